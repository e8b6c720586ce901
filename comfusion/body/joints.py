"""Joint centres from landmarks: the published rules, the subject's dimensions and their fallbacks.

Owns the hip (Harrington et al. 2007, default, or Davis et al. 1991), lumbar (LJC, Dumas &
Wojtusch 2018) and cervical (CJC, Dumas et al. 2007) regressions, the knee/ankle rules (the
Plug-in Gait chord function or the epicondyle/malleolus midpoint), the Plug-in Gait shoulder,
elbow, wrist and hand rules, the head vertex and the skin points SUP/CERV under CLAV and C7 (see
:mod:`comfusion.body.segments` for how the tables use them), and the subject measurements these
rules need: read from the C3D PROCESSING group, else the documented fallbacks
(:data:`DEFAULT_MARKER_DIAMETER_M`, :data:`FALLBACK_WIDTH_RATIOS`, pelvic width and leg length
from the markers), each fallback named in a note.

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

Units and frames: points (n, 3) or (..., 3) in metres, lab frame of the file; measurements in
metres (and radians for the wand rotations), as the reader gives them; the regressions are
evaluated in millimetres internally, as published.

May import: :mod:`.geometry`, :mod:`.markersets` (the MarkerSet type), ``comfusion.errors``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from comfusion.body.geometry import (
    chord_joint_centre,
    chord_with_wand_offset,
    dot,
    mid,
    norm,
    pelvis_axes,
    unit,
)
from comfusion.body.markersets import MarkerSet
from comfusion.errors import ComfusionError, DataWarning

__all__ = [
    "DEFAULT_MARKER_DIAMETER_M",
    "FALLBACK_WIDTH_RATIOS",
    "HEAD_VERTEX_RATIO",
    "SubjectDimensions",
    "hip_joint_centres",
    "joint_centres",
    "lumbar_joint_centre",
    "subject_dimensions",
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
#: Head vertex above the head-marker centroid, as a multiple of the front-back marker distance.
HEAD_VERTEX_RATIO = 0.45

# Dumas & Wojtusch 2018 lumbar joint centre, fractions of the pelvic width, ISB pelvis axes from
# mid-ASIS (MOISSENET and COM_PKG agree; OpenMA's Lyon model gives the same within 1.5 % PW).
_LJC = {"male": (-0.335, -0.032, 0.0), "female": (-0.340, 0.049, 0.0)}
# Dumas et al. 2007 cervical joint centre: angle above C7->SUP and fraction of the thorax width.
_CJC = {"male": (math.radians(8.0), 0.55), "female": (math.radians(14.0), 0.53)}
# Davis et al. 1991 (as published; Vicon's Plug-in Gait uses theta = 0.5 rad, about 0.3 mm apart).
_DAVIS_THETA = math.radians(28.4)
_DAVIS_BETA = math.radians(18.0)

_SIGNS = (("L", -1.0), ("R", 1.0))


# --------------------------------------------------------------------------------------------
# Joint-centre rules (pure, vectorised)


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
    width = norm(rasi - lasi) if pelvic_width_m is None else np.asarray(pelvic_width_m)
    depth = norm(origin - sacr) if pelvic_depth_m is None else np.asarray(pelvic_depth_m)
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
        local = _davis_offsets_mm(pw, leg_length_m, marker_radius_m, asis_trochanter_m)
    else:
        raise ComfusionError(f"unknown hip-joint-centre rule {method!r}; use harrington or davis")
    centres = []
    for x, y, z in local:
        offset = np.stack(np.broadcast_arrays(x, y, z), axis=-1) / 1000.0
        centres.append(origin + np.einsum("...ij,...j->...i", axes, offset))
    return centres[0], centres[1]


def _davis_offsets_mm(
    pw: np.ndarray,
    leg_length_m: float,
    marker_radius_m: float,
    asis_trochanter_m: tuple[float, float] | float | None,
) -> list[tuple]:
    """Davis et al. 1991 hip centres (left, right) in the pelvis axes from mid-ASIS, mm."""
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
        x = chord * math.cos(_DAVIS_THETA) * math.sin(_DAVIS_BETA) - (x_dis + radius) * math.cos(
            _DAVIS_BETA
        )
        up = -chord * math.cos(_DAVIS_THETA) * math.cos(_DAVIS_BETA) - (x_dis + radius) * (
            math.sin(_DAVIS_BETA)
        )
        lateral = pw / 2.0 - chord * math.sin(_DAVIS_THETA)
        local.append((x, up, sign * lateral))
    return local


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
        norm(np.asarray(rasi, float) - np.asarray(lasi, float))
        if pelvic_width_m is None
        else np.asarray(pelvic_width_m)
    )
    fraction = np.asarray(_LJC[sex])
    return origin + width[..., None] * np.einsum("...ij,j->...i", axes, fraction)


def _cervical_joint_centre(
    c7: np.ndarray, clav: np.ndarray, up: np.ndarray, radius: float, sex: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CJC, SUP and CERV (skin points under CLAV and C7) by Dumas et al. 2007."""
    along = unit(clav - c7)
    cerv = c7 + radius * along
    sup = clav - radius * along
    width = norm(sup - cerv)[..., None]
    upward = unit(up - dot(up, along)[..., None] * along)  # in the sagittal plane
    angle, fraction = _CJC[sex]
    cjc = cerv + fraction * width * (math.cos(angle) * along + math.sin(angle) * upward)
    return cjc, sup, cerv


def _head_vertex(lfhd, rfhd, lbhd, rbhd) -> tuple[np.ndarray, np.ndarray]:
    """Head vertex estimate and the head's rightward vector from the four head markers."""
    front, back = mid(lfhd, rfhd), mid(lbhd, rbhd)
    right = mid(rfhd, rbhd) - mid(lfhd, lbhd)
    forward = front - back
    up = unit(np.cross(right, forward))
    centre = 0.25 * (lfhd + rfhd + lbhd + rbhd)
    vertex = centre + HEAD_VERTEX_RATIO * norm(forward)[..., None] * up
    return vertex, right


# --------------------------------------------------------------------------------------------
# Subject dimensions: measurements from the file, else documented fallbacks


@dataclass
class SubjectDimensions:
    """The subject measurements the rules use (m; rotations in rad) and how each was obtained.

    ``values`` holds the per-side widths etc. by Plug-in Gait name, e.g. "LKneeWidth";
    ``notes`` names every fallback used.
    """

    radius: float
    pelvic_width: float
    pelvic_depth: float
    leg_length: dict[str, float]  # per side "L"/"R"
    leg_length_measured: bool
    values: dict[str, float]
    notes: list[str]


def _median_distance(a: np.ndarray, b: np.ndarray) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmedian(norm(a - b)))


def _measured(measurements: Mapping[str, float], key: str) -> float | None:
    """A positive, finite measurement from the file, else None."""
    value = measurements.get(key)
    if value is None or not math.isfinite(value) or value <= 0:
        return None
    return float(value)


def subject_dimensions(
    measurements: Mapping[str, float], lm: Mapping[str, np.ndarray], ms: MarkerSet, hip: str
) -> SubjectDimensions:
    """Marker radius, pelvic width and depth, leg lengths and the widths the rules of ``ms`` and
    ``hip`` need, from ``measurements`` (the trial's PROCESSING values, m) or the fallbacks."""
    notes: list[str] = []
    diameter = _measured(measurements, "MarkerDiameter")
    if diameter is None:
        diameter = DEFAULT_MARKER_DIAMETER_M
        notes.append(f"MarkerDiameter not in the file: {1000 * diameter:.0f} mm assumed")
    width = _measured(measurements, "InterAsisDistance")
    if width is None:
        width = _median_distance(lm["RASI"], lm["LASI"])
        notes.append(
            f"InterAsisDistance not in the file: {width:.3f} m, the median ASIS-marker distance"
        )
    depth = _median_distance(mid(lm["LASI"], lm["RASI"]), lm["SACR"])
    leg, leg_measured = _leg_lengths(measurements, lm, notes)
    values = _widths(measurements, ms, leg, notes)
    values.update(_wand_rotations(measurements, ms, notes))
    if hip == "davis":
        values.update(_asis_trochanter_distances(measurements, leg, notes))
    return SubjectDimensions(diameter / 2, width, depth, leg, leg_measured, values, notes)


def _leg_lengths(
    measurements: Mapping[str, float], lm: Mapping[str, np.ndarray], notes: list[str]
) -> tuple[dict[str, float], bool]:
    """Leg length per side: the file's, the other side's, else ASI-KNE + KNE-ANK."""
    leg: dict[str, float] = {}
    leg_measured = False
    for side, other in (("L", "R"), ("R", "L")):
        value = _measured(measurements, f"{side}LegLength")
        if value is not None:
            leg_measured = True
        elif (value := _measured(measurements, f"{other}LegLength")) is not None:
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
    return leg, leg_measured


def _widths(
    measurements: Mapping[str, float],
    ms: MarkerSet,
    leg: Mapping[str, float],
    notes: list[str],
) -> dict[str, float]:
    """Joint widths the chord and upper-limb rules need: the file's, the other side's, else
    :data:`FALLBACK_WIDTH_RATIOS` x leg length."""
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
            value = _measured(measurements, side + key)
            if value is None and (value := _measured(measurements, other + key)) is not None:
                notes.append(f"{side}{key} not in the file: {other}{key} used")
            if value is None:
                value = FALLBACK_WIDTH_RATIOS[key] * leg[side]
                notes.append(
                    f"{side}{key} not in the file: {1000 * value:.0f} mm = "
                    f"{FALLBACK_WIDTH_RATIOS[key]} x {side}LegLength"
                )
            values[side + key] = value
    return values


def _wand_rotations(
    measurements: Mapping[str, float], ms: MarkerSet, notes: list[str]
) -> dict[str, float]:
    """The file's non-zero ThighRotation/ShankRotation (rad) for the chord rules in use."""
    values: dict[str, float] = {}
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
    return values


def _asis_trochanter_distances(
    measurements: Mapping[str, float], leg: Mapping[str, float], notes: list[str]
) -> dict[str, float]:
    """ASIS-trochanter distance per side for the Davis rule: the file's, the other side's, else
    0.1288 x leg length - 48.56 mm."""
    values: dict[str, float] = {}
    for side, other in (("L", "R"), ("R", "L")):
        key = "AsisTrocanterDistance"
        value = _measured(measurements, side + key) or _measured(measurements, other + key)
        if value is None:
            value = 0.1288 * leg[side] - 0.04856
            notes.append(
                f"{side}{key} not in the file: {1000 * value:.0f} mm = 0.1288 x LegLength "
                "- 48.56 mm (Plug-in Gait)"
            )
        values[side + key] = value
    return values


# --------------------------------------------------------------------------------------------
# Joint centres of a trial


def joint_centres(
    lm: Mapping[str, np.ndarray], ms: MarkerSet, dims: SubjectDimensions, hip: str, sex: str
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Joint centres and derived points from landmark trajectories (all (n, 3) m).

    Returns the landmarks (lateral/medial markers swapped where the labels were) followed by
    LHJC, RHJC, LJC, the knee and ankle centres per side and, for ``ms.model == "full"``, CJC,
    SUP, CERV, HV and per side SJC, EJC, WJC, HND; and the notes naming the rules used. A
    DataWarning (attributed to the caller of the caller) names each swapped marker pair.
    """
    notes: list[str] = []
    points: dict[str, np.ndarray] = dict(lm)
    points.update(_hip_and_lumbar_centres(lm, dims, hip, sex, notes))
    _, pelvis = pelvis_axes(lm["LASI"], lm["RASI"], lm["SACR"])
    lm = dict(lm)
    for s, sign in _SIGNS:
        _correct_swapped_markers(lm, points, ms, s, sign, pelvis[..., 2], notes)
        points[s + "KJC"], points[s + "AJC"] = _knee_and_ankle_centres(lm, points, ms, dims, s)
    if ms.model != "full":
        return points, notes

    r = dims.radius
    # Plug-in Gait thorax: its origin and sagittal plane serve the shoulder and cervical centres.
    down = unit(mid(lm["STRN"], lm["T10"]) - mid(lm["CLAV"], lm["C7"]))
    forward = mid(lm["CLAV"], lm["STRN"]) - mid(lm["C7"], lm["T10"])
    leftward = unit(np.cross(down, forward))
    forward = np.cross(leftward, down)
    thorax_origin = lm["CLAV"] - r * forward
    points["CJC"], points["SUP"], points["CERV"] = _cervical_joint_centre(
        lm["C7"], lm["CLAV"], -down, r, sex
    )
    points["HV"], _ = _head_vertex(lm["LFHD"], lm["RFHD"], lm["LBHD"], lm["RBHD"])
    for s, sign in _SIGNS:
        points.update(_upper_limb_centres(lm, dims, s, sign, thorax_origin, forward))
    return points, notes


def _hip_and_lumbar_centres(
    lm: Mapping[str, np.ndarray], dims: SubjectDimensions, hip: str, sex: str, notes: list[str]
) -> dict[str, np.ndarray]:
    """LHJC and RHJC by the ``hip`` rule, LJC by Dumas & Wojtusch 2018."""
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
    centres: dict[str, np.ndarray] = {}
    centres["LHJC"], centres["RHJC"] = hip_joint_centres(
        lm["LASI"],
        lm["RASI"],
        lm["SACR"],
        method=hip,
        pelvic_width_m=dims.pelvic_width,
        pelvic_depth_m=dims.pelvic_depth,
        leg_length_m=leg,
        marker_radius_m=dims.radius,
        asis_trochanter_m=trochanter,
    )
    centres["LJC"] = lumbar_joint_centre(
        lm["LASI"], lm["RASI"], lm["SACR"], sex=sex, pelvic_width_m=dims.pelvic_width
    )
    return centres


def _correct_swapped_markers(
    lm: dict[str, np.ndarray],
    points: dict[str, np.ndarray],
    ms: MarkerSet,
    s: str,
    sign: float,
    rightward: np.ndarray,
    notes: list[str],
) -> None:
    """Swap side ``s``'s lateral and medial knee/ankle markers (midpoint rules) in ``lm`` and
    ``points`` when the lateral one lies medially; ``sign`` x ``rightward`` (the pelvis Z axis)
    points away from the body on that side."""
    for joint, lateral, medial in (("knee", "KNE", "KNM"), ("ankle", "ANK", "ANM")):
        if getattr(ms, joint) != "midpoint":
            continue
        # The lateral marker must lie on the body's outer side; swapped labels would turn
        # the segment frame by 180 degrees about its long axis.
        outward = sign * dot(lm[s + lateral] - lm[s + medial], rightward)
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
            # attributed to the caller of compute_kinematic_com (this <- joint_centres <- it)
            warnings.warn(message, DataWarning, stacklevel=4)
            points[s + lateral], points[s + medial] = lm[s + lateral], lm[s + medial]


def _knee_and_ankle_centres(
    lm: Mapping[str, np.ndarray],
    points: Mapping[str, np.ndarray],
    ms: MarkerSet,
    dims: SubjectDimensions,
    s: str,
) -> tuple[np.ndarray, np.ndarray]:
    """KJC and AJC of side ``s`` by the chord function (with the wand rotation) or midpoint."""
    r = dims.radius
    sign = -1.0 if s == "L" else 1.0
    if ms.knee == "chord":
        offset = dims.values[s + "KneeWidth"] / 2 + r
        twist = sign * dims.values.get(s + "ThighRotation", 0.0)
        kjc = chord_with_wand_offset(points[s + "HJC"], lm[s + "THI"], lm[s + "KNE"], offset, twist)
    else:
        kjc = mid(lm[s + "KNE"], lm[s + "KNM"])
    if ms.ankle == "chord":
        offset = dims.values[s + "AnkleWidth"] / 2 + r
        twist = sign * dims.values.get(s + "ShankRotation", 0.0)
        ajc = chord_with_wand_offset(kjc, lm[s + "TIB"], lm[s + "ANK"], offset, twist)
    else:
        ajc = mid(lm[s + "ANK"], lm[s + "ANM"])
    return kjc, ajc


def _upper_limb_centres(
    lm: Mapping[str, np.ndarray],
    dims: SubjectDimensions,
    s: str,
    sign: float,
    thorax_origin: np.ndarray,
    forward: np.ndarray,
) -> dict[str, np.ndarray]:
    """SJC, EJC, WJC and HND of side ``s`` (sign -1 left, +1 right) by the Plug-in Gait rules."""
    r = dims.radius
    sho, elb, wra, wrb, fin = (lm[s + k] for k in ("SHO", "ELB", "WRA", "WRB", "FIN"))
    wand = thorax_origin + sign * unit(np.cross(sho - thorax_origin, forward))
    sjc = chord_joint_centre(thorax_origin, wand, sho, dims.values[s + "ShoulderOffset"] + r)
    wri = mid(wra, wrb)
    lateral = -sign * unit(np.cross(sjc - elb, wri - elb))
    ejc = chord_joint_centre(sjc, elb + lateral, elb, dims.values[s + "ElbowWidth"] / 2 + r)
    palmar = sign * unit(np.cross(ejc - wri, wra - wrb))
    wjc = wri + (dims.values[s + "WristWidth"] / 2 + r) * palmar
    hnd = chord_joint_centre(wjc, wri, fin, dims.values[s + "HandThickness"] / 2 + r)
    return {s + "SJC": sjc, s + "EJC": ejc, s + "WJC": wjc, s + "HND": hnd}
