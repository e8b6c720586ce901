"""Kinematic sanity: the body model's output checked against the markers it came from.

Owns :func:`check_kinematics` and every tolerance it applies (:data:`JOINT_REACH_M`,
:data:`SEGMENT_RATIO`, :data:`LENGTH_TOLERANCE`, :data:`BODY_SCALE`, :data:`COM_BOX_MARGIN_M`).
Wrong units, wrong labels, a swapped marker or an absurd subject measurement all show up here as
a joint centre or a segment far from where the markers say the body is; nothing decimetres off
is passed on as a result. Per rule:

1. **Joint centres near their markers.** Each joint centre lies within :data:`JOINT_REACH_M` of
   the nearest marker of its joint (knee centre: the epicondyle markers; hip: the pelvis
   markers; ...). On more than :data:`UNSTABLE_FRACTION` of the frames: ComfusionError (the
   rule or its measurement is wrong for the whole trial); on fewer, those frames become NaN, with
   a DataWarning naming them.
2. **Segment CoMs near their markers.** Each segment CoM lies within 0.75 x the segment length
   + 0.10 m of the nearest of its segment's markers; same error / NaN-frames policy.
3. **Plausible proportions.** The body scale is the median ratio of the limb segments' lengths
   to the table's mean lengths; outside :data:`BODY_SCALE` it is an error (point units or
   labels). A segment whose length relative to that scale is outside ``SEGMENT_RATIO["error"]``
   (labels on the wrong markers) is an error when the length difference times the segment's
   mass fraction exceeds :data:`SEGMENT_EFFECT_M` (it could move the whole-body CoM by that
   much), else a DataWarning (a foot marker on the midfoot shortens a 1 % segment: < 1 mm on the
   CoM); outside ``SEGMENT_RATIO["warn"]`` a DataWarning only (unusual but possible proportions:
   children, amputees; the result is usable), and only when the effect exceeds half
   :data:`SEGMENT_EFFECT_M` (a light segment's approximated endpoints, e.g. de Leva's
   extrapolated toe tip, are not worth a warning).
4. **Stable lengths.** A segment between two joint centres keeps its length, and two markers
   of one segment (the ASIS pair, C7-CLAV, the wand and the epicondyle...) keep their distance:
   frames where it differs from its median by more than :data:`LENGTH_TOLERANCE` /
   :data:`PAIR_TOLERANCE` (relative) become NaN with a DataWarning (a marker swapped or jumping
   there); on more than :data:`UNSTABLE_FRACTION` of the frames it is an error (wrong labels
   throughout).
5. **The CoM inside the markers.** The whole-body CoM lies inside the bounding box of the
   markers used, enlarged by :data:`COM_BOX_MARGIN_M`; frames outside become NaN (warning), all
   frames outside is an error.
6. **Left is left.** The lateral knee and thigh markers of each side lie on that side of the
   pelvis's sagittal plane (mid-ASIS, normal LASI -> RASI): swapped left/right labels, or swapped
   ASIS markers (which turn the pelvis frame upside down), put them on the other side. Same
   NaN-frames / error policy as rule 1.

Units and frames: points (n, 3) m, lab frame of the file; lengths m. May import:
:mod:`.geometry`, :mod:`.segments`, :mod:`.tables` (types), ``comfusion._shared``,
``comfusion.errors``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from comfusion._shared.arrays import runs
from comfusion.body.geometry import norm
from comfusion.body.segments import SegmentGeometry, hat_parameters
from comfusion.body.tables import AnthropometricTable
from comfusion.errors import ComfusionError

__all__ = [
    "BODY_SCALE",
    "COM_BOX_MARGIN_M",
    "JOINT_REACH_M",
    "LENGTH_TOLERANCE",
    "PAIR_TOLERANCE",
    "SEGMENT_EFFECT_M",
    "SEGMENT_RATIO",
    "UNSTABLE_FRACTION",
    "SanityReport",
    "check_kinematics",
]

#: Farthest a joint centre may lie from the nearest marker of its joint, m (typical: hip 10-15 cm
#: from the ASIS markers, knee/ankle/elbow 4-7 cm from the epicondyle/malleolus markers).
JOINT_REACH_M: Mapping[str, float] = MappingProxyType(
    {
        "HJC": 0.30,
        "LJC": 0.30,
        "KJC": 0.15,
        "AJC": 0.15,
        "CJC": 0.20,
        "HV": 0.25,
        "SJC": 0.15,
        "EJC": 0.15,
        "WJC": 0.12,
        "HND": 0.15,
    }
)
# The markers (landmarks) of each joint centre, by unprefixed name (sided centres take their
# side's markers).
_JOINT_MARKERS = {
    "HJC": ("LASI", "RASI", "SACR"),
    "LJC": ("LASI", "RASI", "SACR"),
    "KJC": ("*KNE", "*KNM"),
    "AJC": ("*ANK", "*ANM", "*HEE"),
    "CJC": ("C7", "CLAV"),
    "HV": ("LFHD", "RFHD", "LBHD", "RBHD"),
    "SJC": ("*SHO",),
    "EJC": ("*ELB", "*ELM"),
    "WJC": ("*WRA", "*WRB", "*WRI"),
    "HND": ("*FIN", "*MH2", "*MH5", "*WRA", "*WRB", "*WRI"),
}
# The markers of each segment (for its CoM) and the joint centres its length runs between.
_SEGMENT_MARKERS = {
    "pelvis": ("LASI", "RASI", "SACR"),
    "hat": ("LASI", "RASI", "SACR", "LSHO", "RSHO", "C7", "CLAV"),
    "head_neck": ("LFHD", "RFHD", "LBHD", "RBHD"),
    "torso": ("C7", "CLAV", "STRN", "T10"),
    "trunk": ("C7", "CLAV", "STRN", "T10", "LASI", "RASI", "SACR"),
    "arm": ("*SHO", "*ELB", "*ELM"),
    "forearm": ("*ELB", "*ELM", "*WRA", "*WRB", "*WRI"),
    "hand": ("*WRA", "*WRB", "*WRI", "*FIN", "*MH2", "*MH5"),
    "thigh": ("*THI", "*KNE", "*KNM"),
    "leg": ("*TIB", "*KNE", "*ANK", "*ANM"),
    "foot": ("*HEE", "*TOE", "*ANK"),
}
_LENGTH_ENDS = {
    "thigh": ("HJC", "KJC"),
    "leg": ("KJC", "AJC"),
    "arm": ("SJC", "EJC"),
    "forearm": ("EJC", "WJC"),
    "hand": ("WJC", "HND"),
    "foot": ("AJC", "TOE"),
    "torso": ("CJC", "LJC"),
    "head_neck": ("CJC", "HV"),
    "hat": ("LJC", "HAT_TOP"),  # the marker-based HAT axes (shoulders, thorax)
}
_AXIAL_ENDS = ("LJC", "CJC", "HV", "HAT_TOP")
# Marker pairs on one (nearly) rigid segment: their distance keeps within PAIR_TOLERANCE of its
# median, or one of the two markers is off on that frame ("*": each side).
_PAIRS = (
    ("LASI", "RASI"),
    ("LASI", "SACR"),
    ("RASI", "SACR"),
    ("LFHD", "RBHD"),
    ("RFHD", "LBHD"),
    ("C7", "CLAV"),
    ("CLAV", "STRN"),
    ("C7", "T10"),
    ("LSHO", "RSHO"),
    ("C7", "*SHO"),
    ("SACR", "*SHO"),
    ("*THI", "*KNE"),
    ("*KNE", "*ANK"),
    ("*TIB", "*ANK"),
    ("*HEE", "*TOE"),
    ("*SHO", "*ELB"),
    ("*ELB", "*WRA"),
    ("*ELB", "*WRB"),
    ("*ELB", "*WRI"),
)
#: Relative change of a same-segment marker distance from its median that marks a frame.
PAIR_TOLERANCE = 0.25
_SCALE_SEGMENTS = ("thigh", "leg", "arm", "forearm")
#: Segment length over (body scale x the table's mean length): plausible and possible ranges.
SEGMENT_RATIO: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"warn": (0.75, 1.33), "error": (0.55, 1.8)}
)
#: An implausible segment length is an error when (length difference x mass fraction) exceeds
#: this, m: the whole-body CoM could be that far off.
SEGMENT_EFFECT_M = 0.01
# Lateral markers that never cross the body's midline in gait (rule 6).
_SIDE_MARKERS = ("KNE", "THI")
#: Median limb length over the table's mean: a child of 1 m to a tall adult, with margin.
BODY_SCALE = (0.40, 1.60)
#: Relative change of a segment's length from its median that marks a frame as wrong.
LENGTH_TOLERANCE: Mapping[str, float] = MappingProxyType(
    {
        "thigh": 0.15,
        "leg": 0.15,
        "arm": 0.20,
        "forearm": 0.20,
        "hand": 0.30,
        "foot": 0.25,
        "torso": 0.20,
        "head_neck": 0.20,
        "hat": 0.20,
    }
)
#: Fraction of the frames beyond which a rule's violations are an error rather than NaN frames.
UNSTABLE_FRACTION = 0.25
#: The CoM may lie this far outside the bounding box of the markers used, m.
COM_BOX_MARGIN_M = 0.25
_CENTRE_REACH = 0.75  # segment CoM within this x segment length + _CENTRE_SLACK_M of a marker
_CENTRE_SLACK_M = 0.10


@dataclass
class SanityReport:
    """Frames (n,) bool whose kinematic CoM must not be used, and one message per finding
    (``warnings``: to be issued as DataWarnings; they are also result notes)."""

    bad: np.ndarray
    warnings: list[str] = field(default_factory=list)


def _nearest(point: np.ndarray, markers: list[np.ndarray]) -> np.ndarray:
    """Per-frame distance (n,) from ``point`` (n, 3) to the nearest of ``markers``."""
    return np.min(np.stack([norm(point - m) for m in markers]), axis=0)


def _markers(points: Mapping[str, np.ndarray], names: tuple[str, ...], side: str) -> list:
    return [points[n.replace("*", side)] for n in names if n.replace("*", side) in points]


def _frames(mask: np.ndarray, first_frame: int) -> str:
    spans = [f"{first_frame + a}-{first_frame + b - 1}" for a, b in runs(mask)[:4]]
    more = " ..." if len(runs(mask)) > 4 else ""
    return ", ".join(spans) + more


class _Checker:
    """Applies the rules of the module docstring, collecting bad frames and messages."""

    def __init__(self, n: int, first_frame: int, path: str) -> None:
        self.report = SanityReport(np.zeros(n, dtype=bool))
        self.first_frame = first_frame
        self.path = path

    def flag(self, violated: np.ndarray, valid: np.ndarray, what: str, numbers: str) -> None:
        """Frames where a rule is violated: an error on most valid frames, else NaN frames."""
        violated = violated & valid
        count, total = int(violated.sum()), int(valid.sum())
        if not count:
            return
        if count > UNSTABLE_FRACTION * total:
            raise ComfusionError(
                f"{what}: {numbers} on {count} of {total} frames; wrong units, labels or subject "
                "measurements"
            ).with_path(self.path)
        self.report.bad |= violated
        self.report.warnings.append(
            f"{what}: {numbers} on frames {_frames(violated, self.first_frame)}; the kinematic "
            "CoM is NaN there"
        )


def check_kinematics(
    points: Mapping[str, np.ndarray],
    geometry: Mapping[str, SegmentGeometry],
    segment_com: np.ndarray,
    com: np.ndarray,
    table: AnthropometricTable,
    mass_fractions: np.ndarray,
    *,
    first_frame: int = 1,
    path: str = "",
) -> SanityReport:
    """Check a kinematic CoM against its markers (see the module docstring for the rules).

    ``points``: landmarks and joint centres by name, (n, 3) m; ``geometry``: the segments;
    ``segment_com`` (n, S, 3) and ``mass_fractions`` (S,) in ``geometry`` order; ``com``
    (n, 3). Raises ComfusionError (one
    line, naming ``path``) when a rule fails on most frames; returns the frames to drop and the
    warnings otherwise.
    """
    n = len(com)
    check = _Checker(n, first_frame, path)
    with warnings.catch_warnings(), np.errstate(invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        valid = np.isfinite(com).all(axis=1)
        masses = dict(zip(geometry, np.asarray(mass_fractions, dtype=float), strict=True))
        _check_proportions(check, points, geometry, table, masses, valid)
        _check_joint_reach(check, points, valid)
        _check_marker_pairs(check, points, valid)
        _check_sides(check, points, valid)
        _check_segment_coms(check, points, geometry, segment_com, valid)
        _check_com_box(check, points, com, valid)
    return check.report


def _check_joint_reach(check: _Checker, points, valid: np.ndarray) -> None:
    """Rule 1: every joint centre within JOINT_REACH_M of its joint's markers."""
    for centre, names in _JOINT_MARKERS.items():
        sides = ("",) if centre in ("LJC", "CJC", "HV") else ("L", "R")
        for side in sides:
            key = side + centre
            markers = _markers(points, names, side)
            if key not in points or not markers:
                continue
            distance = _nearest(points[key], markers)
            reach = JOINT_REACH_M[centre]
            check.flag(
                distance > reach,
                valid,
                f"joint centre {key} lies too far from its markers",
                f"{np.nanmax(distance):.2f} m (at most {reach:.2f} m)",
            )


def _check_sides(check: _Checker, points, valid: np.ndarray) -> None:
    """Rule 6: each side's lateral knee and thigh markers on its side of the pelvis."""
    if not all(k in points for k in ("LASI", "RASI")):
        return
    centre = 0.5 * (points["LASI"] + points["RASI"])
    rightward = points["RASI"] - points["LASI"]
    rightward = rightward / norm(rightward)[:, None]
    for side, sign in (("L", -1.0), ("R", 1.0)):
        for name in _SIDE_MARKERS:
            if side + name not in points:
                continue
            outward = sign * np.einsum("ij,ij->i", points[side + name] - centre, rightward)
            check.flag(
                outward < 0,
                valid,
                f"marker {side}{name} lies on the other side of the pelvis",
                "left/right or ASIS labels swapped",
            )


def _check_marker_pairs(check: _Checker, points, valid: np.ndarray) -> None:
    """Rule 4, on the markers: same-segment marker distances stable within PAIR_TOLERANCE."""
    for a, b in _PAIRS:
        for side in ("L", "R") if "*" in a + b else ("",):
            first, second = a.replace("*", side), b.replace("*", side)
            if first not in points or second not in points:
                continue
            distance = norm(points[first] - points[second])
            median = np.nanmedian(np.where(valid, distance, np.nan))
            change = np.abs(distance - median) / median
            check.flag(
                change > PAIR_TOLERANCE,
                valid,
                f"markers {first} and {second} change their distance",
                f"{np.nanmin(distance):.3f}-{np.nanmax(distance):.3f} m about its median "
                f"{median:.3f} m (more than {100 * PAIR_TOLERANCE:.0f} %): a marker jumps or is "
                "swapped",
            )


def _expected_length(name: str, geometry: SegmentGeometry, table: AnthropometricTable) -> float:
    if geometry.row == "hat":
        return hat_parameters(table).reference_length_m
    return table.row(geometry.row).mean_length_m


def _check_proportions(
    check: _Checker, points, geometry, table, masses: Mapping[str, float], valid: np.ndarray
) -> None:
    """Rules 3 and 4: the body scale, each segment's length against it, stable lengths."""
    ratios = {}
    for name, g in geometry.items():
        length = np.nanmedian(np.where(valid, g.length, np.nan))
        expected = _expected_length(name, g, table)
        if np.isfinite(length) and expected > 0:
            ratios[name] = float(length / expected)
    limbs = [r for name, r in ratios.items() if name.rsplit("_", 1)[0] in _SCALE_SEGMENTS]
    if not limbs:
        return
    scale = float(np.median(limbs))
    if not BODY_SCALE[0] <= scale <= BODY_SCALE[1]:
        raise ComfusionError(
            f"the limb segments are {scale:.2f} x the {table.name} table's mean lengths (a "
            f"human is {BODY_SCALE[0]:g}-{BODY_SCALE[1]:g} x): wrong point units or labels"
        ).with_path(check.path)
    for name, ratio in ratios.items():
        if name in ("pelvis", "hat"):
            continue  # short or composed: their lengths vary too much between bodies to judge
        relative = ratio / scale
        expected = _expected_length(name, geometry[name], table) * scale
        numbers = f"{ratio * expected / scale:.3f} m where {expected:.3f} m is expected"
        low, high = SEGMENT_RATIO["error"]
        effect = abs(ratio - scale) * _expected_length(name, geometry[name], table)
        effect *= masses.get(name, 1.0)
        if not low <= relative <= high and effect > SEGMENT_EFFECT_M:
            raise ComfusionError(
                f"segment {name} is {numbers} for this body ({relative:.2f} x): labels on the "
                "wrong markers or a wrong subject measurement"
            ).with_path(check.path)
        low, high = SEGMENT_RATIO["warn"]
        if not low <= relative <= high and effect > SEGMENT_EFFECT_M / 2:
            check.report.warnings.append(
                f"segment {name} is {numbers} for this body ({relative:.2f} x): unusual "
                "proportions; check its markers"
            )
    points = dict(points)
    if "LSHO" in points and "RSHO" in points:
        points["HAT_TOP"] = 0.5 * (points["LSHO"] + points["RSHO"])
    elif "C7" in points and "CLAV" in points:
        points["HAT_TOP"] = 0.5 * (points["C7"] + points["CLAV"])
    for name, g in geometry.items():
        base = name[:-2] if name[-2:] in ("_l", "_r") else name
        if base not in _LENGTH_ENDS or (base == "hat" and g.row != "hat"):
            continue
        side = {"_l": "L", "_r": "R"}.get(name[-2:], "")
        a, b = (e if e in _AXIAL_ENDS else side + e for e in _LENGTH_ENDS[base])
        if a not in points or b not in points:
            continue
        length = norm(points[a] - points[b])
        median = np.nanmedian(np.where(valid, length, np.nan))
        tolerance = LENGTH_TOLERANCE[base]
        change = np.abs(length - median) / median
        check.flag(
            change > tolerance,
            valid,
            f"segment {name} changes length ({a}-{b})",
            f"{np.nanmin(length):.3f}-{np.nanmax(length):.3f} m about its median {median:.3f} m "
            f"(more than {100 * tolerance:.0f} %)",
        )


def _check_segment_coms(check: _Checker, points, geometry, segment_com, valid) -> None:
    """Rule 2: each segment CoM near the markers of its segment."""
    for s, (name, g) in enumerate(geometry.items()):
        base = name.rsplit("_", 1)[0] if name[-2:] in ("_l", "_r") else name
        side = {"_l": "L", "_r": "R"}.get(name[-2:], "")
        markers = _markers(points, _SEGMENT_MARKERS.get(base, ()), side)
        if not markers:
            continue
        distance = _nearest(segment_com[:, s], markers)
        reach = _CENTRE_REACH * np.nanmedian(g.length) + _CENTRE_SLACK_M
        check.flag(
            distance > reach,
            valid,
            f"segment {name}'s CoM lies too far from its markers",
            f"{np.nanmax(distance):.2f} m (at most {reach:.2f} m)",
        )


def _check_com_box(check: _Checker, points, com, valid) -> None:
    """Rule 5: the whole-body CoM inside the markers' bounding box + COM_BOX_MARGIN_M."""
    markers = np.stack(list(points.values()), axis=1)  # (n, P, 3)
    low = np.nanmin(markers, axis=1) - COM_BOX_MARGIN_M
    high = np.nanmax(markers, axis=1) + COM_BOX_MARGIN_M
    outside = np.any((com < low) | (com > high), axis=1)
    check.flag(
        outside,
        valid,
        "the whole-body CoM lies outside the markers",
        f"more than {COM_BOX_MARGIN_M:g} m beyond their bounding box",
    )
