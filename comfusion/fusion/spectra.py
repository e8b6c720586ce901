"""Error spectra of the three CoM signals of one trial, estimated from their disagreements
(``--crossover auto``, issue #8): the input of the data-driven crossovers and weights.

Owns :class:`ErrorSpectra`, :func:`estimate_error_spectra` and the evaluation of the spectra at
any frequency with the paper's priors below the resolved bands (``_spectra_at``), plus the fusion
frame and the input checks that the data-driven fusion shares (``_fusion_frame``, ``_as_signal``,
``_as_mask``).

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

Internally everything runs in the frame (h1, h2, up), whose horizontal axes are the lab axes other
than the one closest to ``up`` (for up = ±z: x, y). Spectra are one-sided PSDs: m²/Hz for
positions, (m/s²)²/Hz for accelerations; frequencies in Hz.

Imports: numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared`; scipy.signal only inside
:func:`estimate_error_spectra`'s periodograms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._shared import dsp
from .._shared.arrays import runs, second_difference
from ..errors import ComfusionError

__all__ = ["ErrorSpectra", "estimate_error_spectra"]

# Third-octave analysis bands (at least _MIN_BINS periodogram bins wide) up to 0.9 of Nyquist.
_BAND_RATIO = 2.0 ** (1.0 / 3.0)
# Welch segments: at most this long (s); runs shorter than _MIN_RUN_S are not analysed.
_SEGMENT_S = 20.0
_MIN_RUN_S = 1.0
# A band is resolved when it pools at least this many periodogram values (per run and bin).
_MIN_BINS = 3
# Each estimated error spectrum is kept above this fraction of the observed spectrum it was
# taken from, so that a noisy estimate near zero cannot make one signal look perfect.
_FLOOR = 0.02
# The acceleration's error level is read from S22 below this frequency (Hz): under the gait
# rhythm, where kin's error is negligible in acceleration terms.
_ACC_LEVEL_HZ = 0.3
# Below the lowest band where kin's error is resolved, it is continued as f^-_KIN_LOW_SLOPE
# (the paper's prior: kin's model bias grows towards the lowest frequencies).
_KIN_LOW_SLOPE = 2.0
# Spectra are kept above this (m²/Hz, (m/s²)²/Hz) so that error-free signals stay defined.
_TINY = 1e-30


# ----------------------------------------------------------------------------------------------
# frame, input checks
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


def _omega2(freqs_hz: np.ndarray, fs: float) -> np.ndarray:
    """Ω² = (2 fs sin(pi f / fs))², minus the response of the central second difference (1/s²)."""
    return (2.0 * fs * np.sin(np.pi * np.asarray(freqs_hz, dtype=float) / fs)) ** 2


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
    found = runs(ok, max(8, round(_MIN_RUN_S * fs)))
    longest = max([b - a - 2 for a, b in found], default=round(_MIN_RUN_S * fs))
    segment = min(longest, round(_SEGMENT_S * fs))
    edges, centres = _bands(fs, segment / fs)
    m = len(centres)
    periodograms, duration = _periodograms(kin_f, acc_f, cp_f, found, segment, fs)
    kin_s, cp_s, acc_s = (np.full((m, 3), np.nan) for _ in range(3))
    s11 = s22 = np.full((m, 3), np.nan)
    bins = np.zeros(m)
    if found:
        freqs, weight, p22, s11, s22, bins = _pooled(periodograms, edges)
        resolved = bins >= _MIN_BINS
        if resolved.any():
            kin_s, cp_s, acc_s = _split_errors(
                centres, edges, fs, freqs, weight, p22, s11, s22, bins
            )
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


def _periodograms(
    kin_f: np.ndarray,
    acc_f: np.ndarray,
    cp_f: np.ndarray,
    found: list[tuple[int, int]],
    segment: int,
    fs: float,
) -> tuple[tuple[list[np.ndarray], ...], float]:
    """Welch periodograms of ``d1 = cp - kin`` (m²/Hz) and ``d2 = acc - D² kin`` ((m/s²)²/Hz)
    over each run (start, stop) of the (n, 3) fusion-frame signals, in Hann segments of at most
    ``segment`` samples with the window-weighted mean removed.

    Returns, per run, the frequencies (Hz), S11, S22 and the number of segments averaged (as
    one weight per frequency), and the time analysed (s).
    """
    raw_f, raw11, raw22, raw_w = [], [], [], []
    duration = 0.0
    for start, stop in found:
        k_r, a_r, c_r = kin_f[start:stop], acc_f[start:stop], cp_f[start:stop]
        d1 = (c_r - k_r)[1:-1]
        d2 = a_r[1:-1] - second_difference(k_r, fs)[1:-1]
        nper = min(len(d1), segment)
        window = dsp.hann(nper)

        def centre(segment_values: np.ndarray, w: np.ndarray = window) -> np.ndarray:
            # remove the window-weighted mean only: a plain (or linear) detrend of d2, whose
            # power is at high frequency, would put the edges' noise at the lowest bins
            return segment_values - (segment_values @ w)[..., None] / w.sum()

        opts = dict(fs=fs, window=window, nperseg=nper, detrend=centre, axis=0)
        freqs, s11 = dsp.welch(d1, **opts)
        _, s22 = dsp.welch(d2, **opts)
        segments = max(1, 1 + (len(d1) - nper) // max(1, nper // 2))
        raw_f.append(freqs)
        raw11.append(s11)
        raw22.append(s22)
        raw_w.append(np.full(len(freqs), float(segments)))
        duration += (stop - start) / fs
    return (raw_f, raw11, raw22, raw_w), duration


def _pooled(
    periodograms: tuple[list[np.ndarray], ...], edges: np.ndarray
) -> tuple[np.ndarray, ...]:
    """The runs' periodograms concatenated and pooled into the bands ``edges`` (Hz).

    Returns the frequencies (bins,) in Hz, the segment weights (bins, 1), S22 per periodogram
    bin (bins, 3), the band means of S11 and S22 (m, 3) (NaN where unresolved) and the number
    of periodogram values pooled per band (m,).
    """
    raw_f, raw11, raw22, raw_w = periodograms
    freqs = np.concatenate(raw_f)
    weight = np.concatenate(raw_w)[:, None]
    p11, p22 = np.concatenate(raw11), np.concatenate(raw22)
    sums = _pool(freqs, np.concatenate([p11, p22], axis=1) * weight, edges)[0]
    bins = _pool(freqs, weight, edges)[0][:, 0]
    resolved = bins >= _MIN_BINS
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(resolved[:, None], sums / bins[:, None], np.nan)
    return freqs, weight, p22, mean[:, :3], mean[:, 3:], bins


def _split_errors(
    centres: np.ndarray,
    edges: np.ndarray,
    fs: float,
    freqs: np.ndarray,
    weight: np.ndarray,
    p22: np.ndarray,
    s11: np.ndarray,
    s22: np.ndarray,
    bins: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split the observed spectra into kin's, cp's and acc's error spectra (m, 3), as in the
    module docstring: S_a the low-frequency level of S22, S_k = (S22 - S_a) / Ω⁴ per
    periodogram bin then pooled (continued as f⁻² below the first band where kin dominates),
    S_p = S11 - S_k horizontally (cp is NaN along up). Needs at least one resolved band."""
    m = len(centres)
    cp_s = np.full((m, 3), np.nan)
    resolved = bins >= _MIN_BINS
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
    return _fill_bands(centres, resolved, kin_s, cp_s, acc_s)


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
