"""``comfusion inspect``: a description of a trial as a JSON-ready dict, and its text rendering.

The dict is a stable contract for scripts (keys documented in the README); the text is for people.
"""

from __future__ import annotations

import math

import numpy as np

from ..body.markersets import markerset_coverage
from ..body.model import trial_measurements
from ..errors import ComfusionError
from ..io import read_trial
from ..options import FLIGHT_THRESHOLD_N
from ..plates.masks import foot_markers
from ..plates.mass import mass_from_standing
from ..plates.signals import plate_signals
from ..plates.vertical import markers_vertical, vertical_axis, verticals_disagree
from ..plates.wrench import plate_wrench
from ..plates.zeroing import detect_unloaded

__all__ = ["describe_trial", "format_description"]

# A trial loaded on this fraction of its frames is a standing (or treadmill) trial.
_STANDING_FRACTION = 0.95


def _finite_or_none(value: float | None, digits: int = 6) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


def describe_trial(path: str) -> dict:
    """Everything ``inspect`` reports about a trial, JSON-ready (SI units, lab frame)."""
    trial = read_trial(path)
    gaps = trial.gap_fraction()
    wrenches = [plate_wrench(plate) for plate in trial.plates]
    plates = [
        _plate_description(plate, wrench, trial.analog_rate_hz)
        for plate, wrench in zip(trial.plates, wrenches, strict=True)
    ]
    axis = vertical_axis(sum(w.force for w in wrenches) if wrenches else None)
    up_axis = _vertical(axis, markers_vertical(trial.points, foot_markers(trial)))
    mass_from_plates, left_out = _standing_mass_and_left_out(trial) if wrenches else (None, [])
    coverage = _markerset_coverage(trial)
    measurements, decisions, plan = trial_measurements(trial)
    return {
        "file": str(trial.path),
        "manufacturer": trial.manufacturer,
        "software": trial.software,
        "subject": trial.subject.name,
        "session_date": trial.session_date,
        "session_date_source": trial.session_date_source,
        "point_rate_hz": trial.point_rate_hz,
        "analog_rate_hz": trial.analog_rate_hz,
        "frames": trial.n_frames,
        "first_frame": trial.first_frame,
        "duration_s": round(trial.duration_s, 6),
        "markers": [
            {"label": label, "gap_fraction": round(float(gap), 4)}
            for label, gap in zip(trial.labels, gaps, strict=True)
        ],
        "analog_channels": len(trial.analog_labels),
        "plates": plates,
        "plate_error": trial.plate_error,
        "plates_left_out": left_out,
        **up_axis,
        "body_mass_kg": _finite_or_none(trial.subject.body_mass_kg, 3),
        "body_mass_source": trial.subject.body_mass_source,
        "mean_vertical_force_mass_kg": _finite_or_none(mass_from_plates, 3),
        "height_m": _finite_or_none(trial.subject.height_m, 4),
        "measurements": {k: round(v, 6) for k, v in sorted(measurements.items())},
        "measurement_units": [
            {
                "name": d.name,
                "written": d.written,
                "unit": d.unit or None,
                "value_m": _finite_or_none(d.value_m),
                "basis": d.basis,
            }
            for d in decisions
        ],
        "markersets": coverage,
        "markerset_detected": plan.markerset.name if plan is not None else None,
        "notes": list(trial.notes),
    }


def _plate_description(plate, wrench, analog_rate_hz: float) -> dict:
    """One plate's entry: index, type, corners (m, lab frame), peak |F| (N) and the mean |F|
    over its longest unloaded period (N; None when it is never unloaded)."""
    magnitude = np.linalg.norm(wrench.force, axis=1)
    unloaded = detect_unloaded(plate, analog_rate_hz)
    offset = None
    if unloaded:
        a, b = max(unloaded, key=lambda run: run[1] - run[0])
        offset = float(np.nanmean(magnitude[a:b]))
    return {
        "index": plate.index,
        "type": plate.type,
        "corners_m": np.round(plate.corners, 6).tolist(),
        "peak_force_n": _finite_or_none(np.nanmax(magnitude) if len(magnitude) else None, 3),
        "unloaded_reading_n": _finite_or_none(offset, 3),
    }


def _standing_mass_and_left_out(trial) -> tuple[float | None, list[str]]:
    """The mass (kg) a standing or treadmill trial shows (loaded nearly all the time; None
    otherwise), from the same wrench and rule as ``run --static`` uses, and the plates the
    run would leave out (or why it cannot use them)."""
    try:
        signals = plate_signals(trial)
    except ComfusionError as error:
        return None, [error.cause]
    vertical = signals.force @ signals.up.unit
    with np.errstate(invalid="ignore"):
        standing = np.mean(vertical > FLIGHT_THRESHOLD_N) > _STANDING_FRACTION
    mass = (
        mass_from_standing(signals, FLIGHT_THRESHOLD_N, trial.point_rate_hz) if standing else None
    )
    return mass, list(signals.left_out)


def _markerset_coverage(trial) -> list[dict]:
    """Each built-in marker set: whether the trial's seen labels serve it, what it lacks, the
    model and fallbacks it would use."""
    seen = ~np.all(np.isnan(trial.points[:, :, 0]), axis=0)
    return [
        {
            "name": c.name,
            "complete": c.complete,
            "missing": list(c.missing),
            "model": c.model,
            "fallbacks": list(c.fallbacks),
        }
        for c in markerset_coverage(trial.labels, seen)
    ]


def _vertical(plates, markers) -> dict:
    """The vertical a run would use — gravity on the plates, else the markers' long axis (feet at
    the bottom), else +z assumed — where it came from, and the markers' own reading."""
    if plates.detected:
        chosen, source = plates, "plates"
    elif markers is not None:
        chosen, source = markers, "markers"
    else:
        chosen, source = plates, "assumed"
    note = None
    if verticals_disagree(plates, markers):
        note = (
            f"the plates' vertical (gravity, {plates.label}) is not the markers' "
            f"({markers.label}): the plates are not in the markers' frame"
        )
    return {
        "vertical_axis": chosen.label,
        "vertical_axis_detected": chosen.detected,
        "vertical_axis_source": source,
        "vertical_axis_markers": markers.label if markers is not None else None,
        "vertical_axis_note": note,
    }


def format_description(d: dict) -> str:
    """Human-readable text of :func:`describe_trial`'s dict."""
    lines = [
        f"file        {d['file']}",
        f"system      {d['manufacturer'] or '?'} / {d['software'] or '?'}",
        f"subject     {d['subject']}",
        f"recorded    {_session_text(d)}",
        f"rates       points {d['point_rate_hz']:g} Hz, analog {d['analog_rate_hz']:g} Hz",
        f"frames      {d['frames']} (from C3D frame {d['first_frame']}), {d['duration_s']:.3f} s",
    ]
    lines += _body_lines(d)
    lines += _vertical_lines(d)
    lines += _plate_lines(d)
    lines += _marker_lines(d)
    lines += _measurement_lines(d)
    lines += _markerset_lines(d)
    for note in d["notes"]:
        lines.append(f"note        {note}")
    return "\n".join(lines)


def _session_text(d: dict) -> str:
    """The capture date and the parameter it came from, or that the file records none."""
    if d.get("session_date") is None:
        return "no capture date in the file"
    return f"{d['session_date']} ({d['session_date_source']})"


def _body_lines(d: dict) -> list[str]:
    """The body mass (kg, with its source and the plates' standing weighing) and height (m)."""
    mass = d["body_mass_kg"]
    height = d["height_m"]
    return [
        "body mass   "
        + (f"{mass:g} kg ({d['body_mass_source']})" if mass is not None else "not in the file")
        + (
            f"; mean vertical force / g = {d['mean_vertical_force_mass_kg']:.1f} kg"
            if d["mean_vertical_force_mass_kg"] is not None
            else ""
        ),
        "height      " + (f"{height:g} m" if height is not None else "not in the file"),
    ]


def _vertical_lines(d: dict) -> list[str]:
    """The vertical axis, where it came from, and the plates/markers disagreement if any."""
    source = d["vertical_axis_source"]
    axis_note = {
        "plates": " (from gravity on the plates)",
        "markers": " (from the markers' long axis: the plates cannot tell it)",
        "assumed": " (assumed: neither the plates nor the markers can tell it)",
    }[source]
    if source == "markers" and not d["vertical_axis_detected"]:
        axis_note = " (the markers' long axis; its sign assumed: no foot markers)"
    if d["vertical_axis"] != "+z" and source != "assumed":
        axis_note = " NOT +z" + axis_note
    lines = [f"vertical    {d['vertical_axis']}{axis_note}"]
    if d["vertical_axis_note"]:
        lines.append(f"            {d['vertical_axis_note']}")
    return lines


def _plate_lines(d: dict) -> list[str]:
    """Each plate (type, peak |F| N, unloaded reading N, corners m) and those left out; or why
    the plates are unusable, or that there are none."""
    if not d["plates"]:
        if d["plate_error"]:
            return [f"plates      unusable: {d['plate_error']}"]
        return ["plates      none (kinematics only)"]
    lines = [f"plates      {len(d['plates'])}"]
    for p in d["plates"]:
        corners = " ".join(
            "(" + ", ".join(f"{c:.3f}" for c in corner) + ")" for corner in p["corners_m"]
        )
        offset = (
            f", unloaded reading {p['unloaded_reading_n']:.1f} N"
            if p["unloaded_reading_n"] is not None
            else ", never unloaded"
        )
        lines.append(
            f"  plate {p['index']}: type {p['type']}, peak |F| {p['peak_force_n'] or 0:.1f} N"
            f"{offset}"
        )
        lines.append(f"    corners (m) {corners}")
    for reason in d["plates_left_out"]:
        lines.append(f"  left out: {reason}")
    return lines


def _marker_lines(d: dict) -> list[str]:
    """The positional points with their gap fractions, six a line."""
    lines = [f"markers     {len(d['markers'])} positional points (gap fraction)"]
    row = []
    for m in d["markers"]:
        row.append(f"{m['label']} {m['gap_fraction']:.0%}")
        if len(row) == 6:
            lines.append("  " + ", ".join(row))
            row = []
    if row:
        lines.append("  " + ", ".join(row))
    return lines


def _measurement_lines(d: dict) -> list[str]:
    """Each PROCESSING length: the unit decided and its value in m, or that it is not used."""
    if not d["measurement_units"]:
        return []
    lines = ["measurements (PROCESSING lengths, unit decided by plausibility)"]
    for m in d["measurement_units"]:
        read = f"{m['unit']} -> {m['value_m']:g} m" if m["unit"] else "not used"
        lines.append(f"  {m['name']} {m['written']:g}: {read} ({m['basis']})")
    return lines


def _markerset_lines(d: dict) -> list[str]:
    """The marker set detected and, for each built-in set, what it serves or lacks."""
    if not d["markersets"]:
        return []
    detected = d["markerset_detected"]
    lines = ["marker sets" + (f" (detected: {detected})" if detected else " (none fits)")]
    for c in d["markersets"]:
        if c["complete"]:
            fallbacks = f"; {'; '.join(c['fallbacks'])}" if c["fallbacks"] else ""
            status = f"served, model {c['model']}{fallbacks}"
        else:
            status = "lacks the " + "; ".join(c["missing"])
        lines.append(f"  {c['name']}: {status}")
    return lines
