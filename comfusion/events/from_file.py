"""Gait events from the file: the C3D's own foot strikes and foot offs, as ``GaitEvent``.

The reader keeps every event the file holds (``Trial.events``: label, context, time); this module
decides which of them are gait events and of which side. Understood spellings (any case, blanks,
``_`` and ``-`` ignored):

* the Vicon / C3D convention: label ``Foot Strike`` or ``Foot Off`` with the context ``Left`` or
  ``Right`` (also ``Heel Strike``, ``Foot Contact``, ``Initial Contact``, ``Toe Off``, ``Foot
  Lift``);
* the side in the label, as Qualisys and header events write it: ``LHS``, ``RTO``, ``LFS``,
  ``RFO``, ``LIC``, ``L_HS``, ``Left Foot Strike``, ``Right Toe Off``...

Other events (``Start``, ``Take-Off``, ``Landing``, ``General`` ones) are not gait events and are
left out. Times stay on the file's clock (see :mod:`.gait_event`).
"""

from __future__ import annotations

import re
import warnings

from ..errors import DataWarning
from ..io.events import FileEvent
from ..io.trial import Trial
from .gait_event import GaitEvent, event_frame, select_events

__all__ = ["gait_event_from_file", "read_events"]

_STRIKE = {
    "footstrike",
    "heelstrike",
    "footcontact",
    "heelcontact",
    "initialcontact",
    "strike",
    "contact",
    "hs",
    "fs",
    "ic",
    "fc",
}
_OFF = {"footoff", "toeoff", "footlift", "toelift", "off", "to", "fo", "tl"}
_SIDES = {"left": "left", "l": "left", "right": "right", "r": "right"}


def _squash(text: str) -> str:
    return re.sub(r"[\s_\-.:]+", "", text.casefold())


def _kind(text: str) -> str | None:
    if text in _STRIKE:
        return "foot_strike"
    if text in _OFF:
        return "foot_off"
    return None


def gait_event_from_file(event: FileEvent, rate_hz: float) -> GaitEvent | None:
    """The gait event a file event stands for (source ``"file"``), or None when it is none."""
    side = _SIDES.get(_squash(event.context))
    label = _squash(event.label)
    kind = _kind(label)
    if side is None or kind is None:
        for prefix in ("left", "right", "l", "r"):
            if label.startswith(prefix) and _kind(label[len(prefix) :]):
                side = side or _SIDES[prefix]
                kind = _kind(label[len(prefix) :])
                break
    if side is None or kind is None:
        return None
    return GaitEvent(
        time_s=event.time_s,
        frame=event_frame(event.time_s, rate_hz),
        side=side,
        kind=kind,
        source="file",
    )


def read_events(trial: Trial) -> tuple[GaitEvent, ...]:
    """The foot strikes and foot offs the trial's file carries (``Trial.events``), in time order;
    empty when it has none. Events that fall outside the trial's frames are left out with a
    ``DataWarning`` (they cannot be placed on its rows)."""
    found = [gait_event_from_file(e, trial.point_rate_hz) for e in trial.events]
    events = [e for e in found if e is not None]
    first, last = trial.first_frame, trial.first_frame + trial.n_frames - 1
    inside = [e for e in events if first <= e.frame <= last]
    if len(inside) < len(events):
        warnings.warn(
            f"{trial.path}: {len(events) - len(inside)} of the file's gait events lie outside "
            f"its frames {first}-{last}; they are left out",
            DataWarning,
            stacklevel=2,
        )
    return select_events(inside)
