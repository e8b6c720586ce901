"""The horizontal CoM velocity inside wrench-usable runs too short for the acc/kin crossover.

The complementary filter hands the band below its crossover f1 to kin and the band above it to
the plates' acceleration. A usable run shorter than one period of f1 holds no band below it:
an overground plate strike gives runs of 0.3-0.9 s between frames where a foot is off the
plates, and there a filter run over the whole trial reaches, through its memory, into the
neighbouring frames where acc is only kin's second difference. Within such a run all that kin
can tell apart from acc is a straight line, so the velocity is acc's integral plus the one
constant that makes acc's double integral plus a straight line fit kin best (least squares over
the run). On simulated overground walking (6 seeds) this took the horizontal velocity error on
wrench-complete frames from 28/10 to 20/4 mm/s (kin's central difference: 48/34).

Along up the filter's velocity stays: a body mass 2 % off is a 0.2 m/s² acceleration bias there
(the plates carry the weight), which a straight line cannot absorb (the same runs: 7 -> 43 mm/s
vertically, against the filter's 14); horizontally the same error scales the small horizontal
forces only (20.4 -> 20.5 mm/s).
"""

from __future__ import annotations

import numpy as np

from .._shared.arrays import runs, trapezoid_integrals
from .spectra import _fusion_frame

__all__ = ["run_velocity", "short_run_velocity"]


def run_velocity(kin: np.ndarray, acc: np.ndarray, fs: float) -> np.ndarray:
    """The velocity (n, k) m/s over one run of ``kin`` (n, k) m and ``acc`` (n, k) m/s² at
    ``fs`` Hz: acc's trapezoidal integral plus the constant v0 of the least-squares fit
    ``kin ≈ p0 + v0 t + (acc's double integral)``. Fewer than 3 samples: NaN."""
    n = kin.shape[0]
    if n < 3:
        return np.full(kin.shape, np.nan)
    velocity, position = trapezoid_integrals(acc, fs)
    t = (np.arange(n) - (n - 1) / 2.0) / fs
    line = np.column_stack([np.ones(n), t])
    _, v0 = np.linalg.lstsq(line, kin - position, rcond=None)[0]
    return velocity + v0


def short_run_velocity(
    velocity: np.ndarray,
    kin: np.ndarray,
    acc: np.ndarray,
    fs: float,
    usable: np.ndarray,
    up: np.ndarray,
    f1_hz: np.ndarray,
) -> np.ndarray:
    """``velocity`` (n, 3) m/s, a zero-phase filter's, with its horizontal part replaced by
    :func:`run_velocity` inside each ``usable`` run shorter than 1 / f1. ``kin`` (n, 3) m and
    ``acc`` (n, 3) m/s² are the filter's inputs (lab frame, ``fs`` Hz), ``up`` (3,) the
    vertical, ``f1_hz`` (2,) the acc/kin crossover along the fusion frame's horizontal axes h1,
    h2 (see :func:`.spectra._fusion_frame`; a NaN crossover leaves its axis alone). Returns a
    copy in the lab frame."""
    frame, _ = _fusion_frame(np.asarray(up, dtype=float))
    out = np.array(velocity, dtype=float) @ frame.T
    kin_f, acc_f = kin @ frame.T, acc @ frame.T
    longest = fs / np.asarray(f1_hz, dtype=float)  # frames in 1 / f1; NaN: never shorter
    for start, stop in runs(usable, min_length=3):
        axes = [a for a in range(2) if stop - start < longest[a]]
        if axes:
            run = slice(start, stop)
            out[run, axes] = run_velocity(kin_f[run, axes], acc_f[run, axes], fs)
    return out @ frame
