"""The plate calibration of the kinematic CoM as a pipeline step (the offset itself is
:mod:`comfusion.fusion.calibration`'s): learnt from this trial's complete frames, combined with
a kept calibration, and the record ``--save-calibration`` keeps."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._shared.arrays import missing_rows
from ..errors import ComfusionError
from ..io import Trial
from ..options import Options
from ..plates.vertical import VerticalAxis
from .record import Estimate

if TYPE_CHECKING:
    from ..fusion.calibration import KinOffset


@dataclass(frozen=True)
class KinCalibration:
    """``kin_cal`` (n, 3) m: kin with its plate-measured horizontal error removed (equal to kin
    where nothing is applied); ``correction`` the offset applied (None: none could be
    estimated or read), ``learnt`` the trial's own evidence alone (what ``--save-calibration``
    keeps), ``subject`` who and which model it is of, ``note`` one line saying what was done."""

    kin_cal: np.ndarray
    correction: KinOffset | None
    learnt: KinOffset | None
    subject: dict
    note: str | None


def calibrate_kinematics(
    trial: Trial,
    options: Options,
    body,
    cp: np.ndarray | None,
    force: np.ndarray | None,
    used: np.ndarray | None,
    up: VerticalAxis,
    mass_kg: float | None,
    zeroed: bool = True,
) -> KinCalibration:
    """The plate calibration of the kinematic CoM ``body.com`` (a KinematicCoM): its offset in
    the heading frame from ``cp`` (n, 3) m and the vertical of ``force`` (n, 3) N over the
    ``used`` frames (wrench complete, in contact, kin present; None: no plates), combined with
    ``options.calibration`` when given (ComfusionError when that file is not of this subject
    and model), applied on every frame where it is supported; ``zeroed`` False when the plates
    were never unloaded (their moment offsets stay: a larger uncertainty)."""
    from ..fusion import calibration as cal

    kin = body.com
    subject = _calibration_subject(trial, options, body, mass_kg)
    raw = KinCalibration(kin, None, None, subject, None)
    if options.kin_calibration == "off":
        return raw
    fs = trial.point_rate_hz
    hips = body.joint_centres
    axes, frame = cal.heading_axes(hips.get("LHJC"), hips.get("RHJC"), up.unit, fs, len(kin))
    learnt = None
    if used is not None and cp is not None and force is not None:
        used = used & ~missing_rows(kin)
        learnt = cal.estimate_offset(kin, cp, force @ up.unit, used, axes, fs, zeroed)
    offset = learnt
    if options.calibration:
        record = _calibration_record(options.calibration)
        name = Path(options.calibration).name
        try:
            cal.check_compatible(record, subject)
            kept = cal.offset_from_record(record, name)
        except ComfusionError as error:
            raise ComfusionError(f"--calibration {name}: {error.cause}") from None
        offset = cal.combine(learnt, kept)
    if offset is None:
        note = (
            "the plate calibration of kin is not applied: fewer than "
            f"{cal.MIN_COMPLETE_S:g} s of wrench-complete contact"
        )
        return KinCalibration(kin, None, None, subject, note)
    what = "the plate calibration of kin" + (" (lab axes: no hips)" if frame == "lab" else "")
    offset = cal.decide(offset, what)
    kin_cal = cal.apply_offset(kin, axes, offset.applied_m)
    return KinCalibration(kin_cal, offset, learnt, subject, offset.note)


def kept_calibration(estimate: Estimate, source: dict) -> dict:
    """The JSON-ready record ``--save-calibration`` keeps of ``estimate``: the offset its own
    plates gave (heading frame, mm, with its standard error), the subject and model, and
    ``source`` (trial, SHA-256, version). ComfusionError when the plates gave none."""
    from ..fusion.calibration import MIN_COMPLETE_S, calibration_record

    if estimate.kin_learnt is None:
        raise ComfusionError(
            f"nothing to save with --save-calibration: the trial has fewer than "
            f"{MIN_COMPLETE_S:g} s of wrench-complete contact to calibrate its kinematics on"
        )
    return calibration_record(estimate.kin_learnt, estimate.calibration_subject or {}, source)


def _calibration_record(path: str) -> dict:
    """The kept calibration at ``path`` as a dict; ComfusionError naming the file otherwise."""
    import json

    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ComfusionError(f"cannot read the calibration: {error.strerror}", path) from None
    try:
        record = json.loads(text)
    except ValueError:
        raise ComfusionError("the calibration is not JSON", path) from None
    if not isinstance(record, dict):
        raise ComfusionError("the calibration is not a JSON object", path)
    return record


def _calibration_subject(trial: Trial, options: Options, body, mass_kg: float | None) -> dict:
    """Who and which model a calibration is of: mass (kg), stature (m), the marker labels the
    marker set knows, table, sex, hip rule and marker set."""
    from ..body.markersets import load_markerset
    from ..io import strip_prefix

    labels = sorted({strip_prefix(label) for label in trial.labels})
    try:
        known = load_markerset(body.markerset)
        names = {
            spec.split("#")[0].casefold()
            for alternatives in known.landmarks.values()
            for alternative in alternatives
            for spec in alternative
        }
        labels = [label for label in labels if label.casefold() in names] or labels
    except ComfusionError:  # a set read from a file that has moved: every label
        pass
    return {
        "mass_kg": mass_kg,
        "height_m": trial.subject.height_m,
        "markerset": body.markerset,
        "labels": labels,
        "table": options.table,
        "sex": options.sex,
        "hip": body.hip,
    }


# ----------------------------------------------------------------------------------------------
# 5. fusion inputs, 6. fusion, 7. hand-over
# ----------------------------------------------------------------------------------------------
