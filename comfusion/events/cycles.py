"""Gait cycles: strides from events, time normalisation to 0-100 % of the cycle, and mean ± SD
over the strides of each side.

A stride of a side runs from one of its foot strikes to its next foot strike; the foot off
between them gives the stance fraction. A curve is normalised to 101 points (0, 1, ..., 100 % of
the stride) by linear interpolation in time; a stride that leaves the recorded rows, or crosses a
NaN sample of the curve, gives a NaN curve (it is not averaged). The SD is the sample SD (ddof 1)
over the strides with a curve; with a single stride it is NaN.

Pure functions over arrays: ``time`` (n,) s on the events' clock (the file's: frame ``f`` at
``(f - 1) / rate``; ``comfusion.events.capture_time`` gives it from frame numbers), curves
(n, ...) in any unit (kept).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .gait_event import SIDES, GaitEvent, select_events

__all__ = [
    "CYCLE_PERCENT",
    "Stride",
    "StrideSummary",
    "normalise_cycle",
    "stride_curves",
    "stride_summaries",
    "strides",
]

CYCLE_PERCENT = np.linspace(0.0, 100.0, 101)  # the normalised cycle's abscissa, %
_MAX_STRIDE_S = 3.0  # a longer "stride" has an event missing in between: not a stride


@dataclass(frozen=True)
class Stride:
    """One stride of one side: foot strike to the next foot strike of that side (s)."""

    side: str
    start_s: float
    end_s: float
    foot_off_s: float | None  # the side's foot off within the stride (None when not found)

    @property
    def duration_s(self) -> float:
        """Stride time, s."""
        return self.end_s - self.start_s

    @property
    def stance_percent(self) -> float:
        """Foot off as % of the stride (NaN without a foot off)."""
        if self.foot_off_s is None:
            return float("nan")
        return 100.0 * (self.foot_off_s - self.start_s) / self.duration_s


def strides(
    events: Sequence[GaitEvent], side: str | None = None, *, max_stride_s: float = _MAX_STRIDE_S
) -> tuple[Stride, ...]:
    """The strides of one side (or of both, left first), in time order. Two foot strikes
    further apart than ``max_stride_s`` (an event missed in between) make no stride."""
    out = []
    for s in SIDES if side is None else (side,):
        strikes = select_events(events, side=s, kind="foot_strike")
        offs = [e.time_s for e in select_events(events, side=s, kind="foot_off")]
        for a, b in itertools.pairwise(strikes):
            if b.time_s - a.time_s > max_stride_s:
                continue
            inside = [t for t in offs if a.time_s < t < b.time_s]
            out.append(Stride(s, a.time_s, b.time_s, inside[0] if inside else None))
    return tuple(out)


def normalise_cycle(
    time: np.ndarray, values: np.ndarray, start_s: float, end_s: float, points: int = 101
) -> np.ndarray:
    """``values`` (n, ...) sampled at ``time`` (n,) s resampled at ``points`` instants evenly
    spread from ``start_s`` to ``end_s`` (linear interpolation), (points, ...); NaN when the
    stride is not inside ``time`` or crosses a non-finite sample."""
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    flat = values.reshape(len(values), -1)
    out = np.full((points, flat.shape[1]), np.nan)
    if len(time) >= 2 and time[0] <= start_s < end_s <= time[-1]:
        first = max(0, np.searchsorted(time, start_s, side="right") - 1)
        last = min(len(time), np.searchsorted(time, end_s, side="left") + 1)
        if np.isfinite(flat[first:last]).all():
            instants = np.linspace(start_s, end_s, points)
            for k in range(flat.shape[1]):
                out[:, k] = np.interp(instants, time[first:last], flat[first:last, k])
    return out.reshape((points,) + values.shape[1:])


def stride_curves(
    time: np.ndarray, values: np.ndarray, chosen: Sequence[Stride], points: int = 101
) -> np.ndarray:
    """Each stride's normalised curve, (n_strides, points, ...)."""
    values = np.asarray(values, dtype=float)
    if not chosen:
        return np.empty((0, points) + values.shape[1:])
    return np.stack([normalise_cycle(time, values, s.start_s, s.end_s, points) for s in chosen])


@dataclass(frozen=True)
class StrideSummary:
    """The strides of one side and each curve over them: per stride (n_strides, 101, ...),
    mean and SD (101, ...) over the strides whose curve is complete, in the curve's unit."""

    side: str
    strides: tuple[Stride, ...]
    curves: dict[str, np.ndarray]
    mean: dict[str, np.ndarray]
    sd: dict[str, np.ndarray]
    percent: np.ndarray  # (101,) %, the abscissa

    @property
    def n_strides(self) -> int:
        return len(self.strides)

    def complete(self, name: str) -> int:
        """How many strides have a complete ``name`` curve (those the mean is over)."""
        curves = self.curves[name]
        return int(np.isfinite(curves.reshape(len(curves), -1)).all(axis=1).sum())


def _mean_sd(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    flat = curves.reshape(len(curves), -1)
    good = np.isfinite(flat).all(axis=1)
    shape = curves.shape[1:]
    if not good.any():
        return np.full(shape, np.nan), np.full(shape, np.nan)
    mean = flat[good].mean(axis=0).reshape(shape)
    sd = flat[good].std(axis=0, ddof=1).reshape(shape) if good.sum() > 1 else np.full(shape, np.nan)
    return mean, sd


def stride_summaries(
    events: Sequence[GaitEvent], time: np.ndarray, curves: Mapping[str, np.ndarray]
) -> dict[str, StrideSummary]:
    """Per side (``"left"``, ``"right"``), the strides of ``events`` and every curve of
    ``curves`` (name -> (n, ...) values at ``time``, s on the events' clock) normalised to the
    gait cycle, with mean ± SD over the strides. Sides without a full stride are left out."""
    out = {}
    for side in SIDES:
        chosen = strides(events, side)
        if not chosen:
            continue
        per_stride = {name: stride_curves(time, values, chosen) for name, values in curves.items()}
        stats = {name: _mean_sd(c) for name, c in per_stride.items()}
        out[side] = StrideSummary(
            side=side,
            strides=chosen,
            curves=per_stride,
            mean={name: m for name, (m, _) in stats.items()},
            sd={name: s for name, (_, s) in stats.items()},
            percent=CYCLE_PERCENT.copy(),
        )
    return out
