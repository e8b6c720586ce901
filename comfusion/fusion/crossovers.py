"""Crossovers and weights of the data-driven complementary fusion, chosen from the trial's error
spectra (:mod:`.spectra`): what ``paper`` and ``optimal`` of :func:`.auto.fuse_auto` apply.

Owns :class:`FusionWeights`, :func:`optimal_weights`, :func:`choose_crossovers`,
:func:`effective_crossovers` and the error integrals they rest on.

- ``paper``: the paper's zero-phase weights (:class:`.design.ComplementaryDesign`)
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
  ``paper``, so ``auto`` does not use it.

Weights are in position terms (dimensionless, ``kin + cp + acc_position == 1``); spectra in
m²/Hz (the acceleration's divided by Ω⁴); frequencies and crossovers in Hz; error RMS in m. Per
fusion axis (h1, h2, up), as :class:`.spectra.ErrorSpectra`.

Imports: numpy, :mod:`comfusion.errors`, :mod:`.design`, :mod:`.spectra`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from .design import ComplementaryDesign
from .spectra import ErrorSpectra, _spectra_at

__all__ = ["FusionWeights", "choose_crossovers", "effective_crossovers", "optimal_weights"]

# The paper-filter crossovers are searched above these multiples of the lowest resolved band.
_F1_RESOLUTION = 2.5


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
