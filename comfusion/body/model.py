"""Body model: joint centres, segment frames, segmental and whole-body centre of mass from markers.

Data flow (each stage a plain function over arrays, vectorised over frames; SI units, lab frame):

1. markers -> landmarks: the marker set (:mod:`.markersets`) names the labels; short gaps
   are filled by PCHIP interpolation (:func:`fill_gaps`), long ones stay NaN.
2. landmarks -> joint centres: hip by Harrington et al. 2007 (default) or Davis et al. 1991, lumbar
   (LJC) by Dumas & Wojtusch 2018, cervical (CJC) by Dumas et al. 2007, knee/ankle by the Plug-in
   Gait chord function (:func:`chord_joint_centre`) or the epicondyle/malleolus midpoint, shoulder,
   elbow, wrist and hand centres by the Plug-in Gait rules, using the subject measurements of the
   C3D PROCESSING group or documented fallbacks.
3. joint centres -> segment geometry (:func:`segment_geometry`): origin, axes and length of each
   segment as the table defines them (Dumas: the segment coordinate systems of Dumas & Wojtusch
   2018 / Dumas et al. 2007; de Leva: the line between his endpoints).
4. geometry -> segment CoMs (:func:`segment_com`) -> whole-body CoM (:func:`whole_body_com`).

Plug-in Gait rules (the same conventions the simulator uses to place markers), with r the marker
radius and s = +1 right / -1 left:

* pelvis: ISB axes, Z = unit(RASI - LASI), Y normal to (RASI, LASI, SACR) pointing up, X = Y x Z.
* knee: KJC = chord(HJC, THI, KNE, KneeWidth/2 + r); ankle: AJC = chord(KJC, TIB, ANK,
  AnkleWidth/2 + r); with the file's ThighRotation/ShankRotation offsets the wand is first
  turned by s x offset about the segment's long axis (as Vicon does; on the bzoo walk this brings
  the knee centres from 8-19 mm to 2 mm of Vicon's own). The ``midpoint`` rules take the mean of
  the lateral and medial markers (swapped lateral/medial labels are detected and corrected).
  ``chord(P, W, M, d)`` is the point at distance d from M in the plane (P, W, M), on the far side
  of the line P-M from W, with the angle P-centre-M = 90 degrees.
* thorax: z_down = unit(mid(STRN, T10) - mid(CLAV, C7)), x forward from mid(C7, T10) to
  mid(CLAV, STRN) made orthogonal; origin CLAV - r x.
* shoulder: SJC = chord(O + s unit((SHO - O) x x), O, SHO, ShoulderOffset + r), O the thorax origin.
* elbow: WRI = mid(WRA, WRB); EJC = chord(ELB - s unit((SJC - ELB) x (WRI - ELB)), SJC, ELB,
  ElbowWidth/2 + r).
* wrist: WJC = WRI + (WristWidth/2 + r) s unit((EJC - WRI) x (WRA - WRB)) (palmar of the bar).
* hand: HND = chord(WJC, WRI, FIN, HandThickness/2 + r), the hand centre used as the Dumas
  MIDMH25 and the de Leva MET3.

Landmark approximations for the tables' endpoints (stated in every result's notes): the head
vertex is the head-marker centroid moved up the head axis by 0.45 x the front-back head-marker
distance; SUP/SUPR = CLAV and CERV = C7 moved by r onto the skin along C7->CLAV; the Dumas foot
runs from AJC towards TOE (= MIDMH15), its X axis along HEE->TOE; de Leva's LMAL is ANK moved by r
towards the AJC, HEEL is HEE moved by r forward and TTIP extrapolates HEEL->TOE, taking the TOE
marker to sit at 72 % of the foot length.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
from scipy.interpolate import PchipInterpolator

from comfusion.body.markersets import MarkerSet, detect_markerset, label_candidates, load_markerset
from comfusion.body.tables import AnthropometricTable, load_table
from comfusion.errors import ComfusionError, DataWarning

__all__ = [
    "DEFAULT_MARKER_DIAMETER_M",
    "FALLBACK_WIDTH_RATIOS",
    "GapRecord",
    "HatParameters",
    "KinematicCoM",
    "SegmentGeometry",
    "chord_joint_centre",
    "compute_kinematic_com",
    "fill_gaps",
    "hat_parameters",
    "hip_joint_centres",
    "lumbar_joint_centre",
    "pelvis_axes",
    "segment_com",
    "segment_geometry",
    "segment_mass_fractions",
    "whole_body_com",
]

#: Marker diameter assumed when PROCESSING:MarkerDiameter is absent (m).
DEFAULT_MARKER_DIAMETER_M = 0.014
#: Widths assumed when the file lacks them, as fractions of the leg length. Knee, elbow, wrist, hand
#: and shoulder: the example adult of the Plug-in Gait documentation (leg length 940 mm; 105, 74,
#: 55, 34 and 40 mm); ankle: 70 mm, a typical adult bimalleolar width. Real subjects differ by
#: 10-25 % (an error e in a width moves the joint centre by about e/2).
FALLBACK_WIDTH_RATIOS: Mapping[str, float] = MappingProxyType(
    {
        "KneeWidth": 0.112,
        "AnkleWidth": 0.074,
        "ElbowWidth": 0.079,
        "WristWidth": 0.059,
        "HandThickness": 0.036,
        "ShoulderOffset": 0.043,
    }
)

_HEAD_VERTEX_RATIO = 0.45  # vertex above the head-marker centroid, x front-back marker distance
_TOE_FOOT_FRACTION = 0.72  # TOE marker (2nd metatarsal head) position along the foot from the heel
_HAT_SJC_DROP = 0.10  # nominal shoulder centres below the CJC, x torso length (Dumas HAT only)

# Dumas & Wojtusch 2018 lumbar joint centre, fractions of the pelvic width, ISB pelvis axes from
# mid-ASIS (MOISSENET and COM_PKG agree; OpenMA's Lyon model gives the same within 1.5 % PW).
_LJC = {"male": (-0.335, -0.032, 0.0), "female": (-0.340, 0.049, 0.0)}
# Dumas et al. 2007 cervical joint centre: angle above C7->SUP and fraction of the thorax width.
_CJC = {"male": (math.radians(8.0), 0.55), "female": (math.radians(14.0), 0.53)}
# Davis et al. 1991 (as published; Vicon's Plug-in Gait uses theta = 0.5 rad, about 0.3 mm apart).
_DAVIS_THETA = math.radians(28.4)
_DAVIS_BETA = math.radians(18.0)

_SIDES = (("L", "l", -1.0, "left"), ("R", "r", 1.0, "right"))
_LIMBS_FULL = ("arm", "forearm", "hand", "thigh", "leg", "foot")
_LIMBS_LOWER = ("thigh", "leg", "foot")
_ROWS = {
    "dumas": {
        "head_neck": "head_neck",
        "torso": "torso",
        "pelvis": "pelvis",
        "arm": "arm",
        "forearm": "forearm",
        "hand": "hand",
        "thigh": "thigh",
        "leg": "leg",
        "foot": "foot",
        "hat": "hat",
    },
    "deleva": {
        "head_neck": "head_neck_alt_vert_cerv",
        "trunk": "trunk",
        "arm": "upper_arm",
        "forearm": "forearm",
        "hand": "hand",
        "thigh": "thigh",
        "leg": "shank",
        "foot": "foot",
        "hat": "hat",
    },
}


# --------------------------------------------------------------------------------------------
# Result types


@dataclass(frozen=True)
class GapRecord:
    """One run of missing samples of a marker. Frames are C3D frame numbers (inclusive)."""

    marker: str
    first_frame: int
    last_frame: int
    filled: bool


@dataclass(frozen=True)
class SegmentGeometry:
    """Where a segment is, frame by frame, as its table row defines it.

    ``origin`` (n, 3) m, lab frame: the row's ``proximal`` endpoint (Dumas: the SCS origin).
    ``axes`` (n, 3, 3): columns are the segment's X, Y, Z unit vectors in the lab frame (Dumas: X
    anterior, Y from the distal to the proximal joint, Z to the right; de Leva: Y from the
    proximal to the distal endpoint, X and Z only complete a right-handed frame).
    ``length`` (n,) m. ``row`` is the table row ("hat" for the composed head-arms-trunk segment),
    ``side`` "right" or "left" (axial segments use "right", as the tables do).
    """

    name: str
    row: str
    side: str
    origin: np.ndarray
    axes: np.ndarray
    length: np.ndarray


@dataclass(frozen=True)
class HatParameters:
    """The head-arms-trunk segment composed from a table's rows in a neutral standing posture.

    ``com_fraction``: CoM in the HAT frame (X anterior, Y up the trunk, Z right) as fractions of
    the HAT length, measured from ``origin`` ("LJC" for Dumas, "MIDH" for de Leva). A subject's
    HAT length is the median origin to mid-shoulder-marker distance (``hat="shoulders"``) or
    ``reference_length_m`` x (thigh + shank length) / ``scale_reference_m`` (``hat="pelvis"``);
    ``reference_length_m`` is the table's mean torso (Dumas) or trunk (de Leva) length.
    """

    mass_fraction: float
    com_fraction: tuple[float, float, float]
    reference_length_m: float
    scale_reference_m: float
    origin: str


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


# --------------------------------------------------------------------------------------------
# Vector helpers (arrays of shape (..., 3))


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, v / norm, np.nan)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1)


def _axes(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Stack unit vectors as the columns of (..., 3, 3) rotation matrices."""
    x, y, z = np.broadcast_arrays(x, y, z)
    return np.stack([x, y, z], axis=-1)


def _frame_from_y(y: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Axes with Y = unit(y), X = unit(Y x right), Z = X x Y (the generic limb frame)."""
    y_axis = _unit(y)
    x_axis = _unit(np.cross(y_axis, right))
    return _axes(x_axis, y_axis, np.cross(x_axis, y_axis))


def _mid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 0.5 * (a + b)


# --------------------------------------------------------------------------------------------
# Joint-centre rules (pure, vectorised)


def chord_joint_centre(
    proximal: np.ndarray, reference: np.ndarray, marker: np.ndarray, offset: float | np.ndarray
) -> np.ndarray:
    """Plug-in Gait chord function: the joint centre at ``offset`` from ``marker``.

    The centre lies in the plane of ``proximal`` (the joint centre above, e.g. HJC), ``reference``
    (a wand marker, e.g. THI) and ``marker`` (on the joint axis, e.g. KNE), on the side of the line
    proximal-marker away from ``reference``, with the angle proximal-centre-marker = 90 degrees.
    Points (..., 3) m, offset m (scalar or (...)); returns (..., 3) m, NaN where the offset exceeds
    the proximal-marker distance or the three points are collinear.
    """
    proximal, reference, marker = (
        np.asarray(a, dtype=float) for a in (proximal, reference, marker)
    )
    to_proximal = proximal - marker
    distance = _norm(to_proximal)
    along = _unit(to_proximal)
    normal = _unit(np.cross(reference - marker, to_proximal))
    across = np.cross(normal, along)  # in the plane, perpendicular to along, away from reference
    offset = np.asarray(offset, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = offset / distance
        sine = np.sqrt(1.0 - cosine**2)
    return marker + offset[..., None] * (cosine[..., None] * along + sine[..., None] * across)


def _rotate_about(points: np.ndarray, origin: np.ndarray, axis: np.ndarray, angle: float):
    """Rotate points (..., 3) by ``angle`` rad about the line through ``origin`` along ``axis``."""
    k = _unit(axis)
    v = points - origin
    cos, sin = math.cos(angle), math.sin(angle)
    return origin + v * cos + np.cross(k, v) * sin + k * (_dot(k, v)[..., None] * (1.0 - cos))


def _chord_with_wand_offset(proximal, wand, marker, offset, angle: float) -> np.ndarray:
    """Chord function with the Plug-in Gait wand rotation offset (ThighRotation/ShankRotation).

    The wand is turned by ``angle`` (already mirrored for the left side) about the segment's long
    axis, proximal -> joint centre; as that axis depends on the result, the fixed point is found
    by iteration (it converges to < 1 nm in four steps; six are run).
    """
    centre = chord_joint_centre(proximal, wand, marker, offset)
    if angle == 0.0:
        return centre
    for _ in range(6):
        turned = _rotate_about(wand, proximal, proximal - centre, angle)
        centre = chord_joint_centre(proximal, turned, marker, offset)
    return centre


def pelvis_axes(
    lasi: np.ndarray, rasi: np.ndarray, sacr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mid-ASIS origin (..., 3) and ISB pelvis axes (..., 3, 3), columns X anterior, Y up, Z right.

    Z = unit(RASI - LASI); Y is normal to the plane (RASI, LASI, SACR) and points up; X = Y x Z.
    ``sacr`` is the sacral marker or the midpoint of the posterior superior iliac spines.
    """
    lasi, rasi, sacr = (np.asarray(a, dtype=float) for a in (lasi, rasi, sacr))
    z_axis = _unit(rasi - lasi)
    y_axis = _unit(np.cross(rasi - sacr, lasi - sacr))
    return _mid(lasi, rasi), _axes(np.cross(y_axis, z_axis), y_axis, z_axis)


def hip_joint_centres(
    lasi: np.ndarray,
    rasi: np.ndarray,
    sacr: np.ndarray,
    *,
    method: str = "harrington",
    pelvic_width_m: float | None = None,
    pelvic_depth_m: float | None = None,
    leg_length_m: float | None = None,
    marker_radius_m: float = DEFAULT_MARKER_DIAMETER_M / 2,
    asis_trochanter_m: tuple[float, float] | float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Left and right hip-joint centres (..., 3) m, lab frame, from the pelvis markers.

    ``method="harrington"`` (Harrington et al. 2007, origin mid-ASIS, ISB pelvis axes, mm):
    X = -0.24 PD - 9.9; with a leg length LL: Y = -0.16 PW - 0.04 LL - 7.1,
    Z = +-(0.28 PD + 0.16 PW + 7.9); without: Y = -0.30 PW - 10.9, Z = +-(0.33 PW + 7.3).
    ``method="davis"`` (Davis et al. 1991, Plug-in Gait; needs ``leg_length_m``): C = 0.115 LL -
    15.3, theta = 28.4 deg, beta = 18 deg, X = C cos(theta) sin(beta) - (x_dis + r) cos(beta),
    vertical = -C cos(theta) cos(beta) - (x_dis + r) sin(beta), lateral = +-(PW/2 - C sin(theta)),
    x_dis the ASIS-trochanter distance (default 0.1288 LL - 48.56 mm), r the marker radius.
    PW (pelvic width, inter-ASIS) and PD (pelvic depth, mid-ASIS to SACR) default to the
    per-frame marker distances. ``asis_trochanter_m`` may be (left, right).
    """
    origin, axes = pelvis_axes(lasi, rasi, sacr)
    lasi, rasi, sacr = (np.asarray(a, dtype=float) for a in (lasi, rasi, sacr))
    width = _norm(rasi - lasi) if pelvic_width_m is None else np.asarray(pelvic_width_m)
    depth = _norm(origin - sacr) if pelvic_depth_m is None else np.asarray(pelvic_depth_m)
    pw, pd = 1000.0 * width, 1000.0 * depth  # the regressions are in mm
    if method == "harrington":
        x = -0.24 * pd - 9.9
        if leg_length_m is None:
            y = -0.30 * pw - 10.9
            z = 0.33 * pw + 7.3
        else:
            ll = 1000.0 * float(leg_length_m)
            y = -0.16 * pw - 0.04 * ll - 7.1
            z = 0.28 * pd + 0.16 * pw + 7.9
        local = [(x, y, -z), (x, y, z)]
    elif method == "davis":
        if leg_length_m is None:
            raise ComfusionError("the Davis hip-joint-centre rule needs the leg length")
        ll = 1000.0 * float(leg_length_m)
        chord = 0.115 * ll - 15.3
        radius = 1000.0 * marker_radius_m
        if asis_trochanter_m is None:
            asis_trochanter_m = (0.1288 * ll - 48.56) / 1000.0
        if np.ndim(asis_trochanter_m) == 0:
            asis_trochanter_m = (float(asis_trochanter_m), float(asis_trochanter_m))
        local = []
        for x_dis_m, sign in zip(asis_trochanter_m, (-1.0, 1.0), strict=True):
            x_dis = 1000.0 * x_dis_m
            x = chord * math.cos(_DAVIS_THETA) * math.sin(_DAVIS_BETA) - (
                x_dis + radius
            ) * math.cos(_DAVIS_BETA)
            up = -chord * math.cos(_DAVIS_THETA) * math.cos(_DAVIS_BETA) - (x_dis + radius) * (
                math.sin(_DAVIS_BETA)
            )
            lateral = pw / 2.0 - chord * math.sin(_DAVIS_THETA)
            local.append((x, up, sign * lateral))
    else:
        raise ComfusionError(f"unknown hip-joint-centre rule {method!r}; use harrington or davis")
    centres = []
    for x, y, z in local:
        offset = np.stack(np.broadcast_arrays(x, y, z), axis=-1) / 1000.0
        centres.append(origin + np.einsum("...ij,...j->...i", axes, offset))
    return centres[0], centres[1]


def lumbar_joint_centre(
    lasi: np.ndarray,
    rasi: np.ndarray,
    sacr: np.ndarray,
    *,
    sex: str = "male",
    pelvic_width_m: float | None = None,
) -> np.ndarray:
    """Lumbar (L5/S1) joint centre (..., 3) m by the Dumas & Wojtusch 2018 regression.

    From mid-ASIS in the ISB pelvis axes, as fractions of the pelvic width PW (inter-ASIS
    distance; default the per-frame marker distance): male (-33.5, -3.2, 0) %, female
    (-34.0, 4.9, 0) %.
    """
    if sex not in _LJC:
        raise ComfusionError(f"unknown sex {sex!r}; choose male or female")
    origin, axes = pelvis_axes(lasi, rasi, sacr)
    width = (
        _norm(np.asarray(rasi, float) - np.asarray(lasi, float))
        if pelvic_width_m is None
        else np.asarray(pelvic_width_m)
    )
    fraction = np.asarray(_LJC[sex])
    return origin + width[..., None] * np.einsum("...ij,j->...i", axes, fraction)


def _cervical_joint_centre(
    c7: np.ndarray, clav: np.ndarray, up: np.ndarray, radius: float, sex: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CJC, SUP and CERV (skin points under CLAV and C7) by Dumas et al. 2007."""
    along = _unit(clav - c7)
    cerv = c7 + radius * along
    sup = clav - radius * along
    width = _norm(sup - cerv)[..., None]
    upward = _unit(up - _dot(up, along)[..., None] * along)  # in the sagittal plane
    angle, fraction = _CJC[sex]
    cjc = cerv + fraction * width * (math.cos(angle) * along + math.sin(angle) * upward)
    return cjc, sup, cerv


def _head_vertex(lfhd, rfhd, lbhd, rbhd) -> tuple[np.ndarray, np.ndarray]:
    """Head vertex estimate and the head's rightward vector from the four head markers."""
    front, back = _mid(lfhd, rfhd), _mid(lbhd, rbhd)
    right = _mid(rfhd, rbhd) - _mid(lfhd, lbhd)
    forward = front - back
    up = _unit(np.cross(right, forward))
    centre = 0.25 * (lfhd + rfhd + lbhd + rbhd)
    vertex = centre + _HEAD_VERTEX_RATIO * _norm(forward)[..., None] * up
    return vertex, right


# --------------------------------------------------------------------------------------------
# Gaps


def fill_gaps(
    positions: np.ndarray, max_gap_frames: int
) -> tuple[np.ndarray, list[tuple[int, int, bool]]]:
    """Fill interior gaps of at most ``max_gap_frames`` samples by PCHIP interpolation.

    ``positions`` (n, 3); a sample is missing when any coordinate is NaN. The shape-preserving
    cubic (scipy PchipInterpolator over all valid samples) uses the neighbouring frames of each
    gap and never overshoots them. Gaps touching the first or last frame, and longer gaps, stay
    NaN. Returns the filled copy and the runs (first index, last index, filled), 0-based.
    """
    positions = np.array(positions, dtype=float)
    missing = np.isnan(positions).any(axis=1)
    positions[missing] = np.nan
    n = len(positions)
    if not missing.any():
        return positions, []
    edges = np.diff(np.concatenate(([0], missing.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1) - 1
    interior = (starts > 0) & (stops < n - 1)
    fillable = interior & (stops - starts + 1 <= max_gap_frames)
    valid = np.flatnonzero(~missing)
    if fillable.any() and len(valid) >= 2:
        frames = np.concatenate(
            [np.arange(a, b + 1) for a, b in zip(starts[fillable], stops[fillable], strict=True)]
        )
        interpolant = PchipInterpolator(valid, positions[valid], axis=0, extrapolate=False)
        positions[frames] = interpolant(frames)
    else:
        fillable[:] = False
    runs = [(int(a), int(b), bool(f)) for a, b, f in zip(starts, stops, fillable, strict=True)]
    return positions, runs


# --------------------------------------------------------------------------------------------
# Segments


def hat_parameters(table: str = "dumas", sex: str = "male") -> HatParameters:
    """Head-arms-trunk segment composed from ``table`` in a neutral standing posture.

    The rows (Dumas: head_neck, torso, arm, forearm, hand; de Leva: head_neck VERT-CERV, trunk,
    upper_arm, forearm, hand) are stacked with their mean lengths, all segment frames aligned
    with the trunk, arms hanging: Dumas with the shoulder centres 0.10 x torso length below the
    CJC (nominal; 3 cm there moves the whole-body CoM by < 3 mm), de Leva with them at the
    published MIDS-MIDH trunk length and CERV level with SUPR.
    """
    tab = load_table(table, sex)
    parts: list[tuple[float, np.ndarray]] = []
    down = np.array([0.0, -1.0, 0.0])
    if tab.name == "dumas":
        length = {
            r: tab.row(r).mean_length_m for r in ("torso", "head_neck", "arm", "forearm", "hand")
        }
        reference = length["torso"]
        cjc = np.array([0.0, reference, 0.0])
        parts.append((tab.row("torso").mass_fraction, cjc + tab.com_in_scs("torso", reference)))
        head = tab.com_in_scs("head_neck", length["head_neck"])
        parts.append((tab.row("head_neck").mass_fraction, cjc + head))
        for side in ("right", "left"):
            joint = cjc + _HAT_SJC_DROP * reference * down
            for row in ("arm", "forearm", "hand"):
                com = joint + tab.com_in_scs(row, length[row], side)
                parts.append((tab.row(row).mass_fraction, com))
                joint = joint + length[row] * down
        scale = tab.row("thigh").mean_length_m + tab.row("leg").mean_length_m
        origin = "LJC"
    else:
        trunk, head = tab.row("trunk"), tab.row("head_neck_alt_vert_cerv")
        reference = trunk.mean_length_m
        supr = np.array([0.0, reference, 0.0])
        parts.append((trunk.mass_fraction, supr * (1.0 - trunk.com[1])))
        parts.append((head.mass_fraction, supr - down * head.mean_length_m * (1.0 - head.com[1])))
        for _side in ("right", "left"):
            joint = np.array([0.0, tab.row("trunk_alt_mids_midh").mean_length_m, 0.0])
            for row in ("upper_arm", "forearm", "hand"):
                entry = tab.row(row)
                parts.append(
                    (entry.mass_fraction, joint + entry.com[1] * entry.mean_length_m * down)
                )
                joint = joint + entry.mean_length_m * down
        scale = tab.row("thigh").mean_length_m + tab.row("shank_alt_kjc_ajc").mean_length_m
        origin = "MIDH"
    masses = np.array([m for m, _ in parts])
    com = np.einsum("s,sk->k", masses, np.array([p for _, p in parts])) / masses.sum()
    fraction = tuple(float(v) for v in com / reference)
    return HatParameters(float(masses.sum()), fraction, float(reference), float(scale), origin)


def segment_mass_fractions(
    segment_names: tuple[str, ...] | list[str], table: str = "dumas", sex: str = "male"
) -> np.ndarray:
    """Mass fractions (S,) of the named segments, normalised to sum 1.

    Names as in :class:`KinematicCoM` ("thigh_l", "hat", ...). The published fractions sum to
    100.2 % (Dumas male), 99.9 % (Dumas female), 100 % (de Leva); normalising keeps the segment
    masses adding up to the body mass.
    """
    tab = load_table(table, sex)
    rows = _ROWS[tab.name]
    fractions = []
    for name in segment_names:
        base = name.rsplit("_", 1)[0] if name.endswith(("_l", "_r")) else name
        if base not in rows:
            raise ComfusionError(f"unknown segment {name!r} for table {tab.name!r}")
        if base == "hat":
            fractions.append(hat_parameters(tab.name, tab.sex).mass_fraction)
        else:
            fractions.append(tab.row(rows[base]).mass_fraction)
    result = np.asarray(fractions, dtype=float)
    return result / result.sum()


def segment_com(
    geometry: SegmentGeometry, table: str | AnthropometricTable = "dumas", sex: str = "male"
) -> np.ndarray:
    """CoM (n, 3) m, lab frame, of one segment: origin + axes @ (table CoM in the SCS x length)."""
    tab = table if isinstance(table, AnthropometricTable) else load_table(table, sex)
    length = np.asarray(geometry.length, dtype=float)
    if geometry.row == "hat":
        local = length[..., None] * np.asarray(hat_parameters(tab.name, tab.sex).com_fraction)
    else:
        local = tab.com_in_scs(geometry.row, length, geometry.side)
    return geometry.origin + np.einsum("...ij,...j->...i", geometry.axes, local)


def whole_body_com(segment_com: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """Mass-weighted mean of segment CoMs: (n, S, 3) m and (S,) kg or fractions -> (n, 3) m.

    A frame where any segment CoM is NaN gives NaN (segments are never silently dropped).
    """
    segment_com = np.asarray(segment_com, dtype=float)
    masses = np.asarray(masses, dtype=float)
    if segment_com.ndim != 3 or segment_com.shape[-1] != 3:
        raise ComfusionError(f"segment CoMs must have shape (n, S, 3), got {segment_com.shape}")
    if masses.shape != segment_com.shape[1:2]:
        raise ComfusionError(f"{segment_com.shape[1]} segments but {masses.size} masses")
    total = masses.sum()
    if np.any(masses < 0) or not total > 0:
        raise ComfusionError("segment masses must be non-negative with a positive sum")
    com = np.einsum("nsk,s->nk", segment_com, masses / total)
    com[~np.isfinite(segment_com).all(axis=(1, 2))] = np.nan  # a partly known segment counts too
    return com


def _lab_vertical(rising: np.ndarray) -> np.ndarray:
    """The lab axis (+-x, +-y, +-z) nearest to the mean of roughly upward vectors (n, 3).

    Labs align one axis with gravity; the legs' mean direction is within about 10 degrees of it,
    far from the 45 degrees that would make the choice ambiguous.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(_unit(rising).reshape(-1, 3), axis=0)
    if not np.all(np.isfinite(mean)):
        return np.full(3, np.nan)
    axis = np.zeros(3)
    index = int(np.argmax(np.abs(mean)))
    axis[index] = math.copysign(1.0, mean[index])
    return axis


def _required_points(table: str, model: str, hat: str | None) -> list[str]:
    names = ["LASI", "RASI", "SACR"]
    names += [s + p for s in "LR" for p in ("HJC", "KJC", "AJC", "KNE", "ANK", "HEE", "TOE")]
    if table == "dumas":
        names.append("LJC")
    if model == "full":
        names += ["CJC", "HV", "SUP", "CERV", "LFHD", "RFHD", "LBHD", "RBHD"]
        names += [s + p for s in "LR" for p in ("SJC", "EJC", "WJC", "HND", "ELB", "WRA", "WRB")]
    elif hat == "shoulders":
        names += ["LSHO", "RSHO"]
    return names


def segment_geometry(
    points: Mapping[str, np.ndarray],
    *,
    table: str = "dumas",
    sex: str = "male",
    model: str = "full",
    hat: str | None = "shoulders",
    marker_radius_m: float = DEFAULT_MARKER_DIAMETER_M / 2,
    vertical: np.ndarray | None = None,
) -> dict[str, SegmentGeometry]:
    """Segment origins, axes and lengths from named points (each (n, 3) m, lab frame).

    Points: the pelvis markers LASI, RASI, SACR; per side (prefix L/R) HJC, KJC, AJC and the
    markers KNE, ANK, HEE, TOE; Dumas also LJC. ``model="full"`` adds CJC, HV (head vertex), SUP
    and CERV (skin points under CLAV and C7), LFHD, RFHD, LBHD, RBHD and per side SJC, EJC, WJC,
    HND (hand centre) and the markers ELB, WRA, WRB. ``model="lower+hat"`` with
    ``hat="shoulders"`` adds LSHO and RSHO: the HAT axis points from its origin (Dumas LJC, de Leva
    mid-HJC) to the mid-shoulder markers and its length is their median distance. ``hat="pelvis"``
    keeps the HAT upright along ``vertical`` (a lab-frame unit vector; None: the lab axis nearest
    to the trial-mean mid-ankle -> mid-ASIS direction), sized by the thigh + shank length.
    ``marker_radius_m`` moves ANK and HEE onto the skin for de Leva's LMAL and HEEL. The rightward
    reference of each limb frame is the lateral marker minus the joint centre (right) or its
    opposite (left); see the module docstring.
    """
    tab = load_table(table, sex)
    missing = [n for n in _required_points(tab.name, model, hat) if n not in points]
    if missing:
        raise ComfusionError(f"segment geometry needs the points {', '.join(missing)}")
    p = {key: np.asarray(value, dtype=float) for key, value in points.items()}
    dumas = tab.name == "dumas"
    rows = _ROWS[tab.name]
    result: dict[str, SegmentGeometry] = {}

    def add(name: str, side: str, origin, axes, length) -> None:
        base = name[:-2] if name.endswith(("_l", "_r")) else name
        result[name] = SegmentGeometry(name, rows[base], side, origin, axes, length)

    def limb(name, side, proximal, distal, right) -> None:
        # Dumas: origin proximal, Y distal->proximal; de Leva: Y proximal->distal.
        y = proximal - distal if dumas else distal - proximal
        add(name, side, proximal, _frame_from_y(y, right), _norm(distal - proximal))

    asis_mid, pelvis = pelvis_axes(p["LASI"], p["RASI"], p["SACR"])
    midh = _mid(p["LHJC"], p["RHJC"])
    if model == "full":
        head_right = _mid(p["RFHD"], p["RBHD"]) - _mid(p["LFHD"], p["LBHD"])
        if dumas:
            cjc, ljc = p["CJC"], p["LJC"]
            head_axes = _frame_from_y(p["HV"] - cjc, head_right)
            add("head_neck", "right", cjc, head_axes, _norm(p["HV"] - cjc))
            y_torso = _unit(cjc - ljc)
            z_torso = _unit(np.cross(p["SUP"] - ljc, cjc - ljc))
            torso_axes = _axes(np.cross(y_torso, z_torso), y_torso, z_torso)
            add("torso", "right", cjc, torso_axes, _norm(cjc - ljc))
        else:
            head_axes = _frame_from_y(p["CERV"] - p["HV"], head_right)
            add("head_neck", "right", p["HV"], head_axes, _norm(p["CERV"] - p["HV"]))
            trunk_axes = _frame_from_y(midh - p["SUP"], pelvis[..., 2])
            add("trunk", "right", p["SUP"], trunk_axes, _norm(midh - p["SUP"]))
    if dumas:
        # Pelvis length: LJC to mid-HJC projected on the sagittal (X, Y) plane.
        to_midh = midh - p["LJC"]
        sagittal = np.hypot(_dot(to_midh, pelvis[..., 0]), _dot(to_midh, pelvis[..., 1]))
        add("pelvis", "right", p["LJC"], pelvis, sagittal)
    if model != "full":
        params = hat_parameters(tab.name, tab.sex)
        origin = p["LJC"] if dumas else midh
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN trial: NaN size
            if hat == "shoulders":
                # Axis and size from the shoulder markers (nominally level with CJC / SUPR).
                towards = _mid(p["LSHO"], p["RSHO"]) - origin
                y_hat = _unit(towards)
                size = np.nanmedian(_norm(towards))
            else:
                # Upright along the lab vertical; size from the thigh + shank length.
                if vertical is None:
                    up = _lab_vertical(asis_mid - _mid(p["LAJC"], p["RAJC"]))
                else:
                    up = _unit(np.asarray(vertical, dtype=float))
                y_hat = np.broadcast_to(up, origin.shape)
                legs = sum(
                    _norm(p[s + "HJC"] - p[s + "KJC"]) + _norm(p[s + "KJC"] - p[s + "AJC"])
                    for s in "LR"
                )
                size = np.nanmedian(legs) / 2.0 / params.scale_reference_m
                size *= params.reference_length_m
        x_pelvis = pelvis[..., 0]
        x_hat = _unit(x_pelvis - _dot(x_pelvis, y_hat)[..., None] * y_hat)
        length = np.full(origin.shape[:-1], size)
        add("hat", "right", origin, _axes(x_hat, y_hat, np.cross(x_hat, y_hat)), length)

    limbs = _LIMBS_FULL if model == "full" else _LIMBS_LOWER
    for prefix, suffix, sign, side in _SIDES:
        q = {key[1:]: value for key, value in p.items() if key.startswith(prefix)}
        knee_right = sign * (q["KNE"] - q["KJC"])
        ankle_right = sign * (q["ANK"] - q["AJC"])
        for part in limbs:
            name = f"{part}_{suffix}"
            if part == "arm":
                limb(name, side, q["SJC"], q["EJC"], sign * (q["ELB"] - q["EJC"]))
            elif part == "forearm":
                limb(name, side, q["EJC"], q["WJC"], sign * (q["WRA"] - q["WRB"]))
            elif part == "hand":
                limb(name, side, q["WJC"], q["HND"], sign * (q["WRA"] - q["WRB"]))
            elif part == "thigh":
                limb(name, side, q["HJC"], q["KJC"], knee_right)
            elif part == "leg":
                distal = q["AJC"]
                if not dumas:  # de Leva's shank ends at the lateral malleolus (LMAL)
                    distal = q["ANK"] - marker_radius_m * _unit(q["ANK"] - q["AJC"])
                limb(name, side, q["KJC"], distal, ankle_right)
            else:  # foot
                forward = _unit(q["TOE"] - q["HEE"])
                if dumas:
                    y_foot = _unit(np.cross(ankle_right, forward))
                    axes = _axes(forward, y_foot, np.cross(forward, y_foot))
                    add(name, side, q["AJC"], axes, _norm(q["TOE"] - q["AJC"]))
                else:
                    heel = q["HEE"] + marker_radius_m * forward
                    tip = heel + (q["TOE"] - heel) / _TOE_FOOT_FRACTION
                    limb(name, side, heel, tip, ankle_right)
    order = ["head_neck", "torso", "trunk", "hat", "pelvis"]
    order += [f"{part}_{side}" for part in _LIMBS_FULL for side in "lr"]
    return {name: result[name] for name in order if name in result}


# --------------------------------------------------------------------------------------------
# Subject dimensions and joint centres from landmarks


@dataclass
class _Dimensions:
    radius: float
    pelvic_width: float
    pelvic_depth: float
    leg_length: dict[str, float]  # per side "L"/"R"
    leg_length_measured: bool
    values: dict[str, float]  # per-side widths etc. by PiG name, e.g. "LKneeWidth"
    notes: list[str]


def _median_distance(a: np.ndarray, b: np.ndarray) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmedian(_norm(a - b)))


def _dimensions(
    measurements: Mapping[str, float], lm: Mapping[str, np.ndarray], ms: MarkerSet, hip: str
) -> _Dimensions:
    notes: list[str] = []

    def measured(key: str) -> float | None:
        value = measurements.get(key)
        if value is None or not math.isfinite(value) or value <= 0:
            return None
        return float(value)

    diameter = measured("MarkerDiameter")
    if diameter is None:
        diameter = DEFAULT_MARKER_DIAMETER_M
        notes.append(f"MarkerDiameter not in the file: {1000 * diameter:.0f} mm assumed")
    width = measured("InterAsisDistance")
    if width is None:
        width = _median_distance(lm["RASI"], lm["LASI"])
        notes.append(
            f"InterAsisDistance not in the file: {width:.3f} m, the median ASIS-marker distance"
        )
    depth = _median_distance(_mid(lm["LASI"], lm["RASI"]), lm["SACR"])

    leg: dict[str, float] = {}
    leg_measured = False
    for side, other in (("L", "R"), ("R", "L")):
        value = measured(f"{side}LegLength")
        if value is not None:
            leg_measured = True
        elif (value := measured(f"{other}LegLength")) is not None:
            leg_measured = True
            notes.append(f"{side}LegLength not in the file: {other}LegLength used")
        else:
            value = _median_distance(lm[side + "ASI"], lm[side + "KNE"]) + _median_distance(
                lm[side + "KNE"], lm[side + "ANK"]
            )
            notes.append(
                f"{side}LegLength not in the file: {value:.3f} m from the markers "
                "(median ASI-KNE plus KNE-ANK distance)"
            )
        leg[side] = value

    keys: list[str] = []
    if ms.knee == "chord":
        keys.append("KneeWidth")
    if ms.ankle == "chord":
        keys.append("AnkleWidth")
    if ms.model == "full":
        keys += ["ShoulderOffset", "ElbowWidth", "WristWidth", "HandThickness"]
    values: dict[str, float] = {}
    for key in keys:
        for side, other in (("L", "R"), ("R", "L")):
            value = measured(side + key)
            if value is None and (value := measured(other + key)) is not None:
                notes.append(f"{side}{key} not in the file: {other}{key} used")
            if value is None:
                value = FALLBACK_WIDTH_RATIOS[key] * leg[side]
                notes.append(
                    f"{side}{key} not in the file: {1000 * value:.0f} mm = "
                    f"{FALLBACK_WIDTH_RATIOS[key]} x {side}LegLength"
                )
            values[side + key] = value
    if ms.knee == "chord" or ms.ankle == "chord":
        twists = []
        for key, rule in (("ThighRotation", ms.knee), ("ShankRotation", ms.ankle)):
            for side in "LR":
                value = measurements.get(side + key)
                if rule == "chord" and value is not None and math.isfinite(value) and value != 0:
                    values[side + key] = float(value)
                    twists.append(f"{side}{key} {math.degrees(value):+.1f} deg")
        if twists:
            notes.append(
                "Plug-in Gait wand rotation offsets from the file applied (wand turned about the "
                "segment's long axis before the chord function): " + ", ".join(twists)
            )
    if hip == "davis":
        for side, other in (("L", "R"), ("R", "L")):
            key = "AsisTrocanterDistance"
            value = measured(side + key) or measured(other + key)
            if value is None:
                value = 0.1288 * leg[side] - 0.04856
                notes.append(
                    f"{side}{key} not in the file: {1000 * value:.0f} mm = 0.1288 x LegLength "
                    "- 48.56 mm (Plug-in Gait)"
                )
            values[side + key] = value
    return _Dimensions(diameter / 2, width, depth, leg, leg_measured, values, notes)


def _joint_centres(
    lm: Mapping[str, np.ndarray], ms: MarkerSet, dims: _Dimensions, hip: str, sex: str
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Joint centres and derived points from landmark trajectories (all (n, 3) m)."""
    r = dims.radius
    notes: list[str] = []
    points: dict[str, np.ndarray] = dict(lm)
    mean_leg = 0.5 * (dims.leg_length["L"] + dims.leg_length["R"])
    if hip == "harrington":
        leg = mean_leg if dims.leg_length_measured else None
        form = "pelvic width, depth and leg length" if leg else "pelvic width and depth"
        notes.append(f"hip joint centres: Harrington et al. 2007 regression ({form} form)")
        trochanter = None
    else:
        leg = mean_leg
        notes.append("hip joint centres: Davis et al. 1991 (Plug-in Gait) regression")
        trochanter = (dims.values["LAsisTrocanterDistance"], dims.values["RAsisTrocanterDistance"])
    points["LHJC"], points["RHJC"] = hip_joint_centres(
        lm["LASI"],
        lm["RASI"],
        lm["SACR"],
        method=hip,
        pelvic_width_m=dims.pelvic_width,
        pelvic_depth_m=dims.pelvic_depth,
        leg_length_m=leg,
        marker_radius_m=r,
        asis_trochanter_m=trochanter,
    )
    points["LJC"] = lumbar_joint_centre(
        lm["LASI"], lm["RASI"], lm["SACR"], sex=sex, pelvic_width_m=dims.pelvic_width
    )
    _, pelvis = pelvis_axes(lm["LASI"], lm["RASI"], lm["SACR"])
    lm = dict(lm)
    for s, sign in (("L", -1.0), ("R", 1.0)):
        for joint, lateral, medial in (("knee", "KNE", "KNM"), ("ankle", "ANK", "ANM")):
            if getattr(ms, joint) != "midpoint":
                continue
            # The lateral marker must lie on the body's outer side; swapped labels would turn
            # the segment frame by 180 degrees about its long axis.
            outward = sign * _dot(lm[s + lateral] - lm[s + medial], pelvis[..., 2])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                inside = np.nanmedian(outward) < 0
            if inside:
                lm[s + lateral], lm[s + medial] = lm[s + medial], lm[s + lateral]
                message = (
                    f"{s}{lateral} and {s}{medial} were swapped: the marker mapped as lateral "
                    "lies medially"
                )
                notes.append(message)
                warnings.warn(message, DataWarning, stacklevel=3)
                points[s + lateral], points[s + medial] = lm[s + lateral], lm[s + medial]
        if ms.knee == "chord":
            offset = dims.values[s + "KneeWidth"] / 2 + r
            twist = sign * dims.values.get(s + "ThighRotation", 0.0)
            points[s + "KJC"] = _chord_with_wand_offset(
                points[s + "HJC"], lm[s + "THI"], lm[s + "KNE"], offset, twist
            )
        else:
            points[s + "KJC"] = _mid(lm[s + "KNE"], lm[s + "KNM"])
        if ms.ankle == "chord":
            offset = dims.values[s + "AnkleWidth"] / 2 + r
            twist = sign * dims.values.get(s + "ShankRotation", 0.0)
            points[s + "AJC"] = _chord_with_wand_offset(
                points[s + "KJC"], lm[s + "TIB"], lm[s + "ANK"], offset, twist
            )
        else:
            points[s + "AJC"] = _mid(lm[s + "ANK"], lm[s + "ANM"])
    if ms.model != "full":
        return points, notes

    # Plug-in Gait thorax: its origin and sagittal plane serve the shoulder and cervical centres.
    down = _unit(_mid(lm["STRN"], lm["T10"]) - _mid(lm["CLAV"], lm["C7"]))
    forward = _mid(lm["CLAV"], lm["STRN"]) - _mid(lm["C7"], lm["T10"])
    leftward = _unit(np.cross(down, forward))
    forward = np.cross(leftward, down)
    thorax_origin = lm["CLAV"] - r * forward
    points["CJC"], points["SUP"], points["CERV"] = _cervical_joint_centre(
        lm["C7"], lm["CLAV"], -down, r, sex
    )
    points["HV"], _ = _head_vertex(lm["LFHD"], lm["RFHD"], lm["LBHD"], lm["RBHD"])
    for s, sign in (("L", -1.0), ("R", 1.0)):
        sho, elb, wra, wrb, fin = (lm[s + k] for k in ("SHO", "ELB", "WRA", "WRB", "FIN"))
        wand = thorax_origin + sign * _unit(np.cross(sho - thorax_origin, forward))
        sjc = chord_joint_centre(thorax_origin, wand, sho, dims.values[s + "ShoulderOffset"] + r)
        wri = _mid(wra, wrb)
        lateral = -sign * _unit(np.cross(sjc - elb, wri - elb))
        ejc = chord_joint_centre(sjc, elb + lateral, elb, dims.values[s + "ElbowWidth"] / 2 + r)
        palmar = sign * _unit(np.cross(ejc - wri, wra - wrb))
        wjc = wri + (dims.values[s + "WristWidth"] / 2 + r) * palmar
        hnd = chord_joint_centre(wjc, wri, fin, dims.values[s + "HandThickness"] / 2 + r)
        points.update({s + "SJC": sjc, s + "EJC": ejc, s + "WJC": wjc, s + "HND": hnd})
    return points, notes


# --------------------------------------------------------------------------------------------
# The pipeline


def _resolve_markers(trial, ms: MarkerSet) -> dict[str, tuple[int, ...]]:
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


def compute_kinematic_com(
    trial,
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
    tab = load_table(table, sex)
    ms = detect_markerset(trial.labels) if markerset is None else load_markerset(markerset)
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

    sources = _resolve_markers(trial, ms)
    used = sorted({i for indices in sources.values() for i in indices})
    filled: dict[int, np.ndarray] = {}
    gaps: list[GapRecord] = []
    for index in used:
        filled[index], runs = fill_gaps(trial.points[:, index, :], max_gap_frames)
        label = trial.labels[index]
        gaps += [
            GapRecord(label, trial.first_frame + a, trial.first_frame + b, f) for a, b, f in runs
        ]
    landmarks = {
        landmark: np.mean([filled[i] for i in indices], axis=0)
        for landmark, indices in sources.items()
    }
    dims = _dimensions(trial.subject.measurements, landmarks, ms, hip)
    points, rule_notes = _joint_centres(landmarks, ms, dims, hip, tab.sex)
    geometry = segment_geometry(
        points,
        table=tab.name,
        sex=tab.sex,
        model=ms.model,
        hat=ms.hat,
        marker_radius_m=dims.radius,
        vertical=vertical,
    )
    names = tuple(geometry)
    per_segment = np.stack([segment_com(geometry[name], tab) for name in names], axis=1)
    fractions = segment_mass_fractions(names, tab.name, tab.sex)
    com = whole_body_com(per_segment, fractions)
    every_marker = np.all([np.isfinite(filled[i]).all(axis=1) for i in used], axis=0)
    valid = every_marker & np.isfinite(com).all(axis=1)
    com[~valid] = np.nan

    notes = [f"marker set {ms.name}: {ms.description}", f"table: {tab.citation}"]
    notes += dims.notes + rule_notes
    notes += _model_notes(tab, ms, sex)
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
        warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=2)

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


def _model_notes(tab: AnthropometricTable, ms: MarkerSet, sex: str) -> list[str]:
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
                f"+ {_HEAD_VERTEX_RATIO} x front-back head-marker distance up the head axis; "
                "SUP = CLAV on the skin; MIDMH25 = Plug-in Gait hand centre; MIDMH15 = TOE; "
                "foot X axis along HEE->TOE"
            )
        else:
            notes.append(
                "de Leva endpoints from Plug-in Gait markers: head & neck by the alternative "
                "VERT-CERV row (no marker near the gonion); VERT = head-marker centroid + "
                f"{_HEAD_VERTEX_RATIO} x front-back head-marker distance; SUPR = CLAV and CERV = "
                "C7 on the skin; MET3 = Plug-in Gait hand centre; LMAL = ANK on the skin; "
                f"HEEL = HEE on the skin; TTIP extrapolated with TOE at {_TOE_FOOT_FRACTION} of "
                "the foot length"
            )
    else:
        params = hat_parameters(tab.name, tab.sex)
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
