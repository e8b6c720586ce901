"""What a reader of the report needs to know about a trial before its figures, in words: subject,
session date (and where it came from), mass and its source, method, quality flags, and the
settings of the run as labelled values with units (no raw provenance keys, no ``None``).

Labels and units of the run settings come from their one home, the metadata of
:class:`comfusion.options.Options` (``label``, ``unit``, keyed by the provenance key); the keys the
run decides (mass, crossovers, rates, events...) are labelled here. Pure Python on the provenance
record of a :class:`~comfusion.results.readers.TrialResult`; nothing here draws.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..._shared.files import file_sha256
from ...options import Options, setting_info
from ...results.readers import TrialResult
from .summary import recorded_mass

__all__ = ["TrialFacts", "crossovers_text", "settings_rows", "trial_facts"]

_METHODS = {
    "complementary": "complementary filter (Carpentier et al. 2015)",
    "kalman": "classical Kalman filter",
    "masuya": "Kalman filter of Masuya & Sugihara 2015",
    "kinematic": "kinematic CoM only (no fusion with the plates)",
}
_TABLES = {"dumas": "Dumas, Chèze & Verriest 2007", "deleva": "de Leva 1996"}
# Labels (and units) of the provenance keys that are not run settings: what the run decided and
# where the result came from. Settings take theirs from Options.
_DECIDED = {
    "mass_kg": ("body mass", "kg"),
    "mass_source": ("body mass from", None),
    "markerset": ("marker set", None),
    "crossovers_hz": ("crossovers used", None),
    "point_rate_hz": ("marker rate", "Hz"),
    "analog_rate_hz": ("analog rate", "Hz"),
    "vertical_axis": ("vertical axis", None),
    "segment_mass_kg": ("segment masses", "kg"),
    "events": ("gait events", None),
    "events_source": ("gait events from", None),
    "velocity_source": ("CoM velocity from", None),
    "balance_leg_length_m": ("pendulum length l of ω0 = √(g/l)", "m"),
    "balance_leg_length_source": ("pendulum length from", None),
    "kin_correction": ("plate calibration of kin", None),
    "reconstruction": ("marker gaps reconstructed", None),
    "subject": ("subject", None),
    "session_date": ("session date", None),
    "comfusion_version": ("comfusion version", None),
    "fingerprint": ("settings fingerprint", None),
    "source": ("trial file", None),
    "source_sha256": ("trial file SHA-256", None),
    "frames": ("frames", None),
}
# Shown elsewhere in the report, or only meaningful for another output format.
_NOT_IN_TABLE = {"notes", "units", "mass_kg", "mass_source", "c3d_com_labels", "f1_hz", "f2_hz"}
_FIXED_CROSSOVERS = ("fixed",)
_UNIT_SUFFIXES = {"_hz": "Hz", "_kg": "kg", "_n": "N", "_m": "m", "_s": "s", "_rad": "rad"}


def _setting_labels() -> dict[str, tuple[str, str | None]]:
    labels = {}
    for spec in dataclasses.fields(Options):
        info = setting_info(spec.name)
        if info.record:
            labels[info.record] = (info.label or info.record.replace("_", " "), info.unit)
    return labels


@dataclass(frozen=True)
class TrialFacts:
    """The words at the top of a trial: ``subject`` and ``date`` with where each came from,
    ``mass`` (with its source), ``method`` (with mode and crossovers), ``flags`` (quality
    warnings a reader must see, possibly empty)."""

    subject: str
    subject_origin: str
    date: str
    date_origin: str
    mass: str
    method: str
    flags: tuple[str, ...]


def _number(value: float, unit: str | None) -> str:
    text = f"{value:g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3g}"
    return f"{text} {unit}" if unit else text


def humanise(value, unit: str | None = None) -> str:
    """A provenance value as a person reads it: booleans on/off, None as "none", numbers with
    their unit, lists and mappings joined."""
    if value is None or value == "" or value == []:
        return "none"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, int | float):
        return _number(float(value), unit) if math.isfinite(value) else "—"
    if isinstance(value, dict):
        return "; ".join(f"{k} {humanise(v, unit)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(humanise(v, unit) for v in value)
    return f"{value} {unit}" if unit and unit not in str(value) else str(value)


def crossovers_text(settings: dict) -> str:
    """The crossovers the run used, per axis (f1 / f2 Hz): the recorded ``crossovers_hz`` (what
    auto chose), else the fixed ``f1_hz``/``f2_hz``; "none" for the kinematic method."""
    method = settings.get("method")
    if method == "kinematic":
        return "none (no fusion)"
    used = settings.get("crossovers_hz")
    if method in ("kalman", "masuya") and not used:
        return "none (a Kalman filter weighs the signals by their noise, not by crossovers)"
    if isinstance(used, dict) and used:
        parts = []
        for axis, pair in used.items():
            values = pair if isinstance(pair, list | tuple) else [pair]
            known = [f"{float(v):.2g}" for v in values if isinstance(v, int | float)]
            missing = "" if len(known) == len(values) else " (no f2)"
            parts.append(f"{axis} {' / '.join(known) or '—'} Hz{missing}")
        return ", ".join(parts)
    f1, f2 = settings.get("f1_hz"), settings.get("f2_hz")
    if isinstance(f1, int | float) and isinstance(f2, int | float):
        return f"f1 {f1:g} Hz, f2 {f2:g} Hz (every axis)"
    return "not recorded"


def settings_rows(settings: dict) -> list[tuple[str, str]]:
    """(label, value) of every recorded setting and decision, run settings first in the order
    of Options, then the decided values, then anything newer this version does not know
    (labelled from its key). The crossovers row states those used, not the unused --f1/--f2."""
    labels = _setting_labels()
    rows: list[tuple[str, str]] = []
    ordered = [k for k in labels if k in settings] + [k for k in _DECIDED if k in settings]
    ordered += sorted(k for k in settings if k not in labels and k not in _DECIDED)
    for key in ordered:
        if key in _NOT_IN_TABLE or key in ("subject", "session_date"):
            continue
        value = settings[key]
        if key == "crossovers_hz":
            rows.append(("crossovers used (f1 / f2)", crossovers_text(settings)))
            continue
        if key == "crossover":
            rows.append((labels[key][0], _crossover_choice(settings)))
            continue
        label, unit = labels.get(key) or _DECIDED.get(key) or _guess_label(key)
        if key == "method":
            text = _METHODS.get(str(value), humanise(value))
        elif key == "table":
            text = _TABLES.get(str(value), humanise(value))
        elif key == "segment_mass_kg" and isinstance(value, dict):
            total = sum(v for v in value.values() if isinstance(v, int | float))
            text = f"{len(value)} segments, {total:.1f} kg in all"
        elif key == "kin_correction" and isinstance(value, dict):
            text = str(value.get("note") or humanise(value))
        elif key == "reconstruction" and isinstance(value, dict):
            text = _reconstruction_text(value)
        elif key == "source_sha256" and isinstance(value, str):
            text = value[:16] + "…"
        else:
            text = humanise(value, unit)
        rows.append((label, text))
    return rows


def _reconstruction_text(counts: dict) -> str:
    """The provenance's gap counts in words."""
    if not counts.get("markers") and not counts.get("stand_in_frames"):
        return "none needed"
    text = (
        f"{counts.get('markers', 0)} marker(s) on {counts.get('frames', 0)} frames (longest "
        f"stretch {counts.get('longest_stretch_frames', 0)} frames, rigid-fit residual up to "
        f"{counts.get('max_residual_mm', 0)} mm)"
    )
    if counts.get("stand_in_frames"):
        text += f"; a segment stood in on {counts['stand_in_frames']} frames"
    if counts.get("refused_stretches"):
        text += f"; {counts['refused_stretches']} stretch(es) refused"
    return text


def _crossover_choice(settings: dict) -> str:
    value = settings.get("crossover")
    if settings.get("method") in ("kalman", "masuya", "kinematic"):
        return f"not used by this method (recorded: {value})"
    if value in _FIXED_CROSSOVERS:
        return f"fixed: {crossovers_text(settings)}"
    recorded = isinstance(settings.get("crossovers_hz"), dict)
    return f"{value} (chosen from the trial's error spectra; " + (
        "the values used are below)" if recorded else "the values used are not recorded)"
    )


def _guess_label(key: str) -> tuple[str, str | None]:
    for suffix, unit in _UNIT_SUFFIXES.items():
        if key.endswith(suffix):
            return key[: -len(suffix)].replace("_", " "), unit
    return key.replace("_", " "), None


def _session_date(trial: TrialResult, settings: dict) -> tuple[str, str]:
    recorded = settings.get("session_date")
    if recorded:
        where = settings.get("session_date_source")
        return str(recorded), (f"{where} in the trial file" if where else "recorded in the result")
    source = settings.get("source")
    if not source:
        return "unknown", "the result records no trial file"
    path = Path(str(source))
    try:
        stamp = path.stat().st_mtime
        # The date of the file the result was made from, not of another one at that path.
        same = settings.get("source_sha256") in (None, file_sha256(path))
    except OSError:
        return "unknown", f"the trial file {path.name} is not at its recorded path"
    if not same:
        return "unknown", f"the file at the recorded path {path.name} is not the trial's (SHA-256)"
    day = datetime.fromtimestamp(stamp, UTC).strftime("%Y-%m-%d")
    return day, f"modification date of the trial file {path.name}"


def trial_facts(trial: TrialResult, wrench_complete_pct: float) -> TrialFacts:
    """The facts at the top of a trial's section (see :class:`TrialFacts`)."""
    settings = trial.settings or {}
    subject = settings.get("subject")
    if subject:
        subject_text, subject_origin = str(subject), "recorded in the result's provenance"
    else:
        subject_text, subject_origin = "not recorded", f"trial {trial.label}"
    date, date_origin = _session_date(trial, settings)
    mass = recorded_mass(settings)
    mass_text = "unknown" if mass is None else f"{mass:.1f} kg"
    if mass is not None and settings.get("mass_source"):
        mass_text += f" (from {settings['mass_source']})"
    method = settings.get("method")
    if method is None:
        method_text = "not recorded (settings unknown)"
    else:
        method_text = _METHODS.get(str(method), str(method))
        if method != "kinematic":
            mode = settings.get("mode")
            method_text += f", {mode}" if mode else ""
            method_text += f"; crossovers {crossovers_text(settings)}"
    return TrialFacts(
        subject=subject_text,
        subject_origin=subject_origin,
        date=date,
        date_origin=date_origin,
        mass=mass_text,
        method=method_text,
        flags=tuple(_flags(trial, settings, wrench_complete_pct)),
    )


def _flags(trial: TrialResult, settings: dict, wrench_complete_pct: float) -> list[str]:
    flags = []
    if not settings:
        flags.append("settings unknown: the result has no provenance record")
    if settings.get("method") == "kinematic":
        flags.append("kinematic CoM only: the plates were not fused")
    if math.isfinite(wrench_complete_pct) and wrench_complete_pct < 50.0:
        flags.append(
            f"wrench complete on {wrench_complete_pct:.0f} % of frames only: elsewhere the "
            "estimate leans on the markers (shaded orange)"
        )
    source = str(settings.get("mass_source") or "")
    if "impulse" in source:
        flags.append("body mass estimated from the trial's own vertical impulse")
    if settings and recorded_mass(settings) is None:
        flags.append("body mass unknown")
    if not np.isfinite(trial.com).all(axis=1).any():
        flags.append("the fused CoM is missing on every frame")
    for note in settings.get("notes") or []:
        if "kinematic CoM" in str(note) and "NaN" not in str(note):
            flags.append(str(note))
    if not trial.events and not trial.strides:
        flags.append("no gait events in the result: no gait-cycle curves")
    return flags
