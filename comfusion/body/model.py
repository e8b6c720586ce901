"""The kinematic CoM of a trial: markers to landmarks, joint centres, segments, whole body.

Owns :class:`KinematicCoM` and :func:`compute_kinematic_com`, the one entry point that runs the
stages of the body model in order (each stage a plain function over arrays, vectorised over
frames; SI units, lab frame of the file):

1. markers -> landmarks: the marker set (:mod:`.markersets`) names the labels (several markers
   per landmark = their centroid) and its plan picks, per joint and side, the first rule the
   trial's markers serve; short gaps are filled by PCHIP interpolation
   (:func:`~comfusion.body.gaps.fill_gaps`), long ones stay NaN. The units of the subject
   measurements are decided against these landmarks (:mod:`.measurements`).
2. landmarks -> joint centres (:mod:`.joints`): hip by Harrington et al. 2007 (default) or Davis
   et al. 1991, lumbar (LJC) by Dumas & Wojtusch 2018, cervical (CJC) by Dumas et al. 2007,
   knee/ankle by the Plug-in Gait chord function or the epicondyle/malleolus midpoint, shoulder,
   elbow, wrist and hand centres by the Plug-in Gait rules, using the subject measurements of the
   C3D PROCESSING group or documented fallbacks.
3. joint centres -> segment geometry (:func:`~comfusion.body.segments.segment_geometry`): origin,
   axes and length of each segment as the table defines them.
4. geometry -> segment CoMs -> whole-body CoM (:mod:`.segments`).
5. the sanity rules (:mod:`.sanity`): joint centres and segment CoMs near their markers,
   plausible and stable segment lengths, the CoM inside the markers; frames that fail are NaN
   (DataWarning), a trial that fails throughout is refused (ComfusionError).

The anthropometric table is loaded here, once, by name; every stage takes the
:class:`~comfusion.body.tables.AnthropometricTable` itself. Every rule, fallback and approximation
used is stated in the result's ``notes``.

May import: every other module of :mod:`comfusion.body`, ``comfusion.errors``,
``comfusion._shared``, and the Trial type of ``comfusion.io.trial`` (type hints only).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from comfusion._shared.arrays import missing_rows, runs
from comfusion.body.gaps import GapRecord, fill_gaps
from comfusion.body.joints import joint_centres
from comfusion.body.labels import LabelIndex
from comfusion.body.markersets import (
    LANDMARK_SEGMENT,
    MarkerSet,
    Plan,
    detect_markerset,
    load_markerset,
)
from comfusion.body.measurements import MeasurementUnit, measurement_units, subject_dimensions
from comfusion.body.model_notes import setup_notes
from comfusion.body.reconstruction import Reconstruction, reconstruct_landmarks, segment_stand_ins
from comfusion.body.sanity import check_kinematics
from comfusion.body.segments import (
    SegmentGeometry,
    segment_com,
    segment_geometry,
    segment_mass_fractions,
    whole_body_com,
)
from comfusion.body.tables import AnthropometricTable, load_table
from comfusion.errors import ComfusionError, DataWarning

if TYPE_CHECKING:
    from comfusion.io.trial import Trial

__all__ = ["KinematicCoM", "compute_kinematic_com", "trial_measurements"]


@dataclass(frozen=True)
class KinematicCoM:
    """Geometric whole-body CoM of a trial and how it was obtained.

    ``com`` (n, 3) m, lab frame, NaN where not computable; ``valid`` (n,) bool. ``segment_names``
    (S,), ``segment_mass_fraction`` (S,) normalised to sum 1, ``segment_mass_kg`` (S,) or None
    without a body mass, ``segment_com`` (n, S, 3) m when requested. ``joint_centres`` maps names
    such as "LHJC", "RKJC", "LJC", "CJC" to (n, 3) m; ``geometry`` maps segment names to their
    :class:`SegmentGeometry`. ``gaps`` lists every run of missing samples of a marker the model
    uses; ``notes`` every rule, fallback and approximation used. ``hip`` is the hip rule used
    (the marker set's default unless one was asked for), ``model`` the model the plan chose,
    ``rules`` the rule per joint and side, ``measurement_units`` how each PROCESSING length was
    read, ``data_warnings`` the DataWarnings issued (their content is also in ``notes``).
    ``reconstructed`` (n,) bool: frames of ``com`` that hold a marker not measured there (filled
    by interpolation or :mod:`.reconstruction`, or a segment standing in); ``stand_in`` (n,)
    bool: frames where a segment's CoM stands in from a neighbour's frame; ``reconstructions``
    every stretch reconstructed or refused.
    """

    com: np.ndarray
    valid: np.ndarray
    segment_names: tuple[str, ...]
    segment_mass_fraction: np.ndarray
    segment_mass_kg: np.ndarray | None
    segment_com: np.ndarray | None
    markerset: str
    table: str
    sex: str
    hip: str
    gaps: list[GapRecord] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    joint_centres: Mapping[str, np.ndarray] = field(default_factory=dict)
    geometry: Mapping[str, SegmentGeometry] = field(default_factory=dict)
    model: str = "full"
    rules: Mapping[str, str] = field(default_factory=dict)
    measurement_units: tuple[MeasurementUnit, ...] = ()
    data_warnings: tuple[str, ...] = ()
    reconstructed: np.ndarray | None = None
    stand_in: np.ndarray | None = None
    reconstructions: tuple[Reconstruction, ...] = ()


def compute_kinematic_com(
    trial: Trial,
    *,
    markerset: str | Path | MarkerSet | None = None,
    table: str = "dumas",
    sex: str = "male",
    mass_kg: float | None = None,
    hip: str | None = None,
    max_gap_frames: int = 10,
    segments: bool = False,
    vertical: np.ndarray | None = None,
) -> KinematicCoM:
    """Geometric whole-body CoM of a :class:`comfusion.io.trial.Trial`, frame by frame.

    ``markerset``: a built-in name, a TOML path or a MarkerSet; None detects the most specific
    built-in set the labels serve. ``table`` "dumas" (Dumas et al. 2007 with its corrigendum) or
    "deleva" (de Leva 1996); ``sex`` "male" or "female"; ``hip`` "harrington" or "davis", None
    for the marker set's default (its first hip rule). Gaps of at most ``max_gap_frames``
    samples inside a marker's trajectory are filled by PCHIP interpolation; longer ones leave
    ``com`` NaN on exactly the frames where a required marker is missing, with a DataWarning
    naming them. ``mass_kg`` only scales ``segment_mass_kg`` (the CoM needs the mass fractions
    alone). ``segments=True`` also returns each segment's CoM, (n, S, 3) m. ``vertical`` (3,) is
    the lab's up direction for the upright HAT of marker sets without shoulder markers (None:
    the lab axis nearest to the legs' mean direction).

    Raises ComfusionError when no marker set fits, a required marker is absent or never seen,
    an option is invalid, or the result fails the sanity rules throughout
    (:mod:`comfusion.body.sanity`). Units: m, lab frame of the file.
    """
    tab = load_table(table, sex)  # the one load of the table: every step below is given it
    ms, hip, plan, seen = _markerset_plan(trial, markerset, hip, max_gap_frames, mass_kg)
    index = LabelIndex(trial.labels, seen)
    gap_fraction = np.isnan(trial.points[:, :, 0]).mean(axis=0)
    sources = _resolve(index, plan.landmarks, gap_fraction)
    landmarks, gaps, interpolated = _measured_landmarks(trial, sources, max_gap_frames)
    landmarks, points, dims, decisions, rule_notes, rebuilt = _reconstructed_centres(
        trial, landmarks, plan, hip, tab.sex
    )
    geometry = segment_geometry(
        points, tab, model=plan.model, hat=plan.hat, marker_radius_m=dims.radius, vertical=vertical
    )
    names = tuple(geometry)
    per_segment, stand_in = _segment_coms(geometry, landmarks, tab)
    fractions = segment_mass_fractions(names, tab)
    # The landmarks no rule needs are looked at by the sanity rules only.
    checked = _centroids(_resolve(index, plan.checks, gap_fraction), _by_point(trial))
    com, valid, sanity = _checked_com(
        trial, {**checked, **points}, geometry, per_segment, tab, fractions
    )

    notes = setup_notes(ms, tab, plan, sex, decisions, dims.notes + rule_notes)
    notes += _gap_notes(trial, gaps, max_gap_frames, rebuilt, ~valid)
    notes += _stand_in_notes(trial, names, stand_in, ~valid)
    issued = _warn(trial, plan, decisions, sanity.warnings)
    notes += sanity.warnings

    centres = {k: v for k, v in points.items() if k not in landmarks}
    return KinematicCoM(
        com=com,
        valid=valid,
        segment_names=names,
        segment_mass_fraction=fractions,
        segment_mass_kg=None if mass_kg is None else fractions * float(mass_kg),
        segment_com=per_segment if segments else None,
        markerset=ms.name,
        table=tab.name,
        sex=tab.sex,
        hip=hip,
        gaps=gaps,
        notes=notes,
        joint_centres=MappingProxyType(centres),
        geometry=MappingProxyType(geometry),
        model=plan.model,
        rules=plan.rules,
        measurement_units=tuple(decisions),
        data_warnings=tuple(issued),
        reconstructed=interpolated & valid,
        stand_in=stand_in.any(axis=1) & valid,
        reconstructions=tuple(rebuilt),
    )


def _markerset_plan(
    trial: Trial,
    markerset: str | Path | MarkerSet | None,
    hip: str | None,
    max_gap_frames: int,
    mass_kg: float | None,
) -> tuple[MarkerSet, str, Plan, np.ndarray]:
    """The marker set (given, else detected), the hip rule (given, else the set's first), the
    set's plan for the trial's labels, and which points are ever seen ((k,) bool).
    ComfusionError for an invalid option or a set that needs markers the trial lacks."""
    seen = ~np.all(np.isnan(trial.points[:, :, 0]), axis=0)
    ms = detect_markerset(trial.labels, seen) if markerset is None else load_markerset(markerset)
    hip = ms.hip[0] if hip is None else hip
    _check_options(ms, hip, max_gap_frames, mass_kg)
    plan = ms.plan(trial.labels, seen)
    if not isinstance(plan, Plan):
        raise ComfusionError(
            f"marker set {ms.name!r} needs markers this trial lacks: {'; '.join(plan.missing)}"
        ).with_path(trial.path)
    return ms, hip, plan, seen


def _by_point(trial: Trial) -> np.ndarray:
    """The trial's points indexed by point first: (k, n, 3) m, a view."""
    return np.moveaxis(trial.points, 1, 0)


def _centroids(
    sources: Mapping[str, tuple[int, ...]], trajectories: Mapping[int, np.ndarray] | np.ndarray
) -> dict[str, np.ndarray]:
    """Each landmark's trajectory (n, 3) m: the mean of its markers' ``trajectories[i]``
    (by trial point index)."""
    return {
        landmark: np.mean([trajectories[i] for i in indices], axis=0)
        for landmark, indices in sources.items()
    }


def _measured_landmarks(
    trial: Trial, sources: Mapping[str, tuple[int, ...]], max_gap_frames: int
) -> tuple[dict[str, np.ndarray], list[GapRecord], np.ndarray]:
    """The landmarks (n, 3) m from their markers with the short gaps filled, every run of
    missing samples, and the frames ((n,) bool) where a used marker was not measured."""
    filled, gaps = _filled_markers(trial, sources, max_gap_frames)
    interpolated = np.any([missing_rows(trial.points[:, i]) for i in filled], axis=0)
    return _centroids(sources, filled), gaps, interpolated


def _segment_coms(
    geometry: Mapping[str, SegmentGeometry],
    landmarks: Mapping[str, np.ndarray],
    tab: AnthropometricTable,
) -> tuple[np.ndarray, np.ndarray]:
    """Each segment's CoM (n, S, 3) m, lab frame, a neighbour standing in where a segment
    cannot be built (:func:`.reconstruction.segment_stand_ins`), and where one did ((n, S)
    bool)."""
    names = tuple(geometry)
    per_segment = np.stack([segment_com(geometry[name], tab) for name in names], axis=1)
    return segment_stand_ins(
        per_segment,
        names,
        np.stack([geometry[name].origin for name in names], axis=1),
        np.stack([geometry[name].axes for name in names], axis=1),
        _segment_markers(landmarks, names),
    )


def _checked_com(
    trial: Trial,
    points: Mapping[str, np.ndarray],
    geometry: Mapping[str, SegmentGeometry],
    per_segment: np.ndarray,
    tab: AnthropometricTable,
    fractions: np.ndarray,
):
    """The whole-body CoM (n, 3) m, lab frame, NaN where a segment is missing or the sanity
    rules (:mod:`.sanity`, on the landmarks and joint centres ``points``) fail; the frames
    where it is valid ((n,) bool) and the sanity result."""
    com = whole_body_com(per_segment, fractions)
    valid = np.isfinite(com).all(axis=1)
    com[~valid] = np.nan
    sanity = check_kinematics(
        points, geometry, per_segment, com, tab, fractions,
        first_frame=trial.first_frame, path=trial.path,
    )  # fmt: skip
    valid &= ~sanity.bad
    com[~valid] = np.nan
    return com, valid, sanity


def trial_measurements(
    trial: Trial, markerset: str | Path | MarkerSet | None = None
) -> tuple[dict[str, float], list[MeasurementUnit], Plan | None]:
    """The subject measurements (m) of a trial with their units decided against the markers of
    ``markerset`` (None: the detected set), the decisions, and the plan (None when no set fits:
    the units are then decided from the file alone). What ``inspect`` reports."""
    seen = ~np.all(np.isnan(trial.points[:, :, 0]), axis=0)
    try:
        ms = (
            detect_markerset(trial.labels, seen) if markerset is None else load_markerset(markerset)
        )
    except ComfusionError:
        measurements, decisions = measurement_units(trial.subject)
        return measurements, decisions, None
    plan = ms.plan(trial.labels, seen)
    if not isinstance(plan, Plan):
        measurements, decisions = measurement_units(trial.subject)
        return measurements, decisions, None
    landmarks = _centroids(_resolve_markers(trial, plan, seen), _by_point(trial))
    measurements, decisions = measurement_units(trial.subject, landmarks)
    return measurements, decisions, plan


def _segment_markers(
    landmarks: Mapping[str, np.ndarray], names: tuple[str, ...]
) -> dict[str, list[np.ndarray]]:
    """Each segment's own landmarks (:data:`LANDMARK_SEGMENT`; de Leva's trunk holds the torso's
    and the pelvis's), the anchors of a segment standing in."""
    merged = {"torso": "trunk", "pelvis": "trunk"} if "trunk" in names else {}
    out: dict[str, list[np.ndarray]] = {}
    for landmark, positions in landmarks.items():
        segment = LANDMARK_SEGMENT.get(landmark)
        out.setdefault(merged.get(segment, segment), []).append(positions)
    return out


def _reconstructed_centres(
    trial: Trial, landmarks: dict[str, np.ndarray], plan: Plan, hip: str, sex: str
) -> tuple:
    """Landmarks with their long gaps reconstructed (:mod:`.reconstruction`), then the subject
    dimensions and joint centres. Where a landmark is still missing, the hip joint centres
    (fixed in the pelvis and in the thigh) join the thigh's markers and the reconstruction is
    tried once more: a Plug-in Gait thigh has only two markers, both on its lateral line."""
    landmarks, _, rebuilt = reconstruct_landmarks(landmarks, trial.first_frame)

    def centres(marks):
        measurements, decisions = measurement_units(trial.subject, marks)
        dims = subject_dimensions(measurements, marks, plan, hip)
        points, rule_notes = joint_centres(marks, plan, dims, hip, sex)
        return points, dims, decisions, rule_notes

    points, dims, decisions, rule_notes = centres(landmarks)
    still = [name for name, x in landmarks.items() if missing_rows(x).any()]
    hips = {f"{s}HJC": f"thigh_{s.lower()}" for s in "LR" if f"{s}HJC" in points}
    if still and hips:
        membership = {**LANDMARK_SEGMENT, **hips}
        again, _, second = reconstruct_landmarks(
            {**landmarks, **{k: points[k] for k in hips}}, trial.first_frame, membership
        )
        if any(not r.refused for r in second if r.landmark in still):
            landmarks = {name: again[name] for name in landmarks}
            points, dims, decisions, rule_notes = centres(landmarks)
        retried = {r.landmark for r in second if r.landmark in still}
        rebuilt = [r for r in rebuilt if r.landmark not in retried or not r.refused]
        rebuilt += [r for r in second if r.landmark in retried]
    return landmarks, points, dims, decisions, rule_notes, rebuilt


def _warn(
    trial: Trial, plan: Plan, decisions: list[MeasurementUnit], findings: list[str]
) -> list[str]:
    """Issue the DataWarnings of a result (attributed to the caller of compute_kinematic_com):
    the HAT once, measurements not used, the sanity findings. Returns their messages."""
    messages = []
    if plan.model == "lower+hat":
        placement = {
            "shoulders": "from the shoulder markers",
            "thorax": "from C7 and the jugular notch",
            "pelvis": "kept upright",
        }[plan.hat]
        hat = f"head, arms and trunk modelled as ONE segment (HAT, {placement})"
        if plan.markerset.model == "full":
            hat = f"no head or arm markers: {hat}"
        else:
            hat = f"{hat}, as marker set {plan.markerset.name} does"
        messages.append(f"{hat}; about 1-3 cm of extra CoM uncertainty")
    unused = [d.name for d in decisions if not d.unit and d.name != "Height"]  # Height: no rule
    if unused:
        messages.append(
            f"subject measurements {', '.join(unused)} are implausible in every unit and not used"
        )
    messages += findings
    for message in messages:
        # attributed to the caller of compute_kinematic_com (this <- compute_kinematic_com <- it)
        warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return messages


def _check_options(ms: MarkerSet, hip: str, max_gap_frames: int, mass_kg: float | None) -> None:
    """ComfusionError for a hip rule the marker set lacks, a bad gap length or body mass."""
    if hip not in ms.hip:
        raise ComfusionError(
            f"hip rule {hip!r} is not supported by marker set {ms.name!r} ({', '.join(ms.hip)})"
        )
    if isinstance(max_gap_frames, bool) or not isinstance(max_gap_frames, int | np.integer):
        raise ComfusionError(f"max_gap_frames must be a whole number, got {max_gap_frames!r}")
    if max_gap_frames < 0:
        raise ComfusionError("max_gap_frames must not be negative")
    if mass_kg is not None and not (math.isfinite(mass_kg) and mass_kg > 0):
        raise ComfusionError(f"body mass must be a positive number of kg, got {mass_kg!r}")


def _filled_markers(
    trial: Trial, sources: Mapping[str, tuple[int, ...]], max_gap_frames: int
) -> tuple[dict[int, np.ndarray], list[GapRecord]]:
    """Each used marker's trajectory (by trial point index, in index order) with its short gaps
    filled, and every run of missing samples in C3D frame numbers."""
    used = sorted({i for indices in sources.values() for i in indices})
    filled: dict[int, np.ndarray] = {}
    gaps: list[GapRecord] = []
    for index in used:
        filled[index], runs = fill_gaps(trial.points[:, index, :], max_gap_frames)
        label = trial.labels[index]
        gaps += [
            GapRecord(label, trial.first_frame + a, trial.first_frame + b, f) for a, b, f in runs
        ]
    return filled, gaps


def _gap_notes(
    trial: Trial,
    gaps: list[GapRecord],
    max_gap_frames: int,
    rebuilt: list[Reconstruction],
    undetermined: np.ndarray,
) -> list[str]:
    """Notes on the filled, reconstructed, refused and open gaps; all but the first also as
    DataWarnings: one line per reconstructed landmark, one per refused stretch, one for the
    frames where kin stays NaN."""
    notes = []
    if filled_runs := [g for g in gaps if g.filled]:
        markers = sorted({g.marker for g in filled_runs})
        notes.append(
            f"{len(filled_runs)} gaps of at most {max_gap_frames} frames filled by PCHIP "
            f"interpolation ({', '.join(markers)})"
        )
    messages = []
    for landmark in dict.fromkeys(r.landmark for r in rebuilt if not r.refused):
        done = [r for r in rebuilt if r.landmark == landmark and not r.refused]
        stretches = ", ".join(f"{r.first_frame}-{r.last_frame}" for r in done[:6])
        more = f" and {len(done) - 6} more" if len(done) > 6 else ""
        partners = ", ".join(dict.fromkeys(p for r in done for p in r.partners))
        ways = "/".join(dict.fromkeys(r.method for r in done))
        messages.append(
            f"{landmark} reconstructed on {sum(r.frames for r in done)} frames (C3D frames "
            f"{stretches}{more}) from {partners} ({ways}; fit residual median "
            f"{np.median([r.residual_mm for r in done]):.1f} mm, max "
            f"{max(r.max_residual_mm for r in done):.1f} mm; error where seen "
            f"{max(r.error_mm for r in done):.1f} mm)"
        )
    messages += [
        f"{r.landmark} not reconstructed on C3D frames {r.first_frame}-{r.last_frame}: "
        f"{r.reason}; left NaN"
        for r in rebuilt
        if r.refused
    ]
    if undetermined.any():
        lost = sorted({g.marker for g in gaps if not g.filled})
        messages.append(
            f"kinematic CoM is NaN on {int(undetermined.sum())} frames where the body is not "
            f"determined by the markers seen (C3D frames "
            f"{_frame_runs(trial, undetermined)}; markers missing there: {', '.join(lost)})"
        )
    for message in messages:
        # attributed to the caller of compute_kinematic_com (this <- compute_kinematic_com <- it)
        warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return notes + messages


def _stand_in_notes(
    trial: Trial, names: tuple[str, ...], stand_in: np.ndarray, undetermined: np.ndarray
) -> list[str]:
    """One DataWarning (and note) per segment whose CoM stands in from a neighbour's frame."""
    messages = []
    for s in np.flatnonzero(stand_in.any(axis=0)):
        frames = stand_in[:, s] & ~undetermined
        if frames.any():
            messages.append(
                f"segment {names[s]} cannot be built from its markers on {int(frames.sum())} "
                f"frames (C3D frames {_frame_runs(trial, frames)}): its CoM is placed at its "
                "median position relative to a marker it keeps (else to its neighbour's origin), "
                "turned with its neighbour towards the pelvis"
            )
    for message in messages:
        # attributed to the caller of compute_kinematic_com (this <- compute_kinematic_com <- it)
        warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return messages


def _frame_runs(trial: Trial, mask: np.ndarray, shown: int = 6) -> str:
    """The runs of ``mask`` as C3D frame ranges, the first ``shown`` of them."""
    found = runs(mask)
    first = trial.first_frame
    text = ", ".join(f"{first + a}-{first + b - 1}" for a, b in found[:shown])
    return text + (f" and {len(found) - shown} more" if len(found) > shown else "")


def _resolve_markers(trial: Trial, plan: Plan, seen: np.ndarray) -> dict[str, tuple[int, ...]]:
    """Trial point indices of every landmark of the plan (several = centroid); among markers
    that carry the same label, the seen one with the fewest gaps."""
    gaps = np.isnan(trial.points[:, :, 0]).mean(axis=0)
    return _resolve(LabelIndex(trial.labels, seen), plan.landmarks, gaps)


def _resolve(
    index: LabelIndex, landmarks: Mapping[str, tuple[str, ...]], gaps: np.ndarray
) -> dict[str, tuple[int, ...]]:
    """Point indices of each landmark's label specifications (the seen one with fewest gaps)."""
    return {
        landmark: tuple(
            min(index.candidates(spec, only_seen=True), key=lambda i: gaps[i])
            for spec in alternative
        )
        for landmark, alternative in landmarks.items()
    }
