"""Joint centres from landmarks: the published rules and the fallbacks of sets that lack a landmark.

Owns the hip (Harrington et al. 2007, default, or Davis et al. 1991), lumbar (LJC, Dumas &
Wojtusch 2018) and cervical (CJC, Dumas et al. 2007) regressions, the knee/ankle rules (the
Plug-in Gait chord function or the epicondyle/malleolus midpoint), the Plug-in Gait shoulder,
elbow, wrist and hand rules and their anatomical alternatives, the head vertex and the skin
points SUP/CERV under CLAV and C7 (see :mod:`comfusion.body.segments` for how the tables use
them). The subject dimensions the rules take (widths, leg length, marker radius, each fallback
named in a note) come from :mod:`comfusion.body.measurements`.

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

The anatomical rules and the fallbacks of marker sets that lack a landmark (each chosen per side
by :meth:`comfusion.body.markersets.MarkerSet.plan` and named in the notes):

* elbow ``midpoint``: EJC = mid(ELB, ELM); wrist ``styloids``: WJC = mid(WRA, WRB) (radial and
  ulnar styloid markers); wrist ``marker``: WJC = the one wrist marker WRI, and the forearm's
  lateral reference is the elbow axis (virtual WRA/WRB at WJC +- WristWidth/2 along it); hand
  ``metacarpals``: HND = mid(MH2, MH5) (the Dumas MIDMH25 itself); hand ``forearm``: HND = WJC +
  :data:`HAND_FOREARM_RATIO` (WJC - EJC), the hand in line with the forearm.
* ankle ``foot`` (no malleolus marker): AJC = HEE + a d u + b d w, with d and u the length and
  direction of HEE -> TOE, w the unit normal to u towards the knee centre in their plane, and
  (a, b) = :data:`ANKLE_IN_FOOT`; a virtual ANK is placed AnkleWidth/2 + r lateral of it (the
  shank's lateral reference and de Leva's LMAL).
* foot ``toe`` (no heel marker): a virtual HEE from AJC and TOE by the same foot geometry, the
  foot axis turned up from AJC -> TOE by atan(b / (1 - a)) (16 degrees).

Units and frames: points (n, 3) or (..., 3) in metres, lab frame of the file; measurements in
metres (and radians for the wand rotations), as the reader gives them; the regressions are
evaluated in millimetres internally, as published.

May import: :mod:`.geometry`, :mod:`.markersets` (the Plan type), :mod:`.measurements`,
``comfusion.errors``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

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
from comfusion.body.markersets import Plan
from comfusion.body.measurements import DEFAULT_MARKER_DIAMETER_M, SubjectDimensions
from comfusion.errors import ComfusionError, DataWarning

__all__ = [
    "ANKLE_IN_FOOT",
    "HAND_FOREARM_RATIO",
    "HEAD_VERTEX_RATIO",
    "hip_joint_centres",
    "joint_centres",
    "lumbar_joint_centre",
]

#: Head vertex above the head-marker centroid, as a multiple of the front-back marker distance.
HEAD_VERTEX_RATIO = 0.45
#: Ankle joint centre relative to the heel marker, as fractions of the heel-to-toe-marker distance:
#: along the heel -> toe line, and normal to it towards the knee. Medians of the Plug-in Gait
#: ankle centres of bzoo_HC030A05_walk and _static (0.30-0.34, 0.19-0.22) and the Cortex jump
#: (0.30-0.43, 0.14-0.20); a few cm off on a given foot, < 1 mm on the whole-body CoM.
ANKLE_IN_FOOT = (0.32, 0.20)
#: Hand length (WJC to the metacarpal heads) over forearm length: Dumas 2007 (80 / 253 mm male)
#: and de Leva 1996 (86.2 / 268.9 mm) both give 0.32.
HAND_FOREARM_RATIO = 0.32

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
# Joint centres of a trial


def joint_centres(
    lm: Mapping[str, np.ndarray], plan: Plan, dims: SubjectDimensions, hip: str, sex: str
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Joint centres and derived points from landmark trajectories (all (n, 3) m).

    Returns the landmarks (lateral/medial markers swapped where the labels were; virtual ANK,
    HEE, WRA, WRB where a fallback rule places them) followed by LHJC, RHJC, LJC, the knee and
    ankle centres per side and, for ``plan.model == "full"``, CJC, SUP, CERV, HV and per side
    SJC, EJC, WJC, HND; and the notes naming the rules used. A DataWarning (attributed to the
    caller of the caller) names each swapped marker pair.
    """
    notes: list[str] = []
    points: dict[str, np.ndarray] = dict(lm)
    points.update(_hip_and_lumbar_centres(lm, dims, hip, sex, notes))
    _, pelvis = pelvis_axes(lm["LASI"], lm["RASI"], lm["SACR"])
    lm = dict(lm)
    for s, sign in _SIGNS:
        _correct_swapped_markers(lm, points, plan, s, sign, pelvis[..., 2], notes)
        points.update(_leg_centres(lm, points, plan, dims, s, sign))
    if plan.model != "full":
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
        points.update(_upper_limb_centres(lm, plan, dims, s, sign, thorax_origin, forward))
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
    plan: Plan,
    s: str,
    sign: float,
    rightward: np.ndarray,
    notes: list[str],
) -> None:
    """Swap side ``s``'s lateral and medial knee/ankle markers (midpoint rules) in ``lm`` and
    ``points`` when the lateral one lies medially; ``sign`` x ``rightward`` (the pelvis Z axis)
    points away from the body on that side."""
    for joint, lateral, medial in (("knee", "KNE", "KNM"), ("ankle", "ANK", "ANM")):
        if plan.rule(joint, s) != "midpoint":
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


def _normal_towards(direction: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Unit component of ``target`` normal to the unit vector ``direction``."""
    return unit(target - dot(target, direction)[..., None] * direction)


def _leg_centres(
    lm: Mapping[str, np.ndarray],
    points: Mapping[str, np.ndarray],
    plan: Plan,
    dims: SubjectDimensions,
    s: str,
    sign: float,
) -> dict[str, np.ndarray]:
    """KJC and AJC of side ``s`` by the plan's rules, and the virtual ANK / HEE of the foot
    fallbacks."""
    r = dims.radius
    out: dict[str, np.ndarray] = {}
    if plan.rule("knee", s) == "chord":
        offset = dims.values[s + "KneeWidth"] / 2 + r
        twist = sign * dims.values.get(s + "ThighRotation", 0.0)
        kjc = chord_with_wand_offset(points[s + "HJC"], lm[s + "THI"], lm[s + "KNE"], offset, twist)
    else:
        kjc = mid(lm[s + "KNE"], lm[s + "KNM"])
    ankle = plan.rule("ankle", s)
    if ankle == "chord":
        offset = dims.values[s + "AnkleWidth"] / 2 + r
        twist = sign * dims.values.get(s + "ShankRotation", 0.0)
        ajc = chord_with_wand_offset(kjc, lm[s + "TIB"], lm[s + "ANK"], offset, twist)
    elif ankle == "midpoint":
        ajc = mid(lm[s + "ANK"], lm[s + "ANM"])
    else:  # "foot": no malleolus marker
        along, normal = ANKLE_IN_FOOT
        heel_to_toe = lm[s + "TOE"] - lm[s + "HEE"]
        length = norm(heel_to_toe)[..., None]
        u = unit(heel_to_toe)
        w = _normal_towards(u, kjc - lm[s + "HEE"])
        ajc = lm[s + "HEE"] + length * (along * u + normal * w)
        # The lateral malleolus, on the knee's flexion axis side, for the shank's frame.
        lateral = _normal_towards(unit(kjc - ajc), lm[s + "KNE"] - kjc)
        out[s + "ANK"] = ajc + (dims.values[s + "AnkleWidth"] / 2 + r) * lateral
    if plan.rule("foot", s) == "toe":  # no heel marker: the heel from the same foot geometry
        along, normal = ANKLE_IN_FOOT
        to_toe = lm[s + "TOE"] - ajc
        u0 = unit(to_toe)
        w0 = _normal_towards(u0, kjc - ajc)
        pitch = math.atan2(normal, 1.0 - along)
        u = math.cos(pitch) * u0 + math.sin(pitch) * w0
        w = -math.sin(pitch) * u0 + math.cos(pitch) * w0
        length = norm(to_toe)[..., None] / math.hypot(1.0 - along, normal)
        out[s + "HEE"] = ajc - length * (along * u + normal * w)
    out[s + "KJC"], out[s + "AJC"] = kjc, ajc
    return out


def _upper_limb_centres(
    lm: Mapping[str, np.ndarray],
    plan: Plan,
    dims: SubjectDimensions,
    s: str,
    sign: float,
    thorax_origin: np.ndarray,
    forward: np.ndarray,
) -> dict[str, np.ndarray]:
    """SJC, EJC, WJC and HND of side ``s`` (sign -1 left, +1 right) by the plan's rules (the
    Plug-in Gait ones by default), and the virtual WRA/WRB of the one-marker wrist."""
    r = dims.radius
    out: dict[str, np.ndarray] = {}
    sho, elb = lm[s + "SHO"], lm[s + "ELB"]
    wand = thorax_origin + sign * unit(np.cross(sho - thorax_origin, forward))
    sjc = chord_joint_centre(thorax_origin, wand, sho, dims.values[s + "ShoulderOffset"] + r)
    wrist = plan.rule("wrist", s)
    wri = lm[s + "WRI"] if wrist == "marker" else mid(lm[s + "WRA"], lm[s + "WRB"])
    if plan.rule("elbow", s) == "midpoint":
        ejc = mid(elb, lm[s + "ELM"])
    else:
        lateral = -sign * unit(np.cross(sjc - elb, wri - elb))
        ejc = chord_joint_centre(sjc, elb + lateral, elb, dims.values[s + "ElbowWidth"] / 2 + r)
    if wrist == "bar":
        palmar = sign * unit(np.cross(ejc - wri, lm[s + "WRA"] - lm[s + "WRB"]))
        wjc = wri + (dims.values[s + "WristWidth"] / 2 + r) * palmar
    elif wrist == "styloids":
        wjc = wri
    else:  # one marker: the forearm's lateral reference is the elbow axis
        wjc = wri
        axis = _normal_towards(unit(ejc - wjc), elb - ejc)
        half = dims.values[s + "WristWidth"] / 2
        out[s + "WRA"], out[s + "WRB"] = wjc + half * axis, wjc - half * axis
    hand = plan.rule("hand", s)
    if hand == "chord":
        hnd = chord_joint_centre(wjc, wri, lm[s + "FIN"], dims.values[s + "HandThickness"] / 2 + r)
    elif hand == "metacarpals":
        hnd = mid(lm[s + "MH2"], lm[s + "MH5"])
    else:
        hnd = wjc + HAND_FOREARM_RATIO * (wjc - ejc)
    out.update({s + "SJC": sjc, s + "EJC": ejc, s + "WJC": wjc, s + "HND": hnd})
    return out
