"""The simulated subject: true segments, joint centres, landmarks and marker sites, measurements.

The body is the 15-segment Dumas et al. 2007 whole body. Its lengths are the table's mean lengths
scaled to the stature (with seeded variation), its TRUE masses, CoM locations and inertias are
the table's perturbed by ~20 % (the truth a table-based body model cannot know), and every joint
centre, landmark and Plug-in Gait marker is placed in its segment by the rules that body models
invert (Harrington hip centres, the Dumas LJC and CJC regressions), plus a seeded placement error.
The PROCESSING measurements are what a lab would measure on this body (with caliper error).

Units: m, kg, kg·m². Positions of sites are in their segment's SCS (Dumas 2007: X anterior, Y
from the distal to the proximal joint centre, Z to the right, also on the left side; origin at
the proximal joint centre, the pelvis's at the lumbar joint centre LJC).

Imports: ``config`` and ``geometry`` of the simulator, ``comfusion.body.tables`` (the Dumas
table the body is drawn from).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..body.tables import load_table
from .config import SimulationConfig
from .geometry import axis_rotation

__all__ = [
    "JOINT_CENTRES",
    "MARKERS",
    "PELVIC_TILT_DEG",
    "SEGMENTS",
    "TABLE_ROW",
    "TrueBody",
    "TrueSegment",
    "build_body",
    "neutral_pelvis_height",
    "side_sign",
    "sole_points",
]

SEGMENTS = (
    "head_neck",
    "torso",
    "pelvis",
    "arm_l",
    "arm_r",
    "forearm_l",
    "forearm_r",
    "hand_l",
    "hand_r",
    "thigh_l",
    "thigh_r",
    "leg_l",
    "leg_r",
    "foot_l",
    "foot_r",
)

# The 36 Plug-in Gait full-body labels (SACR is written as well as LPSI/RPSI).
MARKERS = (
    "LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN", "RBAK",
    "LSHO", "LELB", "LWRA", "LWRB", "LFIN", "RSHO", "RELB", "RWRA", "RWRB", "RFIN",
    "LASI", "RASI", "LPSI", "RPSI", "SACR",
    "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
    "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE",
)  # fmt: skip

JOINT_CENTRES = (
    "LJC", "CJC", "HV", "SJC_l", "SJC_r", "EJC_l", "EJC_r", "WJC_l", "WJC_r",
    "HJC_l", "HJC_r", "KJC_l", "KJC_r", "AJC_l", "AJC_r",
)  # fmt: skip

# The Dumas table row of each segment.
TABLE_ROW = {
    "head_neck": "head_neck",
    "torso": "torso",
    "pelvis": "pelvis",
    **{
        f"{s}_{side}": s
        for s in ("arm", "forearm", "hand", "thigh", "leg", "foot")
        for side in "lr"
    },
}
_PARENT = {
    "pelvis": None,
    "torso": "pelvis",
    "head_neck": "torso",
    **{f"arm_{s}": "torso" for s in "lr"},
    **{f"forearm_{s}": f"arm_{s}" for s in "lr"},
    **{f"hand_{s}": f"forearm_{s}" for s in "lr"},
    **{f"thigh_{s}": "pelvis" for s in "lr"},
    **{f"leg_{s}": f"thigh_{s}" for s in "lr"},
    **{f"foot_{s}": f"leg_{s}" for s in "lr"},
}
_ENDPOINTS = {
    "head_neck": ("CJC", "HV"),
    "torso": ("CJC", "LJC"),
    "pelvis": ("LJC", "MIDH"),
    "arm": ("SJC", "EJC"),
    "forearm": ("EJC", "WJC"),
    "hand": ("WJC", "MIDMH25"),
    "thigh": ("HJC", "KJC"),
    "leg": ("KJC", "AJC"),
    "foot": ("AJC", "MIDMH15"),
}

# Body proportions as fractions of the stature H (adult means; see build_body).
_PROPORTIONS = {
    "knee_width": 0.058,
    "ankle_width": 0.040,
    "elbow_width": 0.040,
    "wrist_thickness": 0.024,  # antero-posterior (PROCESSING WristWidth)
    "wrist_breadth": 0.032,  # styloid to styloid
    "hand_thickness": 0.017,
    "shoulder_offset": 0.022,
    "ankle_height": 0.042,  # AJC above the sole
    "heel_back": 0.035,  # sole heel point behind the AJC
    "toe_front": 0.025,  # toe tip in front of the metatarsal heads
    "metatarsal_height": 0.012,  # metatarsal head centres above the sole
    "foot_half_width": 0.025,
    "thigh_wand": 0.050,  # THI lateral of the femur axis
    "tibia_wand": 0.040,
    "shoulder_half_width": 0.100,  # SJC lateral of the mid-line
    "shoulder_drop": 0.028,  # SJC below the CJC
}
_PELVIC_DEPTH_RATIO = 0.67  # ASIS-PSIS depth / inter-ASIS width (Harrington vs Reed HJC agree)
_PSIS_HALF_RATIO = 0.20  # half the PSIS separation / inter-ASIS width
PELVIC_TILT_DEG = 10.0  # anterior tilt of the ASIS-PSIS plane when standing
# Dumas 2007 appendix (Reed 1999): LJC from mid-ASIS in % of the inter-ASIS width, pelvis SCS.
_LJC_FROM_MIDASIS = {"male": (-0.264, 0.126, 0.0), "female": (-0.289, 0.172, 0.0)}
# Dumas 2007 CJC regression from C7 towards SUP: angle above the C7-SUP line, fraction of C7-SUP.
_CJC_REGRESSION = {"male": (math.radians(8.0), 0.55), "female": (math.radians(14.0), 0.53)}
_C7_SUP_SLOPE = math.radians(20.0)  # C7 -> SUP descends anteriorly in the torso SCS
# Table rows whose length sets a segment length (the "_alt" rows: pelvis and torso widths).
_LENGTH_ROWS = ("head_neck", "torso", "arm", "forearm", "hand", "thigh", "leg", "foot")

_X, _Y, _Z = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])


@dataclass(frozen=True)
class TrueSegment:
    """True inertial parameters of one segment, and the table's values for the same segment.

    Positions and tensors are in the segment's SCS (m, kg·m²), about the origin ``proximal``
    (CoM) and about the CoM (inertia). ``table_*`` are what the Dumas table gives for this
    segment length and body mass, i.e. what a body model using the table would assume.
    """

    name: str
    parent: str | None
    proximal: str
    distal: str
    length_m: float
    mass_kg: float
    com_scs_m: np.ndarray
    inertia_scs_kg_m2: np.ndarray
    table_mass_kg: float
    table_com_scs_m: np.ndarray
    table_inertia_scs_kg_m2: np.ndarray


@dataclass(frozen=True)
class TrueBody:
    """The simulated subject.

    ``sites`` maps every joint centre, landmark and marker to (segment name, position in that
    segment's SCS, m). ``measurements`` holds the Plug-in Gait PROCESSING values in SI (lengths
    in m, mass in kg), as measured (with caliper error), and ``foot`` the sole geometry in the
    foot SCS (m).
    """

    sex: str
    mass_kg: float
    height_m: float
    segments: tuple[TrueSegment, ...]
    sites: dict[str, tuple[str, np.ndarray]]
    measurements: dict[str, float]
    foot: dict[str, float]

    def segment(self, name: str) -> TrueSegment:
        """The segment called ``name`` (one of SEGMENTS)."""
        return self.segments[SEGMENTS.index(name)]

    @property
    def masses(self) -> np.ndarray:
        """(S,) true segment masses, kg, in SEGMENTS order."""
        return np.array([s.mass_kg for s in self.segments])


def side_sign(side: str) -> float:
    """+1 for the right side (its lateral direction is +Z of the SCS), -1 for the left."""
    return 1.0 if side == "r" else -1.0


def sole_points(body: TrueBody) -> dict[str, np.ndarray]:
    """Sole points in the foot SCS: heel, metatarsal pivot, toe tip (m), and the sole length."""
    f = body.foot
    heel = np.array([-f["heel_back"], -f["ankle_height"], 0.0])
    pivot = np.array([f["metatarsal_x"], -f["ankle_height"], 0.0])
    toe = np.array([f["toe_front"], -f["ankle_height"], 0.0])
    return {"heel": heel, "pivot": pivot, "toe": toe, "length": float(toe[0] - heel[0])}


def neutral_pelvis_height(sites: dict[str, np.ndarray]) -> float:
    """Height of the LJC above the mid-HJC with the pelvis at its standing tilt, m."""
    upright = axis_rotation(2, -math.radians(PELVIC_TILT_DEG)) @ sites["MIDH"]  # Y is vertical
    return float(-upright[1])


def build_body(cfg: SimulationConfig, rng: np.random.Generator) -> TrueBody:
    """The seeded subject of ``cfg`` (a resolved config): lengths scaled to the stature, sites
    placed by the body-model rules plus placement error, perturbed inertial parameters and the
    measurements a lab would take."""
    table = load_table("dumas", cfg.sex)
    height = cfg.height_m
    variation = {
        n: float(np.clip(1 + cfg.length_variation * rng.standard_normal(), 0.7, 1.3))
        for n in (*_LENGTH_ROWS, "pelvis_alt", "torso_alt")
    }
    offsets = {
        k: cfg.landmark_sd_m * rng.standard_normal(3) for k in ("LJC", "HJC_l", "HJC_r", "CJC")
    }
    lengths, pw, pelvis, scale = _scaled_lengths(cfg, table, variation, offsets)
    sites: dict[str, tuple[str, np.ndarray]] = {}
    for key, value in pelvis.items():
        sites[key] = ("pelvis", value)
    shoulder_offset = _PROPORTIONS["shoulder_offset"] * height
    torso = _torso_sites(cfg, table, lengths, scale, variation["torso_alt"], offsets["CJC"])
    for key, value in torso.items():
        sites[key] = ("torso", value)
    for key, value in _head_sites(lengths["head_neck"], scale).items():
        sites[key] = ("head_neck", value)
    widths = {
        "KneeWidth": _PROPORTIONS["knee_width"] * height,
        "AnkleWidth": _PROPORTIONS["ankle_width"] * height,
        "ElbowWidth": _PROPORTIONS["elbow_width"] * height,
        "WristWidth": _PROPORTIONS["wrist_thickness"] * height,
        "HandThickness": _PROPORTIONS["hand_thickness"] * height,
    }
    foot = _foot_geometry(height, lengths["foot"])
    sites.update(_limb_sites(cfg, lengths, widths, foot, scale))
    # Placement error of every marker (anatomical variation), constant in its segment.
    for label in MARKERS:
        segment, position = sites[label]
        sites[label] = (segment, position + cfg.landmark_sd_m * rng.standard_normal(3))

    segment_lengths = {
        "head_neck": lengths["head_neck"],
        "torso": lengths["torso"],
        "pelvis": float(np.hypot(pelvis["MIDH"][0], pelvis["MIDH"][1])),
        **{
            f"{n}_{s}": lengths[n]
            for n in ("arm", "forearm", "hand", "thigh", "leg", "foot")
            for s in "lr"
        },
    }
    segments = _true_segments(cfg, table, segment_lengths, rng)
    measurements = _measurements(cfg, sites, widths, pw, shoulder_offset, rng)
    return TrueBody(
        sex=cfg.sex,
        mass_kg=float(cfg.body_mass_kg),
        height_m=float(height),
        segments=segments,
        sites=sites,
        measurements=measurements,
        foot=foot,
    )


def _pelvis_geometry(cfg: SimulationConfig, pw: float, offsets: dict[str, np.ndarray]):
    """Pelvic landmarks, markers and joint centres in the pelvis SCS (origin LJC), m."""
    r = cfg.marker_diameter_m / 2
    pd = _PELVIC_DEPTH_RATIO * pw
    half_psis = _PSIS_HALF_RATIO * pw
    ljc_from_mid = np.array(_LJC_FROM_MIDASIS[cfg.sex]) * pw + offsets["LJC"]
    mid_asis = -ljc_from_mid  # origin is the LJC
    x, z = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    sites = {
        "LASI": mid_asis - z * pw / 2 + r * x,
        "RASI": mid_asis + z * pw / 2 + r * x,
        "LPSI": mid_asis + np.array([-pd, 0, -half_psis]) - r * x,
        "RPSI": mid_asis + np.array([-pd, 0, half_psis]) - r * x,
    }
    sites["SACR"] = (sites["LPSI"] + sites["RPSI"]) / 2
    # Harrington et al. 2007 (PW/PD form, mm constants), applied to the markers as body models do.
    mid_marker = (sites["LASI"] + sites["RASI"]) / 2
    pd_marker = float(np.linalg.norm(mid_marker - sites["SACR"]))
    for side in "lr":
        hjc = np.array(
            [
                -0.24 * pd_marker - 0.0099,
                -0.30 * pw - 0.0109,
                side_sign(side) * (0.33 * pw + 0.0073),
            ]
        )
        sites[f"HJC_{side}"] = mid_marker + hjc + offsets[f"HJC_{side}"]
    sites["LJC"] = np.zeros(3)
    sites["MIDH"] = (sites["HJC_l"] + sites["HJC_r"]) / 2
    return sites


def _stature(cfg, table, variation, offsets, scale: float) -> tuple[float, dict, float, dict]:
    """Stature (m) of the body whose table lengths are scaled by ``scale``, with those lengths,
    the inter-ASIS width (m) and the pelvis sites."""
    lengths = {n: table.row(n).mean_length_m * scale * variation[n] for n in _LENGTH_ROWS}
    pw = table.row("pelvis_alt").mean_length_m * scale * variation["pelvis_alt"]
    pelvis = _pelvis_geometry(cfg, pw, offsets)
    total = (
        _PROPORTIONS["ankle_height"] * cfg.height_m
        + lengths["leg"]
        + lengths["thigh"]
        + neutral_pelvis_height(pelvis)
        + lengths["torso"]
        + lengths["head_neck"]
    )
    return total, lengths, pw, pelvis


def _scaled_lengths(cfg, table, variation, offsets) -> tuple[dict, float, dict, float]:
    """Segment lengths, inter-ASIS width (m), pelvis sites and the scale of the table's lengths
    that give the configured stature."""
    # Stature is affine in the scale of the table's lengths: two evaluations solve it exactly.
    s0, s1 = 0.9, 1.1
    h0 = _stature(cfg, table, variation, offsets, s0)[0]
    h1 = _stature(cfg, table, variation, offsets, s1)[0]
    scale = s0 + (cfg.height_m - h0) * (s1 - s0) / (h1 - h0)
    _, lengths, pw, pelvis = _stature(cfg, table, variation, offsets, scale)
    return lengths, pw, pelvis, scale


def _torso_sites(cfg, table, lengths, sc: float, width_variation: float, cjc_offset):
    """Torso sites (origin CJC): LJC below on Y; SUP and C7 from the Dumas CJC regression run
    backwards; the shoulder centres and markers. ``sc``: size relative to the table's body."""
    r = cfg.marker_diameter_m / 2
    height = cfg.height_m
    alpha, k = _CJC_REGRESSION[cfg.sex]
    tw = table.row("torso_alt").mean_length_m * sc * width_variation
    u = np.array([math.cos(_C7_SUP_SLOPE), -math.sin(_C7_SUP_SLOPE), 0.0])
    v = np.array([math.sin(_C7_SUP_SLOPE), math.cos(_C7_SUP_SLOPE), 0.0])
    c7 = -k * tw * (math.cos(alpha) * u + math.sin(alpha) * v) - cjc_offset
    sup = c7 + tw * u
    sites = {
        "CJC": np.zeros(3),
        "LJC_t": -lengths["torso"] * _Y,
        "C7": c7 - r * u,
        "CLAV": sup + r * u,
        "STRN": sup + np.array([0.015, -0.17, 0.0]) * sc + r * _X,
        "T10": c7 + np.array([0.005, -0.22, 0.0]) * sc - r * _X,
        "RBAK": c7 + np.array([-0.025, -0.10, 0.09]) * sc - r * _X,
    }
    so = _PROPORTIONS["shoulder_offset"] * height
    for side in "lr":
        sjc = np.array(
            [
                -0.005,
                -(_PROPORTIONS["shoulder_drop"] * height),
                side_sign(side) * (_PROPORTIONS["shoulder_half_width"] * height),
            ]
        )
        sites[f"SJC_{side}"] = sjc
        sites[f"{side.upper()}SHO"] = sjc + (so + r) * _Y
    return sites


def _head_sites(lh: float, sc: float) -> dict[str, np.ndarray]:
    """Head sites (origin CJC) for a head-neck length ``lh`` (m) and relative size ``sc``."""
    return {
        "HV": lh * _Y,
        "LFHD": np.array([0.10 * sc, 0.64 * lh, -0.065 * sc]),
        "RFHD": np.array([0.10 * sc, 0.64 * lh, 0.065 * sc]),
        "LBHD": np.array([-0.065 * sc, 0.62 * lh, -0.055 * sc]),
        "RBHD": np.array([-0.065 * sc, 0.62 * lh, 0.055 * sc]),
    }


def _foot_geometry(height: float, foot_length: float) -> dict[str, float]:
    """The sole in the foot SCS (m): AJC height above it, heel behind and toe tip in front of
    the AJC, half width, and the metatarsal heads' distance in front of the AJC."""
    ankle_height = _PROPORTIONS["ankle_height"] * height
    foot = {
        "ankle_height": ankle_height,
        "heel_back": _PROPORTIONS["heel_back"] * height,
        "half_width": _PROPORTIONS["foot_half_width"] * height,
    }
    drop = ankle_height - _PROPORTIONS["metatarsal_height"] * height
    x_mh = math.sqrt(foot_length**2 - drop**2)
    foot["toe_front"] = x_mh + _PROPORTIONS["toe_front"] * height
    foot["metatarsal_x"] = x_mh
    return foot


def _limb_sites(cfg, lengths, widths, foot, sc: float) -> dict[str, tuple[str, np.ndarray]]:
    """Joint centres and markers of the arms and legs: (segment, SCS position), per side."""
    r = cfg.marker_diameter_m / 2
    height = cfg.height_m
    drop = foot["ankle_height"] - _PROPORTIONS["metatarsal_height"] * height
    x_mh = foot["metatarsal_x"]
    sites: dict[str, tuple[str, np.ndarray]] = {}
    for side in "lr":
        zs = side_sign(side)
        s = side.upper()
        sites[f"EJC_{side}"] = (f"arm_{side}", -lengths["arm"] * _Y)
        sites[f"{s}ELB"] = (
            f"arm_{side}",
            -lengths["arm"] * _Y + zs * (widths["ElbowWidth"] / 2 + r) * _Z,
        )
        wjc = -lengths["forearm"] * _Y
        half = _PROPORTIONS["wrist_breadth"] * height / 2 + r
        sites[f"WJC_{side}"] = (f"forearm_{side}", wjc)
        sites[f"{s}WRA"] = (f"forearm_{side}", wjc + zs * half * _Z)  # radial: lateral
        sites[f"{s}WRB"] = (f"forearm_{side}", wjc - zs * half * _Z)
        lhand = lengths["hand"]
        sites[f"MIDMH25_{side}"] = (f"hand_{side}", -lhand * _Y)
        sites[f"{s}FIN"] = (
            f"hand_{side}",
            np.array([-(widths["HandThickness"] / 2 + r), -0.88 * lhand, zs * 0.015 * sc]),
        )
        kjc = -lengths["thigh"] * _Y
        sites[f"KJC_{side}"] = (f"thigh_{side}", kjc)
        sites[f"{s}KNE"] = (f"thigh_{side}", kjc + zs * (widths["KneeWidth"] / 2 + r) * _Z)
        thigh_wand = _PROPORTIONS["thigh_wand"] * height
        sites[f"{s}THI"] = (f"thigh_{side}", 2 / 3 * kjc + zs * thigh_wand * _Z)
        ajc = -lengths["leg"] * _Y
        sites[f"AJC_{side}"] = (f"leg_{side}", ajc)
        sites[f"{s}ANK"] = (f"leg_{side}", ajc + zs * (widths["AnkleWidth"] / 2 + r) * _Z)
        tibia_wand = _PROPORTIONS["tibia_wand"] * height
        sites[f"{s}TIB"] = (f"leg_{side}", 2 / 3 * ajc + zs * tibia_wand * _Z)
        toe_y = -drop + 0.011 * height + r
        sites[f"MIDMH15_{side}"] = (f"foot_{side}", np.array([x_mh, -drop, 0.0]))
        sites[f"{s}TOE"] = (f"foot_{side}", np.array([x_mh, toe_y, -zs * 0.006 * sc]))
        sites[f"{s}HEE"] = (f"foot_{side}", np.array([-foot["heel_back"] - r, toe_y, 0.0]))
    return sites


def _true_segments(cfg, table, lengths: dict[str, float], rng) -> tuple[TrueSegment, ...]:
    """Table parameters for each segment, and their seeded perturbation (the truth)."""
    mass = cfg.body_mass_kg
    fractions = np.array([table.row(TABLE_ROW[n]).mass_fraction for n in SEGMENTS])
    factors = np.clip(1 + cfg.mass_perturbation * rng.standard_normal(len(SEGMENTS)), 0.25, None)
    true_fractions = fractions * factors
    true_fractions /= true_fractions.sum()  # the segments make up the body mass exactly
    out = []
    for i, name in enumerate(SEGMENTS):
        row_name = TABLE_ROW[name]
        side = "left" if name.endswith("_l") else "right"
        length = lengths[name]
        table_mass = fractions[i] * mass
        table_com = table.com_in_scs(row_name, length, side=side)
        table_inertia = table.inertia_tensor(row_name, table_mass, length, side=side)
        com = table_com + cfg.com_perturbation * np.linalg.norm(table_com) / math.sqrt(3) * (
            rng.standard_normal(3)
        )
        true_mass = true_fractions[i] * mass
        inertia = _perturbed_inertia(cfg, table_inertia, true_mass / table_mass, rng)
        proximal, distal = _ENDPOINTS[row_name]
        out.append(
            TrueSegment(
                name=name,
                parent=_PARENT[name],
                proximal=proximal,
                distal=distal,
                length_m=float(length),
                mass_kg=float(true_mass),
                com_scs_m=com,
                inertia_scs_kg_m2=(inertia + inertia.T) / 2,
                table_mass_kg=float(table_mass),
                table_com_scs_m=np.asarray(table_com, dtype=float),
                table_inertia_scs_kg_m2=np.asarray(table_inertia, dtype=float),
            )
        )
    return tuple(out)


def _perturbed_inertia(cfg, table_inertia, mass_ratio: float, rng) -> np.ndarray:
    """The true inertia tensor (kg·m², not yet symmetrised) from the table's, for a segment
    whose true mass is ``mass_ratio`` times the table's."""
    # Perturb the second moment of mass S = tr(I)/2 - I (positive semi-definite for any real
    # body) by a congruence, so the perturbed tensor stays physical.
    second = np.trace(table_inertia) / 2 * np.eye(3) - table_inertia
    w, vec = np.linalg.eigh(second)
    second = (vec * np.clip(w, 1e-3 * w.max(), None)) @ vec.T
    scale = np.diag(np.clip(1 + cfg.inertia_perturbation * rng.standard_normal(3), 0.5, 1.5))
    second = scale @ second @ scale
    return (np.trace(second) * np.eye(3) - second) * mass_ratio


def _measurements(cfg, sites, widths, pw, shoulder_offset, rng) -> dict[str, float]:
    """PROCESSING values as a lab would measure them (SI), with caliper/tape error."""
    sd = cfg.measurement_sd_m

    def measured(value: float, factor: float = 1.0) -> float:
        return float(value + factor * sd * rng.standard_normal())

    out = {
        "Bodymass": float(cfg.body_mass_kg),
        "Height": float(cfg.height_m),
        "MarkerDiameter": float(cfg.marker_diameter_m),
        "InterAsisDistance": measured(pw),
    }
    # Leg length: ASIS to medial malleolus via the knee, in the standing pose (thigh and shank
    # vertical, pelvis at its standing tilt).
    tilt = math.radians(PELVIC_TILT_DEG)
    pelvis_to_lab = axis_rotation(2, -tilt)  # pelvis SCS -> upright frame (X fwd, Y up, Z right)
    r = cfg.marker_diameter_m / 2
    for side in "lr":
        s = side.upper()
        zs = side_sign(side)
        asis = pelvis_to_lab @ (sites[f"{s}ASI"][1] - np.array([r, 0, 0]))
        hjc = pelvis_to_lab @ sites[f"HJC_{side}"][1]
        kjc = hjc + sites[f"KJC_{side}"][1]
        medial_malleolus = (
            kjc + sites[f"AJC_{side}"][1] - zs * widths["AnkleWidth"] / 2 * np.array([0, 0, 1.0])
        )
        leg = np.linalg.norm(asis - kjc) + np.linalg.norm(kjc - medial_malleolus)
        out[f"{s}LegLength"] = measured(leg, 3.0)
        for key, value in widths.items():
            out[f"{s}{key}"] = measured(value)
        out[f"{s}ShoulderOffset"] = measured(shoulder_offset)
        # Vicon's default when the distance is not measured (0.1288 LL - 48.56 mm).
        out[f"{s}AsisTrocanterDistance"] = 0.1288 * out[f"{s}LegLength"] - 0.04856
        out[f"{s}ThighRotation"] = 0.0
        out[f"{s}ShankRotation"] = 0.0
    return out
