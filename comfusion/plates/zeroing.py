"""Plate offsets and invalid samples: unloaded periods, zeroing (with drift), saturation.

Works on one plate's SI channels at the analog rate (``ForcePlate.signals``); returns channel
offsets in the channels' units and boolean masks. Nothing reads files.
"""

from __future__ import annotations

import numpy as np

from .._shared.arrays import runs
from ..errors import ComfusionError
from ..io.trial import ForcePlate
from .wrench import plate_frame_outputs

__all__ = [
    "UNLOADED_FORCE_N",
    "UNLOADED_MOMENT_NM",
    "detect_unloaded",
    "saturated_samples",
    "zero_plate",
]

# A plate counts as unloaded for zeroing while its |F| stays below this (N); real offsets are a
# few tens of newtons at most, body weight is hundreds.
UNLOADED_FORCE_N = 50.0
# ... and its moment about the surface centre stays below what that force can make at the plate's
# edge plus this (N·m; unloaded offsets are a few N·m).
UNLOADED_MOMENT_NM = 50.0


def detect_unloaded(
    plate: ForcePlate,
    rate_hz: float,
    *,
    force_limit_n: float = UNLOADED_FORCE_N,
    min_duration_s: float = 0.05,
    margin_s: float = 0.02,
) -> list[tuple[int, int]]:
    """Runs of samples (start, stop) in which the plate carries no load.

    A sample is unloaded when the plate's raw |F| is below ``force_limit_n`` (offsets are far
    smaller than any foot load) and its moment about the surface centre is one such a force can
    make (below ``force_limit_n`` x the half-diagonal plus ``UNLOADED_MOMENT_NM``: a spike on a
    moment channel would otherwise poison the offsets); each run loses ``margin_s`` at both ends
    (the tails of a foot-strike or toe-off) and is kept when at least ``min_duration_s`` long.
    """
    force_p, moment_p, _ = plate_frame_outputs(plate, plate.signals)
    magnitude = np.linalg.norm(force_p, axis=1)
    reach = np.linalg.norm(plate.corners - plate.corners.mean(axis=0), axis=1).max()
    with np.errstate(invalid="ignore", over="ignore"):
        turning = np.linalg.norm(moment_p, axis=1)
        quiet = (magnitude < force_limit_n) & (turning < force_limit_n * reach + UNLOADED_MOMENT_NM)
    margin = round(margin_s * rate_hz)
    shortest = max(1, round(min_duration_s * rate_hz))
    found = []
    for start, stop in runs(quiet):
        start, stop = start + margin, stop - margin
        if stop - start >= shortest:
            found.append((start, stop))
    return found


def zero_plate(
    plate: ForcePlate,
    rate_hz: float,
    window_s: tuple[float, float] | None = None,
) -> tuple[np.ndarray | None, str]:
    """Channel offsets of a plate measured while it is unloaded, and how they were found.

    With ``window_s`` = (start, end) in seconds from the first sample, the offsets are the channel
    means over that window (the user vouches it is unloaded). Otherwise unloaded runs are
    detected (:func:`detect_unloaded`): one run gives constant offsets; several runs give offsets
    interpolated linearly in time between the runs' means (long treadmill trials drift) and
    continued beyond the first and last run with the slope of a straight-line fit to all means.
    Returns (None, reason) when no unloaded period exists (a plate loaded throughout: nothing can
    be said about its offset).
    """
    n = len(plate.signals)
    if window_s is not None:
        start = max(0, round(window_s[0] * rate_hz))
        stop = min(n, round(window_s[1] * rate_hz))
        if stop - start < 1:
            raise ComfusionError(
                f"zero window {window_s[0]:g}-{window_s[1]:g} s holds no samples of plate "
                f"{plate.index}"
            )
        label = f"window {window_s[0]:g}-{window_s[1]:g} s"
        return np.nanmean(plate.signals[start:stop], axis=0), label
    runs = detect_unloaded(plate, rate_hz)
    if not runs:
        return None, "never unloaded: not zeroed"
    means = np.array([np.nanmean(plate.signals[a:b], axis=0) for a, b in runs])
    if len(runs) == 1:
        return means[0], f"unloaded {runs[0][0] / rate_hz:.2f}-{runs[0][1] / rate_hz:.2f} s"
    centres = np.array([(a + b - 1) / 2 for a, b in runs])
    samples = np.arange(n)
    # inside the span of the runs: piecewise linear through their means; outside it: continued
    # with the slope of the least-squares line through all of them (a drift does not stop).
    slope = np.polyfit(centres, means, 1)[0]
    offsets = np.column_stack(
        [np.interp(samples, centres, means[:, k]) for k in range(means.shape[1])]
    )
    before, after = samples < centres[0], samples > centres[-1]
    offsets[before] = means[0] + np.outer(samples[before] - centres[0], slope)
    offsets[after] = means[-1] + np.outer(samples[after] - centres[-1], slope)
    return offsets, f"{len(runs)} unloaded periods, drift interpolated"


def saturated_samples(signals: np.ndarray, rate_hz: float) -> np.ndarray:
    """(n,) bool: samples where some channel is clipped at an amplifier rail, or not finite.

    Clipping shows as a run of at least 5 samples (and 5 ms) of identical values at the
    channel's extreme, where the signal next to the run moves by more than 3 converter steps per
    sample (the step: the smallest gap between the channel's distinct values). A slow peak sampled
    by a coarse converter repeats values too, but its neighbours move by a step or so; an
    unloaded plate reading exactly zero, or a channel sitting at its median, is not clipped.
    """
    flags = ~np.all(np.isfinite(signals), axis=1)
    shortest = max(5, round(0.005 * rate_hz))
    for channel in signals.T:
        finite = channel[np.isfinite(channel)]
        if finite.size < shortest:
            continue
        lo, hi = finite.min(), finite.max()
        candidates = [
            e for e in (lo, hi) if e != 0.0 and np.count_nonzero(channel == e) >= shortest
        ]
        if hi <= lo or not candidates:
            continue  # the common case: no value repeats at an extreme, nothing to sort
        median = np.median(finite)
        step = np.diff(np.unique(finite)).min()
        for extreme in candidates:
            if extreme == median:
                continue
            for start, stop in runs(channel == extreme):
                if stop - start < shortest:
                    continue
                around = np.concatenate(
                    [channel[max(0, start - 3) : start], channel[stop : stop + 3]]
                )
                if around.size >= 2 and np.nanmax(np.abs(np.diff(around))) > 3 * step:
                    flags[start:stop] = True
    return flags
