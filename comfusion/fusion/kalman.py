"""Kalman estimators of the whole-body CoM, offered next to the complementary filter.

Two estimators, both fed the signals of one trial at the point rate ``fs`` (lab frame, SI, time on
axis 0, shape (n, 3)):

- :func:`classical_kalman`: the "classical" Kalman filter that Carpentier et al. (2015, section
  V-C) compare their complementary filter against. Per lab axis, state ``[c, c_d, c_dd]`` driven
  by white jerk (their eq. 13-14); ``kin``, ``acc`` and ``cp`` are measurements of ``c``,
  ``c_dd`` and ``c`` corrupted by white noise.
- :func:`masuya_kalman`: Masuya & Sugihara's filter (eq. 15-23). State ``[p, v]`` (6), input
  ``u = acc`` (f/m - g), measurements ``[kin, kin velocity, tau]`` with the moment equation
  ``-[f x] p = tau`` as the third block of ``C_k``.

``smooth=True`` adds a Rauch-Tung-Striebel pass (the zero-phase mode for files); ``smooth=False``
is the causal filter. Frames where a measurement is unavailable (NaN kin; no contact for ``cp`` and
``tau``; an incomplete wrench for ``acc``, ``cp`` and ``tau``) contribute nothing on that frame.
Noise settings default to values derived from the trial itself (:func:`estimate_noise`): each
signal's error level as measured by its disagreement with the plate signals in the bands where
those are trusted, so that both filters weigh kin against the plates instead of following it.

:func:`mame` and :func:`rmse` are Masuya & Sugihara's error metrics (eq. 31-32).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion.complementary import fuse_zero_phase
from comfusion.plates.central_axis import central_axis_at_height

__all__ = [
    "KalmanNoise",
    "KalmanResult",
    "classical_kalman",
    "estimate_noise",
    "mame",
    "masuya_kalman",
    "rmse",
]

# Gaussian MAD -> standard deviation.
_MAD_TO_STD = 1.482602218505602
# Numerical floors (variance units of each field): far below any lab instrument's resolution, they
# only keep innovation covariances invertible when a synthetic signal is exactly noise-free.
_KIN_VAR_FLOOR = 1e-12  # (1 um)^2
_ACC_VAR_FLOOR = 1e-8  # (1e-4 m/s^2)^2
_MOMENT_VAR_FLOOR = 1e-8  # (1e-4 N m)^2
# Fewest samples a variance is estimated from; with fewer the field is NaN ("not estimated").
_MIN_SAMPLES = 8
# Relative change of the predicted covariance below which the Riccati recursion is at its fixed
# point and its gain is held for the rest of a stretch of identical measurement patterns.
_HOLD_RTOL = 1e-11
# Shortest stretch of a constant recursion worth solving in modal form with scipy.signal.lfilter.
_MODAL_MIN_LEN = 32
# Largest eigenvector condition number accepted for the modal form (else the exact loop runs).
_MODAL_MAX_COND = 1e4


# --------------------------------------------------------------------------------------------
# Noise settings
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KalmanNoise:
    """Every noise setting of both filters, per lab axis (x, y, z).

    Each field holds three floats (a scalar broadcasts to the three axes). A field may be NaN,
    meaning "not estimated" (e.g. ``cp_var`` for a trial without contact); a filter raises only if
    it needs that field on some frame. All values must otherwise be finite and > 0.
    """

    kin_var: tuple[float, float, float]
    """Variance per sample of the geometric CoM ``kin``'s error (m²): its whole error level,
    a constant bias included, as the white-noise model must carry it."""
    acc_var: tuple[float, float, float]
    """White-noise variance of the plate acceleration ``acc`` per sample ((m/s²)²): its
    high-frequency noise floor (the classical filter's acc measurement)."""
    cp_var: tuple[float, float, float]
    """Error variance of the central-axis projection ``cp`` per sample (m²); classical filter."""
    moment_var: tuple[float, float, float]
    """Variance per sample of the white noise that matches the error of the moment equation
    ``-[f x] p = tau`` below f2 ((N·m)²); Masuya's filter."""
    motion_acc_var: tuple[float, float, float]
    """Variance of the true CoM acceleration over the trial ((m/s²)²)."""
    motion_time: tuple[float, float, float]
    """Correlation time of the CoM acceleration, sigma_acc / sigma_jerk (s); also sets the
    window of Masuya's kin velocity."""
    kin_velocity_var: tuple[float, float, float] = (math.nan,) * 3
    """Error variance per sample of Masuya's kin velocity with the centred window ((m/s)²);
    NaN: ``kin_var * sum(h²)``, h the Savitzky-Golay weights (kin's error taken as white)."""
    input_var: tuple[float, float, float] = (math.nan,) * 3
    """Variance per sample of the white noise that matches the error of ``acc`` below f2
    ((m/s²)²): the input noise of Masuya's time update (its process noise); NaN: ``acc_var``."""

    def __post_init__(self) -> None:
        for spec in fields(self):
            raw = getattr(self, spec.name)
            try:
                value = np.broadcast_to(np.asarray(raw, dtype=float), (3,))
            except (TypeError, ValueError):
                raise ComfusionError(
                    f"noise setting {spec.name} must be a number or 3 numbers, got {raw!r}"
                ) from None
            bad = ~np.isnan(value) & ~(np.isfinite(value) & (value > 0))
            if np.any(bad):
                raise ComfusionError(
                    f"noise setting {spec.name} must be finite and > 0 (NaN: not estimated), "
                    f"got {value.tolist()}"
                )
            object.__setattr__(self, spec.name, tuple(float(v) for v in value))

    @property
    def jerk_psd(self) -> NDArray[np.float64]:
        """White-jerk spectral density of the classical filter's process (m²/s⁵), shape (3,).

        ``motion_acc_var / motion_time``: a random walk of the acceleration with this density
        wanders by one acceleration standard deviation over one correlation time.
        """
        return np.asarray(self.motion_acc_var) / np.asarray(self.motion_time)

    @property
    def blind_acc_psd(self) -> NDArray[np.float64]:
        """White-acceleration density used where the wrench is incomplete (m²/s³), shape (3,).

        ``motion_acc_var * motion_time``: where ``acc`` must not be used, Masuya's filter
        propagates with zero input and lets the velocity random-walk by one
        ``sigma_acc * motion_time`` per correlation time (the inflated process noise).
        """
        return np.asarray(self.motion_acc_var) * np.asarray(self.motion_time)

    def require(self, names: Sequence[str], who: str) -> None:
        """Raise ComfusionError if any of the named fields is NaN (not estimated)."""
        for name in names:
            if np.any(np.isnan(getattr(self, name))):
                raise ComfusionError(
                    f"{who} needs noise setting {name}, which could not be estimated from "
                    "this trial; pass a KalmanNoise that sets it"
                )


@dataclass(frozen=True, eq=False)
class KalmanResult:
    """Output of :func:`classical_kalman` and :func:`masuya_kalman`.

    Attributes:
        com: estimated CoM position, (n, 3), m, lab frame.
        velocity: estimated CoM velocity, (n, 3), m/s, lab frame.
        com_std: posterior standard deviation of each position component, (n, 3), m (filtered
            or smoothed, as ``com``); it is the model's own uncertainty, valid insofar as the
            white-noise assumptions hold.
        noise: the noise settings used (estimated from the trial or passed in).
        smoothed: True when the Rauch-Tung-Striebel pass ran (zero-phase), False for the
            causal filter.
    """

    com: NDArray[np.float64]
    velocity: NDArray[np.float64]
    com_std: NDArray[np.float64]
    noise: KalmanNoise
    smoothed: bool


def estimate_noise(
    kin: ArrayLike,
    acc: ArrayLike,
    cp: ArrayLike | None,
    force: ArrayLike | None,
    moment: ArrayLike | None,
    fs: float,
    contact: ArrayLike,
    wrench_complete: ArrayLike,
    *,
    f1: float = 4.0,
    f2: float = 0.4,
) -> KalmanNoise:
    """Derive every noise setting from the trial itself (the defaults of both filters).

    Args:
        kin: geometric CoM (n, 3), m, NaN where missing.
        acc: plate CoM acceleration f/m - g (n, 3), m/s².
        cp: central-axis projection of kin (n, 3), m, or None (then ``cp_var`` is NaN and the
            central axis comes from ``force`` and ``moment``).
        force: total ground reaction on the subject (n, 3), N, or None.
        moment: total contact moment about the lab origin (n, 3), N·m, or None (with ``force``
            None, ``moment_var`` is NaN).
        fs: point rate, Hz.
        contact, wrench_complete: boolean masks (n,).
        f1, f2: the bands in which each signal is trusted (Hz): the central axis below f2, kin
            between f2 and f1, acc above f1 (Carpentier et al.'s spectral analysis; the
            complementary filter's defaults).

    Every error is measured against the **plate reference** r: the zero-phase complementary
    estimate with f1 and f2, i.e. the central axis below f2, kin in [f2, f1] and acc above f1,
    each plate signal only on frames where it is usable (kin stands in elsewhere). The statistics
    use only frames where kin is finite and the wrench complete; ``cp`` and the moment also need
    contact. Rules, per lab axis:

    - ``kin_var = mean((kin - r)²)``, at least kin's white-noise level (below): kin's error
      outside [f2, f1], where the plates can check it: its bias and slow drift against the
      central axis (which misses the CoM by M_G x f / |f|², and M_G averages to delta L / T ->
      0), its fast error against acc. The mean square counts a bias as noise of that size: the
      white-noise model has no other place for it.
    - ``cp_var = mean((cp - r)²)`` on contact frames, at least kin's white-noise level: cp's
      error above f2 (angular momentum at gait frequencies, plate noise).
    - ``acc_var``: acc's high-frequency white-noise floor. The third difference passes white
      noise with variance gain C(6, 3) = 20 while a smooth CoM leaks only ``(2 pi f / fs)³`` of
      its amplitude, so ``acc_var = (1.4826 MAD(diff3 acc))² / 20`` (the median ignores heel
      strikes and gap edges). kin's white-noise level is the same statistic of kin.
    - ``kin_velocity_var``: mean square of ``v_kin - integral(acc)`` high-passed at f2 (second-
      order Butterworth, zero phase), v_kin the centred Savitzky-Golay velocity of Masuya's
      filter: above f2 the integral of acc drifts far less than kin's velocity errs (soft
      tissue moves at 0.3-3 Hz); below f2 kin's errors are too slow to have a velocity. At
      least kin's white noise through the Savitzky-Golay weights.
    - ``moment_var`` and ``input_var`` are **low-band levels**: the variance of the white noise
      whose spectral density below f2 equals the error's. For the moment, of ``tau - r x f``
      (M_G plus the plate errors); for acc, of ``acc - kin''`` (kin's bias and soft-tissue
      motion have almost no acceleration below f2). Masuya's filter takes its position offset
      from kin and the moment equation, and above the gait band its prediction (acc
      integrated, with kin's velocity) is the better estimate; how much of kin's bias the
      moment removes is set by the moment's error below f2, and how far the prediction drifts
      by acc's error there - not by their far larger variance at gait frequencies and above,
      which that structure rejects. Only stretches of complete wrench (flight included, the
      moment counting as absent there) of at least 1 / f2 can resolve the band: without one,
      input_var is NaN (Masuya's filter then uses acc_var) and moment_var is the residual's
      whole variance.
    - ``motion_acc_var``: variance of acc minus its noise variance.
    - ``motion_time``: ``sigma_acc / sigma_jerk`` of the acceleration vector (variances summed
      over the axes, the same value on each axis), with the jerk variance from the first
      difference of acc, ``(var(diff acc) - 2 acc_var) / dt²`` (noise removed); clamped to
      [2 dt, trial duration]. Both feed the process noise (:attr:`KalmanNoise.jerk_psd`,
      :attr:`KalmanNoise.blind_acc_psd`). Without any usable plate frame they come from the
      second and third differences of kin instead (with a DataWarning); kin_var is then kin's
      white-noise level and the plate-checked fields are NaN.

    What the trial cannot tell is not counted: kin's error inside [f2, f1] (only kin measures
    position there) and its constant error along f, mostly vertical (the central axis runs
    along f, acc loses constants). A slow disagreement between kin and the central axis is
    taken as kin's (it is, for a constant); a moment error slow enough to move the axis itself
    below f2 therefore shows in kin_var, not in moment_var. Near frames where a plate signal is
    unusable the reference leans on kin, which lowers kin_var and cp_var a little.

    Nothing in these rules is fitted to a trial: f1 and f2 are the published bands, and the
    rest are mean squares and spectral levels of the trial's own disagreements. The statistics
    use the whole trial, so a causal filter run with these defaults is causal in its state
    estimate, not in its settings; pass a KalmanNoise for strictly online use.
    """
    kin_a, acc_a, dt = _check_common(kin, acc, fs)
    n = kin_a.shape[0]
    contact_m = _as_mask("contact", contact, n)
    complete_m = _as_mask("wrench_complete", wrench_complete, n)
    if not (0 < f2 < f1 < 0.5 * fs):
        raise ComfusionError(f"the trusted bands need 0 < f2 < f1 < fs/2, got f1={f1}, f2={f2}")
    kin_rows = np.isfinite(kin_a).all(axis=1)
    acc_ok = complete_m & np.isfinite(acc_a).all(axis=1)

    white = _white_noise_var(kin_a)
    if np.isnan(white).any():
        raise ComfusionError(
            f"kin needs at least {_MIN_SAMPLES + 3} frames with finite values in a row on every "
            "axis to estimate its noise; pass a KalmanNoise instead"
        )
    white = np.maximum(white, _KIN_VAR_FLOOR)
    acc_var = np.maximum(_white_noise_var(np.where(acc_ok[:, None], acc_a, np.nan)), _ACC_VAR_FLOOR)

    # The central axis: given as cp (classical filter), or from the wrench (Masuya's filter).
    cp_a = None if cp is None else _as_signal("cp", cp, n)
    force_a = moment_a = None
    tau_ok = np.zeros(n, dtype=bool)
    if force is not None and moment is not None:
        force_a = _as_signal("force", force, n)
        moment_a = _as_signal("moment", moment, n)
        tau_ok = (
            contact_m
            & complete_m
            & np.isfinite(force_a).all(axis=1)
            & np.isfinite(moment_a).all(axis=1)
            & kin_rows
        )
    kin_filled = _fill_gaps(kin_a)
    if cp_a is not None:
        axis_point = cp_a
        axis_ok = contact_m & complete_m & np.isfinite(cp_a).all(axis=1) & kin_rows
    elif force_a is not None and tau_ok.any():
        # as the pipeline's cp: the central axis at kin's height, "up" being the mean reaction
        up = force_a[tau_ok].sum(axis=0)
        up /= np.linalg.norm(up)
        with np.errstate(invalid="ignore", divide="ignore"):
            axis_point = central_axis_at_height(kin_filled, force_a, moment_a, up)
        axis_ok = tau_ok & np.isfinite(axis_point).all(axis=1)
    else:
        axis_point, axis_ok = kin_filled, np.zeros(n, dtype=bool)

    motion_acc_var, motion_time = _motion_statistics(kin_a, acc_a, acc_ok, white, acc_var, dt)
    checked = acc_ok & kin_rows  # frames where the plates can check kin
    reference = None
    if checked.sum() >= _MIN_SAMPLES:
        reference = _plate_reference(kin_filled, acc_a, axis_point, acc_ok, axis_ok, fs, f1, f2)

    kin_var = white
    kin_velocity_var = np.full(3, np.nan)
    cp_var = np.full(3, np.nan)
    moment_var = np.full(3, np.nan)
    input_var = np.full(3, np.nan)
    if reference is not None:
        gap = kin_a - reference  # = kin's error outside [f2, f1] - what the plates get wrong there
        kin_var = np.maximum(np.mean(gap[checked] ** 2, axis=0), white)
        velocity, gains = _kin_velocity(kin_a, dt, motion_time, causal=False, lead=0.5)
        kin_velocity_var = np.maximum(
            _velocity_error_var(velocity, kin_filled, acc_a, checked, fs, f2), white * gains
        )
        if cp_a is not None and axis_ok.sum() >= _MIN_SAMPLES:
            cp_var = np.maximum(np.mean((cp_a - reference)[axis_ok] ** 2, axis=0), white)
        if tau_ok.sum() >= _MIN_SAMPLES:
            residual = moment_a - np.cross(reference, force_a)  # = M_G + plate errors
            # flight frames belong to the record (the moment is absent there, not an error)
            moment_var = _low_band_level(residual, checked, fs, f2, present=tau_ok)
            if np.isnan(moment_var).any():  # no record as long as 1 / f2: its whole variance
                moment_var = residual[tau_ok].var(axis=0)
            moment_var = np.maximum(moment_var, _MOMENT_VAR_FLOOR)
        input_var = np.maximum(_input_level(kin_filled, acc_a, checked, fs, f1, f2), _ACC_VAR_FLOOR)

    return KalmanNoise(
        kin_var=tuple(kin_var),
        acc_var=tuple(acc_var),
        cp_var=tuple(cp_var),
        moment_var=tuple(moment_var),
        motion_acc_var=tuple(motion_acc_var),
        motion_time=tuple(motion_time),
        kin_velocity_var=tuple(kin_velocity_var),
        input_var=tuple(input_var),
    )


def _white_noise_var(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-column white-noise variance from the MAD of the third difference; NaN if too few."""
    third = np.diff(x, n=3, axis=0)
    out = np.full(x.shape[1], np.nan)
    for axis in range(x.shape[1]):
        values = third[np.isfinite(third[:, axis]), axis]
        if values.size >= _MIN_SAMPLES:
            mad = np.median(np.abs(values - np.median(values)))
            out[axis] = (_MAD_TO_STD * mad) ** 2 / 20.0
    return out


def _low_band_level(
    x: NDArray[np.float64],
    mask: NDArray[np.bool_],
    fs: float,
    edge_hz: float,
    present: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Per-sample variance (k,) of the white noise whose density below ``edge_hz`` equals x's.

    x (n, k) is used on ``mask`` frames, about its mean there, each stretch of them tapered by
    raised-cosine ramps of half a period of ``edge_hz`` (an abrupt start or end would leak x's
    high-frequency content into the low band); only stretches of at least one period count.
    ``present`` (within mask) marks where the measurement exists: elsewhere on mask x counts as
    0 (the moment in flight), and the level is per present frame. The tapered series is
    low-passed forward and backward by a 4th-order Butterworth filter at ``edge_hz`` with zeros
    around it; white noise of variance r on the present frames leaves that with energy
    ``r sum(w²) sum(g²)`` (w the taper there, g the filter's impulse response, ``sum(g²) =
    mean(|H|^4)`` over [0, fs/2)), hence ``r = sum(low²) / (sum(w²) mean(|H|^4))``. NaN
    without a long enough stretch.
    """
    period = max(_MIN_SAMPLES, round(fs / edge_hz))
    mask = _long_runs(mask, period)  # shorter stretches cannot resolve the band
    present = mask if present is None else present & mask
    if not present.any():
        return np.full(x.shape[1], np.nan)
    taper = _stretch_taper(mask, period // 2)
    centred = np.where(present[:, None], x - x[present].mean(axis=0), 0.0) * taper[:, None]
    pad = np.zeros((math.ceil(4.0 * fs / edge_hz), x.shape[1]))  # ~25 time constants
    sos = signal.butter(4, edge_hz, fs=fs, output="sos")
    low = signal.sosfiltfilt(sos, np.concatenate([pad, centred, pad]), axis=0, padtype=None)
    _, response = signal.sosfreqz(sos, worN=1 << 16, fs=fs)
    gain = float(np.mean(np.abs(response) ** 4))
    return np.sum(low**2, axis=0) / (gain * float(np.sum(taper[present] ** 2)))


def _long_runs(mask: NDArray[np.bool_], length: int) -> NDArray[np.bool_]:
    """``mask`` with its runs of True shorter than ``length`` frames cleared."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, stops = edges[0::2], edges[1::2]
    out = np.zeros_like(mask)
    for start, stop in zip(starts, stops, strict=True):
        if stop - start >= length:
            out[start:stop] = True
    return out


def _stretch_taper(mask: NDArray[np.bool_], ramp: int) -> NDArray[np.float64]:
    """Weights (n,): 0 off ``mask``, rising as sin² over ``ramp`` frames from each end of every
    run of mask frames (the record's ends count as ends)."""
    n = mask.shape[0]
    index = np.arange(n)
    last_off = np.maximum.accumulate(np.where(~mask, index, -1))
    next_off = np.minimum.accumulate(np.where(~mask, index, n)[::-1])[::-1]
    distance = np.minimum(index - last_off, next_off - index)  # >= 1 on mask frames
    return np.where(mask, np.sin(0.5 * np.pi * np.minimum(distance / ramp, 1.0)) ** 2, 0.0)


def _input_level(
    kin_filled: NDArray[np.float64],
    acc: NDArray[np.float64],
    checked: NDArray[np.bool_],
    fs: float,
    f1: float,
    f2: float,
) -> NDArray[np.float64]:
    """White-noise level (3,) (m/s²)² of acc's error below ``f2``: the low-band level of
    ``acc - kin''`` on ``checked`` frames (see :func:`estimate_noise`).

    Both are first low-passed at ``f1`` (which leaves the band below f2 as it is): kin's white
    noise, twice differenced, grows as f^4 and would leak into the low band through the ends
    of the usable stretches. Frames within one time constant of f1 of an unchecked frame (where
    kin's curvature stands in for acc, or kin was interpolated) are left out.
    """
    n = kin_filled.shape[0]
    if n < 3:
        return np.full(3, np.nan)
    sos = signal.butter(2, f1, fs=fs, output="sos")
    padlen = min(n - 1, math.ceil(fs / f1))
    acc_in = np.where(checked[:, None], acc, _curvature(kin_filled, fs))
    smooth_acc = signal.sosfiltfilt(sos, acc_in, axis=0, padlen=padlen)
    smooth_curvature = _curvature(signal.sosfiltfilt(sos, kin_filled, axis=0, padlen=padlen), fs)
    margin = math.ceil(fs / (2 * math.pi * f1))
    usable = ~_dilate(~checked, margin)
    return _low_band_level(smooth_acc - smooth_curvature, usable, fs, f2)


def _dilate(mask: NDArray[np.bool_], frames: int) -> NDArray[np.bool_]:
    """``mask`` grown by ``frames`` on each side."""
    if frames <= 0 or not mask.any():
        return mask
    return np.convolve(mask.astype(float), np.ones(2 * frames + 1), mode="same") > 0.5


def _plate_reference(
    kin_filled: NDArray[np.float64],
    acc: NDArray[np.float64],
    axis_point: NDArray[np.float64],
    acc_ok: NDArray[np.bool_],
    axis_ok: NDArray[np.bool_],
    fs: float,
    f1: float,
    f2: float,
) -> NDArray[np.float64] | None:
    """Zero-phase complementary estimate (n, 3), m: kin in [f2, f1], acc above f1, the central
    axis below f2. Where acc or the axis is unusable kin stands in for it, so that nothing but
    kin enters there. None when the trial is too short for the filter."""
    acc_in = np.where(acc_ok[:, None], acc, _curvature(kin_filled, fs))
    axis_in = np.where(axis_ok[:, None], axis_point, kin_filled)
    try:
        return fuse_zero_phase(kin_filled, acc_in, axis_in, fs, f1=f1, f2=f2).com
    except ComfusionError:
        return None


def _velocity_error_var(
    kin_velocity: NDArray[np.float64],
    kin_filled: NDArray[np.float64],
    acc: NDArray[np.float64],
    checked: NDArray[np.bool_],
    fs: float,
    edge_hz: float,
) -> NDArray[np.float64]:
    """Mean square (3,) (m/s)² of kin's velocity minus the integral of acc, high-passed at
    ``edge_hz``, on ``checked`` frames (see :func:`estimate_noise`); NaN with too few frames.

    Both velocities are taken at ``t_k + dt/2``: the running sum of acc is the velocity at the
    middle of each step. Off ``checked`` frames kin's curvature stands in for acc.
    """
    n = kin_filled.shape[0]
    acc_in = np.where(checked[:, None], acc, _curvature(kin_filled, fs))
    gap = kin_velocity - np.cumsum(acc_in, axis=0) / fs
    ok = checked & np.isfinite(gap).all(axis=1)
    if ok.sum() < _MIN_SAMPLES or n < 2:
        return np.full(3, np.nan)
    sos = signal.butter(2, edge_hz, btype="highpass", fs=fs, output="sos")
    filled = _fill_gaps(np.where(ok[:, None], gap, np.nan))
    high = signal.sosfiltfilt(sos, filled, axis=0, padlen=min(n - 1, math.ceil(fs / edge_hz)))
    return np.mean(high[ok] ** 2, axis=0)


def _curvature(x: NDArray[np.float64], fs: float) -> NDArray[np.float64]:
    """Central second difference (n, k) times fs², the end values repeated (n >= 3)."""
    out = np.empty_like(x)
    if x.shape[0] < 3:
        out[:] = 0.0
        return out
    out[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * fs**2
    out[0], out[-1] = out[1], out[-2]
    return out


def _fill_gaps(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear interpolation across NaN samples, per column (ends held); all-NaN columns stay."""
    out = x.copy()
    index = np.arange(x.shape[0])
    for column in range(x.shape[1]):
        ok = np.isfinite(x[:, column])
        if ok.any() and not ok.all():
            out[:, column] = np.interp(index, index[ok], x[ok, column])
    return out


def _motion_statistics(
    kin: NDArray[np.float64],
    acc: NDArray[np.float64],
    acc_ok: NDArray[np.bool_],
    kin_var: NDArray[np.float64],
    acc_var: NDArray[np.float64],
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Variance of the CoM acceleration and its correlation time, noise removed."""
    n = kin.shape[0]
    masked = np.where(acc_ok[:, None], acc, np.nan)
    first = np.diff(masked, axis=0)
    if np.isfinite(first[:, 0]).sum() >= _MIN_SAMPLES:
        acc_motion = np.nanvar(masked, axis=0) - acc_var
        jerk_motion = (np.nanvar(first, axis=0) - 2.0 * acc_var) / dt**2
        floor = acc_var
    else:
        warnings.warn(
            "no usable force-plate frames: the process noise comes from kin derivatives",
            DataWarning,
            stacklevel=3,
        )
        acc_motion = (np.nanvar(np.diff(kin, n=2, axis=0), axis=0) - 6.0 * kin_var) / dt**4
        jerk_motion = (np.nanvar(np.diff(kin, n=3, axis=0), axis=0) - 20.0 * kin_var) / dt**6
        floor = np.full(3, _ACC_VAR_FLOOR)
    acc_motion = np.maximum(np.nan_to_num(acc_motion, nan=0.0), floor)
    # One time scale for the acceleration vector (sums over the axes): the axis with little or
    # slow motion (mediolateral in gait) has a jerk buried in plate noise, and its own ratio
    # would be meaningless; the vector's is dominated by the axes where it is resolvable.
    jerk_total = float(np.nansum(jerk_motion))
    duration = max(n * dt, 2.0 * dt)
    if jerk_total > 0:
        corr_time = min(max(math.sqrt(float(acc_motion.sum()) / jerk_total), 2.0 * dt), duration)
    else:
        corr_time = duration
    return acc_motion, np.full(3, corr_time)


# --------------------------------------------------------------------------------------------
# The two filters
# --------------------------------------------------------------------------------------------


def classical_kalman(
    kin: ArrayLike,
    acc: ArrayLike,
    cp: ArrayLike,
    fs: float,
    contact: ArrayLike,
    wrench_complete: ArrayLike,
    noise: KalmanNoise | None = None,
    smooth: bool = False,
) -> KalmanResult:
    """The "classical" Kalman filter of Carpentier et al. 2015 (section V-C), per lab axis.

    Args:
        kin: geometric CoM (n, 3), m, lab frame; NaN where it could not be computed.
        acc: plate CoM acceleration f/m - g (n, 3), m/s².
        cp: projection of kin on the central axis of the contact wrench (n, 3), m.
        fs: point rate, Hz.
        contact: (n,) bool, |f| above the flight threshold.
        wrench_complete: (n,) bool, False where a foot is on the floor off the plates.
        noise: noise settings; None estimates them from the trial (:func:`estimate_noise`).
        smooth: run the Rauch-Tung-Striebel smoother after the filter (zero phase).

    Model, independently on each lab axis: state ``[c, c_d, c_dd]`` with white jerk of density
    :attr:`KalmanNoise.jerk_psd` (eq. 13-14 of the paper, discretised exactly), measurements
    ``kin = c + w``, ``acc = c_dd + w``, ``cp = c + w`` with white noise of variances ``kin_var``,
    ``acc_var`` and ``cp_var``. A measurement is skipped on frames where it is unavailable: kin
    where NaN; acc where the wrench is incomplete (in flight acc = -g is used); cp without contact
    or with an incomplete wrench. Where acc is skipped the jerk model alone carries the
    acceleration, so the estimate follows kin and cannot drift in free fall.

    The default variances are each signal's whole error level per sample (:func:`estimate_noise`),
    as a white-noise design would set them. At low frequency the filter then averages kin and cp
    with weights 1 / kin_var and 1 / cp_var; cp's variance is dominated by its gait-frequency
    error, so most of kin's bias stays (the paper's point against this filter), while acc is
    used wherever its noise floor beats kin's error level.

    The model is time invariant, so the gain is the fixed point of the Riccati recursion within
    every stretch of identical measurement availability; those stretches (and the smoother's) are
    solved in modal form with ``scipy.signal.lfilter``, the transients between them exactly.

    Returns:
        KalmanResult with com, velocity and com_std of shape (n, 3).
    """
    kin_a, acc_a, dt = _check_common(kin, acc, fs)
    n = kin_a.shape[0]
    cp_a = _as_signal("cp", cp, n)
    contact_m = _as_mask("contact", contact, n)
    complete_m = _as_mask("wrench_complete", wrench_complete, n)
    if noise is None:
        noise = estimate_noise(kin_a, acc_a, cp_a, None, None, fs, contact_m, complete_m)
    acc_ok = complete_m & np.isfinite(acc_a).all(axis=1)
    cp_ok = contact_m & complete_m & np.isfinite(cp_a).all(axis=1)
    needed = ["kin_var", "motion_acc_var", "motion_time"]
    needed += ["acc_var"] if acc_ok.any() else []
    needed += ["cp_var"] if cp_ok.any() else []
    noise.require(needed, "classical_kalman")

    transition = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    jerk_cov = np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    rows = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # kin, acc, cp
    available = np.stack(
        [np.isfinite(kin_a), np.repeat(acc_ok[:, None], 3, 1), np.repeat(cp_ok[:, None], 3, 1)],
        axis=2,
    )  # (n, axis, measurement)
    measured = np.stack([kin_a, acc_a, cp_a], axis=2)
    variances = np.nan_to_num(
        np.column_stack([noise.kin_var, noise.acc_var, noise.cp_var]), nan=1.0
    )

    velocity0, velocity_var = _initial_velocity(kin_a, dt, noise)
    x0 = np.empty((3, 3))
    p0 = np.zeros((3, 3, 3))
    for axis in range(3):
        kin_first, kin_spread = _first_and_spread(kin_a[:, axis])
        acc_first, acc_spread = _first_and_spread(np.where(acc_ok, acc_a[:, axis], np.nan))
        if math.isnan(acc_first):
            acc_first, acc_spread = 0.0, noise.motion_acc_var[axis]
        else:
            acc_spread += noise.acc_var[axis]
        x0[axis] = (kin_first, velocity0[axis], acc_first)
        p0[axis] = np.diag([kin_spread + noise.kin_var[axis], velocity_var[axis], acc_spread])
    state, cov = _linear_kalman(
        transition,
        np.broadcast_to(noise.jerk_psd[:, None, None] * jerk_cov, (n, 3, 3, 3)),
        np.broadcast_to(rows, (n, 3, 3, 3)),
        available,
        measured,
        variances,
        np.zeros((n, 3, 3)),
        x0,
        p0,
        smooth,
    )
    com = state[:, :, 0].copy()
    velocity = state[:, :, 1].copy()
    std = np.sqrt(cov[:, :, 0, 0])
    return KalmanResult(com=com, velocity=velocity, com_std=std, noise=noise, smoothed=smooth)


def masuya_kalman(
    kin: ArrayLike,
    acc: ArrayLike,
    force: ArrayLike,
    moment: ArrayLike,
    fs: float,
    contact: ArrayLike,
    wrench_complete: ArrayLike,
    noise: KalmanNoise | None = None,
    smooth: bool = False,
) -> KalmanResult:
    """Masuya & Sugihara's Kalman filter fusing kinematics, plate force and moment (eq. 15-23).

    Args:
        kin: geometric CoM (n, 3), m, lab frame; NaN where it could not be computed.
        acc: plate CoM acceleration f/m - g (n, 3), m/s² (the input u).
        force: total ground reaction on the subject (n, 3), N, lab frame.
        moment: total contact moment about the lab origin (n, 3), N·m (tau of eq. 13).
        fs: point rate, Hz.
        contact: (n,) bool, |f| above the flight threshold.
        wrench_complete: (n,) bool, False where a foot is on the floor off the plates.
        noise: noise settings; None estimates them from the trial (:func:`estimate_noise`).
        smooth: run the Rauch-Tung-Striebel smoother after the filter (zero phase).

    Model: state ``x = [p, v]``; forward-difference time update ``x_{k+1} = A x_k + u_k`` with
    ``A = [[I, dt I], [0, I]]``, ``u_k = [0, dt acc_k]`` (eq. 17, 22-23); measurements
    ``y_k = [kin, kin velocity, tau] = C_k x_k + w`` with ``C_k = [[I, 0], [0, I], [-[f_k x], 0]]``
    (eq. 18) and the measurement update of eq. 19-21 (in Joseph form, for symmetry).

    - Kin velocity: the derivative of a local quadratic least-squares fit of kin
      (Savitzky-Golay: a low-pass and a central difference in one FIR), over an odd window of
      about one acceleration correlation time (``motion_time``, at least 5 samples): a quadratic
      is exact over a span in which the acceleration barely changes, and a longer window would
      only bias it. Centred (zero phase) when ``smooth``, trailing (causal, fitted to samples up
      to k) otherwise. The slope is taken at ``t_k + dt/2`` because the forward difference of
      eq. 17 makes ``v_k`` the mean velocity over ``[t_k, t_k+1]``; without that shift the
      velocity and position measurements disagree by ``acc dt / 2`` (2.5 cm/s in flight at
      200 Hz). Windows that touch a gap give no velocity. Its variance is
      ``kin_velocity_var`` (for the trailing window plus kin's white noise times the extra gain
      sum(h²) of its weights h), or ``kin_var * sum(h²)`` when that field is NaN.
    - Measurement variances: ``kin_var`` for kin, ``moment_var`` for tau (see
      :func:`estimate_noise` for why the moment's is its low-band level).
    - Process noise Q_s (cov of w_s dt): velocity ``input_var dt²`` (acc's error integrated over
      one step; ``acc_var`` when NaN) and position ``(dt²/2)² motion_acc_var`` (the
      acceleration term the forward difference drops).
    - Unavailable measurements are skipped: kin and its velocity where NaN; tau without contact
      or with an incomplete wrench. Where the wrench is incomplete (or acc is NaN) acc is wrong:
      the input is set to zero and Q_s becomes the exact white-acceleration covariance of
      density :attr:`KalmanNoise.blind_acc_psd`, so the estimate follows kin and its velocity
      without free-fall drift. In flight (no contact, complete wrench) u = acc = -g is used.

    The gain depends on f_k, so this runs a loop over frames with 6 x 6 and 9 x 9 matrices.

    Returns:
        KalmanResult with com, velocity and com_std of shape (n, 3); the velocity reported at
        t_k is ``v_k - u_k / 2`` (see above).
    """
    kin_a, acc_a, dt = _check_common(kin, acc, fs)
    n = kin_a.shape[0]
    force_a = _as_signal("force", force, n)
    moment_a = _as_signal("moment", moment, n)
    contact_m = _as_mask("contact", contact, n)
    complete_m = _as_mask("wrench_complete", wrench_complete, n)
    if noise is None:
        noise = estimate_noise(kin_a, acc_a, None, force_a, moment_a, fs, contact_m, complete_m)
    acc_ok = complete_m & np.isfinite(acc_a).all(axis=1)
    tau_ok = (
        contact_m
        & complete_m
        & np.isfinite(force_a).all(axis=1)
        & np.isfinite(moment_a).all(axis=1)
    )
    needed = ["kin_var", "motion_acc_var", "motion_time"]
    needed += ["acc_var"] if acc_ok.any() and np.isnan(noise.input_var).any() else []
    needed += ["moment_var"] if tau_ok.any() else []
    noise.require(needed, "masuya_kalman")

    # Forward differences (eq. 17) make v_k the mean velocity over [t_k, t_k+1], i.e. the
    # velocity at t_k + dt/2: measure kin's velocity there, and report v_k - u_k/2 below.
    kin_velocity, gain = _kin_velocity(kin_a, dt, noise.motion_time, causal=not smooth, lead=0.5)
    kin_var = np.asarray(noise.kin_var)
    velocity_var = kin_var * gain
    estimated = np.isfinite(noise.kin_velocity_var)
    if estimated.any():
        velocity_var = np.where(estimated, noise.kin_velocity_var, velocity_var)
        if not smooth:
            # kin_velocity_var holds for the centred window; the trailing one passes kin's
            # white noise with the larger gain of its weights
            centred_gain = np.array(
                [
                    float(w @ w)
                    for w in (
                        _slope_weights(_velocity_window(time, dt, n), False, 0.5, dt)
                        for time in noise.motion_time
                    )
                ]
            )
            white = np.nan_to_num(_white_noise_var(kin_a), nan=0.0)
            velocity_var = velocity_var + np.where(
                estimated, white * np.maximum(gain - centred_gain, 0.0), 0.0
            )
    variances = np.concatenate([kin_var, velocity_var, np.nan_to_num(noise.moment_var, nan=1.0)])
    measured = np.concatenate([kin_a, kin_velocity, moment_a], axis=1)
    available = np.concatenate(
        [np.isfinite(kin_a), np.isfinite(kin_velocity), np.repeat(tau_ok[:, None], 3, axis=1)],
        axis=1,
    )
    rows = np.zeros((n, 9, 6))
    rows[:, 0:3, 0:3] = np.eye(3)
    rows[:, 3:6, 3:6] = np.eye(3)
    rows[:, 6:9, 0:3] = -_skew(np.where(tau_ok[:, None], force_a, 0.0))

    eye = np.eye(3)
    transition = np.block([[eye, dt * eye], [0 * eye, eye]])
    driven = np.zeros((6, 6))
    driven[0:3, 0:3] = np.diag((dt**2 / 2) ** 2 * np.asarray(noise.motion_acc_var))
    input_var = np.where(np.isnan(noise.input_var), noise.acc_var, noise.input_var)
    driven[3:6, 3:6] = np.diag(dt**2 * np.nan_to_num(input_var, nan=0.0))
    q = noise.blind_acc_psd
    blind = np.block(
        [
            [np.diag(q * dt**3 / 3), np.diag(q * dt**2 / 2)],
            [np.diag(q * dt**2 / 2), np.diag(q * dt)],
        ]
    )
    process = np.where(acc_ok[:, None, None], driven, blind)
    inputs = np.zeros((n, 6))
    inputs[:, 3:6] = np.where(acc_ok[:, None], dt * np.nan_to_num(acc_a), 0.0)

    pos_first, pos_spread = zip(*(_first_and_spread(kin_a[:, a]) for a in range(3)), strict=True)
    vel_first, vel_spread = _initial_velocity(kin_a, dt, noise)
    x0 = np.concatenate([pos_first, vel_first])
    p0 = np.diag(np.concatenate([np.asarray(pos_spread) + kin_var, vel_spread]))
    state, cov = _linear_kalman(
        transition,
        process[:, None],
        rows[:, None],
        available[:, None],
        measured[:, None],
        variances[None],
        inputs[:, None],
        x0[None],
        p0[None],
        smooth,
    )
    state, cov = state[:, 0], cov[:, 0]
    std = np.sqrt(np.diagonal(cov[:, 0:3, 0:3], axis1=1, axis2=2))
    return KalmanResult(
        com=state[:, 0:3].copy(),
        velocity=state[:, 3:6] - inputs[:, 3:6] / 2,
        com_std=std.copy(),
        noise=noise,
        smoothed=smooth,
    )


# --------------------------------------------------------------------------------------------
# Metrics of Masuya & Sugihara (eq. 31-32)
# --------------------------------------------------------------------------------------------


def mame(errors: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Mean of the absolute mean error over trials (Masuya & Sugihara eq. 31), per lab axis.

    Args:
        errors: one array per trial (noise pattern) of estimate - truth, shape (n_i, 3), m.
            NaN frames are left out of that trial's mean, axis by axis.

    Returns:
        (3,) array, m: ``mean_i |mean_k e_ik|``; NaN on an axis with no finite frame in some
        trial.
    """
    return np.mean(np.abs(np.stack([_nanmean0(e) for e in _check_errors(errors)])), axis=0)


def rmse(errors: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Root-mean-square error pooled over trials (Masuya & Sugihara eq. 32), per lab axis.

    Args:
        errors: one array per trial of estimate - truth, shape (n_i, 3), m; NaN frames are left
            out of that trial's mean square, axis by axis.

    Returns:
        (3,) array, m: ``sqrt(mean_i mean_k e_ik²)`` (each trial weighs the same, as in eq. 32).
    """
    return np.sqrt(np.mean(np.stack([_nanmean0(e**2) for e in _check_errors(errors)]), axis=0))


def _check_errors(errors: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
    if isinstance(errors, np.ndarray) and errors.ndim == 2:
        raise ComfusionError("errors must be a list of per-trial (n, 3) arrays, not one array")
    checked = [np.asarray(e, dtype=float) for e in errors]
    if not checked:
        raise ComfusionError("errors is empty: give at least one trial's (n, 3) error array")
    for i, e in enumerate(checked):
        if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] == 0:
            raise ComfusionError(f"errors[{i}] must have shape (n, 3) with n >= 1, got {e.shape}")
    return checked


def _nanmean0(x: NDArray[np.float64]) -> NDArray[np.float64]:
    finite = np.isfinite(x)
    count = finite.sum(axis=0)
    total = np.where(finite, x, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


# --------------------------------------------------------------------------------------------
# Linear Kalman filter / RTS smoother shared by both estimators
# --------------------------------------------------------------------------------------------


def _linear_kalman(
    transition: NDArray[np.float64],
    process: NDArray[np.float64],
    rows: NDArray[np.float64],
    available: NDArray[np.bool_],
    measured: NDArray[np.float64],
    variances: NDArray[np.float64],
    inputs: NDArray[np.float64],
    x0: NDArray[np.float64],
    p0: NDArray[np.float64],
    smooth: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Kalman filter (and RTS smoother) for B independent systems with per-frame availability.

    ``x_{k+1} = F x_k + u_k + w_k`` (cov ``process[k]``), ``y_k = H_k x_k + v_k`` (diagonal cov
    ``variances``). Shapes: F (d, d); process (n, B, d, d); rows (n, B, m, d); available,
    measured (n, B, m); variances (B, m); inputs (n, B, d); prior x0 (B, d), p0 (B, d, d) for
    frame 0. Rows of ``H_k`` and entries of ``y_k`` that are not available are zeroed: a zero
    row with unit variance contributes nothing to the gain nor to the innovation.
    Returns the filtered (or smoothed) states (n, B, d) and covariances (n, B, d, d).
    """
    n, batch, d = inputs.shape
    h = rows * available[..., None]
    r = np.where(available, variances, 1.0)
    y = np.where(available, measured, 0.0)
    p_pred, p_filt, gain = _covariance_pass(transition, process, h, r, p0)

    # x_{k|k} = (I - K_k H_k)(F x_{k-1|k-1} + u_{k-1}) + K_k y_k, with x_{-1} such that the
    # prediction of frame 0 is x0 (F is invertible: F^-1 propagates backwards in time).
    closed = np.eye(d) - gain @ h
    shifted_inputs = np.concatenate([np.zeros((1, batch, d)), inputs[:-1]])
    drive = np.einsum("kbij,kbj->kbi", closed, shifted_inputs)
    drive += np.einsum("kbij,kbj->kbi", gain, y)
    start = np.linalg.solve(transition, x0.T).T
    x_filt = np.empty((n, batch, d))
    for b in range(batch):
        x_filt[:, b] = _linear_recursion(closed[:, b] @ transition, drive[:, b], start[b])
    if not smooth:
        return x_filt, p_filt

    # RTS: x_s,k = x_f,k + G_k (x_s,k+1 - x_p,k+1), G_k = P_f,k F^T P_p,k+1^-1 (G_{n-1} = 0).
    smoother = np.zeros((n, batch, d, d))
    smoother[:-1] = np.swapaxes(
        np.linalg.solve(
            np.swapaxes(p_pred[1:], -1, -2), transition @ np.swapaxes(p_filt[:-1], -1, -2)
        ),
        -1,
        -2,
    )
    x_pred_next = np.zeros((n, batch, d))
    x_pred_next[:-1] = x_filt[:-1] @ transition.T + inputs[:-1]
    drive = x_filt - np.einsum("kbij,kbj->kbi", smoother, x_pred_next)
    x_smooth = np.empty((n, batch, d))
    for b in range(batch):
        x_smooth[::-1, b] = _linear_recursion(smoother[::-1, b], drive[::-1, b], np.zeros(d))
    p_smooth = _smoothed_covariance(p_filt, p_pred, smoother)
    return x_smooth, p_smooth


def _covariance_pass(
    transition: NDArray[np.float64],
    process: NDArray[np.float64],
    h: NDArray[np.float64],
    r: NDArray[np.float64],
    p0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Riccati recursion: predicted and filtered covariances (n, B, d, d), gains (n, B, d, m).

    Within a stretch of frames whose (H_k, R_k, Q_k) are identical, once the predicted covariance
    stops changing (relative 1e-11) the fixed point and its gain are held for the rest of the
    stretch: that is the steady-state gain of the time-invariant filter.
    """
    n, batch, m, d = h.shape
    same = np.zeros(n, dtype=bool)
    same[1:] = (
        (h[1:] == h[:-1]).all(axis=(1, 2, 3))
        & (r[1:] == r[:-1]).all(axis=(1, 2))
        & (process[1:] == process[:-1]).all(axis=(1, 2, 3))
    )
    starts = np.flatnonzero(~same)
    stretch_end = np.repeat(np.append(starts[1:], n), np.diff(np.append(starts, n)))

    p_pred = np.empty((n, batch, d, d))
    p_filt = np.empty((n, batch, d, d))
    gain = np.empty((n, batch, d, m))
    eye = np.eye(d)
    diagonal = np.arange(m)
    h_t = np.swapaxes(h, -1, -2)
    f_t = transition.T
    p = np.array(p0, dtype=float)
    k = 0
    while k < n:
        hk, rk = h[k], r[k]
        pht = p @ h_t[k]
        innovation = hk @ pht
        innovation[:, diagonal, diagonal] += rk
        kk = pht @ np.linalg.inv(innovation)
        # Eq. 21 in Joseph form, which stays symmetric positive definite when a prior is vague
        # (metres) and a measurement precise (micrometres): the plain form loses that to
        # cancellation.
        ikh = eye - kk @ hk
        pf = ikh @ p @ np.swapaxes(ikh, -1, -2) + (kk * rk[:, None, :]) @ np.swapaxes(kk, -1, -2)
        pn = transition @ pf @ f_t + process[k]
        p_pred[k], p_filt[k], gain[k] = p, pf, kk
        end = stretch_end[k]
        if end > k + 1 and abs(pn - p).max() <= _HOLD_RTOL * abs(p).max():
            p_pred[k + 1 : end] = p
            p_filt[k + 1 : end] = pf
            gain[k + 1 : end] = kk
            k = end
        else:
            k += 1
        p = pn
    return p_pred, p_filt, gain


def _smoothed_covariance(
    p_filt: NDArray[np.float64], p_pred: NDArray[np.float64], smoother: NDArray[np.float64]
) -> NDArray[np.float64]:
    """RTS covariance ``P_s,k = P_f,k + G_k (P_s,k+1 - P_p,k+1) G_k^T``, held at fixed points."""
    n = p_filt.shape[0]
    p_smooth = np.empty_like(p_filt)
    p_smooth[-1] = p_filt[-1]
    if n == 1:
        return p_smooth
    # Map k uses (G_k, P_f,k, P_p,k+1); equal[k]: map k is identical to map k - 1.
    equal = np.zeros(n - 1, dtype=bool)
    equal[1:] = (
        (smoother[1:-1] == smoother[:-2]).all(axis=(1, 2, 3))
        & (p_filt[1:-1] == p_filt[:-2]).all(axis=(1, 2, 3))
        & (p_pred[2:] == p_pred[1:-1]).all(axis=(1, 2, 3))
    )
    index = np.arange(n - 1)
    stretch_start = np.maximum.accumulate(np.where(equal, 0, index))
    gain_t = np.swapaxes(smoother, -1, -2)
    k = n - 2
    while k >= 0:
        new = p_filt[k] + smoother[k] @ (p_smooth[k + 1] - p_pred[k + 1]) @ gain_t[k]
        p_smooth[k] = new
        start = stretch_start[k]
        if (
            start < k
            and k + 1 <= n - 2
            and equal[k + 1]
            and abs(new - p_smooth[k + 1]).max() <= _HOLD_RTOL * abs(new).max()
        ):
            p_smooth[start:k] = new
            k = start - 1
        else:
            k -= 1
    return p_smooth


def _linear_recursion(
    matrices: NDArray[np.float64], drive: NDArray[np.float64], z_init: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Solve ``z_k = M_k z_{k-1} + b_k`` (k = 0..n-1, ``z_{-1} = z_init``); returns (n, d).

    Stretches where M_k is constant and long are solved in modal form (one first-order
    ``lfilter`` per eigenvalue); the rest runs as an exact loop.
    """
    n, d = drive.shape
    out = np.empty((n, d))
    same = np.zeros(n, dtype=bool)
    same[1:] = (matrices[1:] == matrices[:-1]).all(axis=(1, 2))
    bounds = np.append(np.flatnonzero(~same), n)
    z = np.array(z_init, dtype=float)
    for start, end in itertools.pairwise(bounds):
        segment = None
        if end - start >= _MODAL_MIN_LEN:
            segment = _modal_recursion(matrices[start], drive[start:end], z)
        if segment is None:
            m = matrices[start:end]
            for j in range(end - start):
                z = m[j] @ z + drive[start + j]
                out[start + j] = z
        else:
            out[start:end] = segment
            z = segment[-1]
    return out


def _modal_recursion(
    matrix: NDArray[np.float64], drive: NDArray[np.float64], z_init: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """``z_k = M z_{k-1} + b_k`` for constant M via its eigenbasis; None when M is unsuitable."""
    eigenvalues, vectors = np.linalg.eig(matrix)
    if np.any(np.abs(eigenvalues) >= 1.0) or np.linalg.cond(vectors) > _MODAL_MAX_COND:
        return None  # unstable or nearly defective: the exact loop is safer
    inverse = np.linalg.inv(vectors)
    modal_drive = drive @ inverse.T
    modal_init = inverse @ z_init
    modes = np.empty_like(modal_drive)
    for i, lam in enumerate(eigenvalues):
        modes[:, i], _ = signal.lfilter(
            [1.0], [1.0, -lam], modal_drive[:, i], zi=[lam * modal_init[i]]
        )
    return (modes @ vectors.T).real


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _velocity_window(motion_time: float, dt: float, n: int) -> int:
    """Odd Savitzky-Golay window spanning about one ``motion_time`` (>= 5, <= n samples)."""
    return 2 * max(2, min(round(motion_time / dt / 2), (n - 1) // 2)) + 1


def _slope_weights(window: int, causal: bool, lead: float, dt: float) -> NDArray[np.float64]:
    """FIR weights (window,) of the slope at ``t_k + lead * dt`` of a quadratic least-squares
    fit over ``window`` samples, trailing (causal: the last sample is k) or centred on k."""
    pos = window - 1 if causal else window // 2
    tau = (np.arange(window) - pos - lead) * dt
    return np.linalg.pinv(np.column_stack([np.ones(window), tau, tau**2]))[1]


def _kin_velocity(
    kin: NDArray[np.float64],
    dt: float,
    motion_time: Sequence[float],
    causal: bool,
    lead: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Savitzky-Golay (quadratic) velocity of kin, (n, 3) m/s, and its noise gain sum(h²), (3,).

    The slope at ``t_k + lead * dt`` of a quadratic least-squares fit over an odd window that
    spans about one ``motion_time`` of each axis (at most the trial, at least 5 samples), either
    trailing (causal: samples up to k) or centred on k. NaN wherever the window touches a gap or
    the array end.
    """
    n = kin.shape[0]
    velocity = np.full((n, 3), np.nan)
    gains = np.empty(3)
    for axis in range(3):
        window = _velocity_window(motion_time[axis], dt, n)
        weights = _slope_weights(window, causal, lead, dt)
        pos = window - 1 if causal else window // 2
        gains[axis] = float(weights @ weights)
        if n >= window:
            windows = sliding_window_view(kin[:, axis], window)
            velocity[pos : pos + windows.shape[0], axis] = windows @ weights
    return velocity, gains


def _initial_velocity(
    kin: NDArray[np.float64], dt: float, noise: KalmanNoise
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Prior velocity at frame 0 and its variance, each (3,) (m/s, (m/s)²).

    The mean is the slope at the first finite kin sample of a quadratic least-squares fit over
    the following velocity window (the filters' only look-ahead: a start-up value, like the
    complementary filter's initialisation). The variance is that fit's noise variance plus the
    mean square deviation of the trial's causal kin velocity from it, so the prior is
    uninformative at the scale of the motion (or, without any kin velocity, the mean square speed
    needed to cover kin's excursion within the trial).
    """
    n = kin.shape[0]
    causal_velocity, _ = _kin_velocity(kin, dt, noise.motion_time, causal=True)
    first = np.zeros(3)
    spread = np.empty(3)
    for axis in range(3):
        finite = np.flatnonzero(np.isfinite(kin[:, axis]))
        window = _velocity_window(noise.motion_time[axis], dt, n)
        used = finite[finite < finite[0] + window] if finite.size else finite
        if used.size >= 3:
            tau = (used - used[0]) * dt
            design = np.column_stack([np.ones_like(tau), tau, tau**2])
            coefficients, *_ = np.linalg.lstsq(design, kin[used, axis], rcond=None)
            first[axis] = coefficients[1]
            fit_var = noise.kin_var[axis] * np.linalg.inv(design.T @ design)[1, 1]
        else:
            fit_var = 0.0
        velocities = causal_velocity[np.isfinite(causal_velocity[:, axis]), axis]
        if velocities.size:
            spread[axis] = np.mean((velocities - first[axis]) ** 2) + fit_var
        else:
            excursion = np.nanmax(kin[:, axis]) - np.nanmin(kin[:, axis])
            spread[axis] = (excursion**2 + noise.kin_var[axis]) / (n * dt) ** 2 + fit_var
    return first, spread


def _first_and_spread(x: NDArray[np.float64]) -> tuple[float, float]:
    """First finite value of a 1-D signal and the mean square deviation from it (NaN, 0 if none).

    The prior of a state is its first measured value with the variance of the trial's own
    excursion from it: uninformative at the scale of the motion, exact for a static signal.
    """
    finite = np.flatnonzero(np.isfinite(x))
    if finite.size == 0:
        return math.nan, 0.0
    first = float(x[finite[0]])
    return first, float(np.mean((x[finite] - first) ** 2))


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross-product matrices [v x] of vectors (n, 3) -> (n, 3, 3)."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _check_common(
    kin: ArrayLike, acc: ArrayLike, fs: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    try:
        rate = float(fs)
    except (TypeError, ValueError):
        raise ComfusionError(f"fs must be a number in Hz, got {fs!r}") from None
    if not (math.isfinite(rate) and rate > 0):
        raise ComfusionError(f"fs must be finite and > 0 Hz, got {fs!r}")
    kin_a = _as_signal("kin", kin, None)
    if not np.isfinite(kin_a).any():
        raise ComfusionError("kin has no finite value: nothing to estimate the CoM from")
    acc_a = _as_signal("acc", acc, kin_a.shape[0])
    return kin_a, acc_a, 1.0 / rate


def _as_signal(name: str, x: ArrayLike, n: int | None) -> NDArray[np.float64]:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ComfusionError(f"{name} must be a numeric (n, 3) array") from None
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ComfusionError(f"{name} must have shape (n, 3) with n >= 1, got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ComfusionError(f"{name} has {a.shape[0]} frames but kin has {n}")
    if np.isinf(a).any():
        raise ComfusionError(f"{name} contains infinite values (missing data must be NaN)")
    return a


def _as_mask(name: str, m: ArrayLike, n: int) -> NDArray[np.bool_]:
    a = np.asarray(m)
    if a.shape != (n,):
        raise ComfusionError(f"{name} must be a boolean array of shape ({n},), got {a.shape}")
    if a.dtype != bool:
        if not np.isin(a, (0, 1)).all():
            raise ComfusionError(f"{name} must be boolean (or 0/1)")
        a = a.astype(bool)
    return a
