"""Noise settings of the Kalman estimators (:class:`KalmanNoise`) and their estimation from the
trial itself (:func:`estimate_noise`, the defaults of both filters of :mod:`.kalman`).

Each signal's error level is measured by its disagreement with the **plate reference**, the
zero-phase complementary estimate (:func:`.complementary.fuse_zero_phase`: the central axis
below f2, kin in [f2, f1], acc above f1, Carpentier et al.'s bands), in the bands where the
plates are trusted, so that both filters weigh kin against the plates instead of following it.
Variances per sample and per lab axis: m² (kin, cp), (m/s)² (kin velocity), (m/s²)² (acc, the
input noise and the motion's acceleration), (N·m)² (the moment equation ``-[f x] p = tau`` of
Masuya & Sugihara eq. 18); correlation times in s.

Imports: numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared`,
:mod:`comfusion.plates.central_axis` (the central axis at kin's height), :mod:`.complementary`,
:mod:`.kalman_inputs`; scipy.signal only inside the functions that filter.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.arrays import dilate, interpolate_nan, runs, second_difference
from ..errors import ComfusionError, DataWarning
from ..plates.central_axis import central_axis_at_height
from .complementary import fuse_zero_phase
from .kalman_inputs import _as_mask, _as_signal, _check_common, _kin_velocity, _moment_frames

__all__ = ["KalmanNoise", "estimate_noise"]

# Gaussian MAD -> standard deviation.
_MAD_TO_STD = 1.482602218505602
# Numerical floors (variance units of each field): far below any lab instrument's resolution, they
# only keep innovation covariances invertible when a synthetic signal is exactly noise-free.
_KIN_VAR_FLOOR = 1e-12  # (1 um)^2
_ACC_VAR_FLOOR = 1e-8  # (1e-4 m/s^2)^2
_MOMENT_VAR_FLOOR = 1e-8  # (1e-4 N m)^2
# Fewest samples a variance is estimated from; with fewer the field is NaN ("not estimated").
_MIN_SAMPLES = 8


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
    white, acc_var = _white_levels(kin_a, acc_a, acc_ok)
    cp_a, force_a, moment_a, tau_ok = _wrench_inputs(
        cp, force, moment, n, contact_m, complete_m, kin_rows
    )
    kin_filled = interpolate_nan(kin_a)
    axis_point, axis_ok = _central_axis(
        kin_filled, cp_a, force_a, moment_a, tau_ok, contact_m & complete_m & kin_rows
    )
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
            moment_var = _moment_level(moment_a, force_a, reference, checked, tau_ok, fs, f2)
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


def _white_levels(
    kin: NDArray[np.float64], acc: NDArray[np.float64], acc_ok: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """White-noise variances (3,) of kin (m²) and of acc on ``acc_ok`` frames ((m/s²)²), each
    at least its numerical floor; raises when kin has too few consecutive finite samples."""
    white = _white_noise_var(kin)
    if np.isnan(white).any():
        raise ComfusionError(
            f"kin needs at least {_MIN_SAMPLES + 3} frames with finite values in a row on every "
            "axis to estimate its noise; pass a KalmanNoise instead"
        )
    white = np.maximum(white, _KIN_VAR_FLOOR)
    acc_var = np.maximum(_white_noise_var(np.where(acc_ok[:, None], acc, np.nan)), _ACC_VAR_FLOOR)
    return white, acc_var


def _wrench_inputs(
    cp: ArrayLike | None,
    force: ArrayLike | None,
    moment: ArrayLike | None,
    n: int,
    contact: NDArray[np.bool_],
    complete: NDArray[np.bool_],
    kin_rows: NDArray[np.bool_],
) -> tuple[NDArray[np.float64] | None, ...]:
    """The checked cp (m), force (N) and moment (N·m), each (n, 3) or None, and the (n,) frames
    where the moment equation holds (contact, complete wrench, finite wrench and kin)."""
    cp_a = None if cp is None else _as_signal("cp", cp, n)
    force_a = moment_a = None
    tau_ok = np.zeros(n, dtype=bool)
    if force is not None and moment is not None:
        force_a = _as_signal("force", force, n)
        moment_a = _as_signal("moment", moment, n)
        tau_ok = _moment_frames(contact, complete, force_a, moment_a) & kin_rows
    return cp_a, force_a, moment_a, tau_ok


def _central_axis(
    kin_filled: NDArray[np.float64],
    cp: NDArray[np.float64] | None,
    force: NDArray[np.float64] | None,
    moment: NDArray[np.float64] | None,
    tau_ok: NDArray[np.bool_],
    supported: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The central axis (n, 3), m, and the frames where it is usable: given as ``cp``
    (classical filter) on ``supported`` frames (contact, complete wrench, finite kin), or from
    the wrench (Masuya's filter) at kin's height; without either, kin and no usable frame."""
    if cp is not None:
        return cp, supported & np.isfinite(cp).all(axis=1)
    if force is not None and tau_ok.any():
        # as the pipeline's cp: the central axis at kin's height, "up" being the mean reaction
        up = force[tau_ok].sum(axis=0)
        up /= np.linalg.norm(up)
        with np.errstate(invalid="ignore", divide="ignore"):
            axis_point = central_axis_at_height(kin_filled, force, moment, up)
        return axis_point, tau_ok & np.isfinite(axis_point).all(axis=1)
    return kin_filled, np.zeros(kin_filled.shape[0], dtype=bool)


def _moment_level(
    moment: NDArray[np.float64],
    force: NDArray[np.float64],
    reference: NDArray[np.float64],
    checked: NDArray[np.bool_],
    tau_ok: NDArray[np.bool_],
    fs: float,
    f2: float,
) -> NDArray[np.float64]:
    """``moment_var`` (3,) (N·m)²: the low-band level below ``f2`` of the moment equation's
    error ``tau - r x f`` (see :func:`estimate_noise`), or its whole variance without a record
    as long as 1 / f2; at least the numerical floor."""
    residual = moment - np.cross(reference, force)  # = M_G + plate errors
    # flight frames belong to the record (the moment is absent there, not an error)
    moment_var = _low_band_level(residual, checked, fs, f2, present=tau_ok)
    if np.isnan(moment_var).any():  # no record as long as 1 / f2: its whole variance
        moment_var = residual[tau_ok].var(axis=0)
    return np.maximum(moment_var, _MOMENT_VAR_FLOOR)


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
    from scipy import signal

    period = max(_MIN_SAMPLES, round(fs / edge_hz))
    long = np.zeros_like(mask)
    for start, stop in runs(mask, period):  # shorter stretches cannot resolve the band
        long[start:stop] = True
    mask = long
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
    from scipy import signal

    n = kin_filled.shape[0]
    if n < 3:
        return np.full(3, np.nan)
    sos = signal.butter(2, f1, fs=fs, output="sos")
    padlen = min(n - 1, math.ceil(fs / f1))
    acc_in = np.where(checked[:, None], acc, second_difference(kin_filled, fs))
    smooth_acc = signal.sosfiltfilt(sos, acc_in, axis=0, padlen=padlen)
    smooth_kin = signal.sosfiltfilt(sos, kin_filled, axis=0, padlen=padlen)
    smooth_curvature = second_difference(smooth_kin, fs)
    margin = math.ceil(fs / (2 * math.pi * f1))
    usable = ~dilate(~checked, margin)
    return _low_band_level(smooth_acc - smooth_curvature, usable, fs, f2)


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
    acc_in = np.where(acc_ok[:, None], acc, second_difference(kin_filled, fs))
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
    from scipy import signal

    n = kin_filled.shape[0]
    acc_in = np.where(checked[:, None], acc, second_difference(kin_filled, fs))
    gap = kin_velocity - np.cumsum(acc_in, axis=0) / fs
    ok = checked & np.isfinite(gap).all(axis=1)
    if ok.sum() < _MIN_SAMPLES or n < 2:
        return np.full(3, np.nan)
    sos = signal.butter(2, edge_hz, btype="highpass", fs=fs, output="sos")
    filled = interpolate_nan(np.where(ok[:, None], gap, np.nan))
    high = signal.sosfiltfilt(sos, filled, axis=0, padlen=min(n - 1, math.ceil(fs / edge_hz)))
    return np.mean(high[ok] ** 2, axis=0)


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
