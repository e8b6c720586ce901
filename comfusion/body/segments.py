"""Segments: where each table segment is, its CoM, its mass, and the whole-body CoM.

Owns :class:`SegmentGeometry` and :func:`segment_geometry` (origin, axes and length of each
segment as the table defines them: Dumas, the segment coordinate systems of Dumas & Wojtusch
2018 / Dumas et al. 2007; de Leva, the line between his endpoints), the head-arms-trunk segment
of the lower-body marker sets (:class:`HatParameters`, :func:`hat_parameters`), the segment CoM
(:func:`segment_com`), the normalised mass fractions (:func:`segment_mass_fractions`) and the
mass-weighted whole-body CoM (:func:`whole_body_com`). Every function takes the
:class:`~comfusion.body.tables.AnthropometricTable` itself; the caller loads it once.

Landmark approximations for the tables' endpoints (stated in every result's notes): the head
vertex is the head-marker centroid moved up the head axis by 0.45 x the front-back head-marker
distance; SUP/SUPR = CLAV and CERV = C7 moved by r onto the skin along C7->CLAV (both computed
with the joint centres, :mod:`comfusion.body.joints`); the Dumas foot runs from AJC towards TOE
(= MIDMH15), its X axis along HEE->TOE; de Leva's LMAL is ANK moved by r towards the AJC, HEEL is
HEE moved by r forward and TTIP extrapolates HEEL->TOE, taking the TOE marker to sit at 72 % of
the foot length.

Units and frames: points (n, 3) m in the lab frame of the file; segment axes (n, 3, 3) with the
segment's X, Y, Z unit vectors as columns in the lab frame; lengths (n,) m; mass fractions of the
whole-body mass.

May import: :mod:`.tables`, :mod:`.geometry`, :mod:`.measurements` (constants),
``comfusion.errors``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from comfusion.body.geometry import dot, frame_from_y, mid, norm, pelvis_axes, stack_axes, unit
from comfusion.body.measurements import DEFAULT_MARKER_DIAMETER_M
from comfusion.body.tables import AnthropometricTable
from comfusion.errors import ComfusionError

__all__ = [
    "TOE_FOOT_FRACTION",
    "HatParameters",
    "SegmentGeometry",
    "hat_parameters",
    "segment_com",
    "segment_geometry",
    "segment_mass_fractions",
    "whole_body_com",
]

#: TOE marker (2nd metatarsal head) position along the foot from the heel (de Leva's TTIP).
TOE_FOOT_FRACTION = 0.72
_HAT_SJC_DROP = 0.10  # nominal shoulder centres below the CJC, x torso length (Dumas HAT only)

_SIDES = (("L", "l", -1.0, "left"), ("R", "r", 1.0, "right"))
_LIMBS_FULL = ("arm", "forearm", "hand", "thigh", "leg", "foot")
_LIMBS_LOWER = ("thigh", "leg", "foot")
_ORDER = (
    "head_neck",
    "torso",
    "trunk",
    "hat",
    "pelvis",
    *(f"{part}_{side}" for part in _LIMBS_FULL for side in "lr"),
)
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


# A segment's place before it is named: (side, origin, axes, length).
_Placed = tuple[str, np.ndarray, np.ndarray, np.ndarray]


# --------------------------------------------------------------------------------------------
# Mass and CoM


def hat_parameters(table: AnthropometricTable) -> HatParameters:
    """Head-arms-trunk segment composed from ``table`` in a neutral standing posture.

    The rows (Dumas: head_neck, torso, arm, forearm, hand; de Leva: head_neck VERT-CERV, trunk,
    upper_arm, forearm, hand) are stacked with their mean lengths, all segment frames aligned
    with the trunk, arms hanging: Dumas with the shoulder centres 0.10 x torso length below the
    CJC (nominal; 3 cm there moves the whole-body CoM by < 3 mm), de Leva with them at the
    published MIDS-MIDH trunk length and CERV level with SUPR.
    """
    parts: list[tuple[float, np.ndarray]] = []
    down = np.array([0.0, -1.0, 0.0])
    if table.name == "dumas":
        length = {
            r: table.row(r).mean_length_m for r in ("torso", "head_neck", "arm", "forearm", "hand")
        }
        reference = length["torso"]
        cjc = np.array([0.0, reference, 0.0])
        parts.append((table.row("torso").mass_fraction, cjc + table.com_in_scs("torso", reference)))
        head = table.com_in_scs("head_neck", length["head_neck"])
        parts.append((table.row("head_neck").mass_fraction, cjc + head))
        for side in ("right", "left"):
            joint = cjc + _HAT_SJC_DROP * reference * down
            for row in ("arm", "forearm", "hand"):
                com = joint + table.com_in_scs(row, length[row], side)
                parts.append((table.row(row).mass_fraction, com))
                joint = joint + length[row] * down
        scale = table.row("thigh").mean_length_m + table.row("leg").mean_length_m
        origin = "LJC"
    else:
        trunk, head = table.row("trunk"), table.row("head_neck_alt_vert_cerv")
        reference = trunk.mean_length_m
        supr = np.array([0.0, reference, 0.0])
        parts.append((trunk.mass_fraction, supr * (1.0 - trunk.com[1])))
        parts.append((head.mass_fraction, supr - down * head.mean_length_m * (1.0 - head.com[1])))
        for _side in ("right", "left"):
            joint = np.array([0.0, table.row("trunk_alt_mids_midh").mean_length_m, 0.0])
            for row in ("upper_arm", "forearm", "hand"):
                entry = table.row(row)
                parts.append(
                    (entry.mass_fraction, joint + entry.com[1] * entry.mean_length_m * down)
                )
                joint = joint + entry.mean_length_m * down
        scale = table.row("thigh").mean_length_m + table.row("shank_alt_kjc_ajc").mean_length_m
        origin = "MIDH"
    masses = np.array([m for m, _ in parts])
    com = np.einsum("s,sk->k", masses, np.array([p for _, p in parts])) / masses.sum()
    fraction = tuple(float(v) for v in com / reference)
    return HatParameters(float(masses.sum()), fraction, float(reference), float(scale), origin)


def segment_mass_fractions(
    segment_names: tuple[str, ...] | list[str], table: AnthropometricTable
) -> np.ndarray:
    """Mass fractions (S,) of the named segments, normalised to sum 1.

    Names as in :class:`~comfusion.body.model.KinematicCoM` ("thigh_l", "hat", ...). The
    published fractions sum to 100.2 % (Dumas male), 99.9 % (Dumas female), 100 % (de Leva);
    normalising keeps the segment masses adding up to the body mass.
    """
    rows = _ROWS[table.name]
    fractions = []
    for name in segment_names:
        base = name.rsplit("_", 1)[0] if name.endswith(("_l", "_r")) else name
        if base not in rows:
            raise ComfusionError(f"unknown segment {name!r} for table {table.name!r}")
        if base == "hat":
            fractions.append(hat_parameters(table).mass_fraction)
        else:
            fractions.append(table.row(rows[base]).mass_fraction)
    result = np.asarray(fractions, dtype=float)
    return result / result.sum()


def segment_com(geometry: SegmentGeometry, table: AnthropometricTable) -> np.ndarray:
    """CoM (n, 3) m, lab frame, of one segment: origin + axes @ (table CoM in the SCS x length)."""
    length = np.asarray(geometry.length, dtype=float)
    if geometry.row == "hat":
        local = length[..., None] * np.asarray(hat_parameters(table).com_fraction)
    else:
        local = table.com_in_scs(geometry.row, length, geometry.side)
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


# --------------------------------------------------------------------------------------------
# Geometry


def segment_geometry(
    points: Mapping[str, np.ndarray],
    table: AnthropometricTable,
    *,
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
    mid-HJC) to the mid-shoulder markers and its length is their median distance; ``hat="thorax"``
    the same towards the midpoint of C7 and CLAV. ``hat="pelvis"``
    keeps the HAT upright along ``vertical`` (a lab-frame unit vector; None: the lab axis nearest
    to the trial-mean mid-ankle -> mid-ASIS direction), sized by the thigh + shank length.
    ``marker_radius_m`` moves ANK and HEE onto the skin for de Leva's LMAL and HEEL. The rightward
    reference of each limb frame is the lateral marker minus the joint centre (right) or its
    opposite (left); see the module docstring.
    """
    missing = [n for n in _required_points(table.name, model, hat) if n not in points]
    if missing:
        raise ComfusionError(f"segment geometry needs the points {', '.join(missing)}")
    p = {key: np.asarray(value, dtype=float) for key, value in points.items()}
    dumas = table.name == "dumas"
    placed: dict[str, _Placed] = {}
    asis_mid, pelvis = pelvis_axes(p["LASI"], p["RASI"], p["SACR"])
    midh = mid(p["LHJC"], p["RHJC"])
    if model == "full":
        placed.update(_head_and_trunk(p, dumas, pelvis, midh))
    if dumas:
        # Pelvis length: LJC to mid-HJC projected on the sagittal (X, Y) plane.
        to_midh = midh - p["LJC"]
        sagittal = np.hypot(dot(to_midh, pelvis[..., 0]), dot(to_midh, pelvis[..., 1]))
        placed["pelvis"] = ("right", p["LJC"], pelvis, sagittal)
    if model != "full":
        placed["hat"] = _hat(p, table, hat, asis_mid, pelvis, midh, vertical)
    limbs = _LIMBS_FULL if model == "full" else _LIMBS_LOWER
    for prefix, suffix, sign, side in _SIDES:
        q = {key[1:]: value for key, value in p.items() if key.startswith(prefix)}
        for part, where in _limbs(q, limbs, sign, dumas, marker_radius_m).items():
            placed[f"{part}_{suffix}"] = (side, *where)
    rows = _ROWS[table.name]
    return {
        name: SegmentGeometry(name, rows[_base(name)], *placed[name])
        for name in _ORDER
        if name in placed
    }


def _base(name: str) -> str:
    return name[:-2] if name.endswith(("_l", "_r")) else name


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
    elif hat == "thorax":
        names += ["C7", "CLAV"]
    return names


def _line(proximal, distal, right, dumas: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origin, axes and length of a segment between two endpoints, ``right`` its rightward
    reference. Dumas: origin proximal, Y distal->proximal; de Leva: Y proximal->distal."""
    y = proximal - distal if dumas else distal - proximal
    return proximal, frame_from_y(y, right), norm(distal - proximal)


def _head_and_trunk(
    p: Mapping[str, np.ndarray], dumas: bool, pelvis: np.ndarray, midh: np.ndarray
) -> dict[str, _Placed]:
    """Dumas head & neck (CJC to HV) and torso (CJC to LJC); de Leva head & neck (VERT to
    CERV) and trunk (SUPR to mid-HJC)."""
    head_right = mid(p["RFHD"], p["RBHD"]) - mid(p["LFHD"], p["LBHD"])
    if dumas:
        cjc, ljc = p["CJC"], p["LJC"]
        head_axes = frame_from_y(p["HV"] - cjc, head_right)
        y_torso = unit(cjc - ljc)
        z_torso = unit(np.cross(p["SUP"] - ljc, cjc - ljc))
        torso_axes = stack_axes(np.cross(y_torso, z_torso), y_torso, z_torso)
        return {
            "head_neck": ("right", cjc, head_axes, norm(p["HV"] - cjc)),
            "torso": ("right", cjc, torso_axes, norm(cjc - ljc)),
        }
    head_axes = frame_from_y(p["CERV"] - p["HV"], head_right)
    trunk_axes = frame_from_y(midh - p["SUP"], pelvis[..., 2])
    return {
        "head_neck": ("right", p["HV"], head_axes, norm(p["CERV"] - p["HV"])),
        "trunk": ("right", p["SUP"], trunk_axes, norm(midh - p["SUP"])),
    }


def _hat(
    p: Mapping[str, np.ndarray],
    table: AnthropometricTable,
    hat: str | None,
    asis_mid: np.ndarray,
    pelvis: np.ndarray,
    midh: np.ndarray,
    vertical: np.ndarray | None,
) -> _Placed:
    """The head-arms-trunk segment of the lower-body models (see :func:`segment_geometry`)."""
    params = hat_parameters(table)
    origin = p["LJC"] if table.name == "dumas" else midh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN trial: NaN size
        if hat in ("shoulders", "thorax"):
            # Axis and size from the shoulder markers, or from C7 and the jugular notch (both
            # nominally level with CJC / SUPR).
            top = mid(p["LSHO"], p["RSHO"]) if hat == "shoulders" else mid(p["C7"], p["CLAV"])
            towards = top - origin
            y_hat = unit(towards)
            size = np.nanmedian(norm(towards))
        else:
            # Upright along the lab vertical; size from the thigh + shank length.
            if vertical is None:
                up = _lab_vertical(asis_mid - mid(p["LAJC"], p["RAJC"]))
            else:
                up = unit(np.asarray(vertical, dtype=float))
            y_hat = np.broadcast_to(up, origin.shape)
            legs = sum(
                norm(p[s + "HJC"] - p[s + "KJC"]) + norm(p[s + "KJC"] - p[s + "AJC"]) for s in "LR"
            )
            size = np.nanmedian(legs) / 2.0 / params.scale_reference_m
            size *= params.reference_length_m
    x_pelvis = pelvis[..., 0]
    x_hat = unit(x_pelvis - dot(x_pelvis, y_hat)[..., None] * y_hat)
    length = np.full(origin.shape[:-1], size)
    return "right", origin, stack_axes(x_hat, y_hat, np.cross(x_hat, y_hat)), length


def _lab_vertical(rising: np.ndarray) -> np.ndarray:
    """The lab axis (+-x, +-y, +-z) nearest to the mean of roughly upward vectors (n, 3).

    Labs align one axis with gravity; the legs' mean direction is within about 10 degrees of it,
    far from the 45 degrees that would make the choice ambiguous.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(unit(rising).reshape(-1, 3), axis=0)
    if not np.all(np.isfinite(mean)):
        return np.full(3, np.nan)
    axis = np.zeros(3)
    index = int(np.argmax(np.abs(mean)))
    axis[index] = math.copysign(1.0, mean[index])
    return axis


def _limbs(
    q: Mapping[str, np.ndarray],
    limbs: tuple[str, ...],
    sign: float,
    dumas: bool,
    marker_radius_m: float,
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Origin, axes and length of each of one side's ``limbs``; ``q`` the side's points without
    the L/R prefix, ``sign`` -1 left, +1 right."""
    knee_right = sign * (q["KNE"] - q["KJC"])
    ankle_right = sign * (q["ANK"] - q["AJC"])
    result = {}
    for part in limbs:
        if part == "arm":
            result[part] = _line(q["SJC"], q["EJC"], sign * (q["ELB"] - q["EJC"]), dumas)
        elif part == "forearm":
            result[part] = _line(q["EJC"], q["WJC"], sign * (q["WRA"] - q["WRB"]), dumas)
        elif part == "hand":
            result[part] = _line(q["WJC"], q["HND"], sign * (q["WRA"] - q["WRB"]), dumas)
        elif part == "thigh":
            result[part] = _line(q["HJC"], q["KJC"], knee_right, dumas)
        elif part == "leg":
            distal = q["AJC"]
            if not dumas:  # de Leva's shank ends at the lateral malleolus (LMAL)
                distal = q["ANK"] - marker_radius_m * unit(q["ANK"] - q["AJC"])
            result[part] = _line(q["KJC"], distal, ankle_right, dumas)
        else:  # foot
            forward = unit(q["TOE"] - q["HEE"])
            if dumas:
                y_foot = unit(np.cross(ankle_right, forward))
                axes = stack_axes(forward, y_foot, np.cross(forward, y_foot))
                result[part] = (q["AJC"], axes, norm(q["TOE"] - q["AJC"]))
            else:
                heel = q["HEE"] + marker_radius_m * forward
                tip = heel + (q["TOE"] - heel) / TOE_FOOT_FRACTION
                result[part] = _line(heel, tip, ankle_right, dumas)
    return result
