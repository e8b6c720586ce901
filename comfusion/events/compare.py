"""Two sets of gait events side by side: each reference event (a file's own, a simulator's
truth) paired with the nearest event of the same side and kind in another set (detected), and
their difference in frames.

Used to validate the detectors (README, tests) and to compare detected events with those a
capture software wrote. Times on the file's clock (see :mod:`.gait_event`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .gait_event import GaitEvent

__all__ = ["EventMatch", "frame_errors", "match_events"]


@dataclass(frozen=True)
class EventMatch:
    """A reference event and its nearest detected counterpart (None: none within tolerance);
    ``frame_error`` = detected frame - reference frame."""

    reference: GaitEvent
    detected: GaitEvent | None

    @property
    def frame_error(self) -> int | None:
        return None if self.detected is None else self.detected.frame - self.reference.frame


def match_events(
    detected: Sequence[GaitEvent], reference: Sequence[GaitEvent], *, tolerance_s: float = 0.2
) -> tuple[EventMatch, ...]:
    """Each ``reference`` event with the nearest ``detected`` event of the same side and kind
    within ``tolerance_s`` (s), in the reference's order."""
    out = []
    for r in reference:
        near = [d for d in detected if d.side == r.side and d.kind == r.kind]
        best = min(near, key=lambda d: abs(d.time_s - r.time_s), default=None)
        if best is not None and abs(best.time_s - r.time_s) > tolerance_s:
            best = None
        out.append(EventMatch(r, best))
    return tuple(out)


def frame_errors(matches: Sequence[EventMatch], source: str | None = None) -> np.ndarray:
    """Frame errors (int array) of the matched pairs, of detected events of one ``source``
    (None: any); unmatched reference events are left out (count them from ``matches``)."""
    return np.array(
        [
            m.frame_error
            for m in matches
            if m.detected is not None and (source is None or m.detected.source == source)
        ],
        dtype=int,
    )
