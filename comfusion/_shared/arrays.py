"""Small array helpers over time series (time on axis 0): runs of a mask, dilation, linear
bridging of NaN samples, the central second difference, the trapezoidal integrals.

Each exists once here because copies of them had drifted apart (different end rules, different
treatment of all-NaN columns). Pure numpy; no units are assumed except where a rate is passed.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "dilate",
    "interpolate_nan",
    "missing_rows",
    "runs",
    "second_difference",
    "trapezoid_integrals",
]


def runs(mask: np.ndarray, min_length: int = 1) -> list[tuple[int, int]]:
    """(start, stop) index pairs, stop exclusive, of each run of True in the 1-D ``mask`` that
    is at least ``min_length`` samples long, in order."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [
        (int(a), int(b))
        for a, b in zip(edges[0::2], edges[1::2], strict=True)
        if b - a >= min_length
    ]


def dilate(mask: np.ndarray, frames: int) -> np.ndarray:
    """The 1-D boolean ``mask`` grown by ``frames`` samples on each side (unchanged for
    ``frames`` <= 0)."""
    mask = np.asarray(mask, dtype=bool)
    if frames <= 0 or not mask.any():
        return mask
    # the sums are small integers, exact in floating point: > 0 is "some True within reach"
    return np.convolve(mask.astype(float), np.ones(2 * frames + 1), mode="same") > 0


def missing_rows(x: np.ndarray) -> np.ndarray:
    """(n,) bool: rows of ``x`` (n, ...) holding any non-finite value."""
    x = np.asarray(x)
    return ~np.all(np.isfinite(x.reshape(len(x), -1)), axis=1)


def interpolate_nan(x: np.ndarray) -> np.ndarray:
    """Copy of ``x`` (n, ...) with non-finite samples bridged by linear interpolation in the
    sample index, each column on its own; before the first and after the last finite sample the
    nearest finite value is held. Columns without any finite sample stay as they are."""
    x = np.asarray(x, dtype=float)
    out = x.reshape(len(x), -1).copy()
    index = np.arange(len(x))
    for column in np.flatnonzero(~np.all(np.isfinite(out), axis=0)):
        ok = np.isfinite(out[:, column])
        if ok.any():
            out[:, column] = np.interp(index, index[ok], out[ok, column])
    return out.reshape(x.shape)


def second_difference(x: np.ndarray, fs: float) -> np.ndarray:
    """Central second difference of ``x`` (n, ...) times ``fs``², same shape: from m, m/s² at
    ``fs`` Hz. The first and last values repeat their neighbours'; fewer than 3 samples give
    zeros."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    if len(x) < 3:
        return out
    out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fs**2
    out[0], out[-1] = out[1], out[-2]
    return out


def trapezoid_integrals(acc: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The first and second integrals (n, k) of (n, k) ``acc`` sampled at ``fs`` Hz, by the
    trapezoidal rule, both zero on the first sample (m/s and m for an acceleration in m/s²)."""
    acc = np.asarray(acc, dtype=float)
    start = np.zeros((1,) + acc.shape[1:])
    velocity = np.concatenate([start, np.cumsum(0.5 * (acc[1:] + acc[:-1]), axis=0) / fs])
    position = np.concatenate([start, np.cumsum(0.5 * (velocity[1:] + velocity[:-1]), axis=0) / fs])
    return velocity, position
