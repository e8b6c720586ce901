"""estimate(trial, options) -> Estimate: the chain from a read trial to the fused CoM, as public
steps that scripts and tests can call one by one.

1. :func:`kinematic_com` — markers -> the body model's CoM ``kin`` (m).
2. ``plate_signals`` (``comfusion.plates``) — plates -> the wrench at the lab origin, point rate.
3. :func:`contact_and_mass` — contact and wrench-complete masks, body mass and its source.
4. :func:`plate_cues` — ``acc`` = f/m - g (m/s²) and ``cp``, the central axis at kin's height (m).
   :func:`calibrate_kinematics` — kin's horizontal error measured by the plates on the
   wrench-complete frames (``comfusion.fusion.calibration``), optionally with a kept calibration,
   and ``kin_cal``, which stands in for the plates wherever kin did.
5. :func:`fusion_inputs` — what the estimator is given: gaps bridged, and kin_cal's own signals
   where the wrench does not describe the body, so that nothing of a wrong wrench is integrated.
6. :func:`fuse` — the chosen estimator (complementary, Kalman, Masuya) -> fused CoM.
7. :func:`hand_over` — back to kin where the wrench is incomplete, smoothly at the edges.

Plain functions over arrays (SI units, lab frame of the file) and dataclasses; the only file
reading is :func:`estimate` on a path and a ``--static`` trial. May import every package to its
left (io, body, plates, fusion); nothing to its right (results, app, study).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._shared.arrays import dilate, interpolate_nan, missing_rows, runs, second_difference
from ._shared.constants import GRAVITY
from ._shared.filtering import lowpass
from .errors import ComfusionError, DataWarning
from .io import Trial, read_trial
from .options import Options
from .plates.central_axis import central_axis_at_height
from .plates.masks import (
    contact_mask,
    feet_off_plates,
    feet_still_off_plates,
    foot_markers,
    force_deficit,
)
from .plates.mass import (
    IMPULSE_SOURCE,
    STANDING_MIN_S,
    mass_from_impulse,
    mass_from_standing,
    remove_force_offset,
    resolve_mass,
)
from .plates.plausibility import fused_departure, kin_outside_markers, markers_problem
from .plates.signals import PlateSignals, plate_signals, usable_plate_signals
from .plates.vertical import VerticalAxis

if TYPE_CHECKING:
    from .fusion.calibration import KinOffset

__all__ = [
    "ContactState",
    "Estimate",
    "Fused",
    "FusionInputs",
    "KinCalibration",
    "bridge_kin_gaps",
    "calibrate_kinematics",
    "contact_and_mass",
    "estimate",
    "estimate_trial",
    "fuse",
    "fusion_inputs",
    "hand_over",
    "handover_weight",
    "kept_calibration",
    "kinematic_com",
    "plate_cues",
    "reconstruction_counts",
    "static_mass",
]

# Hand-over between fused and kinematic CoM at the edges of wrench-complete windows, s.
HANDOVER_S = 0.25
# Frames next to an incomplete frame are also treated as incomplete (a foot lands or leaves).
INCOMPLETE_DILATION_S = 0.03
# The first and last frames, where the low-passed kinematic acceleration is unreliable, s.
_UNRELIABLE_ENDS_S = 0.1
# The vertical when neither the plates nor the markers can tell it.
_ASSUMED_UP = VerticalAxis(2, 1, False, float("nan"))
# The shortest trial every estimator fuses: the Kalman filters estimate their noise from 11
# frames, the complementary filter's start fit needs 0.1 s.
MIN_FUSION_FRAMES = 11
MIN_FUSION_S = 0.1
# Shorter than a gait cycle, the plates' low band (the central axis) is not averaged over a
# stride: fused walking trials of 0.2-0.8 s came out 1-8 cm worse than kin on the simulations.
SHORT_TRIAL_S = 1.0
# The plates weigh the subject within a few % of the true mass (6 % at worst on the real trials);
# a quarter off, the mass or the plates are wrong.
MASS_CONFLICT = 0.25


@dataclass(frozen=True)
class Estimate:
    """The result for one trial (arrays at the point rate, SI, lab frame)."""

    path: Path
    frame: np.ndarray  # (n,) C3D frame numbers
    time: np.ndarray  # (n,) s since the first frame
    com: np.ndarray  # (n, 3) m, fused
    kin: np.ndarray  # (n, 3) m, geometric
    cp: np.ndarray  # (n, 3) m, central-axis projection after the flight fallback
    acc: np.ndarray  # (n, 3) m/s², f/m - g
    grf: np.ndarray  # (n, 3) N
    cop: np.ndarray  # (n, 3) m
    contact: np.ndarray  # (n,) bool
    wrench_complete: np.ndarray  # (n,) bool
    mass_kg: float | None
    mass_source: str | None
    options: Options
    markerset: str | None
    point_rate_hz: float
    analog_rate_hz: float
    vertical_axis: VerticalAxis
    moment: np.ndarray | None = None  # (n, 3) N·m about the lab origin (None without plates)
    components: dict[str, np.ndarray] | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    crossovers_hz: np.ndarray | None = None  # (3, 2) per lab axis: f1, f2 actually used
    segment_names: tuple[str, ...] = ()
    segment_com: np.ndarray | None = None  # (n, S, 3) m, with Options(segments=True)
    segment_mass_kg: np.ndarray | None = None  # (S,) kg, from the mass used
    kin_cal: np.ndarray | None = None  # (n, 3) m, kin with the plate calibration applied
    kin_correction: KinOffset | None = None  # what kin_cal applies (None: nothing to apply)
    kin_learnt: KinOffset | None = None  # the offset this trial's own plates gave
    calibration_subject: dict | None = None  # who and which model the calibration is of
    subject: str | None = None  # the trial's subject name (SUBJECTS:NAMES), when it has one
    reconstructed: np.ndarray | None = None  # (n,) bool, frames holding markers not measured
    reconstruction: dict | None = None  # counts: see reconstruction_counts
    events: tuple = ()  # GaitEvents (comfusion.events): the file's, else detected
    file_events: int = 0  # entries of the file's own EVENT section (any label)
    velocity: np.ndarray | None = None  # (n, 3) m/s, from the fusion (--velocity, --balance)
    velocity_source: str | None = None
    xcom: np.ndarray | None = None  # (n, 3) m, extrapolated CoM (--balance)
    mos: np.ndarray | None = None  # (n, 2) m, margins of stability AP, ML
    inclination: np.ndarray | None = None  # (n, 2) rad, CoM-CoP inclination AP, ML
    leg_length_m: float | None = None  # the l of omega0 = sqrt(g / l)
    leg_length_source: str | None = None

    @property
    def n_frames(self) -> int:
        return len(self.frame)


# ----------------------------------------------------------------------------------------------
# 1. kinematics, 3. masks and mass, 4. plate cues
# ----------------------------------------------------------------------------------------------


def kinematic_com(trial: Trial, options: Options, up: VerticalAxis | None = None):
    """The body model's CoM with the run's settings (``comfusion.body.KinematicCoM``); the
    vertical detected from the plates (``up``) orients the upright HAT of lower-body sets."""
    from .body import compute_kinematic_com

    return compute_kinematic_com(
        trial,
        markerset=options.markerset,
        table=options.table,
        sex=options.sex,
        mass_kg=options.mass_kg or trial.subject.body_mass_kg,
        hip=options.hip,
        max_gap_frames=options.max_gap_frames,
        segments=options.segments,
        vertical=up.unit if up is not None and up.detected else None,
    )


@functools.lru_cache(maxsize=16)
def _standing_mass(path: str, zero: str, threshold_n: float) -> float:
    static = read_trial(path)
    try:
        signals = plate_signals(static, zero)
    except ComfusionError as error:
        raise error.with_path(path) from None
    mass = mass_from_standing(signals, threshold_n, static.point_rate_hz)
    if mass is None:
        raise ComfusionError(
            f"the static trial has less than {STANDING_MIN_S} s of load on the plates", path
        )
    return mass


def static_mass(options: Options) -> tuple[str, float] | None:
    """(source name, kg) of the ``--static`` standing trial: its mean vertical reaction over the
    loaded frames (above the flight threshold), over g; None without ``--static``."""
    if not options.static:
        return None
    mass = _standing_mass(options.static, options.zero, options.flight_threshold_n)
    return f"static trial {Path(options.static).name}", mass


@dataclass(frozen=True)
class ContactState:
    """When the subject touches the ground, when the plates see every contact, and the mass."""

    contact: np.ndarray  # (n,) bool, |f| >= the flight threshold
    complete: np.ndarray  # (n,) bool, every contact on a plate and the analog data valid
    mass_kg: float
    mass_source: str
    notes: tuple[str, ...]
    conflict: str | None = None  # why the mass and the plates' weighing cannot both be right


def contact_and_mass(
    trial: Trial, options: Options, signals: PlateSignals, kin: np.ndarray
) -> ContactState:
    """Contact and wrench-complete masks and the body mass (kg) of a trial.

    A foot off the plates is seen by its markers (``feet_off_plates``) or, when the markers
    missed it, as missing vertical force (plates < m (z''_kin + g) by a quarter of the body
    weight); a foot still off the plates at any height (``feet_still_off_plates``: a box, a
    step) where the plates carry a quarter of the body weight less than m g, on every frame
    including the trial's ends. Those tests need the mass, and the mass — when no other source
    has it — needs complete frames: two rounds settle both. Raises ComfusionError without any
    mass.
    """
    fs = trial.point_rate_hz
    up = signals.up.unit
    if missing_rows(kin).all():
        raise ComfusionError("no frame has a usable value (the markers the CoM needs are missing)")
    contact = contact_mask(signals.force, options.flight_threshold_n)
    feet = foot_markers(trial)
    n = trial.n_frames
    corners = list(signals.plate_corners)
    off_plates = feet_off_plates(feet, corners, up, fs) if feet else np.zeros(n, bool)
    # a foot still off the plates (a box, a step) where the plates miss part of the weight:
    # incomplete, on the trial's ends too (no kinematic acceleration needed)
    still_off = feet_still_off_plates(feet, corners, up, fs) if feet else np.zeros(n, bool)
    complete = signals.valid & ~off_plates
    kin_up_acc = second_difference(lowpass(kin, fs), fs) @ up
    measured = lowpass(signals.force @ up, fs)
    ends = round(_UNRELIABLE_ENDS_S * fs)
    unreliable = dilate(missing_rows(kin), ends)
    unreliable[:ends] = True
    unreliable[len(unreliable) - ends :] = True
    static = static_mass(options)
    candidate = complete & ~still_off  # the plates weigh the subject where no foot may be elsewhere
    weighed = None  # the plates' own weighing of the subject (impulse over complete frames)
    for _ in range(2):
        guess = mass_from_impulse(signals, kin, candidate, fs)
        weighed = guess if guess is not None else weighed
        mass, _, _ = resolve_mass(
            trial, given_kg=options.mass_kg, static=static, from_impulse=guess, quiet=True
        )
        if mass is None:
            break
        expected = lowpass(mass * (kin_up_acc + GRAVITY), fs)
        deficit = force_deficit(measured, expected, mass * GRAVITY) & ~unreliable
        deficit |= still_off & force_deficit(measured, mass * GRAVITY, mass * GRAVITY)
        candidate = complete & ~deficit
        candidate &= ~dilate(~candidate, round(INCOMPLETE_DILATION_S * fs))
    mass, source, notes = resolve_mass(
        trial, given_kg=options.mass_kg, static=static, from_impulse=guess
    )
    if mass is None:
        if weighed is not None:
            raise ComfusionError(
                f"body mass unknown: the file carries none and the plates weigh the subject at "
                f"{weighed:.3g} kg, not a person (check the analog scales); give --mass KG"
            )
        raise ComfusionError(
            "body mass unknown: the file carries none and the wrench is never complete for "
            "0.3 s; give --mass KG or --static FILE"
        )
    conflict = None
    weighed_other = source != IMPULSE_SOURCE and weighed is not None
    if weighed_other and abs(weighed - mass) > MASS_CONFLICT * mass:
        conflict = (
            f"the body mass ({mass:.3g} kg, {source}) and the plates' weighing of the subject "
            f"({weighed:.3g} kg, {IMPULSE_SOURCE}) differ by {100 * abs(weighed / mass - 1):.0f} "
            "%: the mass or the plates' calibration is wrong"
        )
    return ContactState(contact, candidate, mass, source, tuple(notes), conflict)


def plate_cues(
    signals: PlateSignals, kin: np.ndarray, contact: np.ndarray, mass_kg: float
) -> tuple[np.ndarray, np.ndarray]:
    """``acc`` = f/m - g (n, 3) m/s² and ``cp`` (n, 3) m: the central axis at the height of
    ``kin`` on contact frames, ``kin`` elsewhere (flight: the paper's fallback) and wherever the
    axis is undefined."""
    up = signals.up.unit
    acc = signals.force / mass_kg - GRAVITY * up
    with np.errstate(invalid="ignore"):
        cp = np.where(
            contact[:, None], central_axis_at_height(kin, signals.force, signals.moment, up), kin
        )
    return acc, np.where(np.isfinite(cp), cp, kin)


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
    from .fusion import calibration as cal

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
    from .fusion.calibration import MIN_COMPLETE_S, calibration_record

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
    from .body.markersets import load_markerset
    from .io import strip_prefix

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


@dataclass(frozen=True)
class FusionInputs:
    """What an estimator is given (SI, lab frame, ``fs`` Hz). ``kin`` has its gaps bridged
    (``kin_raw`` keeps them, ``kin_missing`` marks them); ``acc`` and ``cp`` are the plates'
    signals where ``usable`` (wrench complete and kin present) and kin's own (its second
    difference, itself) elsewhere, so that nothing of a wrong wrench is integrated."""

    kin: np.ndarray
    kin_raw: np.ndarray
    kin_missing: np.ndarray
    acc: np.ndarray
    cp: np.ndarray
    usable: np.ndarray
    contact: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    up: VerticalAxis
    fs: float

    @classmethod
    def from_estimate(cls, estimate: Estimate) -> FusionInputs:
        """The inputs the pipeline gave (or would give) the estimator for ``estimate``'s trial:
        run a ``kinematic`` estimate to get the unfused signals, then fuse them your way."""
        if estimate.moment is None:
            raise ComfusionError("the estimate has no plate wrench to fuse")
        return fusion_inputs(
            estimate.kin,
            estimate.acc,
            estimate.cp,
            estimate.wrench_complete,
            estimate.contact,
            estimate.grf,
            estimate.moment,
            estimate.vertical_axis,
            estimate.point_rate_hz,
        )


def fusion_inputs(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    complete: np.ndarray,
    contact: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray,
    up: VerticalAxis,
    fs: float,
    kin_stand_in: np.ndarray | None = None,
) -> FusionInputs:
    """Build :class:`FusionInputs` from the pipeline's signals: ``kin``, ``cp`` (n, 3) m, ``acc``
    (n, 3) m/s², ``complete`` and ``contact`` (n,) bool, ``force`` N and ``moment`` N·m about
    the lab origin (n, 3). ``kin_stand_in`` (n,) bool: frames where kin holds a segment standing
    in for one its markers cannot build; on wrench-complete frames they are treated as missing.

    A kinematic gap does not end a wrench-complete window: inside it kin is bridged by the
    double integral of acc, anchored on kin at both ends (:func:`bridge_kin_gaps`), and cp is
    the central axis at that height, so the fused CoM there is the plates' (a Kalman filter is
    given the gap as missing measurements and predicts). A gap at a trial's end or where the
    wrench is incomplete stays unusable. Raises ComfusionError when kin is missing on every
    frame."""
    model = np.array(kin, dtype=float)
    kin = model.copy()
    if kin_stand_in is not None:
        kin[np.asarray(kin_stand_in, bool) & complete] = np.nan
    bridged, bridge = bridge_kin_gaps(kin, acc, complete, fs)
    kin = np.where(bridge[:, None], kin, model)  # a stand-in the plates cannot bridge stays
    kin_missing = missing_rows(kin)
    if kin_missing.all():
        raise ComfusionError("no frame has a usable value (the markers the CoM needs are missing)")
    kin_filled = np.where(bridge[:, None], bridged, interpolate_nan(kin))
    usable = complete & (~kin_missing | bridge)  # the wrench is the body's; kin anchors it
    if bridge.any():
        with np.errstate(invalid="ignore"):
            axis = central_axis_at_height(kin_filled, force, moment, up.unit)
        cp = np.array(cp, dtype=float)
        # the caller's cp where it has one (a stand-in's height is mm from the bridge's, and the
        # caller's cp may be stance-weighted); the axis at the bridge's height where kin was lost
        fresh = bridge & ~np.isfinite(cp).all(axis=1)
        cp[fresh] = np.where(contact[fresh, None], axis[fresh], kin_filled[fresh])
    acc_in = np.where(usable[:, None], acc, second_difference(kin_filled, fs))
    cp_in = np.where(usable[:, None] & np.isfinite(cp), cp, kin_filled)
    acc_in = np.where(np.isfinite(acc_in), acc_in, 0.0)
    return FusionInputs(
        kin_filled, kin, kin_missing, acc_in, cp_in, usable, contact, force, moment, up, fs
    )


def bridge_kin_gaps(
    kin: np.ndarray, acc: np.ndarray, complete: np.ndarray, fs: float
) -> tuple[np.ndarray, np.ndarray]:
    """kin (n, 3) m across its interior gaps where the wrench is complete throughout: the double
    integral of ``acc`` (n, 3) m/s² (trapezoidal, ``fs`` Hz) from the last frame before the gap,
    plus the straight line that makes it meet kin on the first frame after it. Returns the
    bridged copy and the mask (n,) of the bridged frames."""
    out = np.array(kin, dtype=float)
    bridge = np.zeros(len(out), dtype=bool)
    dt = 1.0 / fs
    for a, b in runs(missing_rows(out)):
        if a == 0 or b == len(out) or not complete[a - 1 : b + 1].all():
            continue
        segment = acc[a - 1 : b + 1]
        if not np.isfinite(segment).all():
            continue
        velocity = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (segment[1:] + segment[:-1]), 0)])
        position = np.concatenate(
            [[np.zeros(3)], np.cumsum(0.5 * (velocity[1:] + velocity[:-1]), 0)]
        )
        position *= dt * dt
        ramp = np.linspace(0.0, 1.0, b - a + 2)[:, None]
        line = out[a - 1] + ramp * (out[b] - out[a - 1] - position[-1])
        out[a:b] = (position + line)[1:-1]
        bridge[a:b] = True
    return out, bridge


@dataclass(frozen=True)
class Fused:
    """An estimator's output on :class:`FusionInputs` (before the hand-over)."""

    com: np.ndarray  # (n, 3) m
    components: dict[str, np.ndarray] | None  # kin_part, acc_part, cp_part (complementary)
    crossovers_hz: np.ndarray | None  # (3, 2) f1, f2 per lab axis
    notes: tuple[str, ...] = ()
    velocity: np.ndarray | None = None  # (n, 3) m/s when asked for (NaN where not estimated)


def fuse(inputs: FusionInputs, options: Options) -> Fused:
    """Run the estimator ``options.method`` (not ``kinematic``) on ``inputs``."""
    if options.method == "complementary":
        return _fuse_complementary(inputs, options)
    from .fusion import classical_kalman, masuya_kalman

    smooth = options.mode == "zero-phase"
    # The Kalman filters bridge kin's gaps themselves; smoothing (which looks ahead anyway) is
    # also given the plate-driven bridge of fusion_inputs as kin where the wrench is complete:
    # predicting across 1-2 s from acc alone let Masuya's vertical drift by 2 mm RMS (validate).
    kin = inputs.kin_raw
    if smooth:
        kin = np.where((inputs.kin_missing & inputs.usable)[:, None], inputs.kin, kin)
    velocity = options.wants_velocity
    if options.method == "kalman":
        result = classical_kalman(
            kin,
            inputs.acc,
            inputs.cp,
            inputs.fs,
            inputs.contact,
            inputs.usable,
            smooth=smooth,
        )
    else:
        result = masuya_kalman(
            kin,
            inputs.acc,
            inputs.force,
            inputs.moment,
            inputs.fs,
            inputs.contact,
            inputs.usable,
            smooth=smooth,
        )
    return Fused(result.com, None, None, velocity=result.velocity if velocity else None)


def _fuse_complementary(inputs: FusionInputs, options: Options) -> Fused:
    kin, acc, cp, fs = inputs.kin, inputs.acc, inputs.cp, inputs.fs
    if options.crossover != "fixed":
        from .fusion import fuse_auto

        auto = fuse_auto(
            kin,
            acc,
            cp,
            fs,
            inputs.usable,
            inputs.up.unit,
            strategy=options.crossover,
            mode=options.mode,
            f1=options.f1_hz,
            f2=options.f2_hz,
            bias=options.vertical_bias,
            contact=inputs.contact,
            velocity=options.wants_velocity,
        )
        parts = {"kin_part": auto.kin_part, "acc_part": auto.acc_part, "cp_part": auto.cp_part}
        crossovers = _lab_axes_crossovers(auto, inputs.up.unit)
        return Fused(auto.com, parts, crossovers, tuple(auto.notes), auto.velocity)
    from .fusion import fuse_causal, fuse_zero_phase

    apply = fuse_causal if options.mode == "causal" else fuse_zero_phase
    f1, f2, velocity = options.f1_hz, options.f2_hz, options.wants_velocity
    result = apply(kin, acc, cp, fs, f1=f1, f2=f2, velocity=velocity)
    parts = {"kin_part": result.kin_part, "acc_part": result.acc_part, "cp_part": result.cp_part}
    crossovers = np.tile([f1, f2], (3, 1))
    return Fused(result.com, parts, crossovers, velocity=result.velocity)


def _lab_axes_crossovers(auto, up: np.ndarray) -> np.ndarray:
    """The auto fusion's crossovers (given per fusion axis h1, h2, up) per lab axis x, y, z."""
    out = np.full((3, 2), np.nan)
    for k, name in enumerate(auto.axes):
        if name in ("x", "y", "z"):
            out["xyz".index(name)] = auto.crossovers_hz[k]
    if np.isnan(out).all():  # axes not named after lab axes: the up axis is the last
        out[int(np.argmax(np.abs(up)))] = auto.crossovers_hz[2]
    return out


def handover_weight(usable: np.ndarray, fs: float, causal: bool) -> np.ndarray:
    """Weight (n,) of the fused estimate: 0 on frames that are not ``usable``, rising to 1 over
    ``HANDOVER_S`` inside usable windows (raised cosine of the distance to the nearest unusable
    frame; in causal mode only the distance since the last one, which needs no future)."""
    n = len(usable)
    if usable.all():
        return np.ones(n)
    index = np.arange(n)
    last_bad = np.maximum.accumulate(np.where(~usable, index, -(10**9)))
    distance = index - last_bad
    if not causal:
        next_bad = np.minimum.accumulate(np.where(~usable, index, 10**9)[::-1])[::-1]
        distance = np.minimum(distance, next_bad - index)
    ramp = np.clip(distance / (HANDOVER_S * fs), 0.0, 1.0)
    return np.where(usable, 0.5 - 0.5 * np.cos(np.pi * ramp), 0.0)


def kinematic_velocity(kin: np.ndarray, fs: float) -> np.ndarray:
    """The velocity (n, 3) m/s of the kinematic CoM (m, ``fs`` Hz): the central difference of
    kin low-passed in the gait band (6 Hz); NaN where kin is missing."""
    missing = missing_rows(kin)
    smooth = lowpass(interpolate_nan(kin), fs)
    velocity = np.gradient(smooth, axis=0) * fs if len(kin) > 1 else np.full_like(smooth, np.nan)
    velocity[missing] = np.nan
    return velocity


def hand_over_velocity(fused: Fused, inputs: FusionInputs, causal: bool) -> np.ndarray:
    """The velocity (n, 3) m/s that goes with :func:`hand_over`'s CoM: the fusion's where the
    wrench is usable, kin's (:func:`kinematic_velocity`) where not, blended with the same
    weights; NaN where kin is missing. The blend's own rate times (fused - kin) is left out:
    it is the hand-over's, not the body's (on simulated overground walking it doubled the
    lateral velocity error of the hand-over frames)."""
    weight = handover_weight(inputs.usable, inputs.fs, causal)[:, None]
    kin_velocity = kinematic_velocity(inputs.kin, inputs.fs)
    fused_velocity = np.where(weight > 0, fused.velocity, 0.0)
    velocity = kin_velocity + weight * (fused_velocity - kin_velocity)
    velocity[inputs.kin_missing] = np.nan
    return velocity


def hand_over(fused: np.ndarray, inputs: FusionInputs, causal: bool) -> np.ndarray:
    """The output CoM (n, 3) m: ``fused`` where the wrench is usable, kin where not, blended by
    :func:`handover_weight`; NaN exactly where kin is missing and the wrench is not usable."""
    weight = handover_weight(inputs.usable, inputs.fs, causal)[:, None]
    com = inputs.kin + weight * (fused - inputs.kin)
    com[inputs.kin_missing & ~inputs.usable] = np.nan
    return com


# ----------------------------------------------------------------------------------------------
# the whole chain
# ----------------------------------------------------------------------------------------------


def estimate_trial(trial: Trial, options: Options) -> Estimate:
    """Fused CoM of a read trial (see the module docstring for the chain).

    A trial whose plates cannot describe the subject (none, no load, not in the markers' frame,
    impossible readings, a body mass they contradict, a fused CoM that leaves the kinematic one)
    gets its kinematic CoM, recorded as ``kinematic``, and a one-line warning naming the cause;
    with ``require_plates`` that cause is the error instead."""
    notes: list[str] = list(trial.notes)
    if (missing := markers_problem(trial)) is not None:
        raise ComfusionError(missing)
    signals, marker_up, unusable = usable_plate_signals(trial, options.zero)
    if signals is not None and signals.left_out:
        _warn(trial, "force plates left out: " + "; ".join(signals.left_out), notes)
    if unusable is not None and options.require_plates:
        raise ComfusionError(f"{unusable} (--require-plates)")
    up = signals.up if signals is not None else (marker_up or _ASSUMED_UP)
    body = kinematic_com(trial, options, up)
    notes += list(body.notes)
    if (wrong := kin_outside_markers(body.com, trial.points, trial.frame_numbers)) is not None:
        raise ComfusionError(wrong)
    if signals is None:
        return _kinematic_only(trial, options, body, notes, up, unusable)
    if options.method != "kinematic" and (short := _too_short_to_fuse(trial)) is not None:
        return _kinematic_only(trial, options, body, notes, up, short)
    notes += list(signals.zeroing)
    kin = body.com
    fs = trial.point_rate_hz
    try:
        state = contact_and_mass(trial, options, signals, kin)
    except ComfusionError as error:  # kinematics alone needs no mass
        if options.method != "kinematic" or not error.cause.startswith("body mass unknown"):
            raise
        return _kinematic_only(trial, options, body, notes, up, error.cause)
    notes += list(state.notes)
    if state.conflict is not None:
        return _kinematic_only(trial, options, body, notes, up, state.conflict)
    if options.zero == "auto" and signals.never_unloaded:
        signals, offset_note = remove_force_offset(
            signals, kin, state.complete, state.mass_kg, fs, state.mass_source
        )
        if offset_note:
            notes.append(offset_note)
    acc, cp = plate_cues(signals, kin, state.contact, state.mass_kg)
    # the plates' low band: complete contact frames, not the trial's first and last 0.1 s (the
    # resampled wrench's ends put 5 mm into the offset of a 4 s simulated walk)
    calibrating = state.complete & state.contact
    ends = round(_UNRELIABLE_ENDS_S * fs)
    calibrating[:ends] = False
    calibrating[len(calibrating) - ends :] = False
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
        from .fusion.calibration import stance_weighted_cp

        cp = stance_weighted_cp(cp, kin_cal, signals.force @ signals.up.unit, calibrating, fs)
    components = crossovers = velocity = None
    if options.method == "kinematic":
        com = kin.copy()
    else:
        inputs = fusion_inputs(
            kin_cal,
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
        com = hand_over(fused.com, inputs, options.mode == "causal")
        if fused.velocity is not None:
            velocity = hand_over_velocity(fused, inputs, options.mode == "causal")
        departure = fused_departure(com, kin, fs)
        if departure is not None:
            return _kinematic_only(trial, options, body, notes, up, departure)
        crossovers = fused.crossovers_hz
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
    return _estimate(
        trial,
        options,
        body,
        com=com,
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
        components=components,
        notes=tuple(notes),
        crossovers_hz=crossovers,
        calibration=calibration,
        velocity=velocity,
    )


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
    from .events import trial_events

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
    from .events.derived import derived_measures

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
