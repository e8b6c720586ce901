"""Data-driven complementary fusion (``--crossover auto``): per-trial error spectra, per-axis
crossovers or minimum-variance weights, and an estimator of kin's constant vertical bias
(issue #8), put together by :func:`fuse_auto`.

Owns :func:`fuse_auto` and :class:`AutoFusionResult`, and the application of zero-phase
position weights to one run (:func:`fuse_with_weights`: double integral of the acceleration,
mirror extension and DCT-I, end settling). The spectra are :mod:`.spectra`'s, the crossovers and
weights :mod:`.crossovers`', the bias :mod:`.bias`'.

Fusion strategies (:func:`fuse_auto`):

- ``paper``: the paper's zero-phase weights with per-axis crossovers f1, f2 that minimise the
  estimated error variance (:func:`.crossovers.choose_crossovers`);
- ``optimal``: per frequency the minimum-variance weights (:func:`.crossovers.optimal_weights`);
  on the simulated trials it is not better than ``paper``, so ``auto`` does not use it;
- ``prior``: the paper's filter at the gait-lab crossovers f1 = 1 Hz, f2 = 0.4 Hz, when the
  trial has less than 3 s of usable runs of 1 s for the spectra;
- ``fixed``: the paper's filter at the given crossovers.

``paper`` and ``optimal`` are applied per usable run by :func:`fuse_with_weights` (mirror
extension and DCT-I, with the acceleration's drift slope and cp's gait-band error settled at the
ends); ``prior`` and ``fixed``, and every strategy in causal mode, by the paper's own filters
(:func:`.complementary.fuse_zero_phase`, ``fuse_causal``) over the whole signals. ``auto``
is ``paper`` with enough data, ``prior`` otherwise. Frames outside the usable runs get kin (the
pipeline hands over to kin there anyway).

Bias: :func:`.bias.estimate_vertical_bias`. Internally everything runs in the frame (h1, h2,
up), whose horizontal axes are the lab axes other than the one closest to ``up`` (for up = ±z:
x, y). Signals in SI (kin, cp in m, acc in m/s²), lab frame, (n, 3); rates and crossovers in Hz.

Imports: numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared`, :mod:`.complementary`,
:mod:`.spectra`, :mod:`.crossovers`, :mod:`.bias`; scipy.fft only inside ``_mirror_filter``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .._shared import dsp
from .._shared.arrays import runs
from ..errors import ComfusionError
from .bias import VerticalBias, estimate_vertical_bias
from .complementary import fuse_causal, fuse_zero_phase
from .crossovers import (
    FusionWeights,
    _analysis_grid,
    _expected_rms,
    _paper_weights,
    choose_crossovers,
    effective_crossovers,
    optimal_weights,
)
from .short_runs import short_run_velocity
from .spectra import ErrorSpectra, _as_mask, _as_signal, _fusion_frame, estimate_error_spectra

__all__ = ["AutoFusionResult", "fuse_auto", "fuse_with_weights", "velocity_with_weights"]

Strategy = Literal["auto", "paper", "prior", "fixed", "optimal"]

# Usable data (runs of at least _MIN_RUN_S) for which "auto" fits the crossovers (s); with
# less it takes the gait-lab prior crossovers (Hz).
_PAPER_MIN_S = 3.0
_PRIOR_F1_HZ = 1.0
_PRIOR_F2_HZ = 0.4
# A usable run shorter than this (s) is fused without cp: its error is locked to the gait cycle
# (angular momentum; ±5-10 cm within a walking step), so a run shorter than a stride (walking
# 1.0-1.3 s) cannot average it out and the run's mean cp is off by centimetres (fuzzing found
# 10 cm on 0.25 s runs left between corrupted plate samples). There kin owns the low band.
_CP_MIN_RUN_S = 1.5
# The velocity's end slopes are the acceleration integral's over this span (s): short against
# the gait cycle, long against the sample noise of the integral (none: it is smooth).
_VELOCITY_END_S = 0.05


# ----------------------------------------------------------------------------------------------
# application
# ----------------------------------------------------------------------------------------------


def _double_integral(acc: np.ndarray, fs: float) -> np.ndarray:
    """The exact inverse of the central second difference: p with p[0] = p[1] = 0 and
    D²p = acc on samples 1..n-2 (acc[0] and acc[-1] are not used). (n, k) -> (n, k), m."""
    n = acc.shape[0]
    out = np.zeros_like(acc)
    if n > 2:
        velocity = np.cumsum(acc[1:-1], axis=0) / fs  # v[k + 1/2] - v[1/2]
        out[2:] = np.cumsum(velocity, axis=0) / fs
    return out


def _polyfit_rows(t: np.ndarray, y: np.ndarray, degree: int, slope: bool = False) -> np.ndarray:
    """Least-squares polynomial of (n, k) ``y`` over ``t``, evaluated at ``t`` (n, k); with
    ``slope``, its derivative along ``t`` instead."""
    degree = min(degree, len(t) - 1)
    vander = np.vander(t, degree + 1, increasing=True)
    coef = np.linalg.lstsq(vander, y, rcond=None)[0]
    if not slope:
        return vander @ coef
    powers = np.arange(1, degree + 1)
    return (vander[:, :degree] * powers) @ coef[1:]


def _mirror_filter(x: np.ndarray, gains) -> np.ndarray:
    """Zero-phase weighting of (n, k) ``x`` extended by mirror symmetry at both ends.

    DCT-I is the DFT of the whole-sample mirror-periodic extension (period 2(n - 1)), so
    multiplying its coefficients by real ``gains(freqs_hz)`` (k', k) weights that extension with
    no edge. Coefficient j is at frequency j fs / (2 (n - 1)).
    """
    n = x.shape[0]
    coefs = dsp.dct1(x, axis=0)
    return dsp.idct1(coefs * gains(np.arange(n)), axis=0)


def _mirror_derivative(coefs: np.ndarray, fs: float) -> np.ndarray:
    """The time derivative (n, k), per s, of the mirror-periodic series whose DCT-I coefficients
    are (n, k) ``coefs`` (the spectral derivative: coefficient j at angular frequency
    pi j fs / (n - 1), a sine series; zero at both ends, as the mirror extension is even)."""
    n = coefs.shape[0]
    j = np.arange(n, dtype=float)[:, None]
    weighted = coefs * j
    weighted[[0, -1]] = 0.0
    sines = -np.fft.fft(weighted, n=2 * (n - 1), axis=0).imag[:n]  # sum_j a_j sin(pi j k/(n-1))
    return -(math.pi * fs / (n - 1) ** 2) * sines


def _end_slopes(x: np.ndarray, fs: float, end_s: float) -> np.ndarray:
    """The cubic (n, k) with zero mean whose slopes at both ends are those of lines fitted to
    (n, k) ``x`` over its first and last ``end_s`` s (at most a third of the run)."""
    return _end_cubic(x, fs, end_s)[0]


def _end_cubic(x: np.ndarray, fs: float, end_s: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_end_slopes`' cubic (n, k) and its time derivative (n, k), per s."""
    n = x.shape[0]
    m = max(3, min(round(end_s * fs), n // 3))
    local = (np.arange(m) - (m - 1) / 2.0) / fs
    design = local - local.mean()
    slopes = [(design @ (part - part.mean(axis=0))) / (design @ design) for part in (x[:m], x[-m:])]
    duration = (n - 1) / fs
    u = np.arange(n) / fs
    # Hermite basis for the derivative: g'(0) = s0, g'(T) = s1, g(0) = 0, g(T) free (cubic)
    h0 = u - 2.0 * u**2 / duration + u**3 / duration**2
    h1 = -(u**2) / duration + u**3 / duration**2
    cubic = h0[:, None] * slopes[0] + h1[:, None] * slopes[1]
    d0 = 1.0 - 4.0 * u / duration + 3.0 * u**2 / duration**2
    d1 = -2.0 * u / duration + 3.0 * u**2 / duration**2
    return cubic - cubic.mean(axis=0), d0[:, None] * slopes[0] + d1[:, None] * slopes[1]


def _settle_ends(x: np.ndarray, fs: float, level_s: np.ndarray | float) -> np.ndarray:
    """(n, k) ``x`` blended at each end into its local level: over the last m = 2 ``level_s``
    samples (at most a third of the run) ``level + (x - level) r``, the level a mean weighted by
    sin² (zero at the edge, so that the edge's noise does not enter it) and r a sin² ramp from 0
    at the edge to 1. Channels whose ``level_s`` is NaN are left as they are."""
    n, k = x.shape
    spans = np.broadcast_to(np.asarray(level_s, dtype=float), (k,))
    out = x.copy()
    for channel, span in enumerate(spans):
        if not np.isfinite(span):
            continue
        m = int(min(n // 3, max(4, round(2.0 * span * fs))))
        if m < 4:
            continue
        phase = np.arange(m) / m
        weight = np.sin(np.pi * phase) ** 2
        ramp = np.sin(0.5 * np.pi * phase) ** 2
        for part, w, r in (
            (slice(0, m), weight, ramp),
            (slice(n - m, n), weight[::-1], ramp[::-1]),
        ):
            values = x[part, channel]
            level = (w @ values) / w.sum()
            out[part, channel] = level + (values - level) * r
    return out


def fuse_with_weights(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    weights,
    end_s: float = 1.0,
    level_s: np.ndarray | float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fuse one run of (n, k) kin, cp (m) and acc (m/s²) with zero-phase position weights.

    ``weights(freqs_hz) -> (w_kin, w_cp, w_acc)``, each (len(freqs), k), summing to one. Returns
    (kin_part, acc_part, cp_part), each (n, k) m; their sum is the fused CoM. The acceleration
    enters as its exact double integral (inverse of the central second difference) plus the
    quadratic that best matches kin over the run, less a cubic that takes out the drift's slope
    at both ends (the slope of a line fitted to p_a - kin over ``end_s`` s there), so that the
    mirror extension has no kink where the acceleration's drift is. With ``level_s`` (s, scalar
    or one per channel; NaN: none), ``cp - kin`` is settled to its local level over the last
    2 ``level_s`` at each end (:func:`_settle_ends`): cp's weight is a narrow low-pass, which
    mirrored at an edge would let cp's large gait-band error through. A quadratic fitted to kin
    is removed from all three before the mirror-extended weighting and added back to the part
    that owns DC (cp where its DC weight is 1, kin otherwise). The sum is kin + W_p (cp - kin)
    + W_A (p_a - kin), so the true CoM (kin = cp = c, acc = D² c) passes exactly.
    """
    n = kin.shape[0]
    if n < 4:
        zero = np.zeros_like(kin)
        return kin.copy(), zero, zero.copy()
    _, cp, p_acc, trend = _weighted_inputs(kin, acc, cp, fs, end_s, level_s)
    scale = fs / (2.0 * (n - 1))
    cache: dict[str, tuple[np.ndarray, ...]] = {}

    def gains(which: int):
        def pick(j: np.ndarray) -> np.ndarray:
            if "w" not in cache:
                cache["w"] = weights(j * scale)
            return cache["w"][which]

        return pick

    kin_part = _mirror_filter(kin - trend, gains(0))
    cp_part = _mirror_filter(cp - trend, gains(1))
    acc_part = _mirror_filter(p_acc - trend, gains(2))
    dc_to_cp = np.isclose(cache["w"][1][0], 1.0)
    cp_part = cp_part + np.where(dc_to_cp, trend, 0.0)
    kin_part = kin_part + np.where(dc_to_cp, 0.0, trend)
    return kin_part, acc_part, cp_part


def _weighted_inputs(kin, acc, cp, fs: float, end_s: float, level_s):
    """What :func:`fuse_with_weights` weights: the centred time (n,) s, cp settled at the ends,
    the acceleration's double integral matched to kin (its end slopes taken out) and kin's
    quadratic trend, each (n, k) m."""
    n = kin.shape[0]
    t = (np.arange(n) - (n - 1) / 2.0) / fs
    p_raw = _double_integral(acc, fs)
    p_acc = p_raw + _polyfit_rows(t, kin - p_raw, 2)
    p_acc = p_acc - _end_slopes(p_acc - kin, fs, end_s)
    if level_s is not None:
        cp = kin + _settle_ends(cp - kin, fs, level_s)
    return t, cp, p_acc, _polyfit_rows(t, kin, 2)


def velocity_with_weights(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    weights,
    end_s: float = 1.0,
    level_s: np.ndarray | float | None = None,
) -> np.ndarray:
    """The CoM velocity (n, k) m/s of :func:`fuse_with_weights` (same arguments): each weighted
    input differentiated in the frequency domain of the same mirror extension (``s W``
    applied: the acceleration enters as its integral), plus the trend's slope. The same ends
    handling as the position, and one more step: the series' derivative is zero at the mirror
    edges, so a cubic with the end slopes of the acceleration's integral (over
    ``_VELOCITY_END_S``) is taken out of all three inputs first and its slope added back (the
    weights sum to one: the true CoM still passes exactly)."""
    n = kin.shape[0]
    if n < 4:
        return np.full_like(kin, np.nan)
    t, cp, p_acc, trend = _weighted_inputs(kin, acc, cp, fs, end_s, level_s)
    edges, edge_slope = _end_cubic(p_acc - trend, fs, _VELOCITY_END_S)
    trend = trend + edges
    w_kin, w_cp, w_acc = weights(np.arange(n) * fs / (2.0 * (n - 1)))
    coefs = w_kin * dsp.dct1(kin - trend, axis=0) + w_cp * dsp.dct1(cp - trend, axis=0)
    coefs = coefs + w_acc * dsp.dct1(p_acc - trend, axis=0)
    return _mirror_derivative(coefs, fs) + _polyfit_rows(t, kin, 2, slope=True) + edge_slope


# ----------------------------------------------------------------------------------------------
# the auto fusion
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AutoFusionResult:
    """Fused CoM and its three contributions (n, 3) in m, lab frame; com = sum of the parts.

    ``crossovers_hz`` (3, 2): per fusion axis (``axes``, in the order h1, h2, up) the acc/kin
    crossover f1 and the kin/cp crossover f2 used (the effective ones for ``optimal``; f2 is
    NaN along up, where cp is kin). ``strategy``: ``paper``, ``prior``, ``fixed`` or
    ``optimal``; ``expected_rms_m`` (3,) the error RMS that the estimated spectra predict for
    it (NaN without spectra); ``spectra`` the error spectra (None for ``fixed``); ``weights``
    the optimal weights (``optimal`` only); ``bias`` the vertical-bias estimate (None unless
    asked); ``notes`` what was decided and why, one line each.
    """

    com: np.ndarray
    kin_part: np.ndarray
    acc_part: np.ndarray
    cp_part: np.ndarray
    crossovers_hz: np.ndarray
    axes: tuple[str, str, str]
    strategy: str
    expected_rms_m: np.ndarray
    spectra: ErrorSpectra | None = None
    weights: FusionWeights | None = None
    bias: VerticalBias | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    velocity: np.ndarray | None = None  # (n, 3) m/s with velocity=True; NaN outside usable


def fuse_auto(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    usable: np.ndarray | None = None,
    up: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 1.0),
    *,
    strategy: Strategy = "auto",
    mode: Literal["zero-phase", "causal"] = "zero-phase",
    f1: float = 4.0,
    f2: float = 0.4,
    bias: bool = False,
    contact: np.ndarray | None = None,
    velocity: bool = False,
) -> AutoFusionResult:
    """Complementary fusion with crossovers (or weights) chosen from the trial's error spectra.

    ``kin``, ``cp`` (m) and ``acc`` (m/s²) are (n, 3), lab frame, finite (gaps filled), at
    ``fs`` Hz, as :mod:`comfusion.pipeline` hands them to the fusion; ``usable`` (n,) bool marks
    the frames whose wrench is the body's (default all); ``up`` (3,) the vertical.

    ``strategy``: ``auto`` takes ``paper`` with at least 3 s of usable runs of 1 s or more,
    else ``prior``; ``paper`` is the paper's filter with per-axis crossovers that minimise the
    estimated error variance (:func:`choose_crossovers`); ``prior`` the paper's filter at the
    gait-lab crossovers f1 = 1 Hz, f2 = 0.4 Hz (plates are accurate through the gait band,
    markers carry soft-tissue artefact there); ``fixed`` the paper's filter at ``f1``, ``f2``
    (Hz); ``optimal`` the per-frequency minimum-variance weights (:func:`optimal_weights`,
    zero-phase only). ``mode``: ``zero-phase`` or ``causal`` (the paper's causal filter; the
    crossovers are still chosen from the whole trial). Frames outside ``usable`` get kin.

    ``bias``: estimate the result's constant vertical error (:func:`estimate_vertical_bias`,
    restricted to ``contact`` (n,) frames when given) and remove it where it is significant
    and plausible.

    ``velocity``: also the CoM velocity (n, 3) m/s from the same filters differentiated (the
    derivative filters of :func:`.complementary.fuse_zero_phase` and ``fuse_causal``, or
    :func:`velocity_with_weights` per run); NaN outside ``usable``, where the CoM is kin's. In
    zero-phase mode, inside usable runs shorter than 1 / f1 the horizontal velocity is
    :func:`.short_runs.short_run_velocity`'s.
    """
    kin, acc, cp, usable = _checked_inputs(kin, acc, cp, usable, strategy, mode)
    frame, labels = _fusion_frame(np.asarray(up, dtype=float))
    notes: list[str] = []
    spectra = None
    chosen = strategy
    if strategy != "fixed":
        spectra = estimate_error_spectra(kin, acc, cp, fs, usable, up)
        chosen = _choose_strategy(strategy, spectra, notes)
    kin_f, acc_f, cp_f = kin @ frame.T, acc @ frame.T, cp @ frame.T
    crossovers, weights, expected, weigh = _weighting(chosen, spectra, fs, f1, f2)
    if chosen in ("fixed", "prior") or mode == "causal":
        parts = _fuse_whole(kin_f, acc_f, cp_f, fs, crossovers, usable, mode, velocity)
    else:
        parts = _fuse_runs(kin_f, acc_f, cp_f, fs, crossovers, usable, weigh, velocity)
    rate = parts.pop() @ frame if velocity else None
    if velocity and mode == "zero-phase":
        rate = short_run_velocity(
            rate, kin, acc, fs, usable, frame[2], np.asarray(crossovers)[:2, 0]
        )
    crossovers = np.array(crossovers, dtype=float)
    crossovers[2, 1] = np.nan
    if spectra is not None:
        notes.append(_crossover_note(chosen, labels, crossovers))
    kin_part, acc_part, cp_part = (p @ frame for p in parts)
    estimate = None
    if bias:
        estimate = estimate_vertical_bias(
            kin_part + acc_part + cp_part, kin, acc, cp, fs, usable, up, contact
        )
        kin_part = _without_vertical_bias(kin_part, estimate, usable, frame[2], notes)
    return AutoFusionResult(
        com=kin_part + acc_part + cp_part,
        kin_part=kin_part,
        acc_part=acc_part,
        cp_part=cp_part,
        crossovers_hz=crossovers,
        axes=labels,
        strategy=chosen,
        expected_rms_m=expected,
        spectra=spectra,
        weights=weights,
        bias=estimate,
        notes=tuple(notes),
        velocity=rate,
    )


def _checked_inputs(kin, acc, cp, usable, strategy: str, mode: str):
    """``kin``, ``acc``, ``cp`` as (n, 3) float arrays and ``usable`` as (n,) bool (default all);
    ComfusionError for an unknown strategy or mode, or a signal with NaN/inf."""
    kin, acc, cp = (_as_signal(x, name) for x, name in ((kin, "kin"), (acc, "acc"), (cp, "cp")))
    _check_choices(strategy, mode)
    usable = _as_mask(usable, kin.shape[0])
    for name, x in (("kin", kin), ("acc", acc), ("cp", cp)):
        if not np.all(np.isfinite(x)):
            raise ComfusionError(f"{name} has NaN/inf values: fill gaps before fusing")
    return kin, acc, cp, usable


def _without_vertical_bias(
    kin_part: np.ndarray,
    estimate: VerticalBias,
    usable: np.ndarray,
    vertical: np.ndarray,
    notes: list[str],
) -> np.ndarray:
    """The kin part (n, 3) m, lab frame, less the applied vertical bias on the usable frames
    (unchanged where none is applied: not significant or not plausible), with a note."""
    if estimate.applied_m == 0.0:
        return kin_part
    notes.append(
        f"vertical bias {1000 * estimate.value_m:+.1f} ± "
        f"{1000 * estimate.standard_error_m:.1f} mm removed"
    )
    return kin_part - np.where(usable[:, None], estimate.applied_m * vertical, 0.0)


def _crossover_note(chosen: str, labels: tuple[str, ...], crossovers: np.ndarray) -> str:
    """One line naming the crossovers (Hz) used per fusion axis (f2 left out where NaN)."""
    text = ", ".join(
        f"{a} {c1:.2g}" + ("" if not np.isfinite(c2) else f"/{c2:.2g}")
        for a, (c1, c2) in zip(labels, crossovers, strict=True)
    )
    return f"crossovers ({chosen}) f1/f2 Hz: {text}"


def _check_choices(strategy: str, mode: str) -> None:
    """Raise ComfusionError for an unknown strategy or mode, or optimal weights in causal mode."""
    if strategy not in ("auto", "optimal", "paper", "prior", "fixed"):
        raise ComfusionError(
            f"unknown strategy {strategy!r}: use auto, paper, prior, fixed or optimal"
        )
    if mode not in ("zero-phase", "causal"):
        raise ComfusionError(f"unknown mode {mode!r}: use zero-phase or causal")
    if strategy == "optimal" and mode == "causal":
        raise ComfusionError("the optimal weights are zero-phase only: use mode zero-phase")


def _choose_strategy(strategy: str, spectra: ErrorSpectra, notes: list[str]) -> str:
    """The strategy applied for the requested one, given the spectra: ``auto`` is ``paper`` with
    at least 3 s of usable runs and a resolved band, else ``prior``; ``paper`` and ``optimal``
    fall back to ``prior`` without a resolved band. A fallback adds a line to ``notes``."""
    analysed = spectra.duration_s
    enough = analysed >= _PAPER_MIN_S and spectra.resolved.any()
    chosen = strategy
    if strategy == "auto":
        chosen = "paper" if enough else "prior"
    elif strategy in ("paper", "optimal") and not spectra.resolved.any():
        chosen = "prior"
    if chosen == "prior" and strategy != "prior":
        notes.append(
            f"{analysed:.1f} s of usable runs of 1 s or more: too little for the error "
            f"spectra, gait-lab crossovers f1 = {_PRIOR_F1_HZ:g} Hz, f2 = {_PRIOR_F2_HZ:g} Hz"
        )
    return chosen


def _weighting(chosen: str, spectra: ErrorSpectra | None, fs: float, f1: float, f2: float):
    """Crossovers (3, 2) Hz, optimal weights (or None), expected error RMS (3,) m and the
    position weights ``weigh(freqs) -> (w_kin, w_cp, w_acc)`` (each (len(freqs), 3)) of the
    strategy ``chosen``, per fusion axis. For the paper's filter f2 along up is f1 / 10 (cp is
    kin there: it does not matter)."""
    weights = None
    expected = np.full(3, np.nan)
    if chosen == "optimal":
        assert spectra is not None
        grid, df = _analysis_grid(spectra)
        weights = optimal_weights(spectra, grid)
        crossovers = effective_crossovers(weights)
        expected = _expected_rms(spectra, weights, grid, df)

        def weigh(freqs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            w = optimal_weights(spectra, freqs)
            return w.kin, w.cp, w.acc_position

    else:
        if chosen == "paper":
            assert spectra is not None
            crossovers, expected = choose_crossovers(spectra)
        elif chosen == "prior":
            crossovers = np.array([[_PRIOR_F1_HZ, _PRIOR_F2_HZ]] * 3)
        else:
            crossovers = np.array([[f1, f2]] * 3, dtype=float)
        crossovers[2, 1] = crossovers[2, 0] / 10.0  # along up cp is kin: f2 does not matter

        def weigh(freqs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            columns = [_paper_weights(*crossovers[axis], fs, freqs) for axis in range(3)]
            return tuple(np.stack([c[i] for c in columns], axis=1) for i in range(3))

    return crossovers, weights, expected, weigh


def _fuse_whole(
    kin_f: np.ndarray,
    acc_f: np.ndarray,
    cp_f: np.ndarray,
    fs: float,
    crossovers: np.ndarray,
    usable: np.ndarray,
    mode: str,
    velocity: bool = False,
) -> list[np.ndarray]:
    """The paper's own filters over the whole (n, 3) fusion-frame signals, as the pipeline runs
    them, per axis at its crossovers; frames outside ``usable`` get kin. Returns the kin, acc
    and cp parts (n, 3), m, and with ``velocity`` the velocity (n, 3) m/s (NaN outside)."""
    fuse = fuse_zero_phase if mode == "zero-phase" else fuse_causal
    parts = [np.empty_like(kin_f) for _ in range(4)]
    for axis in range(3):
        result = fuse(
            kin_f[:, axis], acc_f[:, axis], cp_f[:, axis], fs, *crossovers[axis], velocity=velocity
        )
        parts[0][:, axis] = result.kin_part
        parts[1][:, axis] = result.acc_part
        parts[2][:, axis] = result.cp_part
        if velocity:
            parts[3][:, axis] = result.velocity
    outside = ~usable[:, None]
    out = [
        np.where(outside, kin_f, parts[0]),
        np.where(outside, 0.0, parts[1]),
        np.where(outside, 0.0, parts[2]),
    ]
    return out + [np.where(outside, np.nan, parts[3])] if velocity else out


def _fuse_runs(
    kin_f: np.ndarray,
    acc_f: np.ndarray,
    cp_f: np.ndarray,
    fs: float,
    crossovers: np.ndarray,
    usable: np.ndarray,
    weigh,
    velocity: bool = False,
) -> list[np.ndarray]:
    """Zero-phase weights ``weigh`` applied per usable run, mirror-extended
    (:func:`fuse_with_weights`), cp settled at the ends over the time constant of its
    crossover; in runs shorter than ``_CP_MIN_RUN_S`` cp's weight goes to kin; frames outside
    ``usable`` get kin. Returns the kin, acc and cp parts (n, 3), m, and with ``velocity`` the
    velocity (n, 3) m/s (:func:`velocity_with_weights`, NaN outside)."""
    with np.errstate(divide="ignore"):
        level_s = 1.0 / (2.0 * math.pi * np.asarray(crossovers, dtype=float)[:, 1])
    level_s[2] = np.nan

    def without_cp(freqs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w_kin, w_cp, w_acc = weigh(freqs)
        return w_kin + w_cp, np.zeros_like(w_cp), w_acc

    parts = [kin_f.copy(), np.zeros_like(kin_f), np.zeros_like(kin_f)]
    rate = np.full_like(kin_f, np.nan)
    for start, stop in runs(usable):
        run = slice(start, stop)
        weights = weigh if (stop - start) / fs >= _CP_MIN_RUN_S else without_cp
        signals = (kin_f[run], acc_f[run], cp_f[run], fs, weights)
        fused = fuse_with_weights(*signals, level_s=level_s)
        for part, value in zip(parts, fused, strict=True):
            part[run] = value
        if velocity:
            rate[run] = velocity_with_weights(*signals, level_s=level_s)
    return parts + [rate] if velocity else parts
