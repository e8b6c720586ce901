"""Data-driven complementary fusion (``--crossover auto``): per-trial error spectra, per-axis
crossovers or minimum-variance weights, and an estimator of kin's constant vertical bias
(issue #8).

Signals (lab frame, SI): ``kin = c + e_k`` and ``cp = c + e_p`` (m), ``acc = c'' + e_a`` (m/s²).
The CoM drops out of the differences ``d1 = cp - kin = e_p - e_k`` and ``d2 = acc - D² kin =
e_a + Ω² e_k`` (``D²`` the central second difference, whose response is ``-Ω²``, ``Ω = 2 fs sin(pi
f / fs)``). In position form the acceleration's error is ``S_A = S_a / Ω⁴``.

Error spectra. Welch spectra of d1 and d2 over the usable runs, pooled into third-octave bands
(at least three bins wide). Along ``up`` cp is taken at kin's height, so ``cp = kin`` there and
only d2 exists. The split of the observed spectra rests on what is physically known:

- ``S_a`` is flat at the level of ``S22`` below 0.3 Hz, where kin's error is negligible in
  acceleration terms (``Ω⁴ S_k``), so that ``S22`` is the plates' drift and noise;
- ``S_k = (S22 - S_a) / Ω⁴`` per periodogram bin where kin dominates ``S22``; below the lowest
  such band it grows as f⁻² (the paper's prior: kin's model bias sits at the lowest frequencies);
- ``S_p = S11 - S_k`` (horizontal); where kin's error is only the prior and would leave
  nothing of S11 to cp, S11 is split evenly (the data cannot tell them apart there).

The three-cornered hat (``S_k = -Re S12 / Ω²`` from the cross-spectrum) would need the three
errors to be independent. In gait they are not: kin's soft-tissue artefact and cp's
angular-momentum error are both locked to the gait cycle, their cross-spectrum at the stride
harmonics is of the order of ``sqrt(S_k S_p)`` (coherence 1 in a single trial), far above
``S_k`` where cp is poor, so that estimate is dominated by the cross term; it is not used.

Fusion strategies (:func:`fuse_auto`):

- ``paper``: the paper's zero-phase weights (:class:`.complementary.ComplementaryDesign`)
  with per-axis crossovers f1, f2 that minimise the estimated error variance
  ``∫ W_k² S_k + W_p² S_p + W_A² S_A df`` (:func:`choose_crossovers`), searched only where the
  spectra are resolved;
- ``optimal``: per frequency the minimum-variance weights ``W_i = S_i⁻¹ / sum_j S_j⁻¹``
  (:func:`optimal_weights`), real and non-negative and summing to one, so the fusion has zero
  phase and unit gain on the true CoM; ``W_A`` vanishes at least like f² at DC (like f⁴ when
  kin's low-frequency error is flat), and the acceleration only enters through its double
  integral with a quadratic fitted to kin, so its offset and drift never reach the CoM; DC
  comes from cp horizontally, from kin vertically. Its per-frequency weights follow the
  estimation errors of the spectra, and on the simulated trials it is not better than
  ``paper``, so ``auto`` does not use it;
- ``prior``: the paper's filter at the gait-lab crossovers f1 = 1 Hz, f2 = 0.4 Hz, when the
  trial has less than 3 s of usable runs of 1 s for the spectra;
- ``fixed``: the paper's filter at the given crossovers.

``paper`` and ``optimal`` are applied per usable run by :func:`fuse_with_weights` (mirror
extension and DCT-I, with the acceleration's drift slope and cp's gait-band error settled at the
ends); ``prior`` and ``fixed``, and every strategy in causal mode, by the paper's own filters
(:func:`.complementary.fuse_zero_phase`, ``fuse_causal``) over the whole signals. ``auto``
is ``paper`` with enough data, ``prior`` otherwise. Frames outside the usable runs get kin (the
pipeline hands over to kin there anyway).

Bias: :func:`estimate_vertical_bias`. Internally everything runs in the frame (h1, h2, up),
whose horizontal axes are the lab axes other than the one closest to ``up`` (for up = ±z: x, y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import fft as sfft
from scipy import signal

from ..errors import ComfusionError
from .complementary import ComplementaryDesign, fuse_causal, fuse_zero_phase

__all__ = [
    "AutoFusionResult",
    "ErrorSpectra",
    "FusionWeights",
    "VerticalBias",
    "choose_crossovers",
    "effective_crossovers",
    "estimate_error_spectra",
    "estimate_vertical_bias",
    "fuse_auto",
    "fuse_with_weights",
    "optimal_weights",
]

GRAVITY = 9.80665  # m/s², the value comfusion.pipeline uses

Strategy = Literal["auto", "paper", "prior", "fixed", "optimal"]

# Third-octave analysis bands (at least _MIN_BINS periodogram bins wide) up to 0.9 of Nyquist.
_BAND_RATIO = 2.0 ** (1.0 / 3.0)
# Welch segments: at most this long (s); runs shorter than _MIN_RUN_S are not analysed.
_SEGMENT_S = 20.0
_MIN_RUN_S = 1.0
# A band is resolved when it pools at least this many periodogram values (per run and bin).
_MIN_BINS = 3
# Usable data (runs of at least _MIN_RUN_S) for which "auto" fits the crossovers (s); with
# less it takes the gait-lab prior crossovers (Hz).
_PAPER_MIN_S = 3.0
_PRIOR_F1_HZ = 1.0
_PRIOR_F2_HZ = 0.4
# Each estimated error spectrum is kept above this fraction of the observed spectrum it was
# taken from, so that a noisy estimate near zero cannot make one signal look perfect.
_FLOOR = 0.02
# The acceleration's error level is read from S22 below this frequency (Hz): under the gait
# rhythm, where kin's error is negligible in acceleration terms.
_ACC_LEVEL_HZ = 0.3
# The paper-filter crossovers are searched above these multiples of the lowest resolved band.
_F1_RESOLUTION = 2.5
# Below the lowest band where kin's error is resolved, it is continued as f^-_KIN_LOW_SLOPE
# (the paper's prior: kin's model bias grows towards the lowest frequencies).
_KIN_LOW_SLOPE = 2.0
# Spectra are kept above this (m²/Hz, (m/s²)²/Hz) so that error-free signals stay defined.
_TINY = 1e-30


# ----------------------------------------------------------------------------------------------
# frames and runs
# ----------------------------------------------------------------------------------------------


def _fusion_frame(up: np.ndarray) -> tuple[np.ndarray, tuple[str, str, str]]:
    """Rows h1, h2, up (orthonormal, lab coordinates) and their labels.

    h1 and h2 are the lab axes other than the one closest to ``up``, made orthogonal to it; when
    ``up`` is a lab axis (the usual case) the frame is a signed permutation of the lab's.
    """
    up = np.asarray(up, dtype=float).reshape(-1)
    if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) == 0:
        raise ComfusionError(f"up must be a finite non-zero 3-vector, got {up!r}")
    up = up / np.linalg.norm(up)
    vertical = int(np.argmax(np.abs(up)))
    rows = []
    for axis in (a for a in range(3) if a != vertical):
        e = np.eye(3)[axis]
        for r in [*rows, up]:
            e = e - (e @ r) * r
        rows.append(e / np.linalg.norm(e))
    frame = np.stack([*rows, up])
    names = "xyz"
    aligned = np.isclose(np.abs(up[vertical]), 1.0, atol=1e-9)
    if aligned:
        sign = "-" if up[vertical] < 0 else ""
        labels = tuple(names[a] for a in range(3) if a != vertical) + (sign + names[vertical],)
    else:
        labels = ("h1", "h2", "up")
    return frame, labels  # type: ignore[return-value]


def _runs(mask: np.ndarray, min_len: int = 1) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask`` with at least ``min_len`` frames."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [
        (int(a), int(b)) for a, b in zip(edges[0::2], edges[1::2], strict=True) if b - a >= min_len
    ]


def _omega2(freqs_hz: np.ndarray, fs: float) -> np.ndarray:
    """Ω² = (2 fs sin(pi f / fs))², minus the response of the central second difference (1/s²)."""
    return (2.0 * fs * np.sin(np.pi * np.asarray(freqs_hz, dtype=float) / fs)) ** 2


def _second_difference(x: np.ndarray, fs: float) -> np.ndarray:
    """Central second difference of (n, k) ``x`` on samples 1..n-2, shape (n-2, k), m/s²."""
    return (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fs**2


# ----------------------------------------------------------------------------------------------
# error spectra
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorSpectra:
    """Error spectra of the three signals per analysis band and fusion axis (h1, h2, up).

    ``freqs_hz`` (m,) band centres; ``kin`` and ``cp`` (m, 3) one-sided PSDs of the position
    errors in m²/Hz (``cp`` is NaN along up, where it is kin); ``acc`` (m, 3) PSD of the
    acceleration error in (m/s²)²/Hz; ``bins`` (m,) how many periodogram values each band
    pooled (0: unresolved; the spectra are NaN below the lowest resolved band and interpolated
    between resolved ones); ``frame`` (3, 3) the fusion axes as rows in lab coordinates,
    ``axes`` their labels; ``fs_hz`` the sampling rate;
    ``duration_s`` the usable time analysed; ``observed_d1`` and ``observed_d2`` (m, 3) the
    measured PSDs of ``cp - kin`` (m²/Hz) and ``acc - D² kin`` ((m/s²)²/Hz), NaN where
    unresolved.
    """

    freqs_hz: np.ndarray
    kin: np.ndarray
    cp: np.ndarray
    acc: np.ndarray
    bins: np.ndarray
    frame: np.ndarray
    axes: tuple[str, str, str]
    fs_hz: float
    duration_s: float
    observed_d1: np.ndarray
    observed_d2: np.ndarray

    @property
    def resolved(self) -> np.ndarray:
        """(m,) bool: the bands estimated from data."""
        return self.bins >= _MIN_BINS

    def acc_position(self) -> np.ndarray:
        """(m, 3) the acceleration's error in position form, S_a / Ω⁴ (m²/Hz)."""
        return self.acc / _omega2(self.freqs_hz, self.fs_hz)[:, None] ** 2


def _bands(fs: float, segment_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Analysis band edges (m + 1,) and centres (m,) in Hz: third-octave bands, but at least
    ``_MIN_BINS`` periodogram bins wide for segments of ``segment_s``, from half the first bin
    up to 0.9 of Nyquist."""
    df = 1.0 / segment_s
    top = 0.9 * fs / 2.0
    edges = [0.5 * df]
    while edges[-1] < top:
        edges.append(max(edges[-1] * _BAND_RATIO, edges[-1] + _MIN_BINS * df))
    edges = np.array(edges)
    edges[-1] = min(edges[-1], fs / 2.0)
    return edges, np.sqrt(edges[:-1] * edges[1:])


def _pool(freqs: np.ndarray, values: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sums of ``values`` (bins, c) and bin counts per band [edges[i], edges[i + 1])."""
    index = np.searchsorted(edges, freqs, side="right") - 1
    keep = (freqs > 0) & (index >= 0) & (index < len(edges) - 1)
    sums = np.zeros((len(edges) - 1, values.shape[1]))
    np.add.at(sums, index[keep], values[keep])
    counts = np.bincount(index[keep], minlength=len(edges) - 1).astype(float)
    return sums, counts


def estimate_error_spectra(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    usable: np.ndarray | None = None,
    up: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> ErrorSpectra:
    """Error spectra of kin (m), cp (m) and acc (m/s²), (n, 3) lab frame at ``fs`` Hz.

    Only runs of ``usable`` frames (n,) bool (default all) of at least 1 s are analysed, in
    Welch segments of up to 20 s (Hann window, window-weighted mean removed), pooled over runs
    into bands at least three bins wide. Per axis the observed spectra are ``S22`` of ``acc -
    D² kin`` and, horizontally, ``S11`` of ``cp - kin``; they are split as in the module docstring:
    ``S_a`` is the low-frequency level of ``S22`` (where the acceleration's drift dominates),
    ``S_k = (S22 - S_a) / Ω⁴`` where kin dominates and growing as f⁻² below, ``S_p = S11 -
    S_k``. Runs whose frames are not all finite are skipped.
    """
    kin, acc, cp = (_as_signal(x, name) for x, name in ((kin, "kin"), (acc, "acc"), (cp, "cp")))
    n = kin.shape[0]
    usable = _as_mask(usable, n)
    frame, labels = _fusion_frame(np.asarray(up, dtype=float))
    kin_f, acc_f, cp_f = kin @ frame.T, acc @ frame.T, cp @ frame.T
    ok = usable & np.all(np.isfinite(kin_f), 1) & np.all(np.isfinite(acc_f), 1)
    ok &= np.all(np.isfinite(cp_f), 1)
    runs = _runs(ok, max(8, round(_MIN_RUN_S * fs)))
    longest = max([b - a - 2 for a, b in runs], default=round(_MIN_RUN_S * fs))
    segment = min(longest, round(_SEGMENT_S * fs))
    edges, centres = _bands(fs, segment / fs)
    m = len(centres)
    raw_f, raw11, raw22, raw_w = [], [], [], []
    duration = 0.0
    for start, stop in runs:
        k_r, a_r, c_r = kin_f[start:stop], acc_f[start:stop], cp_f[start:stop]
        d1 = (c_r - k_r)[1:-1]
        d2 = a_r[1:-1] - _second_difference(k_r, fs)
        nper = min(len(d1), segment)
        window = signal.get_window("hann", nper)

        def centre(segment_values: np.ndarray, w: np.ndarray = window) -> np.ndarray:
            # remove the window-weighted mean only: a plain (or linear) detrend of d2, whose
            # power is at high frequency, would put the edges' noise at the lowest bins
            return segment_values - (segment_values @ w)[..., None] / w.sum()

        opts = dict(fs=fs, window=window, nperseg=nper, detrend=centre, axis=0)
        freqs, s11 = signal.welch(d1, **opts)
        _, s22 = signal.welch(d2, **opts)
        segments = max(1, 1 + (len(d1) - nper) // max(1, nper // 2))
        raw_f.append(freqs)
        raw11.append(s11)
        raw22.append(s22)
        raw_w.append(np.full(len(freqs), float(segments)))
        duration += (stop - start) / fs
    kin_s, cp_s, acc_s = (np.full((m, 3), np.nan) for _ in range(3))
    s11 = s22 = np.full((m, 3), np.nan)
    bins = np.zeros(m)
    if runs:
        freqs = np.concatenate(raw_f)
        weight = np.concatenate(raw_w)[:, None]
        p11, p22 = np.concatenate(raw11), np.concatenate(raw22)
        sums = _pool(freqs, np.concatenate([p11, p22], axis=1) * weight, edges)[0]
        bins = _pool(freqs, weight, edges)[0][:, 0]
        resolved = bins >= _MIN_BINS
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(resolved[:, None], sums / bins[:, None], np.nan)
        s11, s22 = mean[:, :3], mean[:, 3:]
        if resolved.any():
            level = _acc_level(centres, s22, resolved)
            # kin per periodogram bin, in position terms, then pooled: Ω⁴ varies a lot
            # across a low band
            om4 = _omega2(freqs, fs)[:, None] ** 2
            with np.errstate(invalid="ignore", divide="ignore"):
                kin_bin = np.where(
                    om4 > 0,
                    np.maximum(p22 - np.minimum(level, (1 - _FLOOR) * p22), _FLOOR * p22) / om4,
                    0.0,
                )
                kin_s = _pool(freqs, kin_bin * weight, edges)[0] / bins[:, None]
            kin_s = np.where(resolved[:, None], kin_s, np.nan)
            acc_s = np.where(resolved[:, None], np.minimum(level, (1 - _FLOOR) * s22), np.nan)
            reliable = resolved[:, None] & (s22 >= 2.0 * level)
            for axis in range(3):
                # below the first band where kin dominates S22, kin's error is hidden under
                # the acceleration's: continue it with the prior slope
                dominant = np.flatnonzero(reliable[:, axis])
                if len(dominant):
                    first = dominant[0]
                    kin_s[:first, axis] = (
                        kin_s[first, axis] * (centres[first] / centres[:first]) ** _KIN_LOW_SLOPE
                    )
            # S11 = S_k + S_p. Where kin's estimate is not resolved (the prior) and leaves less
            # than _FLOOR of S11 to cp, the two cannot be told apart: split S11 evenly.
            horizontal = kin_s[:, :2]
            even = ~reliable[:, :2] & (horizontal > (1.0 - _FLOOR) * s11[:, :2])
            kin_s[:, :2] = np.where(even, 0.5 * s11[:, :2], horizontal)
            cp_s[:, :2] = np.maximum(s11[:, :2] - kin_s[:, :2], _FLOOR * s11[:, :2])
            kin_s, cp_s, acc_s = _fill_bands(centres, resolved, kin_s, cp_s, acc_s)
    resolved = bins >= _MIN_BINS
    return ErrorSpectra(
        freqs_hz=centres,
        kin=kin_s,
        cp=cp_s,
        acc=acc_s,
        bins=np.where(resolved, bins, 0.0),
        frame=frame,
        axes=labels,
        fs_hz=float(fs),
        duration_s=duration,
        observed_d1=s11,
        observed_d2=s22,
    )


def _acc_level(centres: np.ndarray, s22: np.ndarray, resolved: np.ndarray) -> np.ndarray:
    """The acceleration's error level (3,) in (m/s²)²/Hz: the median of S22 over the resolved
    bands below _ACC_LEVEL_HZ (or the lowest band).

    Below the gait rhythm kin's error is small in acceleration terms (Ω⁴ S_k), so S22 there is
    the acceleration's own error: its drift and noise floor. Plates' noise does not fall with
    frequency, so holding that level above is conservative where S22 is not kin's.
    """
    good = np.flatnonzero(resolved)
    low = good[centres[good] <= _ACC_LEVEL_HZ]
    if len(low) == 0:
        low = good[:1]
    return np.median(s22[low], axis=0)


def _fill_bands(centres, resolved, kin_s, cp_s, acc_s):
    """Fill unresolved bands between resolved ones by log-log interpolation (the bands below
    the lowest resolved one are left to the priors of :func:`_spectra_at`)."""
    good = np.flatnonzero(resolved)
    logf = np.log(centres)
    out = []
    for values in (kin_s, cp_s, acc_s):
        filled = values.copy()
        for axis in range(3):
            column = values[good, axis]
            if np.all(np.isfinite(column)) and np.all(column > 0):
                inside = np.arange(good[0], len(centres))
                filled[inside, axis] = np.exp(np.interp(logf[inside], logf[good], np.log(column)))
        out.append(filled)
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# weights
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FusionWeights:
    """Position-domain weights per frequency and fusion axis: ``kin + cp + acc_position == 1``.

    ``freqs_hz`` (m,); ``kin``, ``cp``, ``acc_position`` (m, 3) dimensionless, each in [0, 1].
    ``acc_position`` is the weight of the double-integrated acceleration; the weight on the
    acceleration itself is ``-acc_position / Ω²`` (s²).
    """

    freqs_hz: np.ndarray
    kin: np.ndarray
    cp: np.ndarray
    acc_position: np.ndarray


def _spectra_at(spectra: ErrorSpectra, freqs_hz: np.ndarray) -> tuple[np.ndarray, ...]:
    """kin, cp, acc-position spectra (k, 3) at ``freqs_hz`` by log-log interpolation between
    resolved bands (the acceleration's in acceleration terms, then divided by Ω⁴ at each
    frequency), values held above the highest and, below the lowest, the priors of the paper
    (section III-C): kin's bias grows towards DC (S_k ~ f⁻²), the acceleration's error is flat
    (so its double integral drifts, S_A ~ f⁻⁴), cp's low band is flat. cp is NaN along up."""
    f = np.asarray(freqs_hz, dtype=float)
    good = spectra.resolved
    centres = spectra.freqs_hz[good]
    if not good.any():
        raise ComfusionError("no resolved band in the error spectra")
    logc = np.log(centres)
    safe = np.maximum(f, centres[0] * 1e-6)
    below = safe < centres[0]
    out = []
    for values, slope in ((spectra.kin, -_KIN_LOW_SLOPE), (spectra.cp, 0.0), (spectra.acc, 0.0)):
        result = np.full((len(f), 3), np.nan)
        for axis in range(3):
            column = values[good, axis]
            if not np.all(np.isfinite(column)):
                continue
            # error-free signals have zero spectra: keep them positive for the logarithm
            column = np.maximum(column, _TINY)
            result[:, axis] = np.exp(np.interp(np.log(safe), logc, np.log(column)))
            result[below, axis] = column[0] * (safe[below] / centres[0]) ** slope
        out.append(result)
    omega4 = _omega2(f, spectra.fs_hz)[:, None] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        out[2] = np.where(omega4 > 0, out[2] / omega4, np.inf)
    return tuple(out)


def optimal_weights(spectra: ErrorSpectra, freqs_hz: np.ndarray) -> FusionWeights:
    """Minimum-variance complementary weights at ``freqs_hz`` (Hz, 1-D, >= 0).

    Inverse-variance weights of the three position-domain error spectra (two along up, where cp
    is kin). At DC exactly: cp horizontally, kin vertically (the acceleration has no DC).
    """
    f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    if f.ndim != 1 or np.any(f < 0) or not np.all(np.isfinite(f)):
        raise ComfusionError("frequencies must be a finite 1-D array of values >= 0 Hz")
    s_k, s_p, s_a = _spectra_at(spectra, f)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_k, inv_a = 1.0 / s_k, 1.0 / s_a
        inv_p = np.where(np.isfinite(s_p), 1.0 / s_p, 0.0)
        total = inv_k + inv_p + inv_a
        w_p, w_a = inv_p / total, inv_a / total
    w_a = np.where(np.isfinite(w_a), w_a, 0.0)
    w_p = np.where(np.isfinite(w_p), w_p, 0.0)
    dc = f == 0
    w_a[dc] = 0.0
    w_p[dc] = np.where(np.isfinite(s_p[dc]), 1.0, 0.0)
    w_k = 1.0 - w_p - w_a
    return FusionWeights(freqs_hz=f, kin=w_k, cp=w_p, acc_position=w_a)


def _paper_weights(f1: float, f2: float, fs: float, freqs: np.ndarray) -> tuple[np.ndarray, ...]:
    """The paper filter's zero-phase weights (kin, cp, acc-position) at ``freqs``."""
    design = ComplementaryDesign(f1, f2, fs)
    zp = design.zero_phase_weights(np.minimum(freqs, np.nextafter(fs / 2.0, 0.0)))
    return zp.kin, zp.cp, zp.acc_position


def _expected_error(weights: tuple[np.ndarray, ...], spectra: tuple[np.ndarray, ...], df):
    """Estimated error variance (m²) of weights (kin, cp, acc) given spectra, one axis."""
    w_k, w_p, w_a = weights
    s_k, s_p, s_a = spectra
    if not np.all(np.isfinite(s_p)):  # cp is kin
        w_k, w_p, s_p = w_k + w_p, np.zeros_like(w_p), np.zeros_like(w_p)
    return float(np.sum((w_k**2 * s_k + w_p**2 * s_p + w_a**2 * s_a) * df))


def _analysis_grid(spectra: ErrorSpectra) -> tuple[np.ndarray, np.ndarray]:
    """A geometric grid from a quarter of the lowest resolved band to the highest band, and its
    spacing (Hz), for error integrals."""
    top = spectra.freqs_hz[-1]
    grid = np.geomspace(spectra.freqs_hz[spectra.resolved][0] / 4.0, top, 600)
    df = np.gradient(grid)
    return grid, df


def choose_crossovers(
    spectra: ErrorSpectra,
    f1_grid: np.ndarray | None = None,
    f2_grid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis crossovers (f1, f2) of the paper's filter that minimise the estimated error.

    Searches ``f1_grid`` (default 0.1-8 Hz, at least 2.5 times the lowest resolved band) and
    ``f2_grid`` (default 0.01-1 Hz, at least that band, f2 < f1 / 2) for the zero-phase weights
    of :class:`ComplementaryDesign`. Returns crossovers (3, 2) in Hz
    per fusion axis (along up, where cp is kin, f2 does not matter and is set to f1 / 10) and the
    estimated error RMS (3,) in m.
    """
    fs = spectra.fs_hz
    f1_grid = np.geomspace(0.1, min(8.0, 0.4 * fs), 25) if f1_grid is None else f1_grid
    f2_grid = np.geomspace(0.01, 1.0, 17) if f2_grid is None else f2_grid
    # no crossover where the spectra are not resolved: the lowest resolved band is the limit
    # for f2, and f1 (whose acceleration weight reaches well below it) stays above 2.5 times it
    lowest = spectra.freqs_hz[spectra.resolved][0]
    f1_grid = np.asarray(f1_grid, dtype=float)
    f2_grid = np.asarray(f2_grid, dtype=float)
    f1_grid = (
        f1_grid[f1_grid >= _F1_RESOLUTION * lowest]
        if np.any(f1_grid >= _F1_RESOLUTION * lowest)
        else f1_grid[-1:]
    )
    f2_grid = f2_grid[f2_grid >= lowest] if np.any(f2_grid >= lowest) else f2_grid[-1:]
    grid, df = _analysis_grid(spectra)
    s_k, s_p, s_a = _spectra_at(spectra, grid)
    g = _tustin_power(grid, fs, f1_grid, 4)  # |D^2 H2|^2, (n1, F)
    h = _tustin_power(grid, fs, f2_grid, 0)  # |H3|^2, (n2, F)
    best = np.full((3, 2), np.nan)
    rms = np.full(3, np.nan)
    for axis in range(3):
        sk, sp, sa = s_k[:, axis] * df, s_p[:, axis] * df, s_a[:, axis] * df
        if not np.all(np.isfinite(sp)):  # along up cp is kin: only f1 matters
            error = ((1.0 - g) ** 2) @ sk + g**2 @ sa
            i = int(np.argmin(error))
            best[axis], rms[axis] = (f1_grid[i], f1_grid[i] / 10.0), math.sqrt(error[i])
            continue
        # (1 - g_i - h_j)^2 s_k + h_j^2 s_p + g_i^2 s_a summed over frequency, for every pair
        error = (
            sk.sum()
            + ((g**2 - 2 * g) @ sk + g**2 @ sa)[:, None]
            + ((h**2 - 2 * h) @ sk + h**2 @ sp)[None, :]
            + 2 * (g * sk) @ h.T
        )
        error[f2_grid[None, :] >= f1_grid[:, None] / 2.0] = np.inf
        i, j = np.unravel_index(int(np.argmin(error)), error.shape)
        best[axis], rms[axis] = (f1_grid[i], f2_grid[j]), math.sqrt(error[i, j])
    return best, rms


def _tustin_power(freqs: np.ndarray, fs: float, crossovers: np.ndarray, power: int) -> np.ndarray:
    """|response|^2 of the paper's Tustin-discretised filters at ``freqs`` for each crossover:
    power 4 gives |D^2 H2|^2 = (W t)^4 / (1 + (W t)^2)^2, power 0 gives |H3|^2 =
    1 / (1 + (W t)^2)^2, with W = 2 fs tan(pi f / fs) and t = 1 / (2 pi crossover).
    (n_crossovers, n_freqs); the same values ComplementaryDesign.zero_phase_weights returns."""
    omega = 2.0 * fs * np.tan(np.pi * np.minimum(freqs, np.nextafter(fs / 2.0, 0.0)) / fs)
    x = (omega[None, :] / (2.0 * np.pi * np.asarray(crossovers, dtype=float)[:, None])) ** 2
    return x ** (power // 2) / (1.0 + x) ** 2


def effective_crossovers(weights: FusionWeights) -> np.ndarray:
    """Per-axis effective crossovers (3, 2) in Hz of a weight set.

    f1: the lowest frequency from which the acceleration's weight exceeds kin's; f2: the highest
    frequency below f1 up to which cp's weight exceeds kin's (NaN along up, or when never).
    """
    f = weights.freqs_hz
    out = np.full((3, 2), np.nan)
    for axis in range(3):
        above = weights.acc_position[:, axis] > weights.kin[:, axis]
        # the first frequency after which acc stays ahead of kin
        stays = np.flip(np.cumprod(np.flip(above)).astype(bool))
        if stays.any():
            out[axis, 0] = f[np.argmax(stays)]
        limit = out[axis, 0] if np.isfinite(out[axis, 0]) else np.inf
        cp_ahead = (weights.cp[:, axis] > weights.kin[:, axis]) & (f > 0) & (f < limit)
        if cp_ahead.any():
            out[axis, 1] = f[np.flatnonzero(cp_ahead)[-1]]
    return out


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


def _polyfit_rows(t: np.ndarray, y: np.ndarray, degree: int) -> np.ndarray:
    """Least-squares polynomial of (n, k) ``y`` over ``t``, evaluated at ``t`` (n, k)."""
    degree = min(degree, len(t) - 1)
    vander = np.vander(t, degree + 1, increasing=True)
    coef = np.linalg.lstsq(vander, y, rcond=None)[0]
    return vander @ coef


def _mirror_filter(x: np.ndarray, gains) -> np.ndarray:
    """Zero-phase weighting of (n, k) ``x`` extended by mirror symmetry at both ends.

    DCT-I is the DFT of the whole-sample mirror-periodic extension (period 2(n - 1)), so
    multiplying its coefficients by real ``gains(freqs_hz)`` (k', k) weights that extension with
    no edge. Coefficient j is at frequency j fs / (2 (n - 1)).
    """
    n = x.shape[0]
    coefs = sfft.dct(x, type=1, axis=0)
    return sfft.idct(coefs * gains(np.arange(n)), type=1, axis=0)


def _end_slopes(x: np.ndarray, fs: float, end_s: float) -> np.ndarray:
    """The cubic (n, k) with zero mean whose slopes at both ends are those of lines fitted to
    (n, k) ``x`` over its first and last ``end_s`` s (at most a third of the run)."""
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
    return cubic - cubic.mean(axis=0)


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
    t = (np.arange(n) - (n - 1) / 2.0) / fs
    p_raw = _double_integral(acc, fs)
    p_acc = p_raw + _polyfit_rows(t, kin - p_raw, 2)
    p_acc = p_acc - _end_slopes(p_acc - kin, fs, end_s)
    if level_s is not None:
        cp = kin + _settle_ends(cp - kin, fs, level_s)
    trend = _polyfit_rows(t, kin, 2)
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


# ----------------------------------------------------------------------------------------------
# bias
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VerticalBias:
    """Estimate of a CoM estimate's constant error along up (m), from the tilt of the force.

    ``value_m`` the estimate (NaN when there is too little tilt data), ``standard_error_m`` its
    block-jackknife standard error (it sees the random part of the angular-momentum error, not
    a part locked to the gait cycle), ``applied_m`` what was removed (0 unless requested,
    significant and plausible), ``tilt_rms`` the RMS horizontal tilt |f_h| / f_up over the
    ``frames`` used.
    """

    value_m: float
    standard_error_m: float
    applied_m: float
    tilt_rms: float
    frames: int


# The bias estimate is applied only when it is this many standard errors from zero and below
# _MAX_BIAS_M (anthropometric tables are off by a few cm at most).
_SIGNIFICANCE = 3.0
_MAX_BIAS_M = 0.05
_BLOCK_S = 1.0


def estimate_vertical_bias(
    com: np.ndarray,
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    usable: np.ndarray | None = None,
    up: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 1.0),
    contact: np.ndarray | None = None,
) -> VerticalBias:
    """Constant error along ``up`` of a CoM estimate ``com`` (n, 3) m, from the force's tilt.

    ``cp`` (n, 3) is the central axis at the height of ``kin``; moved to the height of ``com``
    its horizontal part is ``c_h + b t + e_L``, where ``b`` is com's vertical error, ``t =
    f_h / f_up`` the horizontal tilt of the contact force (from ``acc + g up``, m/s²) and
    ``e_L`` the angular-momentum error. Least squares of ``cp_h(com height) - com_h`` on ``t``
    over frames in ``usable`` and ``contact`` whose vertical force exceeds 0.2 g m (each run of
    them centred, both horizontal axes pooled) gives ``b``; the standard error is a jackknife
    over 1 s blocks. This is the "interference" of the vertical and horizontal parts of the
    central axis (Masuya & Sugihara): the bias is observable only as far as the force tilts
    (Carpentier et al., section III), and in steady gait a periodic angular momentum can mimic
    it, which the standard error does not see. ``applied_m`` is the value when it is at least
    three standard errors and at most 5 cm, else 0.
    """
    kin, acc, cp, com = (
        _as_signal(x, name) for x, name in ((kin, "kin"), (acc, "acc"), (cp, "cp"), (com, "com"))
    )
    n = kin.shape[0]
    frame, _ = _fusion_frame(np.asarray(up, dtype=float))
    k_f, a_f, c_f, m_f = kin @ frame.T, acc @ frame.T, cp @ frame.T, com @ frame.T
    specific = a_f.copy()
    specific[:, 2] += GRAVITY
    mask = _as_mask(usable, n) & (specific[:, 2] > 0.2 * GRAVITY)
    mask &= np.all(np.isfinite(np.concatenate([k_f, a_f, c_f, m_f], axis=1)), axis=1)
    if contact is not None:
        mask &= _as_mask(contact, n)
    tilt = specific[:, :2] / np.where(mask, specific[:, 2], 1.0)[:, None]
    residual = c_f[:, :2] + (m_f[:, 2] - k_f[:, 2])[:, None] * tilt - m_f[:, :2]
    blocks_t, blocks_r = [], []
    block = max(2, round(_BLOCK_S * fs))
    for start, stop in _runs(mask, 5):
        t_run = tilt[start:stop] - tilt[start:stop].mean(axis=0)
        r_run = residual[start:stop] - residual[start:stop].mean(axis=0)
        for first in range(0, stop - start, block):
            blocks_t.append(t_run[first : first + block].reshape(-1))
            blocks_r.append(r_run[first : first + block].reshape(-1))
    frames = int(sum(len(b) for b in blocks_t) // 2)
    nothing = VerticalBias(np.nan, np.nan, 0.0, np.nan, frames)
    if frames < 0.5 * fs or len(blocks_t) < 3:
        return nothing
    sxx = np.array([b @ b for b in blocks_t])
    sxy = np.array([t @ r for t, r in zip(blocks_t, blocks_r, strict=True)])
    if sxx.sum() <= 0:
        return nothing
    value = float(sxy.sum() / sxx.sum())
    # delete-one-block jackknife
    keep = sxx.sum() - sxx
    with np.errstate(invalid="ignore", divide="ignore"):
        leave_out = (sxy.sum() - sxy) / keep
    leave_out = leave_out[np.isfinite(leave_out)]
    k = len(leave_out)
    standard_error = float(np.sqrt((k - 1) / k * np.sum((leave_out - leave_out.mean()) ** 2)))
    tilt_rms = float(np.sqrt(sxx.sum() / frames))
    significant = abs(value) >= _SIGNIFICANCE * standard_error and abs(value) <= _MAX_BIAS_M
    return VerticalBias(value, standard_error, value if significant else 0.0, tilt_rms, frames)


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
    """
    kin, acc, cp = (_as_signal(x, name) for x, name in ((kin, "kin"), (acc, "acc"), (cp, "cp")))
    if strategy not in ("auto", "optimal", "paper", "prior", "fixed"):
        raise ComfusionError(
            f"unknown strategy {strategy!r}: use auto, paper, prior, fixed or optimal"
        )
    if mode not in ("zero-phase", "causal"):
        raise ComfusionError(f"unknown mode {mode!r}: use zero-phase or causal")
    if strategy == "optimal" and mode == "causal":
        raise ComfusionError("the optimal weights are zero-phase only: use mode zero-phase")
    n = kin.shape[0]
    usable = _as_mask(usable, n)
    for name, x in (("kin", kin), ("acc", acc), ("cp", cp)):
        if not np.all(np.isfinite(x)):
            raise ComfusionError(f"{name} has NaN/inf values: fill gaps before fusing")
    frame, labels = _fusion_frame(np.asarray(up, dtype=float))
    notes: list[str] = []
    spectra = None
    chosen = strategy
    if strategy != "fixed":
        spectra = estimate_error_spectra(kin, acc, cp, fs, usable, up)
        analysed = spectra.duration_s
        enough = analysed >= _PAPER_MIN_S and spectra.resolved.any()
        if strategy == "auto":
            chosen = "paper" if enough else "prior"
        elif strategy in ("paper", "optimal") and not spectra.resolved.any():
            chosen = "prior"
        if chosen == "prior" and strategy != "prior":
            notes.append(
                f"{analysed:.1f} s of usable runs of 1 s or more: too little for the error "
                f"spectra, gait-lab crossovers f1 = {_PRIOR_F1_HZ:g} Hz, f2 = {_PRIOR_F2_HZ:g} Hz"
            )
    kin_f, acc_f, cp_f = kin @ frame.T, acc @ frame.T, cp @ frame.T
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

    if chosen in ("fixed", "prior") or mode == "causal":
        # the paper's own filters over the whole signals, as the pipeline runs them
        fuse = fuse_zero_phase if mode == "zero-phase" else fuse_causal
        parts = [np.empty_like(kin_f) for _ in range(3)]
        for axis in range(3):
            result = fuse(kin_f[:, axis], acc_f[:, axis], cp_f[:, axis], fs, *crossovers[axis])
            parts[0][:, axis] = result.kin_part
            parts[1][:, axis] = result.acc_part
            parts[2][:, axis] = result.cp_part
        outside = ~usable[:, None]
        parts = [
            np.where(outside, kin_f, parts[0]),
            np.where(outside, 0.0, parts[1]),
            np.where(outside, 0.0, parts[2]),
        ]
    else:
        # per usable run, mirror-extended (fuse_with_weights); cp settled at the ends over the
        # time constant of its crossover
        with np.errstate(divide="ignore"):
            level_s = 1.0 / (2.0 * math.pi * np.asarray(crossovers, dtype=float)[:, 1])
        level_s[2] = np.nan
        parts = [kin_f.copy(), np.zeros_like(kin_f), np.zeros_like(kin_f)]
        for start, stop in _runs(usable):
            run = slice(start, stop)
            fused = fuse_with_weights(kin_f[run], acc_f[run], cp_f[run], fs, weigh, level_s=level_s)
            for part, value in zip(parts, fused, strict=True):
                part[run] = value
    crossovers = np.array(crossovers, dtype=float)
    crossovers[2, 1] = np.nan
    if spectra is not None:
        text = ", ".join(
            f"{a} {c1:.2g}" + ("" if not np.isfinite(c2) else f"/{c2:.2g}")
            for a, (c1, c2) in zip(labels, crossovers, strict=True)
        )
        notes.append(f"crossovers ({chosen}) f1/f2 Hz: {text}")
    kin_part, acc_part, cp_part = (p @ frame for p in parts)
    estimate = None
    if bias:
        com = kin_part + acc_part + cp_part
        estimate = estimate_vertical_bias(com, kin, acc, cp, fs, usable, up, contact)
        if estimate.applied_m != 0.0:
            kin_part = kin_part - np.where(usable[:, None], estimate.applied_m * frame[2], 0.0)
            notes.append(
                f"vertical bias {1000 * estimate.value_m:+.1f} ± "
                f"{1000 * estimate.standard_error_m:.1f} mm removed"
            )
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
    )


def _expected_rms(spectra: ErrorSpectra, weights: FusionWeights, grid, df) -> np.ndarray:
    """Estimated error RMS (3,) in m of a weight set given the spectra."""
    s_k, s_p, s_a = _spectra_at(spectra, grid)
    return np.array(
        [
            math.sqrt(
                _expected_error(
                    (weights.kin[:, a], weights.cp[:, a], weights.acc_position[:, a]),
                    (s_k[:, a], s_p[:, a], s_a[:, a]),
                    df,
                )
            )
            for a in range(3)
        ]
    )


def _as_signal(x: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ComfusionError(f"{name} must have shape (n, 3), got {a.shape}")
    return a


def _as_mask(mask: np.ndarray | None, n: int) -> np.ndarray:
    if mask is None:
        return np.ones(n, dtype=bool)
    m = np.asarray(mask, dtype=bool).reshape(-1)
    if m.shape != (n,):
        raise ComfusionError(f"masks must have shape ({n},), got {m.shape}")
    return m
