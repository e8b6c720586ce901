"""Gaps in marker trajectories: which samples are missing, and the short ones filled.

Owns :class:`GapRecord` (one run of missing samples of a marker, in C3D frame numbers) and
:func:`fill_gaps` (shape-preserving PCHIP interpolation of short interior gaps; gaps touching
either end of the trial, and longer ones, stay NaN).

Units: positions (n, 3) in metres, any frame (the interpolation is per coordinate); frames are
sample indices (0-based) inside :func:`fill_gaps` and C3D frame numbers in :class:`GapRecord`.
Missing data is NaN: a sample is missing when any of its coordinates is NaN.

May import: numpy, ``comfusion._shared`` (its numpy PCHIP spares the default path the 0.7 s
import of scipy.interpolate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._shared.arrays import runs
from .._shared.dsp import pchip_interpolate

__all__ = ["GapRecord", "fill_gaps"]


@dataclass(frozen=True)
class GapRecord:
    """One run of missing samples of a marker. Frames are C3D frame numbers (inclusive)."""

    marker: str
    first_frame: int
    last_frame: int
    filled: bool


def fill_gaps(
    positions: np.ndarray, max_gap_frames: int
) -> tuple[np.ndarray, list[tuple[int, int, bool]]]:
    """Fill interior gaps of at most ``max_gap_frames`` samples by PCHIP interpolation.

    ``positions`` (n, 3); a sample is missing when any coordinate is NaN. The shape-preserving cubic
    (PCHIP over all valid samples, as scipy's PchipInterpolator) uses the neighbouring frames of
    each gap and never overshoots them. Gaps touching the first or last frame, and longer gaps, stay
    NaN. Returns the filled copy and the runs (first index, last index, filled), 0-based.
    """
    positions = np.array(positions, dtype=float)
    missing = np.isnan(positions).any(axis=1)
    positions[missing] = np.nan
    n = len(positions)
    if not missing.any():
        return positions, []
    found = runs(missing)
    starts = np.array([a for a, _ in found])
    stops = np.array([b - 1 for _, b in found])  # inclusive
    interior = (starts > 0) & (stops < n - 1)
    fillable = interior & (stops - starts + 1 <= max_gap_frames)
    valid = np.flatnonzero(~missing)
    if fillable.any() and len(valid) >= 2:
        frames = np.concatenate(
            [np.arange(a, b + 1) for a, b in zip(starts[fillable], stops[fillable], strict=True)]
        )
        positions[frames] = pchip_interpolate(valid, positions[valid], frames, axis=0)
    else:
        fillable[:] = False
    gaps = [(int(a), int(b), bool(f)) for a, b, f in zip(starts, stops, fillable, strict=True)]
    return positions, gaps
