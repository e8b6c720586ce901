"""The kinematic CoM of a trial: markers to landmarks, joint centres, segments, whole body.

Owns :class:`KinematicCoM` and :func:`compute_kinematic_com`, the one entry point that runs the
stages of the body model in order (each stage a plain function over arrays, vectorised over
frames; SI units, lab frame of the file):

1. markers -> landmarks: the marker set (:mod:`.markersets`) names the labels (several markers
   per landmark = their centroid); short gaps are filled by PCHIP interpolation
   (:func:`~comfusion.body.gaps.fill_gaps`), long ones stay NaN.
2. landmarks -> joint centres (:mod:`.joints`): hip by Harrington et al. 2007 (default) or Davis
   et al. 1991, lumbar (LJC) by Dumas & Wojtusch 2018, cervical (CJC) by Dumas et al. 2007,
   knee/ankle by the Plug-in Gait chord function or the epicondyle/malleolus midpoint, shoulder,
   elbow, wrist and hand centres by the Plug-in Gait rules, using the subject measurements of the
   C3D PROCESSING group or documented fallbacks.
3. joint centres -> segment geometry (:func:`~comfusion.body.segments.segment_geometry`): origin,
   axes and length of each segment as the table defines them.
4. geometry -> segment CoMs -> whole-body CoM (:mod:`.segments`).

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

from comfusion._shared.arrays import missing_rows
from comfusion.body.gaps import GapRecord, fill_gaps
from comfusion.body.joints import HEAD_VERTEX_RATIO, joint_centres, subject_dimensions
from comfusion.body.markersets import MarkerSet, detect_markerset, label_candidates, load_markerset
from comfusion.body.segments import (
    TOE_FOOT_FRACTION,
    SegmentGeometry,
    hat_parameters,
    segment_com,
    segment_geometry,
    segment_mass_fractions,
    whole_body_com,
)
from comfusion.body.tables import AnthropometricTable, load_table
from comfusion.errors import ComfusionError, DataWarning

if TYPE_CHECKING:
    from comfusion.io.trial import Trial

__all__ = ["KinematicCoM", "compute_kinematic_com"]


@dataclass(frozen=True)
class KinematicCoM:
    """Geometric whole-body CoM of a trial and how it was obtained.

    ``com`` (n, 3) m, lab frame, NaN where not computable; ``valid`` (n,) bool. ``segment_names``
    (S,), ``segment_mass_fraction`` (S,) normalised to sum 1, ``segment_mass_kg`` (S,) or None
    without a body mass, ``segment_com`` (n, S, 3) m when requested. ``joint_centres`` maps names
    such as "LHJC", "RKJC", "LJC", "CJC" to (n, 3) m; ``geometry`` maps segment names to their
    :class:`SegmentGeometry`. ``gaps`` lists every run of missing samples of a marker the model
    uses; ``notes`` every rule, fallback and approximation used.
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


def compute_kinematic_com(
    trial: Trial,
    *,
    markerset: str | Path | MarkerSet | None = None,
    table: str = "dumas",
    sex: str = "male",
    mass_kg: float | None = None,
    hip: str = "harrington",
    max_gap_frames: int = 10,
    segments: bool = False,
    vertical: np.ndarray | None = None,
) -> KinematicCoM:
    """Geometric whole-body CoM of a :class:`comfusion.io.trial.Trial`, frame by frame.

    ``markerset``: a built-in name, a TOML path or a MarkerSet; None detects the most complete
    built-in set. ``table`` "dumas" (Dumas et al. 2007 with its corrigendum) or "deleva" (de Leva
    1996); ``sex`` "male" or "female"; ``hip`` "harrington" or "davis". Gaps of at most
    ``max_gap_frames`` samples inside a marker's trajectory are filled by PCHIP interpolation;
    longer ones leave ``com`` NaN on exactly the frames where a required marker is missing, with
    a DataWarning naming them. ``mass_kg`` only scales ``segment_mass_kg`` (the CoM needs the
    mass fractions alone). ``segments=True`` also returns each segment's CoM, (n, S, 3) m.
    ``vertical`` (3,) is the lab's up direction for the upright HAT of marker sets without
    shoulder markers (None: the lab axis nearest to the legs' mean direction).

    Raises ComfusionError when no marker set fits, a required marker is absent or never seen, or
    an option is invalid. Units: m, lab frame of the file.
    """
    tab = load_table(table, sex)  # the one load of the table: every step below is given it
    ms = detect_markerset(trial.labels) if markerset is None else load_markerset(markerset)
    _check_options(ms, hip, max_gap_frames, mass_kg)

    sources = _resolve_markers(trial, ms)
    filled, gaps = _filled_markers(trial, sources, max_gap_frames)
    landmarks = {
        landmark: np.mean([filled[i] for i in indices], axis=0)
        for landmark, indices in sources.items()
    }
    dims = subject_dimensions(trial.subject.measurements, landmarks, ms, hip)
    points, rule_notes = joint_centres(landmarks, ms, dims, hip, tab.sex)
    geometry = segment_geometry(
        points, tab, model=ms.model, hat=ms.hat, marker_radius_m=dims.radius, vertical=vertical
    )
    names = tuple(geometry)
    per_segment = np.stack([segment_com(geometry[name], tab) for name in names], axis=1)
    fractions = segment_mass_fractions(names, tab)
    com = whole_body_com(per_segment, fractions)
    every_marker = ~np.any([missing_rows(positions) for positions in filled.values()], axis=0)
    valid = every_marker & np.isfinite(com).all(axis=1)
    com[~valid] = np.nan

    notes = [f"marker set {ms.name}: {ms.description}", f"table: {tab.citation}"]
    notes += dims.notes + rule_notes
    notes += _model_notes(tab, ms, sex)
    notes += _gap_notes(trial, gaps, max_gap_frames, every_marker)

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
    )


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
    trial: Trial, gaps: list[GapRecord], max_gap_frames: int, every_marker: np.ndarray
) -> list[str]:
    """Notes on the filled gaps and on the open ones; the latter also as a DataWarning."""
    notes = []
    if filled_runs := [g for g in gaps if g.filled]:
        markers = sorted({g.marker for g in filled_runs})
        notes.append(
            f"{len(filled_runs)} gaps of at most {max_gap_frames} frames filled by PCHIP "
            f"interpolation ({', '.join(markers)})"
        )
    if open_runs := [g for g in gaps if not g.filled]:
        shown = ", ".join(f"{g.marker} {g.first_frame}-{g.last_frame}" for g in open_runs[:10])
        more = f" and {len(open_runs) - 10} more" if len(open_runs) > 10 else ""
        message = (
            f"kinematic CoM is NaN on {int((~every_marker).sum())} frames where required markers "
            f"are missing (C3D frames): {shown}{more}"
        )
        notes.append(message)
        # attributed to the caller of compute_kinematic_com (this <- compute_kinematic_com <- it)
        warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return notes


def _resolve_markers(trial: Trial, ms: MarkerSet) -> dict[str, tuple[int, ...]]:
    """Trial point indices of every required landmark (several = centroid); ComfusionError
    naming every required label that is absent or never seen."""
    seen = ~np.all(np.isnan(trial.points[:, :, 0]), axis=0)
    gaps = np.isnan(trial.points[:, :, 0]).mean(axis=0)
    chosen: dict[str, tuple[int, ...]] = {}
    problems: list[str] = []
    for landmark in ms.required_landmarks:
        alternatives = ms.landmarks[landmark]
        found = None
        for alternative in alternatives:
            indices = []
            for spec in alternative:
                candidates = [i for i in label_candidates(trial.labels, spec) if seen[i]]
                if not candidates:
                    break
                indices.append(min(candidates, key=lambda i: gaps[i]))
            else:
                found = tuple(indices)
                break
        if found is None:
            for spec in alternatives[0]:
                present = label_candidates(trial.labels, spec)
                if not present:
                    problems.append(f"{spec} (absent)")
                elif not any(seen[i] for i in present):
                    problems.append(f"{spec} (no valid frame)")
            if len(alternatives) > 1:
                problems[-1] += f" [or {ms.describe(landmark)}]"
        else:
            chosen[landmark] = found
    if problems:
        raise ComfusionError(
            f"marker set {ms.name!r} needs markers this trial lacks: {', '.join(problems)}"
        ).with_path(trial.path)
    return chosen


def _model_notes(tab: AnthropometricTable, ms: MarkerSet, sex: str) -> list[str]:
    """The rules and approximations of the marker set's model with this table."""
    notes = []
    if tab.name == "dumas" or ms.model != "full":
        notes.append(
            "lumbar joint centre: Dumas & Wojtusch 2018 regression on the pelvic width "
            f"({sex}); knee {ms.knee}, ankle {ms.ankle} rule"
        )
    if ms.model == "full":
        notes.append(
            f"cervical joint centre: Dumas et al. 2007 regression from C7 and CLAV ({sex}); "
            "shoulder, elbow, wrist and hand centres: Plug-in Gait rules"
        )
        if tab.name == "dumas":
            notes.append(
                "Dumas endpoints from Plug-in Gait markers: head vertex = head-marker centroid "
                f"+ {HEAD_VERTEX_RATIO} x front-back head-marker distance up the head axis; "
                "SUP = CLAV on the skin; MIDMH25 = Plug-in Gait hand centre; MIDMH15 = TOE; "
                "foot X axis along HEE->TOE"
            )
        else:
            notes.append(
                "de Leva endpoints from Plug-in Gait markers: head & neck by the alternative "
                "VERT-CERV row (no marker near the gonion); VERT = head-marker centroid + "
                f"{HEAD_VERTEX_RATIO} x front-back head-marker distance; SUPR = CLAV and CERV = "
                "C7 on the skin; MET3 = Plug-in Gait hand centre; LMAL = ANK on the skin; "
                f"HEEL = HEE on the skin; TTIP extrapolated with TOE at {TOE_FOOT_FRACTION} of "
                "the foot length"
            )
    else:
        params = hat_parameters(tab)
        if ms.hat == "shoulders":
            placement = "axis and size from the origin to the mid-shoulder markers"
        else:
            placement = "kept upright along the lab vertical, sized by thigh + shank length"
        notes.append(
            f"HAT: head, arms and trunk as ONE rigid segment ({100 * params.mass_fraction:.1f} % "
            f"of body mass) in a neutral posture, origin {params.origin}, {placement}; arm swing "
            "and trunk/head motion relative to it are ignored, which adds about 1-3 cm of "
            "whole-body CoM error in walking (more with large arm or trunk motion, or trunk "
            "proportions unlike the table's adults)"
        )
    return notes
