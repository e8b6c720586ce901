"""The ``GaitEvent`` type and the clock events live on.

A gait event is a foot strike or a foot off of one side, with where it came from. Its time is on
the C3D file's clock, the clock of its ``EVENT`` section: point frame number ``f`` (1-based) is
at ``(f - 1) / rate`` (the Vicon and Qualisys events of the real trials agree with their plates
on this clock to 1-2 frames). A trial that starts at
frame 286 therefore has its first row at 2.85 s (100 Hz), and an event read from a file and
written back keeps its time. ``frame`` is the C3D frame number nearest the event (the ``frame``
column of the output contract).

Imports nothing of comfusion.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "KINDS",
    "SIDES",
    "SOURCES",
    "GaitEvent",
    "capture_time",
    "event_frame",
    "select_events",
]

SIDES = ("left", "right")
KINDS = ("foot_strike", "foot_off")
SOURCES = ("file", "plates", "markers")


@dataclass(frozen=True)
class GaitEvent:
    """One foot strike or foot off.

    ``time_s``: s on the file's clock (frame ``f`` at ``(f - 1) / rate``); ``frame``: the C3D
    frame number nearest to it; ``side``: ``"left"`` or ``"right"``; ``kind``: ``"foot_strike"``
    or ``"foot_off"``; ``source``: ``"file"`` (the C3D's own events), ``"plates"`` (a force
    plate's load crossing its threshold) or ``"markers"`` (the foot markers relative to the
    pelvis, Zeni et al. 2008).
    """

    time_s: float
    frame: int
    side: str
    kind: str
    source: str

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise ValueError(f"GaitEvent side must be one of {SIDES}, not {self.side!r}")
        if self.kind not in KINDS:
            raise ValueError(f"GaitEvent kind must be one of {KINDS}, not {self.kind!r}")
        if self.source not in SOURCES:
            raise ValueError(f"GaitEvent source must be one of {SOURCES}, not {self.source!r}")


def event_frame(time_s: float, rate_hz: float) -> int:
    """C3D frame number nearest to a time on the file's clock (frame ``f`` at (f - 1)/rate)."""
    return int(np.floor(time_s * rate_hz + 0.5)) + 1


def capture_time(frames: np.ndarray, rate_hz: float) -> np.ndarray:
    """Times (s) of C3D frame numbers on the file's clock, the clock of ``GaitEvent.time_s``:
    ``(frame - 1) / rate``. For a trial, ``capture_time(trial.frame_numbers, rate)`` equals
    ``trial.time_s + (first_frame - 1) / rate``."""
    return (np.asarray(frames, dtype=float) - 1.0) / rate_hz


def select_events(
    events: Iterable[GaitEvent],
    *,
    side: str | None = None,
    kind: str | None = None,
    source: str | None = None,
) -> tuple[GaitEvent, ...]:
    """The events of one side / kind / source (None: any), in time order."""
    chosen = [
        e
        for e in events
        if (side is None or e.side == side)
        and (kind is None or e.kind == kind)
        and (source is None or e.source == source)
    ]
    return tuple(sorted(chosen, key=lambda e: (e.time_s, e.side, e.kind)))
