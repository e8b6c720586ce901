"""Gait events of a trial, in one call: the file's own, else detected from the plates and the
markers.

``detect_events`` combines the two detectors. Plate events (:mod:`.from_plates`) are the
reference wherever a foot lands on a plate; marker events (:mod:`.from_markers`, Zeni et al.
2008) fill in the steps off the plates. The Zeni rule has a bias of its own that depends on the
gait and the marker placement (on the simulated walks, foot strikes 30 ms early and foot offs
60 ms late; in running foot offs 130 ms late), so where the trial has plate events the marker
events of each kind are shifted by the median difference between the plate events and their
marker counterparts (same side and kind, within ``_PAIR_S``) — a per-trial calibration of the
rule against the plates. A marker event within ``_PAIR_S`` of a plate event of the same side and
kind is the same event and is left out. Each side's strikes and offs must alternate
(:func:`alternating`): a marker event that breaks the alternation gives way.

Times on the file's clock (see :mod:`.gait_event`), lab frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..io.trial import Trial
from ..plates import PlateWrench, vertical_axis
from .from_file import read_events
from .from_markers import MIN_STRIDE_S, marker_events
from .from_plates import PLATE_THRESHOLD_N, plate_events, plate_wrenches
from .gait_event import KINDS, SIDES, GaitEvent, event_frame, select_events

__all__ = ["alternating", "calibrate_marker_events", "detect_events", "trial_events"]

_PAIR_S = 0.2  # a plate and a marker event closer than this are the same event, s


def _pairs(reference: Sequence[GaitEvent], other: Sequence[GaitEvent]) -> list[float]:
    """reference - other time differences (s) of same side/kind events closer than _PAIR_S."""
    out = []
    for r in reference:
        near = [o for o in other if o.side == r.side and o.kind == r.kind]
        if near:
            nearest = min(near, key=lambda o: abs(o.time_s - r.time_s))
            if abs(nearest.time_s - r.time_s) < _PAIR_S:
                out.append(r.time_s - nearest.time_s)
    return out


def calibrate_marker_events(
    markers: Sequence[GaitEvent], reference: Sequence[GaitEvent], rate_hz: float
) -> tuple[tuple[GaitEvent, ...], dict[str, float]]:
    """Marker events shifted, per kind, by the median time difference to the ``reference``
    (plate) events they pair with; kinds without a pair are left as they are. Returns the
    shifted events and the shift used per kind (s)."""
    shifts = {}
    for kind in KINDS:
        differences = _pairs(select_events(reference, kind=kind), select_events(markers, kind=kind))
        if differences:
            shifts[kind] = float(np.median(differences))
    shifted = []
    for e in markers:
        time = e.time_s + shifts.get(e.kind, 0.0)
        shifted.append(replace(e, time_s=time, frame=event_frame(time, rate_hz)))
    return tuple(shifted), shifts


def alternating(events: Sequence[GaitEvent]) -> tuple[GaitEvent, ...]:
    """The events with each side's strikes and offs alternating: of two successive events of
    the same side and kind, a marker event gives way to a plate or file event, else the later
    one is dropped (a foot cannot strike twice without leaving the ground)."""
    kept: list[GaitEvent] = []
    for side in SIDES:
        previous: GaitEvent | None = None
        for e in select_events(events, side=side):
            if previous is not None and previous.kind == e.kind:
                if previous.source == "markers" and e.source != "markers":
                    kept.remove(previous)
                else:
                    continue
            kept.append(e)
            previous = e
    return select_events(kept)


def detect_events(
    trial: Trial,
    wrenches: Sequence[PlateWrench] | None = None,
    *,
    up: np.ndarray | None = None,
    plate_threshold_n: float = PLATE_THRESHOLD_N,
    min_stride_s: float = MIN_STRIDE_S,
    use_plates: bool = True,
    use_markers: bool = True,
    calibrate: bool = True,
) -> tuple[GaitEvent, ...]:
    """Foot strikes and foot offs detected from the plates and the markers (module docstring),
    each with its source, in time order. The file's own events are not looked at (see
    :func:`trial_events`).

    ``wrenches``: the plates' wrenches at the analog rate (``comfusion.plates.plate_wrench``
    per plate, zeroed), computed here when None. ``up``: the lab's vertical (3,), from the
    plates' mean reaction when None (+z without load). ``plate_threshold_n``: N.
    ``min_stride_s``: the shortest stride the marker rule accepts, s.
    """
    plates_usable = use_plates and bool(trial.plates) and trial.plate_error is None
    if plates_usable and wrenches is None:
        wrenches = plate_wrenches(trial)
    if up is None:
        total = sum(w.force for w in wrenches) if plates_usable and wrenches else None
        up = vertical_axis(total).unit
    found: list[GaitEvent] = []
    if plates_usable and wrenches:
        found += plate_events(trial, wrenches, up, threshold_n=plate_threshold_n)
    if use_markers:
        markers = marker_events(trial, up, min_stride_s=min_stride_s)
        if calibrate and found:
            markers, _ = calibrate_marker_events(markers, found, trial.point_rate_hz)
        found += [
            m
            for m in markers
            if not any(
                p.side == m.side and p.kind == m.kind and abs(p.time_s - m.time_s) < _PAIR_S
                for p in found
            )
        ]
    return alternating(found)


def trial_events(trial: Trial, **detect_options) -> tuple[GaitEvent, ...]:
    """The trial's gait events: the file's own (:func:`read_events`) when it has any, else
    :func:`detect_events` (``detect_options`` are passed on)."""
    return read_events(trial) or detect_events(trial, **detect_options)
