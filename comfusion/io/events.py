"""The events a C3D file carries: the ``EVENT`` parameter group, else the header's event block.

What is read is kept as the file says it (label, context, time); what an event means (a foot
strike of the left foot, ...) is decided in ``comfusion.events``. Times are seconds on the file's
clock: point frame number ``f`` (1-based) is at ``(f - 1) / POINT:RATE``, whatever the trial's
first frame (the Vicon and Qualisys trials of ../shared/data agree with their plates so).

Input: ezc3d's ``c3d["parameters"]`` and ``c3d["header"]`` dictionaries. Imports only the
parameter accessors of this package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import first_number, number_array, strings

__all__ = ["FileEvent", "file_events"]


@dataclass(frozen=True)
class FileEvent:
    """One event as the file stores it.

    ``time_s`` is on the file's clock (frame ``f`` at ``(f - 1) / rate``); ``label`` and
    ``context`` are the file's strings (e.g. ``"Foot Strike"``, ``"Left"``; header events have
    a 4-character label and no context); ``origin`` is ``"EVENT"`` or ``"header"``.
    """

    label: str
    context: str
    time_s: float
    subject: str = ""
    origin: str = "EVENT"


def _event_times(params: dict, count: int) -> np.ndarray:
    """EVENT:TIMES as seconds: (2, n) (minutes, seconds) as the standard writes it; a flat list
    is taken as seconds."""
    raw = number_array(params, "EVENT", "TIMES")
    if raw.ndim == 2 and raw.shape[0] == 2:
        return raw[0] * 60.0 + raw[1]
    if raw.ndim == 2 and raw.shape[1] == 2 and raw.shape[0] == count:
        return raw[:, 0] * 60.0 + raw[:, 1]
    return raw.ravel()


def _parameter_events(params: dict) -> tuple[FileEvent, ...]:
    used = first_number(params, "EVENT", "USED")  # None when absent or not a number
    count = int(used) if used is not None and 0 < used < 1e6 else 0
    if count <= 0:
        return ()
    times = _event_times(params, count)
    labels = strings(params, "EVENT", "LABELS")
    contexts = strings(params, "EVENT", "CONTEXTS")
    subjects = strings(params, "EVENT", "SUBJECTS")
    count = min(count, len(times))
    found = []
    for i in range(count):
        time = float(times[i])
        if not math.isfinite(time):
            continue
        found.append(
            FileEvent(
                label=labels[i] if i < len(labels) else "",
                context=contexts[i] if i < len(contexts) else "",
                time_s=time,
                subject=subjects[i] if i < len(subjects) else "",
            )
        )
    return tuple(found)


def _header_events(header: dict) -> tuple[FileEvent, ...]:
    """The header's event block (up to 18 events with 4-character labels); unused slots have an
    empty label and time 0."""
    block = header.get("events") if isinstance(header, dict) else None
    if not block:
        return ()
    times = list(block.get("events_time", ()))
    labels = [str(label).strip() for label in block.get("events_label", ())]
    found = []
    for time, label in zip(times, labels, strict=False):
        if label and math.isfinite(float(time)):
            found.append(FileEvent(label=label, context="", time_s=float(time), origin="header"))
    return tuple(found)


def file_events(params: dict, header: dict) -> tuple[FileEvent, ...]:
    """The file's events in time order: the EVENT group when it holds any, else the header's
    event block (older files and some exporters write only that)."""
    events = _parameter_events(params) or _header_events(header)
    return tuple(sorted(events, key=lambda e: e.time_s))
