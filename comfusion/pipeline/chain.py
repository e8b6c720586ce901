"""The whole chain, trial -> Estimate (:func:`estimate_trial`, :func:`estimate`), its
kinematic-only branches, and the fields every Estimate gets (events, velocity, balance)."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import ComfusionError, DataWarning
from ..io import Trial, read_trial
from ..options import Options
from ..plates.mass import (
    remove_force_offset,
    resolve_mass,
)
from ..plates.plausibility import fused_departure, kin_outside_markers, markers_problem
from ..plates.signals import PlateSignals, usable_plate_signals
from ..plates.vertical import VerticalAxis
from .calibration import KinCalibration, calibrate_kinematics
from .fusion_step import fuse, fusion_inputs, hand_over, hand_over_velocity, kinematic_velocity
from .kinematics_and_plates import (
    UNRELIABLE_ENDS_S,
    ContactState,
    contact_and_mass,
    kinematic_com,
    plate_cues,
    static_mass,
)
from .record import Estimate

# The vertical when neither the plates nor the markers can tell it.
_ASSUMED_UP = VerticalAxis(2, 1, False, float("nan"))
# The shortest trial every estimator fuses: the Kalman filters estimate their noise from 11
# frames, the complementary filter's start fit needs 0.1 s.
MIN_FUSION_FRAMES = 11
MIN_FUSION_S = 0.1
# Shorter than a gait cycle, the plates' low band (the central axis) is not averaged over a
# stride: fused walking trials of 0.2-0.8 s came out 1-8 cm worse than kin on the simulations.
SHORT_TRIAL_S = 1.0


def estimate_trial(trial: Trial, options: Options) -> Estimate:
    """Fused CoM of a read trial (see the module docstring for the chain).

    A trial whose plates cannot describe the subject (none, no load, not in the markers' frame,
    impossible readings, a body mass they contradict, a fused CoM that leaves the kinematic one)
    gets its kinematic CoM, recorded as ``kinematic``, and a one-line warning naming the cause;
    with ``require_plates`` that cause is the error instead."""
    notes: list[str] = list(trial.notes)
    if (missing := markers_problem(trial)) is not None:
        raise ComfusionError(missing)
    signals, up, unusable = _plates_and_vertical(trial, options, notes)
    body = _checked_kinematic_com(trial, options, up, notes)
    if signals is None:
        return _kinematic_only(trial, options, body, notes, up, unusable)
    if options.method != "kinematic" and (short := _too_short_to_fuse(trial)) is not None:
        return _kinematic_only(trial, options, body, notes, up, short)
    notes += list(signals.zeroing)
    try:
        state = contact_and_mass(trial, options, signals, body.com)
    except ComfusionError as error:  # kinematics alone needs no mass
        if options.method != "kinematic" or not error.cause.startswith("body mass unknown"):
            raise
        return _kinematic_only(trial, options, body, notes, up, error.cause)
    notes += list(state.notes)
    if state.conflict is not None:
        return _kinematic_only(trial, options, body, notes, up, state.conflict)
    signals = _without_force_offset(trial, options, signals, state, body.com, notes)
    acc, cp, calibration = _calibrated_cues(trial, options, body, signals, state, notes)
    if options.method == "kinematic":
        fusion = dict(com=body.com.copy(), components=None, crossovers_hz=None, velocity=None)
    else:
        fusion, departure = _fused_com(
            trial, options, body, signals, state, acc, cp, calibration, notes
        )
        if departure is not None:
            return _kinematic_only(trial, options, body, notes, up, departure)
    return _estimate(
        trial,
        options,
        body,
        cp=cp,
        acc=acc,
        grf=signals.force,
        moment=signals.moment,
        cop=signals.cop,
        contact=state.contact,
        wrench_complete=state.complete,
        mass_kg=state.mass_kg,
        mass_source=state.mass_source,
        vertical_axis=signals.up,
        notes=tuple(notes),
        calibration=calibration,
        **fusion,
    )


def _plates_and_vertical(
    trial: Trial, options: Options, notes: list[str]
) -> tuple[PlateSignals | None, VerticalAxis, str | None]:
    """The usable plate signals (None when there are none), the vertical (the plates', else the
    markers', else +z assumed) and why the plates cannot be used (None when they can); plates
    left out are warned about. With ``require_plates``, unusable plates are the error."""
    signals, marker_up, unusable = usable_plate_signals(trial, options.zero)
    if signals is not None and signals.left_out:
        _warn(trial, "force plates left out: " + "; ".join(signals.left_out), notes)
    if unusable is not None and options.require_plates:
        raise ComfusionError(f"{unusable} (--require-plates)")
    up = signals.up if signals is not None else (marker_up or _ASSUMED_UP)
    return signals, up, unusable


def _checked_kinematic_com(trial: Trial, options: Options, up: VerticalAxis, notes: list[str]):
    """The body model's CoM (``comfusion.body.KinematicCoM``, m, lab frame), its notes kept; a
    ComfusionError when it lies outside the markers (a wrong model or unit)."""
    body = kinematic_com(trial, options, up)
    notes += list(body.notes)
    if (wrong := kin_outside_markers(body.com, trial.points, trial.frame_numbers)) is not None:
        raise ComfusionError(wrong)
    return body


def _without_force_offset(
    trial: Trial,
    options: Options,
    signals: PlateSignals,
    state: ContactState,
    kin: np.ndarray,
    notes: list[str],
) -> PlateSignals:
    """The plate signals with a constant force offset removed when ``--zero auto`` found no
    unloaded period to zero them on (``remove_force_offset``); unchanged otherwise."""
    if options.zero == "auto" and signals.never_unloaded:
        signals, offset_note = remove_force_offset(
            signals, kin, state.complete, state.mass_kg, trial.point_rate_hz, state.mass_source
        )
        if offset_note:
            notes.append(offset_note)
    return signals


def _calibrated_cues(
    trial: Trial,
    options: Options,
    body,
    signals: PlateSignals,
    state: ContactState,
    notes: list[str],
) -> tuple[np.ndarray, np.ndarray, KinCalibration]:
    """The plates' cues ``acc`` (n, 3) m/s² and ``cp`` (n, 3) m (lab frame) and kin's
    calibration on the plates' low band; where a calibration corrects kin, the cues are taken
    again with the calibrated kin (it stands in for the plates, in flight too), and in
    zero-phase mode cp is weighted towards stance (it looks ahead)."""
    fs = trial.point_rate_hz
    acc, cp = plate_cues(signals, body.com, state.contact, state.mass_kg)
    calibrating = _calibrating_frames(state, fs)
    calibration = calibrate_kinematics(
        trial,
        options,
        body,
        cp,
        signals.force,
        calibrating,
        signals.up,
        state.mass_kg,
        zeroed=not signals.never_unloaded,
    )
    if calibration.note:
        notes.append(calibration.note)
    kin_cal = calibration.kin_cal
    if calibration.correction is not None:  # kin_cal stands in for the plates, in flight too
        acc, cp = plate_cues(signals, kin_cal, state.contact, state.mass_kg)
    if options.kin_calibration != "off" and options.mode == "zero-phase":  # it looks ahead
        from ..fusion.calibration import stance_weighted_cp

        cp = stance_weighted_cp(cp, kin_cal, signals.force @ signals.up.unit, calibrating, fs)
    return acc, cp, calibration


def _calibrating_frames(state: ContactState, fs: float) -> np.ndarray:
    """(n,) bool: the frames kin is calibrated on, the plates' low band: complete contact
    frames, not the trial's first and last 0.1 s (the resampled wrench's ends put 5 mm into the
    offset of a 4 s simulated walk)."""
    calibrating = state.complete & state.contact
    ends = round(UNRELIABLE_ENDS_S * fs)
    calibrating[:ends] = False
    calibrating[len(calibrating) - ends :] = False
    return calibrating


def _fused_com(
    trial: Trial,
    options: Options,
    body,
    signals: PlateSignals,
    state: ContactState,
    acc: np.ndarray,
    cp: np.ndarray,
    calibration: KinCalibration,
    notes: list[str],
) -> tuple[dict, str | None]:
    """The Estimate fields of the fusion of the calibrated kin with ``acc`` and ``cp``: ``com``
    (n, 3) m handed over to kin where the wrench is unusable, ``velocity`` (m/s, when asked
    for), ``components`` (when asked for) and ``crossovers_hz``; and why the fused CoM cannot
    be trusted (it leaves kin), None when it can."""
    fs = trial.point_rate_hz
    inputs = fusion_inputs(
        calibration.kin_cal,
        acc,
        cp,
        state.complete,
        state.contact,
        signals.force,
        signals.moment,
        signals.up,
        fs,
        kin_stand_in=body.stand_in,
    )
    fused = fuse(inputs, options)
    notes += list(fused.notes)
    causal = options.mode == "causal"
    com = hand_over(fused.com, inputs, causal)
    velocity = None if fused.velocity is None else hand_over_velocity(fused, inputs, causal)
    departure = fused_departure(com, body.com, fs)
    if departure is not None:
        return {}, departure
    components = None
    if fused.components is not None and options.components:
        missing = (inputs.kin_missing & ~inputs.usable)[:, None]
        components = {k: np.where(missing, np.nan, v) for k, v in fused.components.items()}
    if not inputs.usable.any():
        notes.append("the wrench is never complete: the estimate is the kinematic CoM")
    elif trial.duration_s < SHORT_TRIAL_S:
        _warn(
            trial,
            f"the trial lasts {trial.duration_s:.2f} s, less than a gait cycle: the plates' "
            "low band is not averaged over a stride, the fused CoM can be a few cm off",
            notes,
        )
    fields = {"com": com, "components": components, "crossovers_hz": fused.crossovers_hz}
    return {**fields, "velocity": velocity}, None


def _too_short_to_fuse(trial: Trial) -> str | None:
    """Why the trial is too short for the estimators (None when it is not)."""
    if trial.n_frames >= MIN_FUSION_FRAMES and trial.duration_s >= MIN_FUSION_S:
        return None
    return (
        f"the trial is too short to fuse ({trial.n_frames} frames, {trial.duration_s:.3g} s; "
        f"the estimators need {MIN_FUSION_FRAMES} frames and {MIN_FUSION_S:g} s)"
    )


def _warn(trial: Trial, message: str, notes: list[str]) -> None:
    """A one-line DataWarning naming the trial, also kept in the run's notes."""
    notes.append(message)
    warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)


def _kinematic_only(
    trial: Trial, options: Options, body, notes: list[str], up: VerticalAxis, why: str | None
) -> Estimate:
    """The estimate from the markers alone: kin, the mass from what is known, recorded as
    ``kinematic``; ``why`` the plates were not used is warned about (unless kinematics was asked
    for) and noted."""
    if why is not None:
        message = f"{why}; the estimate is the kinematic CoM"
        if options.method != "kinematic":
            _warn(trial, message, notes)
        else:
            notes.append(message)
    mass, source, mass_notes = resolve_mass(
        trial, given_kg=options.mass_kg, static=static_mass(options)
    )
    # a kept calibration still corrects kin where kin stands in (no plates to learn from)
    calibration = calibrate_kinematics(trial, options, body, None, None, None, up, mass)
    if calibration.correction is not None:
        mass_notes = [*mass_notes, calibration.note]
    stand_in = calibration.kin_cal if options.method != "kinematic" else body.com
    n = trial.n_frames
    nan3 = np.full((n, 3), np.nan)
    no = np.zeros(n, dtype=bool)
    return _estimate(
        trial,
        replace(options, method="kinematic"),
        body,
        com=stand_in.copy(),
        cp=body.com.copy(),
        acc=nan3,
        grf=nan3,
        cop=nan3,
        contact=no,
        wrench_complete=no,
        mass_kg=mass,
        mass_source=source,
        vertical_axis=up,
        notes=tuple(notes + mass_notes),
        calibration=calibration,
    )


def _estimate(
    trial: Trial, options: Options, body, calibration: KinCalibration, **fields
) -> Estimate:
    """An Estimate with the fields every branch shares filled in: the calibration, segments,
    events, and the velocity and balance measures when asked for."""
    notes = list(fields.pop("notes", ()))
    fields["events"] = _events(trial, notes)
    fields["file_events"] = len(trial.events)
    fields["subject"] = trial.subject.name or None
    fields["session_date"] = trial.session_date
    fields["session_date_source"] = trial.session_date_source
    if options.wants_velocity:
        fields.update(_velocity_fields(trial, options, fields))
    if options.balance:
        fields.update(_balance_fields(trial, body, fields, notes))
    fields["notes"] = tuple(notes)
    if options.segments:
        mass = fields.get("mass_kg")
        fields["segment_names"] = tuple(body.segment_names)
        fields["segment_com"] = body.segment_com
        fields["segment_mass_kg"] = (
            None if mass is None else np.asarray(body.segment_mass_fraction) * mass
        )
    if body.reconstructed is not None:
        fields["reconstructed"] = body.reconstructed
        fields["reconstruction"] = reconstruction_counts(body)
    return Estimate(
        path=trial.path,
        frame=trial.frame_numbers,
        time=trial.time_s,
        kin=body.com,
        options=replace(options, hip=body.hip),  # the hip rule used, recorded
        markerset=body.markerset,
        point_rate_hz=trial.point_rate_hz,
        analog_rate_hz=trial.analog_rate_hz,
        kin_cal=calibration.kin_cal,
        kin_correction=calibration.correction,
        kin_learnt=calibration.learnt,
        calibration_subject=calibration.subject,
        **fields,
    )


def reconstruction_counts(body) -> dict:
    """The provenance counts of a :class:`~comfusion.body.KinematicCoM`'s gap handling: markers
    reconstructed, frames holding a marker not measured, the longest reconstructed stretch
    (frames), stretches refused, frames where a segment stood in."""
    done = [r for r in body.reconstructions if not r.refused]
    return {
        "markers": len({r.landmark for r in done}),
        "frames": int(np.count_nonzero(body.reconstructed)),
        "longest_stretch_frames": max((r.frames for r in done), default=0),
        "refused_stretches": sum(r.refused for r in body.reconstructions),
        "stand_in_frames": int(np.count_nonzero(body.stand_in)),
        "max_residual_mm": round(max((r.max_residual_mm for r in done), default=0.0), 1),
    }


def _events(trial: Trial, notes: list[str]) -> tuple:
    """The trial's gait events (``comfusion.events.trial_events``); none, with a note, when
    they cannot be found."""
    from ..events import trial_events

    try:
        return trial_events(trial)
    except (ComfusionError, ValueError) as error:
        notes.append(f"no gait events: {error}")
        return ()


def _velocity_fields(trial: Trial, options: Options, fields: dict) -> dict:
    """``velocity`` (n, 3) m/s and its source: the fusion's (handed over to kin's where the CoM
    is kin's), or kin's own when the estimate is kinematic."""
    kin_rule = "kin's 6 Hz low-passed central difference"
    fused = fields.get("velocity")
    if fused is None:
        velocity = kinematic_velocity(fields["com"], trial.point_rate_hz)
        return {"velocity": velocity, "velocity_source": f"kinematic: {kin_rule}"}
    how = "derivative filters" if options.method == "complementary" else "filter state"
    source = f"{options.method} {how}; {kin_rule} where the CoM is kin's"
    return {"velocity": fused, "velocity_source": source}


def _balance_fields(trial: Trial, body, fields: dict, notes: list[str]) -> dict:
    """XCoM, margins of stability, inclination and the pendulum length
    (``comfusion.events.derived_measures``; the inclination NaN where the wrench is incomplete,
    the plates' CoP not the body's); NaN arrays with a warning when the trial lacks what they
    need (foot markers, a direction of progression, a pendulum length)."""
    from ..events.derived import derived_measures

    com, up = fields["com"], fields["vertical_axis"].unit
    # the plates' CoP is the body's only where they see every contact
    cop = np.where(fields["wrench_complete"][:, None], fields["cop"], np.nan)
    try:
        derived = derived_measures(
            trial, fields["events"], com, fields["velocity"], cop, up, body.joint_centres
        )
    except (ComfusionError, ValueError) as error:
        cause = error.cause if isinstance(error, ComfusionError) else str(error)
        _warn(trial, f"no balance measures: {cause}", notes)
        n = len(com)
        return {
            "xcom": np.full((n, 3), np.nan),
            "mos": np.full((n, 2), np.nan),
            "inclination": np.full((n, 2), np.nan),
        }
    return {
        "xcom": derived.xcom,
        "mos": derived.mos,
        "inclination": derived.inclination,
        "leg_length_m": derived.length_m,
        "leg_length_source": derived.length_source,
    }


def estimate(source: str | Path | Trial, options: Options | None = None) -> Estimate:
    """Estimate the CoM of a trial given as a C3D path or an already-read :class:`Trial`;
    ComfusionError (naming the file) on failure."""
    options = options or Options()
    trial = source if isinstance(source, Trial) else None
    path = trial.path if trial is not None else source
    try:
        return estimate_trial(trial if trial is not None else read_trial(path), options)
    except ComfusionError as error:
        raise error.with_path(path) from None
