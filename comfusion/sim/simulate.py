"""Synthetic gait-lab trials with ground truth (``comfusion simulate``).

``simulate(config)`` builds a seeded, physically consistent trial: a 15-segment body (the Dumas et
al. 2007 whole body) whose TRUE inertial parameters differ from the table, a motion whose true
centre of mass (CoM) and angular momentum about it are known at every analog sample, the contact
wrench of the Newton-Euler equations (Carpentier et al. 2015, eq. 3-6), that wrench distributed
over the feet and the force plates under them, and Plug-in Gait markers with noise, soft-tissue
artefact and gaps. ``write_simulation(sim, out)`` writes ``OUT.c3d``, ``OUT.truth.csv`` and
``OUT.truth.json`` (see ``comfusion.sim.c3dwrite``).

Frames and units. Everything is SI in the lab frame: x forward (the direction of progression), y
to the left, z up, the floor (belt, walkway and plate surfaces) at z = 0, gravity (0, 0, -g).
Segment coordinate systems (SCS) follow Dumas 2007: X anterior, Y superior (distal to proximal
joint centre), Z to the right, origin at the proximal joint centre (pelvis: the lumbar joint centre
LJC); the left side keeps Z pointing right.

How the truth is made exact.

* Motion design (in a "walkway" frame; a treadmill trial is the same gait seen from the belt's
  moving frame). Foot poses come first: planted feet (heel rocker with a short heel slide, flat
  foot, rolling over the metatarsal heads) and quintic swing paths, all C2. Walking: the
  horizontal CoM is the periodic solution of the ZMP equation (eq. 8, angular-momentum term
  included, iterated against the motion) for a CoP reference that rolls heel to toe under the
  stance feet and hands over smoothly in double support; the vertical CoM oscillates at the step
  frequency. Running: the contact force is designed (flat-topped polynomial stance pulses, zero
  in flight; its line of action meets the floor at a CMP that rolls heel to forefoot) and
  integrated exactly, so flight is ballistic (c_dd = -g exactly); the feet roll over heel and
  toes turning (not at rest) at touch-down and toe-off, and the swing follows thigh and knee
  angle targets from treadmill-running data about the measured hip paths. Standing: slow sway.
* Pose: trunk, head and arm joint angles are analytic; the legs are solved by inverse
  kinematics from the hip to the designed ankle, and the pelvis is placed (Newton, to 1e-12 m)
  so that the whole-body CoM equals the imposed trajectory at every sample. The mean CoM height
  is the one that keeps the straightest knee (running: the stance knee) slightly flexed.
* Angular momentum L about the CoM comes from all segments (inertia tensors included) by
  8th-order central differences at the analog rate. Running designs it (_run_momentum): periodic
  trunk and arm corrections and the swing's shape, by least squares over one stride, keep L a
  few kg·m²/s, constant in flight (L_dot = 0, so the wrench vanishes) and, in stance, with the
  CoP near the CMP and on the sole. The stance feet are never moved: no slip or penetration.
* Wrench: f = m (c_dd + g), tau = m c x (c_dd + g) + L_dot about the lab origin. It is split over
  the feet in contact (load shares, heel-to-toe CoP, an internal push-apart pair in double
  support) so that the parts add up to the total exactly, and each foot's part goes to the plate
  under its centre of pressure.
* Plates carry that wrench in their own z-down axes (the reaction on the subject, as labs' files
  hold it) plus band-limited noise and constant channel offsets; markers carry soft-tissue
  artefact, white noise and gaps.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import interpolate, signal

from ..body.tables import load_table
from ..errors import ComfusionError

__all__ = [
    "GRAVITY",
    "MARKERS",
    "SCENARIOS",
    "SEGMENTS",
    "SimulatedPlate",
    "Simulation",
    "SimulationConfig",
    "TrueBody",
    "TrueSegment",
    "simulate",
    "write_simulation",
]

GRAVITY = 9.80665  # m/s², standard gravity (the value comfusion.pipeline uses)

SCENARIOS = ("treadmill-walk", "treadmill-run", "overground-walk", "standing")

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

_TABLE_ROW = {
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

# Body proportions as fractions of the stature H (adult means; see _build_body).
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
_ZMP_POINTS = 512  # collocation points of the periodic ZMP solution over one stride
_PELVIC_DEPTH_RATIO = 0.67  # ASIS-PSIS depth / inter-ASIS width (Harrington vs Reed HJC agree)
_PSIS_HALF_RATIO = 0.20  # half the PSIS separation / inter-ASIS width
_WALK_HOVER = 0.01  # late-swing foot lift / stature
_WALK_LIFT = 0.04  # early-swing foot lift / stature
_RUN_PULSE_KAPPA = 2.0  # flatness of the running vertical force pulse (see _run_pulse)
_RUN_ROLL_RATE = (1.5, 2.0)  # _Contact.rate_on, rate_off when running
# Running foot: heel-strike angle, heel-rise angle at toe-off, fractions of stance at foot flat
# and at heel off.
_RUN_FOOT = {"pitch_on_deg": 8.0, "pitch_off_deg": 40.0, "flat": 0.15, "heel_off": 0.6}
_RUN_REACH = 0.96  # largest hip-ankle distance / leg length in stance at 3 m/s (running)
_RUN_REACH_PER_SPEED = 0.015  # ... less per m/s faster
_RUN_DUTY = 0.7  # stance time / step time at 3 m/s
_WALK_REACH = 0.99  # largest hip-ankle distance / leg length (walking, standing)
_WALK_SLIDE = 0.008  # heel slip after heel strike / stature
_WALK_HEEL_OFF = 0.55  # fraction of stance at which the heel rises
_WALK_COP_START = 0.06  # CoP at foot flat, fraction of the sole from the heel
_WALK_BOUNCE = 0.013  # vertical CoM amplitude / stature (+-2.3 cm; Gard et al. 2004: 2-2.5 cm)
_WALK_PITCH_ON = 22.0  # heel-strike foot angle, deg
_PELVIC_TILT_DEG = 10.0  # anterior tilt of the ASIS-PSIS plane when standing
# Dumas 2007 appendix (Reed 1999): LJC from mid-ASIS in % of the inter-ASIS width, pelvis SCS.
_LJC_FROM_MIDASIS = {"male": (-0.264, 0.126, 0.0), "female": (-0.289, 0.172, 0.0)}
# Dumas 2007 CJC regression from C7 towards SUP: angle above the C7-SUP line, fraction of C7-SUP.
_CJC_REGRESSION = {"male": (math.radians(8.0), 0.55), "female": (math.radians(14.0), 0.53)}
_C7_SUP_SLOPE = math.radians(20.0)  # C7 -> SUP descends anteriorly in the torso SCS

# 8th-order central differences (first and second derivative), half-width 4.
_D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
_PAD = 4


def _option(default: Any, help: str, unit: str | None = None) -> Any:
    """A config field whose metadata the CLI can turn into an option with help text."""
    return field(default=default, metadata={"help": help, "unit": unit})


@dataclass(frozen=True)
class SimulationConfig:
    """Every setting of a simulated trial. ``None`` means "the scenario's default".

    Lengths in m, times in s, rates in Hz, masses in kg, forces in N, moments in N·m. The same
    config with the same ``seed`` gives byte-identical files.
    """

    scenario: str = _option(
        "treadmill-walk", "treadmill-walk | treadmill-run | overground-walk | standing"
    )
    duration_s: float = _option(10.0, "trial duration", "s")
    seed: int = _option(0, "seed of every random choice (body, noise, gaps, plates)")
    point_rate_hz: float = _option(100.0, "marker (point) rate", "Hz")
    analog_rate_hz: float = _option(1000.0, "analog rate; a whole multiple of the point rate", "Hz")
    body_mass_kg: float = _option(75.0, "body mass", "kg")
    height_m: float = _option(1.75, "stature", "m")
    sex: str = _option("male", "male | female (selects the Dumas table the body is drawn from)")
    speed_m_s: float | None = _option(
        None, "walking/running (belt) speed; default 1.25 walk, 3.0 run", "m/s"
    )
    step_frequency_hz: float | None = _option(
        None, "steps per second; default 1.8 walk, 2.8 run", "Hz"
    )
    step_width_m: float | None = _option(
        None,
        "lateral distance of the feet; default 0.075 H walk, 0.04 H run (0.075 H on 2 belts)",
        "m",
    )
    gesticulation: float = _option(1.0, "scale of arm, trunk and head motion (0: arms hang still)")
    mass_perturbation: float = _option(
        0.2, "relative SD of true segment masses vs the table (renormalised)"
    )
    com_perturbation: float = _option(
        0.2, "SD of true segment CoM displacement, fraction of its table distance from the origin"
    )
    inertia_perturbation: float = _option(
        0.2, "relative SD of the true segments' second moments of mass per axis"
    )
    length_variation: float = _option(
        0.03, "relative SD of segment lengths about the scaled table means"
    )
    landmark_sd_m: float = _option(
        0.003, "SD of joint centres vs the rules that place markers (anatomical variation)", "m"
    )
    measurement_sd_m: float = _option(
        0.001, "SD of the written subject measurements (calipers)", "m"
    )
    marker_diameter_m: float = _option(0.014, "marker diameter", "m")
    marker_noise_m: float = _option(0.001, "SD of white marker noise per coordinate", "m")
    soft_tissue: bool = _option(
        True, "add soft-tissue artefact (0.3-3 Hz marker motion on the bone)"
    )
    soft_tissue_scale: float = _option(
        1.0, "scale of the soft-tissue artefact (thigh RMS 8 mm at 1)"
    )
    gaps: int = _option(0, "number of marker gaps")
    gap_min_s: float = _option(0.05, "shortest gap", "s")
    gap_max_s: float = _option(0.4, "longest gap", "s")
    write_processing: bool = _option(
        True, "write PROCESSING subject measurements (Bodymass, widths...)"
    )
    plate_type: int = _option(
        2, "C3D force-platform type: 2 (forces, moments) or 4 (calibration matrix)"
    )
    n_plates: int | None = _option(
        None,
        "plates: treadmill-walk 1 or 2 (2), treadmill-run 1 or 2 (1), overground 1-8 (3), "
        "standing 1-2 (2)",
    )
    force_noise_n: float = _option(10.0, "SD of the total force noise per axis", "N")
    moment_noise_nm: float = _option(
        10.0, "SD of the total moment noise per axis (about the plate centres)", "N·m"
    )
    noise_low_hz: float = _option(5.0, "lower edge of the wrench-noise band", "Hz")
    noise_high_hz: float = _option(50.0, "upper edge of the wrench-noise band", "Hz")
    force_offset_n: float = _option(5.0, "SD of constant force-channel offsets", "N")
    moment_offset_nm: float = _option(1.0, "SD of constant moment-channel offsets", "N·m")
    subject_name: str = _option("Sim01", "subject name written to SUBJECTS:NAMES")

    def resolved(self) -> SimulationConfig:
        """The config with scenario defaults filled in, validated (ComfusionError if invalid)."""
        _validate(self)
        walk = self.scenario != "treadmill-run"
        plates = self.n_plates
        if plates is None:
            plates = {"treadmill-walk": 2, "treadmill-run": 1, "overground-walk": 3, "standing": 2}[
                self.scenario
            ]
        resolved = dataclasses.replace(
            self,
            speed_m_s=self.speed_m_s if self.speed_m_s is not None else (1.25 if walk else 3.0),
            step_frequency_hz=self.step_frequency_hz
            if self.step_frequency_hz is not None
            else (1.8 if walk else 2.8),
            step_width_m=self.step_width_m
            if self.step_width_m is not None
            else _default_step_width(self.scenario, plates) * self.height_m,
            n_plates=plates,
        )
        _validate(resolved)
        return resolved


def _default_step_width(scenario: str, plates: int) -> float:
    """Lateral distance of the feet / stature: narrow when running (wider on a split belt, so
    that each foot keeps to its own belt), a little apart standing."""
    if scenario == "treadmill-run":
        return 0.04 if plates == 1 else 0.075
    return 0.10 if scenario == "standing" else 0.075


def _validate(cfg: SimulationConfig) -> None:
    def fail(message: str) -> None:
        raise ComfusionError(message)

    if cfg.scenario not in SCENARIOS:
        fail(f"unknown scenario {cfg.scenario!r}; choose one of {', '.join(SCENARIOS)}")
    if cfg.sex not in ("male", "female"):
        fail(f"sex must be 'male' or 'female', got {cfg.sex!r}")
    for name in ("duration_s", "point_rate_hz", "analog_rate_hz", "body_mass_kg", "height_m"):
        value = getattr(cfg, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            fail(f"{name} must be a positive number, got {value!r}")
    ratio = cfg.analog_rate_hz / cfg.point_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        fail(
            f"analog rate {cfg.analog_rate_hz:g} Hz must be a whole multiple of the point rate "
            f"{cfg.point_rate_hz:g} Hz (C3D stores whole analog samples per frame)"
        )
    if cfg.duration_s * cfg.point_rate_hz < 2:
        fail("the trial must last at least two point frames")
    if cfg.duration_s > 600:
        fail("duration_s above 600 s is not supported")
    if cfg.point_rate_hz < 20:
        fail("point_rate_hz must be at least 20 Hz")
    if not 1.0 <= cfg.height_m <= 2.3:
        fail(f"height_m must be between 1.0 and 2.3 m, got {cfg.height_m:g}")
    if not 20 <= cfg.body_mass_kg <= 250:
        fail(f"body_mass_kg must be between 20 and 250 kg, got {cfg.body_mass_kg:g}")
    if cfg.plate_type not in (2, 4):
        fail(f"plate_type must be 2 or 4, got {cfg.plate_type!r}")
    nonnegative = (
        "gesticulation", "mass_perturbation", "com_perturbation", "inertia_perturbation",
        "length_variation", "landmark_sd_m", "measurement_sd_m", "marker_noise_m",
        "soft_tissue_scale", "force_noise_n", "moment_noise_nm", "force_offset_n",
        "moment_offset_nm",
    )  # fmt: skip
    for name in nonnegative:
        value = getattr(cfg, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            fail(f"{name} must be a non-negative number, got {value!r}")
    if cfg.mass_perturbation > 0.5 or cfg.com_perturbation > 1.0 or cfg.inertia_perturbation > 0.5:
        fail("perturbations above 0.5 (mass, inertia) or 1.0 (CoM) are not physical")
    if cfg.length_variation > 0.15:
        fail("length_variation above 0.15 is not supported")
    if cfg.landmark_sd_m > 0.02 or cfg.measurement_sd_m > 0.02:
        fail("landmark_sd_m and measurement_sd_m must be at most 0.02 m")
    if not 0.005 <= cfg.marker_diameter_m <= 0.03:
        fail("marker_diameter_m must be between 0.005 and 0.03 m")
    if cfg.gesticulation > 2:
        fail("gesticulation above 2 is not supported")
    if not (isinstance(cfg.gaps, int) and cfg.gaps >= 0):
        fail(f"gaps must be a non-negative integer, got {cfg.gaps!r}")
    if not 0 < cfg.gap_min_s <= cfg.gap_max_s:
        fail("gap durations must satisfy 0 < gap_min_s <= gap_max_s")
    nyquist = cfg.analog_rate_hz / 2
    if not 0 < cfg.noise_low_hz < cfg.noise_high_hz < nyquist:
        fail(f"the wrench-noise band must satisfy 0 < low < high < {nyquist:g} Hz (analog Nyquist)")
    walk = cfg.scenario != "treadmill-run"
    if cfg.speed_m_s is not None:
        low, high = (0.5, 2.0) if walk else (2.0, 4.0)
        if cfg.scenario == "standing":
            low = 0.0
        if not low <= cfg.speed_m_s <= high:
            fail(f"speed_m_s must be within {low:g}-{high:g} m/s for {cfg.scenario}")
    if cfg.step_frequency_hz is not None:
        low, high = (1.2, 2.4) if walk else (2.2, 3.6)
        if not low <= cfg.step_frequency_hz <= high:
            fail(f"step_frequency_hz must be within {low:g}-{high:g} Hz for {cfg.scenario}")
    if cfg.step_width_m is not None and not 0.0 <= cfg.step_width_m <= 0.35:
        fail("step_width_m must be within 0-0.35 m")
    if cfg.n_plates is not None:
        allowed = {
            "treadmill-walk": (1, 2),
            "treadmill-run": (1, 2),
            "overground-walk": tuple(range(1, 9)),
            "standing": (1, 2),
        }[cfg.scenario]
        if cfg.n_plates not in allowed:
            fail(f"n_plates must be one of {allowed} for {cfg.scenario}, got {cfg.n_plates!r}")


# ----------------------------------------------------------------------------------------------
# Small vectorised geometry


def _rot(axis: int, angle: np.ndarray | float) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about coordinate axis 0, 1 or 2 by ``angle`` (rad)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((*angle.shape, 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def _apply(rotation: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """R v for stacks: (..., 3, 3) and (..., 3) or (3,)."""
    return np.einsum("...ij,...j->...i", rotation, vector)


def _unskew(matrix: np.ndarray) -> np.ndarray:
    """Axial vector of the antisymmetric part of (..., 3, 3)."""
    return 0.5 * np.stack(
        [
            matrix[..., 2, 1] - matrix[..., 1, 2],
            matrix[..., 0, 2] - matrix[..., 2, 0],
            matrix[..., 1, 0] - matrix[..., 0, 1],
        ],
        axis=-1,
    )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3) with broadcasting; np.cross without its axis juggling."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1] with zero first and second derivatives at both ends (C2)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def _bump(x: np.ndarray) -> np.ndarray:
    """64 x^3 (1 - x)^3 on [0, 1], 0 outside: peak 1 at 0.5, C2 at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return 64.0 * (x * (1.0 - x)) ** 3


def _differentiate(values: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second time derivative of samples padded by ``_PAD`` on both ends.

    ``values`` (n + 2 _PAD, ...) at spacing ``h``; returns three (n, ...) arrays (8th order).
    """
    n = values.shape[0] - 2 * _PAD
    d1 = np.zeros((n, *values.shape[1:]))
    d2 = np.zeros_like(d1)
    for k in range(2 * _PAD + 1):
        window = values[k : k + n]
        if _D1[k]:
            d1 += _D1[k] * window
        d2 += _D2[k] * window
    return values[_PAD : _PAD + n], d1 / h, d2 / (h * h)


# ----------------------------------------------------------------------------------------------
# The body: true segment parameters, joint centres, landmarks and marker sites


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


def _side_sign(side: str) -> float:
    """+1 for the right side (its lateral direction is +Z of the SCS), -1 for the left."""
    return 1.0 if side == "r" else -1.0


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
                _side_sign(side) * (0.33 * pw + 0.0073),
            ]
        )
        sites[f"HJC_{side}"] = mid_marker + hjc + offsets[f"HJC_{side}"]
    sites["LJC"] = np.zeros(3)
    sites["MIDH"] = (sites["HJC_l"] + sites["HJC_r"]) / 2
    return sites


def _neutral_pelvis_height(sites: dict[str, np.ndarray]) -> float:
    """Height of the LJC above the mid-HJC with the pelvis at its standing tilt, m."""
    upright = _rot(2, -math.radians(_PELVIC_TILT_DEG)) @ sites["MIDH"]  # Y is vertical
    return float(-upright[1])


def _build_body(cfg: SimulationConfig, rng: np.random.Generator) -> TrueBody:
    table = load_table("dumas", cfg.sex)
    height = cfg.height_m
    r = cfg.marker_diameter_m / 2
    sd = cfg.landmark_sd_m
    names = ("head_neck", "torso", "arm", "forearm", "hand", "thigh", "leg", "foot")
    variation = {
        n: float(np.clip(1 + cfg.length_variation * rng.standard_normal(), 0.7, 1.3))
        for n in (*names, "pelvis_alt", "torso_alt")
    }
    offsets = {k: sd * rng.standard_normal(3) for k in ("LJC", "HJC_l", "HJC_r", "CJC")}
    ankle_height = _PROPORTIONS["ankle_height"] * height

    def stature(scale: float) -> tuple[float, dict]:
        lengths = {n: table.row(n).mean_length_m * scale * variation[n] for n in names}
        pw = table.row("pelvis_alt").mean_length_m * scale * variation["pelvis_alt"]
        pelvis = _pelvis_geometry(cfg, pw, offsets)
        total = (
            ankle_height
            + lengths["leg"]
            + lengths["thigh"]
            + _neutral_pelvis_height(pelvis)
            + lengths["torso"]
            + lengths["head_neck"]
        )
        return total, {"lengths": lengths, "pw": pw, "pelvis": pelvis}

    # Stature is affine in the scale of the table's lengths: two evaluations solve it exactly.
    s0, s1 = 0.9, 1.1
    h0, h1 = stature(s0)[0], stature(s1)[0]
    scale = s0 + (height - h0) * (s1 - s0) / (h1 - h0)
    _, geometry = stature(scale)
    lengths, pw, pelvis = geometry["lengths"], geometry["pw"], geometry["pelvis"]
    sc = scale  # size of this body relative to the table's mean body

    def prop(key: str) -> float:
        return _PROPORTIONS[key] * height

    sites: dict[str, tuple[str, np.ndarray]] = {}
    for key, value in pelvis.items():
        sites[key] = ("pelvis", value)

    # Torso (origin CJC): LJC below on Y; SUP and C7 from the Dumas CJC regression run backwards.
    alpha, k = _CJC_REGRESSION[cfg.sex]
    tw = table.row("torso_alt").mean_length_m * scale * variation["torso_alt"]
    u = np.array([math.cos(_C7_SUP_SLOPE), -math.sin(_C7_SUP_SLOPE), 0.0])
    v = np.array([math.sin(_C7_SUP_SLOPE), math.cos(_C7_SUP_SLOPE), 0.0])
    c7 = -k * tw * (math.cos(alpha) * u + math.sin(alpha) * v) - offsets["CJC"]
    sup = c7 + tw * u
    up, x_axis, z_axis = np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    torso_sites = {
        "CJC": np.zeros(3),
        "LJC_t": -lengths["torso"] * up,
        "C7": c7 - r * u,
        "CLAV": sup + r * u,
        "STRN": sup + np.array([0.015, -0.17, 0.0]) * sc + r * x_axis,
        "T10": c7 + np.array([0.005, -0.22, 0.0]) * sc - r * x_axis,
        "RBAK": c7 + np.array([-0.025, -0.10, 0.09]) * sc - r * x_axis,
    }
    so = prop("shoulder_offset")
    for side in "lr":
        sjc = np.array(
            [-0.005, -prop("shoulder_drop"), _side_sign(side) * prop("shoulder_half_width")]
        )
        torso_sites[f"SJC_{side}"] = sjc
        torso_sites[f"{side.upper()}SHO"] = sjc + (so + r) * up
    for key, value in torso_sites.items():
        sites[key] = ("torso", value)

    lh = lengths["head_neck"]
    head_sites = {
        "HV": lh * up,
        "LFHD": np.array([0.10 * sc, 0.64 * lh, -0.065 * sc]),
        "RFHD": np.array([0.10 * sc, 0.64 * lh, 0.065 * sc]),
        "LBHD": np.array([-0.065 * sc, 0.62 * lh, -0.055 * sc]),
        "RBHD": np.array([-0.065 * sc, 0.62 * lh, 0.055 * sc]),
    }
    for key, value in head_sites.items():
        sites[key] = ("head_neck", value)

    widths = {
        "KneeWidth": prop("knee_width"),
        "AnkleWidth": prop("ankle_width"),
        "ElbowWidth": prop("elbow_width"),
        "WristWidth": prop("wrist_thickness"),
        "HandThickness": prop("hand_thickness"),
    }
    foot_geometry = {
        "ankle_height": ankle_height,
        "heel_back": prop("heel_back"),
        "half_width": prop("foot_half_width"),
    }
    drop = ankle_height - prop("metatarsal_height")
    x_mh = math.sqrt(lengths["foot"] ** 2 - drop**2)
    foot_geometry["toe_front"] = x_mh + prop("toe_front")
    foot_geometry["metatarsal_x"] = x_mh
    for side in "lr":
        zs = _side_sign(side)
        s = side.upper()
        sites[f"EJC_{side}"] = (f"arm_{side}", -lengths["arm"] * up)
        sites[f"{s}ELB"] = (
            f"arm_{side}",
            -lengths["arm"] * up + zs * (widths["ElbowWidth"] / 2 + r) * z_axis,
        )
        wjc = -lengths["forearm"] * up
        half = prop("wrist_breadth") / 2 + r
        sites[f"WJC_{side}"] = (f"forearm_{side}", wjc)
        sites[f"{s}WRA"] = (f"forearm_{side}", wjc + zs * half * z_axis)  # radial: lateral
        sites[f"{s}WRB"] = (f"forearm_{side}", wjc - zs * half * z_axis)
        lhand = lengths["hand"]
        sites[f"MIDMH25_{side}"] = (f"hand_{side}", -lhand * up)
        sites[f"{s}FIN"] = (
            f"hand_{side}",
            np.array([-(widths["HandThickness"] / 2 + r), -0.88 * lhand, zs * 0.015 * sc]),
        )
        kjc = -lengths["thigh"] * up
        sites[f"KJC_{side}"] = (f"thigh_{side}", kjc)
        sites[f"{s}KNE"] = (f"thigh_{side}", kjc + zs * (widths["KneeWidth"] / 2 + r) * z_axis)
        sites[f"{s}THI"] = (f"thigh_{side}", 2 / 3 * kjc + zs * prop("thigh_wand") * z_axis)
        ajc = -lengths["leg"] * up
        sites[f"AJC_{side}"] = (f"leg_{side}", ajc)
        sites[f"{s}ANK"] = (f"leg_{side}", ajc + zs * (widths["AnkleWidth"] / 2 + r) * z_axis)
        sites[f"{s}TIB"] = (f"leg_{side}", 2 / 3 * ajc + zs * prop("tibia_wand") * z_axis)
        toe_y = -drop + 0.011 * height + r
        sites[f"MIDMH15_{side}"] = (f"foot_{side}", np.array([x_mh, -drop, 0.0]))
        sites[f"{s}TOE"] = (f"foot_{side}", np.array([x_mh, toe_y, -zs * 0.006 * sc]))
        sites[f"{s}HEE"] = (f"foot_{side}", np.array([-foot_geometry["heel_back"] - r, toe_y, 0.0]))
    # Placement error of every marker (anatomical variation), constant in its segment.
    for label in MARKERS:
        segment, position = sites[label]
        sites[label] = (segment, position + sd * rng.standard_normal(3))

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
    measurements = _measurements(cfg, sites, widths, pw, so, rng)
    return TrueBody(
        sex=cfg.sex,
        mass_kg=float(cfg.body_mass_kg),
        height_m=float(height),
        segments=segments,
        sites=sites,
        measurements=measurements,
        foot=foot_geometry,
    )


def _true_segments(cfg, table, lengths: dict[str, float], rng) -> tuple[TrueSegment, ...]:
    """Table parameters for each segment, and their seeded perturbation (the truth)."""
    mass = cfg.body_mass_kg
    fractions = np.array([table.row(_TABLE_ROW[n]).mass_fraction for n in SEGMENTS])
    factors = np.clip(1 + cfg.mass_perturbation * rng.standard_normal(len(SEGMENTS)), 0.25, None)
    true_fractions = fractions * factors
    true_fractions /= true_fractions.sum()  # the segments make up the body mass exactly
    out = []
    for i, name in enumerate(SEGMENTS):
        row_name = _TABLE_ROW[name]
        side = "left" if name.endswith("_l") else "right"
        length = lengths[name]
        table_mass = fractions[i] * mass
        table_com = table.com_in_scs(row_name, length, side=side)
        table_inertia = table.inertia_tensor(row_name, table_mass, length, side=side)
        com = table_com + cfg.com_perturbation * np.linalg.norm(table_com) / math.sqrt(3) * (
            rng.standard_normal(3)
        )
        # Perturb the second moment of mass S = tr(I)/2 - I (positive semi-definite for any real
        # body) by a congruence, so the perturbed tensor stays physical.
        second = np.trace(table_inertia) / 2 * np.eye(3) - table_inertia
        w, vec = np.linalg.eigh(second)
        second = (vec * np.clip(w, 1e-3 * w.max(), None)) @ vec.T
        scale = np.diag(np.clip(1 + cfg.inertia_perturbation * rng.standard_normal(3), 0.5, 1.5))
        second = scale @ second @ scale
        true_mass = true_fractions[i] * mass
        inertia = (np.trace(second) * np.eye(3) - second) * (true_mass / table_mass)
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
    tilt = math.radians(_PELVIC_TILT_DEG)
    pelvis_to_lab = _rot(2, -tilt)  # pelvis SCS -> upright frame (X forward, Y up, Z right)
    r = cfg.marker_diameter_m / 2
    for side in "lr":
        s = side.upper()
        zs = _side_sign(side)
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


# ----------------------------------------------------------------------------------------------
# Motion design, in the walkway frame (treadmill trials are this gait seen from the belt's frame)

# SCS (X forward, Y up, Z right) -> lab (x forward, y left, z up) for an upright subject.
_B0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _base(yaw: np.ndarray | float) -> np.ndarray:
    """SCS -> lab rotation of an upright segment facing ``yaw`` (rad about +z), (..., 3, 3)."""
    return _B0 @ _rot(1, yaw)


@dataclass(frozen=True)
class _Contact:
    """One foot contact: timing, placement and how the foot rolls over the floor."""

    foot: int  # 0 left, 1 right
    t_on: float
    t_off: float
    heel: np.ndarray  # (3,) heel point of the sole on the floor (walkway frame), m
    yaw: float  # heading of the foot, rad about +z
    pitch_on: float  # toe-up angle at contact (heel rocker), rad
    pitch_off: float  # heel-up angle at lift-off (rolling over the metatarsal heads), rad
    flat: float  # fraction of the contact at which the foot is flat
    heel_off: float  # fraction at which the heel rises
    cop: tuple[float, float]  # CoP along the sole (fraction of the heel-to-toe length): start, end
    ramp: float  # load hand-over time at both ends (walking double support), s
    slide: float = 0.0  # heel slip after contact, m
    slide_time: float = 0.03  # s
    # Foot rotation rate at touch-down and at toe-off, in units of the mean rate of the heel
    # rocker and of the heel rise (running: the foot turns at both ends, with zero angular
    # acceleration); 0: at rest at both ends (walking).
    rate_on: float = 0.0
    rate_off: float = 0.0
    roll_point: str = "pivot"  # sole point the heel rise turns about: "pivot" or "toe" (running)


def _roll(w: np.ndarray, rate: float) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1]: zero slope and curvature at 0, slope ``rate`` and zero curvature
    at 1 (``rate`` = 0: the smoothstep). Monotonic for 0 <= rate <= 2."""
    w = np.clip(w, 0.0, 1.0)
    return _smoothstep(w) + rate * w**3 * (-4.0 + 7.0 * w - 3.0 * w * w)


def _stance_pitch(c: _Contact, u: np.ndarray) -> np.ndarray:
    """Foot pitch (rad, toe up > 0) at stance fraction ``u``: heel rocker, flat, heel rise."""
    w_on = np.clip(u / max(c.flat, 1e-12), 0.0, 1.0)
    w_off = np.clip((u - c.heel_off) / max(1 - c.heel_off, 1e-12), 0.0, 1.0)
    rise = c.pitch_on * _roll(1.0 - w_on, c.rate_on)
    fall = -c.pitch_off * _roll(w_off, c.rate_off)
    return np.where(u > c.heel_off, fall, np.where(u < c.flat, rise, 0.0))


def _stance_end(c: _Contact, body: TrueBody, end: str) -> tuple[np.ndarray, ...]:
    """The foot at touch-down (``end`` "on") or toe-off ("off") of a contact without heel slide,
    walkway frame: AJC position, velocity, acceleration (3,) and pitch, its rate and its second
    derivative (rad, rad/s, rad/s^2), from the stance rolling of _stance_pitch."""
    sole = _sole(body)
    dur = c.t_off - c.t_on
    skew = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # d/dp of _rot(2, p)
    base = _base(c.yaw)
    if end == "on":  # heel rocker: pitch_on, turning toe-down at rate_on x the mean rate
        p, rate = c.pitch_on, -c.rate_on * c.pitch_on / (c.flat * dur)
        point, local = c.heel, sole["heel"]
    else:  # heel rise, turning heel-up at rate_off x the mean rate
        p, rate = -c.pitch_off, -c.rate_off * c.pitch_off / ((1 - c.heel_off) * dur)
        local = sole[c.roll_point]
        point = c.heel + base @ (local - sole["heel"])
    second = 0.0
    rotation = base @ _rot(2, p)
    position = point - rotation @ local
    velocity = -rotation @ skew @ local * rate
    acceleration = -rotation @ (skew @ skew @ local * rate**2 + skew @ local * second)
    return position, velocity, acceleration, p, rate, second


@dataclass
class _Design:
    scenario: str
    belt_speed: float  # lab x = walkway x - belt_speed t (treadmills)
    lab_shift: np.ndarray  # (3,) added to walkway positions
    contacts: list[_Contact]
    com: Any  # callable t -> (c, c_d, c_dd) in the walkway frame
    angles: Any  # callable t -> dict of joint-angle arrays (rad)
    clearance: float  # swing-foot lift of the ankle at mid-swing, m
    hover: float = 0.0  # extra lift in late swing (the heel comes down at the end), m
    lift: float = 0.0  # extra lift in early swing (the heel rises as the knee flexes), m
    load_shape: Any = None  # running: callable t -> vertical load / peak (0 in flight)
    stride_s: float = 0.0
    phase_s: float = 0.0  # a right-foot contact time, s
    swing: Any = None  # running: callable (contact, next contact, t) -> AJC (n, 3), pitch (n,)
    momentum: dict[str, float] = field(default_factory=dict)  # running: _run_momentum's numbers
    swing_shape: Any = None  # running: swing thigh and knee bump amplitudes (rad), see _swing_bumps
    hip_paths: Any = None  # running: side -> periodic (x, z) of its hip centre relative to the CoM
    notes: list[str] = field(default_factory=list)


def _sole(body: TrueBody) -> dict[str, np.ndarray]:
    """Sole points in the foot SCS: heel, metatarsal pivot, toe tip (m), and the sole length."""
    f = body.foot
    heel = np.array([-f["heel_back"], -f["ankle_height"], 0.0])
    pivot = np.array([f["metatarsal_x"], -f["ankle_height"], 0.0])
    toe = np.array([f["toe_front"], -f["ankle_height"], 0.0])
    return {"heel": heel, "pivot": pivot, "toe": toe, "length": float(toe[0] - heel[0])}


def _late_bump(x: np.ndarray) -> np.ndarray:
    """x^10 (1 - x)^3 scaled to a peak of 1 (at x = 10/13): the foot hovers in late swing and
    comes down onto the heel only at the end (C2 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    peak = (10 / 13) ** 10 * (3 / 13) ** 3
    return x**10 * (1.0 - x) ** 3 / peak


def _early_bump(x: np.ndarray) -> np.ndarray:
    """x^3 (1 - x)^6 scaled to a peak of 1 (at x = 1/3): the heel rises early in swing while the
    knee flexes (C2 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    peak = (1 / 3) ** 3 * (2 / 3) ** 6
    return x**3 * (1.0 - x) ** 6 / peak


def _skewed_bump(x: np.ndarray, a: int, b: int) -> np.ndarray:
    """x^a (1 - x)^b scaled to a peak of 1 (at x = a / (a + b)); C2 at both ends for a, b >= 3."""
    x = np.clip(x, 0.0, 1.0)
    top = a / (a + b)
    return x**a * (1.0 - x) ** b / (top**a * (1.0 - top) ** b)


def _hermite(x: np.ndarray, p0, v0, p1, v1) -> np.ndarray:
    """Quintic on [0, 1] from p0 (slope v0) to p1 (slope v1), zero second derivative at both
    ends; p and v broadcast as (..., k) against x (n,) -> (n, k)."""
    x = np.clip(x, 0.0, 1.0)[:, None]
    x3, x4, x5 = x**3, x**4, x**5
    return (
        (1 - 10 * x3 + 15 * x4 - 6 * x5) * p0
        + (x - 6 * x3 + 8 * x4 - 3 * x5) * v0
        + (10 * x3 - 15 * x4 + 6 * x5) * p1
        + (-4 * x3 + 7 * x4 - 3 * x5) * v1
    )


def _foot_states(
    t: np.ndarray,
    contacts: list[_Contact],
    body: TrueBody,
    clearance: float,
    hover: float = 0.0,
    lift: float = 0.0,
    swing=None,
):
    """Pose of one foot at times ``t`` from its contacts (sorted): rotation (n, 3, 3), AJC (n, 3),
    contact index (n,) (-1 in swing), CoP reference (n, 3), load share (n,) (walkway frame).
    ``swing`` (running) replaces the walking swing path (see _Design.swing).

    In contact the foot rolls over the heel, lies flat, then rolls over the metatarsal heads. A
    contact may begin with a short heel slide: the heel lands moving forward at
    1.5 slide / slide_time and stops ``slide`` further on (as real heels do), so that the leg
    does not have to over-extend just before heel strike. Swing paths are quintic (C2 joins).
    """
    sole = _sole(body)
    on = np.array([c.t_on for c in contacts])
    off = np.array([c.t_off for c in contacts])
    idx = np.searchsorted(on, t, side="right") - 1
    if np.any(idx < 0) or np.any((idx == len(contacts) - 1) & (t > off[-1])):
        raise ComfusionError("internal: foot contacts do not cover the simulated time")
    stance = t <= off[idx]
    n = len(t)
    pitch = np.zeros(n)
    yaw = np.zeros(n)
    ajc = np.zeros((n, 3))
    cop = np.full((n, 3), np.nan)
    share = np.zeros(n)

    def pose(yaw_, pitch_):
        return _base(yaw_) @ _rot(2, pitch_)

    def heading(c: _Contact) -> np.ndarray:
        return np.array([math.cos(c.yaw), math.sin(c.yaw), 0.0])

    def landing_speed(c: _Contact) -> float:
        return 1.5 * c.slide / c.slide_time if c.slide > 0 else 0.0

    for k, c in enumerate(contacts):
        mask = stance & (idx == k)
        if np.any(mask):
            dur = c.t_off - c.t_on
            tau = t[mask] - c.t_on
            u = tau / dur
            p = _stance_pitch(c, u)
            rotation = pose(c.yaw, p)
            heel = np.repeat(c.heel[None], len(tau), axis=0)
            if c.slide > 0:
                sliding = _hermite(
                    tau / c.slide_time, -c.slide, landing_speed(c) * c.slide_time, 0.0, 0.0
                )
                heel = heel + sliding * heading(c)
            heel_term = heel - _apply(rotation, sole["heel"])
            roll_local = sole[c.roll_point]
            pivot_point = c.heel + _base(c.yaw) @ (roll_local - sole["heel"])
            pivot_term = pivot_point - _apply(rotation, roll_local)
            ajc[mask] = np.where((p < 0)[:, None], pivot_term, heel_term)
            pitch[mask] = p
            yaw[mask] = c.yaw
            roll = _smoothstep((u - c.flat) / max(c.heel_off - c.flat, 1e-12))
            along = (c.cop[0] + (c.cop[1] - c.cop[0]) * roll) * sole["length"]
            cop[mask] = heel + along[:, None] * heading(c)
            if c.ramp > 0:
                share[mask] = _smoothstep(tau / c.ramp) * (
                    1 - _smoothstep((tau - dur + c.ramp) / c.ramp)
                )
            else:
                share[mask] = 1.0
        in_swing = ~stance & (idx == k)
        if np.any(in_swing):
            nxt = contacts[k + 1]
            duration = nxt.t_on - c.t_off
            a_pitch, b_pitch = -c.pitch_off, nxt.pitch_on
            roll_local = sole[c.roll_point]
            pivot = c.heel + _base(c.yaw) @ (roll_local - sole["heel"])
            a_pos = pivot - pose(c.yaw, a_pitch) @ roll_local
            landing = nxt.heel - nxt.slide * heading(nxt)
            b_pos = landing - pose(nxt.yaw, b_pitch) @ sole["heel"]
            b_vel = landing_speed(nxt) * heading(nxt) * duration
            s = (t[in_swing] - c.t_off) / duration
            blend = _smoothstep(s)
            if swing is None:
                ajc[in_swing] = _hermite(s, a_pos, 0.0, b_pos, b_vel)
                ajc[in_swing, 2] += (
                    clearance * _bump(s) + hover * _late_bump(s) + lift * _early_bump(s)
                )
                pitch[in_swing] = a_pitch + blend * (b_pitch - a_pitch)
            else:
                ajc[in_swing], pitch[in_swing] = swing(c, nxt, t[in_swing])
            yaw[in_swing] = c.yaw + blend * (nxt.yaw - c.yaw)
    contact_index = np.where(stance, idx, -1)
    return pose(yaw, pitch), ajc, contact_index, cop, share


class _PeriodicSeries:
    """A real periodic function from samples on one period, evaluated (with derivatives) by its
    Fourier series at any time."""

    def __init__(self, t0: float, period: float, samples: np.ndarray) -> None:
        m = len(samples)
        coefficients = np.fft.rfft(samples, axis=0) / m
        coefficients[1:] *= 2.0
        if m % 2 == 0:
            coefficients[-1] = 0.0  # drop the Nyquist term: the samples are smooth
        # Keep the harmonics that matter to 1e-9 m (or 1e-9 m/s^2 for the acceleration).
        omega = 2 * np.pi * np.arange(len(coefficients)) / period
        size = np.abs(coefficients).reshape(len(coefficients), -1).max(axis=1)
        needed = np.flatnonzero(size * np.maximum(1.0, omega**2) > 1e-9)
        coefficients = coefficients[: (needed[-1] + 1 if len(needed) else 1)]
        self.t0, self.period, self.coefficients = t0, period, coefficients
        self.omega = 2 * np.pi * np.arange(len(coefficients)) / period

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = [np.zeros((len(t), *self.coefficients.shape[1:])) for _ in range(3)]
        for start in range(0, len(t), 4096):
            tau = t[start : start + 4096] - self.t0
            phase = np.exp(1j * np.outer(tau, self.omega))  # (chunk, K)
            for order in range(3):
                weights = self.coefficients * ((1j * self.omega) ** order).reshape(
                    -1, *([1] * (self.coefficients.ndim - 1))
                )
                out[order][start : start + 4096] = np.real(
                    np.tensordot(phase, weights, axes=(1, 0))
                )
        return out[0], out[1], out[2]


def _gait_angles(kind: str, stride: float, t_ref: float, g: float, rng) -> Any:
    """Joint-angle trajectories (rad) as a function of time: pelvis, trunk, head and arms."""
    deg = math.pi / 180
    slow = rng.uniform(0, 2 * np.pi, 8)  # phases of the non-periodic gestures

    def angles(t: np.ndarray) -> dict[str, np.ndarray]:
        th = 2 * np.pi * (t - t_ref) / stride  # stride phase, 0 at right foot contact
        z = np.zeros_like(t)
        a: dict[str, np.ndarray] = {}
        if kind == "walk":
            a["pelvis_yaw"] = 4 * deg * np.cos(th)
            a["pelvis_roll"] = -3 * deg * np.sin(th)
            a["pelvis_tilt"] = _PELVIC_TILT_DEG * deg + 1.5 * deg * np.cos(2 * th)
            a["torso_axial"] = -a["pelvis_yaw"] - g * 3 * deg * np.cos(th)
            a["torso_lateral"] = g * 2 * deg * np.sin(th)
            a["torso_flex"] = 3 * deg + g * 1 * deg * np.cos(2 * th + 0.4)
            a["head_yaw"] = g * (
                3 * deg * np.cos(th) + 8 * deg * np.sin(2 * np.pi * 0.12 * t + slow[0])
            )
            a["head_roll"] = z
            a["head_nod"] = g * 2 * deg * np.cos(2 * th)
            for side, sign in (("r", -1.0), ("l", 1.0)):
                a[f"shoulder_flex_{side}"] = 5 * deg + g * 18 * deg * sign * np.cos(th)
                a[f"shoulder_abd_{side}"] = 8 * deg + g * 2 * deg * np.cos(2 * th)
                a[f"elbow_{side}"] = 25 * deg + g * 10 * deg * sign * np.cos(th - 0.3)
                a[f"pronation_{side}"] = 70 * deg + z
                a[f"wrist_{side}"] = g * 5 * deg * np.sin(th + (0 if sign > 0 else np.pi))
        elif kind == "run":
            a["pelvis_yaw"] = 6 * deg * np.cos(th)
            a["pelvis_roll"] = -4 * deg * np.sin(th)
            a["pelvis_tilt"] = (_PELVIC_TILT_DEG + 2) * deg + 2 * deg * np.cos(2 * th)
            a["torso_axial"] = -a["pelvis_yaw"] - g * 6 * deg * np.cos(th)
            a["torso_lateral"] = g * 2 * deg * np.sin(th)
            a["torso_flex"] = 8 * deg + g * 2 * deg * np.cos(2 * th + 0.4)
            # Periodic with the stride (the momentum design of _run_momentum needs it).
            a["head_yaw"] = g * 6 * deg * np.cos(th)
            a["head_roll"] = z
            a["head_nod"] = g * 3 * deg * np.cos(2 * th)
            for side, sign in (("r", -1.0), ("l", 1.0)):
                a[f"shoulder_flex_{side}"] = 10 * deg + g * 35 * deg * sign * np.cos(th)
                a[f"shoulder_abd_{side}"] = 10 * deg + g * 3 * deg * np.cos(2 * th)
                a[f"elbow_{side}"] = 85 * deg + g * 20 * deg * sign * np.cos(th - 0.4)
                a[f"pronation_{side}"] = 60 * deg + z
                a[f"wrist_{side}"] = g * 5 * deg * np.sin(th)
        else:  # standing: slow sway of the trunk, head turns and arm gestures
            w = 2 * np.pi * t
            a["pelvis_yaw"] = 2 * deg * np.sin(0.11 * w + slow[1])
            a["pelvis_roll"] = 1 * deg * np.sin(0.08 * w + slow[2])
            a["pelvis_tilt"] = _PELVIC_TILT_DEG * deg + 1 * deg * np.sin(0.09 * w + slow[3])
            a["torso_axial"] = g * 10 * deg * np.sin(0.13 * w + slow[4])
            a["torso_lateral"] = g * 3 * deg * np.sin(0.07 * w + slow[5])
            a["torso_flex"] = 2 * deg + g * 4 * deg * np.sin(0.09 * w + slow[6])
            a["head_yaw"] = g * 25 * deg * np.sin(0.10 * w + slow[7])
            a["head_roll"] = g * 3 * deg * np.sin(0.17 * w)
            a["head_nod"] = g * 8 * deg * np.sin(0.21 * w + 1.0)
            raise_r = 0.5 * (1 - np.cos(0.35 * w))
            a["shoulder_flex_r"] = 5 * deg + g * 50 * deg * raise_r
            a["shoulder_abd_r"] = 10 * deg + g * 10 * deg * np.sin(0.35 * w)
            a["elbow_r"] = 15 * deg + g * 60 * deg * 0.5 * (1 - np.cos(0.35 * w + 0.6))
            a["pronation_r"] = 70 * deg + z
            a["wrist_r"] = g * 10 * deg * np.sin(0.3 * w)
            a["shoulder_flex_l"] = 3 * deg + g * 15 * deg * np.sin(0.13 * w + 2.0)
            a["shoulder_abd_l"] = 8 * deg + g * 5 * deg * np.sin(0.17 * w)
            a["elbow_l"] = 20 * deg + g * 20 * deg * 0.5 * (1 - np.cos(0.15 * w))
            a["pronation_l"] = 70 * deg + z
            a["wrist_l"] = z
        return a

    return angles


def _walk_contacts(cfg, body, t_start, t_end, phase0, stride, x_of_time) -> list[_Contact]:
    """Alternating walking contacts covering [t_start, t_end] (walkway frame)."""
    sole = _sole(body)
    ds = 0.11 * stride  # each double support, s
    stance = stride / 2 + ds
    toe_out = math.radians(7.0)
    contacts = []
    n0 = math.floor((t_start - stance - phase0) / stride) - 1
    n1 = math.ceil((t_end - phase0) / stride) + 2
    for n in range(n0, n1):
        for foot, offset, side in ((1, 0.0, -1.0), (0, 0.5, 1.0)):
            t_on = phase0 + (n + offset) * stride
            yaw = side * toe_out
            heel_x = x_of_time(t_on)
            heel_y = side * cfg.step_width_m / 2 - sole["length"] / 2 * math.sin(yaw)
            contacts.append(
                _Contact(
                    foot=foot,
                    t_on=t_on,
                    t_off=t_on + stance,
                    heel=np.array([heel_x, heel_y, 0.0]),
                    yaw=yaw,
                    pitch_on=math.radians(_WALK_PITCH_ON),
                    pitch_off=math.radians(40.0),
                    flat=0.15,
                    heel_off=_WALK_HEEL_OFF,
                    cop=(
                        _WALK_COP_START,
                        float((sole["pivot"][0] - sole["heel"][0]) / sole["length"]),
                    ),
                    ramp=ds,
                    slide=_WALK_SLIDE * cfg.height_m,
                )
            )
    return sorted(contacts, key=lambda c: c.t_on)


def _zmp_com(target: np.ndarray, t0: float, stride: float, speed: float, com_z) -> _PeriodicSeries:
    """Horizontal CoM that is the periodic solution of c - c_z c_dd / (c_z_dd + g) = target.

    ``target`` (_ZMP_POINTS, >= 2) samples the right-hand side over one stride from ``t0`` (walkway
    frame); it advances by speed x stride per stride. The periodic part is solved by Fourier
    collocation; the series returned is c - (speed t, 0).
    """
    m = len(target)
    t = t0 + np.arange(m) * stride / m
    z = np.array(target[:, :2], dtype=float)
    z[:, 0] -= speed * t
    cz, _, czdd = com_z(t)
    gain = cz / (czdd + GRAVITY)
    omega = 2 * np.pi * np.fft.fftfreq(m, d=stride / m)
    second = np.real(np.fft.ifft(-(omega**2)[:, None] * np.fft.fft(np.eye(m), axis=0), axis=0))
    system = np.eye(m) - gain[:, None] * second
    periodic = np.linalg.solve(system, z)
    return _PeriodicSeries(t0, stride, periodic)


def _design(
    cfg: SimulationConfig,
    body: TrueBody,
    t_start: float,
    t_end: float,
    height: float,
    seed_seq: np.random.SeedSequence,
    lever: np.ndarray | None = None,
) -> _Design:
    """The scenario's motion for a mean CoM height ``height`` (m, above the floor); ``lever``
    (walking) is the angular-momentum term of the ZMP equation to design the CoM against."""
    rng = np.random.default_rng(seed_seq)  # the same draws at every call
    sole = _sole(body)
    g = cfg.gesticulation
    H = body.height_m
    if cfg.scenario == "standing":
        toe_out = math.radians(7.0)
        contacts = []
        for foot, side in ((0, 1.0), (1, -1.0)):
            yaw = side * toe_out
            heel = np.array(
                [
                    -body.foot["heel_back"],
                    side * cfg.step_width_m / 2 - sole["length"] / 2 * math.sin(yaw),
                    0.0,
                ]
            )
            contacts.append(
                _Contact(
                    foot,
                    t_start - 1.0,
                    t_end + 1.0,
                    heel,
                    yaw,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                    (0.45, 0.45),
                    0.0,
                )
            )
        freqs = np.array([0.07, 0.17, 0.33, 0.61])
        amp_ap = np.array([6.0, 4.0, 2.0, 1.0]) * 1e-3 * H / 1.75
        amp_ml = np.array([3.0, 2.5, 1.5, 0.8]) * 1e-3 * H / 1.75
        phases = rng.uniform(0, 2 * np.pi, (3, 4))
        x_mean = 0.05 * H / 1.75  # over the mid-foot, a little in front of the ankles

        def com(t):
            w = 2 * np.pi * freqs
            arg = np.outer(t, w)
            out = []
            for order in range(3):
                factor = w**order
                shift = order * np.pi / 2
                xs = (amp_ap * factor * np.sin(arg + phases[0] + shift)).sum(axis=1) + (
                    x_mean if order == 0 else 0
                )
                ys = (amp_ml * factor * np.sin(arg + phases[1] + shift)).sum(axis=1)
                zs = (
                    np.array([1.5e-3, 0.7e-3, 0, 0]) * factor * np.sin(arg + phases[2] + shift)
                ).sum(axis=1)
                zs = zs + (height if order == 0 else 0)
                out.append(np.column_stack([xs, ys, zs]))
            return tuple(out)

        return _Design(
            "standing", 0.0, np.zeros(3), contacts, com,
            _gait_angles("stand", 1.0, 0.0, g, rng), 0.0,
        )  # fmt: skip

    if cfg.scenario in ("treadmill-walk", "overground-walk"):
        return _walking_design(cfg, body, t_start, t_end, height, rng, lever)
    return _running_design(cfg, body, t_start, t_end, height, rng)


def _walking_design(cfg, body, t_start, t_end, height, rng, lever=None) -> _Design:
    """Walking: planted feet, a CoP that rolls heel to toe and hands over in double support, and
    the horizontal CoM that puts the zero-moment point of the whole body, including the rate of
    its angular momentum (eq. 8 of Carpentier et al.), on that CoP reference."""
    H = body.height_m
    v = float(cfg.speed_m_s)
    stride = 2.0 / cfg.step_frequency_hz
    phase0 = -rng.uniform(0, stride)
    amplitude_z = _WALK_BOUNCE * H
    ds = 0.11 * stride
    t_mid = phase0 + ds / 2  # lowest CoM in the middle of double support
    angles = _gait_angles("walk", stride, phase0, cfg.gesticulation, rng)

    def com_z(t):
        w = 4 * np.pi / stride
        arg = w * (t - t_mid)
        return (
            height - amplitude_z * np.cos(arg),
            amplitude_z * w * np.sin(arg),
            amplitude_z * w * w * np.cos(arg),
        )

    # Heel strikes land about half a step length ahead of the body.
    contacts = _walk_contacts(
        cfg, body, t_start, t_end, phase0, stride, lambda t_on: v * t_on + 0.25 * v * stride
    )

    def z_ref(t):
        total = np.zeros((len(t), 3))
        for foot in (0, 1):
            own = [c for c in contacts if c.foot == foot]
            _, _, index, cop, share = _foot_states(t, own, body, 0.0)
            total += np.where((index >= 0)[:, None], share[:, None] * np.nan_to_num(cop), 0.0)
        return total

    treadmill = cfg.scenario == "treadmill-walk"
    t_grid = phase0 + np.arange(_ZMP_POINTS) * stride / _ZMP_POINTS
    target = z_ref(t_grid)
    if lever is not None:
        target[:, :2] -= lever
    series = _zmp_com(target, phase0, stride, v, com_z)

    def com(t):
        c, cd, cdd = series(t)
        z, zd, zdd = com_z(t)
        return (
            np.column_stack([c[:, 0] + v * t, c[:, 1], z]),
            np.column_stack([cd[:, 0] + v, cd[:, 1], zd]),
            np.column_stack([cdd[:, 0], cdd[:, 1], zdd]),
        )

    mean_x = float(series.coefficients[0, 0].real)
    if treadmill:
        shift = np.array([-mean_x, 0.0, 0.0])
    else:  # overground: centred on the lab origin at mid-trial
        shift = np.array([-(mean_x + v * cfg.duration_s / 2), 0.0, 0.0])
    return _Design(
        cfg.scenario, v if treadmill else 0.0, shift, contacts, com, angles,
        0.012 * H, hover=_WALK_HOVER * H, lift=_WALK_LIFT * H, stride_s=stride, phase_s=phase0,
    )  # fmt: skip


def _zmp_lever(design: _Design, body: TrueBody, mass: float) -> np.ndarray:
    """The angular-momentum term of the ZMP (eq. 8), [-L_dot_y, L_dot_x] / (m (c_z_dd + g)),
    over one stride of ``design`` at the collocation points (_ZMP_POINTS, 2), m."""
    fine = 2 * _ZMP_POINTS
    h = design.stride_s / fine
    t = design.phase_s + np.arange(-_PAD, fine + _PAD) * h
    pose = _pose(design, body, t)
    c, cd, cdd = design.com(t[_PAD:-_PAD])
    _, L_dot, _, _ = _segment_dynamics(pose["R"], pose["O"], body, h, c, cd, cdd)
    load = mass * (cdd[::2, 2] + GRAVITY)
    return np.column_stack([-L_dot[::2, 1], L_dot[::2, 0]]) / load[:, None]


class _PiecewiseCoM:
    """CoM from a piecewise-polynomial acceleration, integrated exactly: c = C2(t) + a + b t."""

    def __init__(
        self,
        acceleration: interpolate.PPoly,
        window: tuple[float, float],
        mean_velocity,
        mean_position,
    ):
        self.c2 = acceleration.antiderivative(2)
        c3 = self.c2.antiderivative()
        t0, t1 = window
        span = t1 - t0
        self.b = np.asarray(mean_velocity) - (self.c2(t1) - self.c2(t0)) / span
        mean_c2 = (c3(t1) - c3(t0)) / span
        self.a = np.asarray(mean_position) - mean_c2 - self.b * (t0 + t1) / 2
        self.acceleration = acceleration

    def __call__(self, t):
        return (
            self.c2(t) + self.a + np.outer(t, self.b),
            self.c2(t, 1) + self.b,
            self.acceleration(t),
        )


def _run_pulse() -> np.ndarray:
    """Unit-mean vertical stance pulse b(u), u in [0, 1]: coefficients of powers 0..6 of u.

    b is proportional to x^2 (1 - kappa x), x = u (1 - u): zero with zero slope at touch-down and
    toe-off (the force rises smoothly from zero), and flatter-topped than x^2 alone, so that the
    peak is 1.64 times the mean (at 3 m/s about 2.4 body weights, as measured) and the CoM sinks
    about 6 cm in stance.
    """
    k = _RUN_PULSE_KAPPA
    raw = np.array([0.0, 0.0, 1.0, -(2.0 + k), 1.0 + 3.0 * k, -3.0 * k, k])
    return raw / (1.0 / 30.0 - k / 140.0)


def _run_swing_targets(speed: float) -> tuple[tuple, tuple]:
    """Sagittal joint angles the swing leg passes through, deg, as (fraction of swing, angle,
    whether the angle is an offset from the touch-down angle): thigh angle from the vertical
    (forward > 0) and knee flexion. From mean curves of treadmill running at 3-4 m/s
    (Novacheck 1998; Fukuchi et al. 2017): after toe-off the knee flexes quickly, to about
    70 + 8 v degrees just after mid-swing, while the thigh swings forward; in late swing the
    thigh is a few degrees ahead of its landing angle and the knee extends onto its landing
    angle (relative to the landing, so that the approach suits every body and speed)."""
    knee = (70.0 + 8.0 * speed) / 95.0
    thigh = ((0.38, 8.0, False), (0.54, 21.0, False), (0.8, _RUN_LATE[0], True))
    flexion = ((0.46, 93.0 * knee, False), (0.62, 85.0 * knee, False), (0.82, _RUN_LATE[1], True))
    return thigh, flexion


_RUN_LATE = (4.0, 18.0)  # late swing: thigh and knee angles above their landing values, deg
_RUN_SWING_KNEE_MIN = (12.0, 30.0)  # deg: with measured hip paths, with the nominal hip
_RUN_LIFT = (0.025, 0.012)  # foot lift after toe-off and before touch-down / stature
_RUN_FOOT_FOLLOWS_SHANK = 0.4  # how far the swing foot turns towards the shank's tilt


# Centres and widths (fractions of swing) of the C2 bumps that _run_momentum may add to the swing
# thigh angle and knee flexion.
_RUN_SWING_BUMPS = ((0.1, 0.2), (0.25, 0.3), (0.5, 0.4), (0.75, 0.3), (0.9, 0.2))


def _swing_bumps(s: np.ndarray) -> np.ndarray:
    """(n, B) the swing-shape bumps of _RUN_SWING_BUMPS at swing fractions s (peak 1)."""
    return np.column_stack(
        [_bump((s - centre) / width + 0.5) for centre, width in _RUN_SWING_BUMPS]
    )


def _sagittal_leg(rel: np.ndarray, vel: np.ndarray, acc: np.ndarray, thigh: float, shank: float):
    """Thigh angle and knee flexion (rad) with their first two time derivatives for an ankle at
    ``rel`` (x forward, z up; m) from the hip moving with ``vel``, ``acc``; the knee in front."""
    r = math.hypot(rel[0], rel[1])
    cos_knee = (r * r - thigh * thigh - shank * shank) / (2 * thigh * shank)
    knee = math.acos(min(1.0, max(-1.0, cos_knee)))
    theta = math.atan2(rel[0], -rel[1]) + math.asin(min(1.0, shank * math.sin(knee) / r))
    lower = theta - knee
    jacobian = np.array(
        [
            [thigh * math.cos(theta) + shank * math.cos(lower), -shank * math.cos(lower)],
            [thigh * math.sin(theta) + shank * math.sin(lower), -shank * math.sin(lower)],
        ]
    )
    # (least squares: a leg stretched beyond reach, tried while calibrating, is singular)
    rates = np.linalg.lstsq(jacobian, vel, rcond=None)[0]
    centripetal = thigh * rates[0] ** 2 * np.array([-math.sin(theta), math.cos(theta)]) + shank * (
        rates[0] - rates[1]
    ) ** 2 * np.array([-math.sin(lower), math.cos(lower)])
    seconds = np.linalg.lstsq(jacobian, acc - centripetal, rcond=None)[0]
    return (theta, rates[0], seconds[0]), (knee, rates[1], seconds[1])


def _run_hip_offset(body: TrueBody) -> np.ndarray:
    """Nominal mid-hip position relative to the CoM in running, (x forward, z up), m: the pelvis
    at its running tilt, its origin (LJC) a little behind the CoM (the trunk leans forward)."""
    tilt = math.radians(_PELVIC_TILT_DEG + 2.0)
    midh = _rot(2, -tilt) @ body.sites["MIDH"][1]  # SCS: X forward, Y up
    return np.array([midh[0] - 0.017 * body.height_m, midh[1]])


def _running_design(cfg, body, t_start, t_end, height, rng) -> _Design:
    """Running: stance force pulses (zero in flight) integrated exactly into the CoM; the feet are
    placed under the centre of pressure that force direction implies; the swing feet follow
    paths designed relative to the CoM from joint-angle targets (knee flexed in swing)."""
    sole = _sole(body)
    v = float(cfg.speed_m_s)
    step = 1.0 / cfg.step_frequency_hz
    duty = float(np.clip(_RUN_DUTY * math.sqrt(3.0 / v), 0.45, 0.85))
    stance = duty * step
    stride = 2 * step
    phase0 = -rng.uniform(0, stride)
    # Vertical acceleration g (step / stance) b(u) - g: the pulses carry the body weight.
    pulse = _run_pulse()
    lift = GRAVITY * step / stance
    # Fore-aft force f_x = g(u) f_z, g quadratic: the line of action passes through the CoM and
    # meets the floor at the CMP, which rolls from cop_start to cop_end along the sole while the
    # CoM travels v x stance; the heel lands (0.06 + 0.04 v) x H / 1.75 m ahead of the CoM. The
    # CoM passes over the foot before mid-stance (braking is shorter than propulsion, as
    # measured), and g has no net impulse, so the mean speed stays v.
    cop_start, cop_end = 0.2, 0.72
    heel_ahead = (0.06 + 0.04 * v) * body.height_m / 1.75
    g0 = -(heel_ahead + cop_start * sole["length"]) / height
    g1 = -(heel_ahead + cop_end * sole["length"] - v * stance) / height
    second = float(np.sum(pulse / (np.arange(len(pulse)) + 3)))  # integral of u^2 b(u)
    a1, a2 = np.linalg.solve([[1.0, 1.0], [0.5, second]], [g1 - g0, -g0])
    pulse_x = np.polynomial.polynomial.polymul([g0, a1, a2], pulse)
    k_y = (cfg.step_width_m / 2) / height  # f_y = -side k_y f_z (side +1 left)
    n0 = math.floor((t_start - stride - phase0) / step) - 2
    n1 = math.ceil((t_end - phase0) / step) + 3
    timing = [(phase0 + n * step, 1 if n % 2 == 0 else 0) for n in range(n0, n1)]  # (t_on, foot)
    # Acceleration PPoly over alternating stance / flight intervals (highest power first).
    order = len(pulse_x)
    scale = stance ** -np.arange(order)  # u^p = tau^p / stance^p
    b_u = np.r_[pulse, np.zeros(order - len(pulse))] * scale
    bx_u = pulse_x * scale
    breaks, coefficients = [], []
    for t_on, foot in timing:
        side = 1.0 if foot == 0 else -1.0
        cz = lift * b_u
        cz[0] -= GRAVITY
        cx = lift * bx_u
        cy = -side * k_y * lift * b_u
        coefficients.append(np.stack([cx, cy, cz], axis=-1)[::-1])
        breaks.append(t_on)
        flight = np.zeros((order, 3))
        flight[-1, 2] = -GRAVITY
        coefficients.append(flight)
        breaks.append(t_on + stance)
    breaks.append(timing[-1][0] + step)
    acceleration = interpolate.PPoly(np.stack(coefficients, axis=1), np.array(breaks))
    window = (timing[1][0], timing[1][0] + 2 * stride)
    com = _PiecewiseCoM(acceleration, window, [v, 0.0, 0.0], [v * sum(window) / 2, 0.0, height])

    contacts = []
    toe_out = math.radians(3.0)
    t_on_all = np.array([t for t, _ in timing])
    c_on, _, _ = com(t_on_all)
    for (t_on, foot), c in zip(timing, c_on, strict=True):
        side = 1.0 if foot == 0 else -1.0
        cop = np.array([c[0] - c[2] * g0, c[1] + side * c[2] * k_y, 0.0])  # CMP at u = 0
        yaw = side * toe_out
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        contacts.append(
            _Contact(
                foot=foot,
                t_on=t_on,
                t_off=t_on + stance,
                heel=cop - cop_start * sole["length"] * heading,
                yaw=yaw,
                pitch_on=math.radians(_RUN_FOOT["pitch_on_deg"]),
                pitch_off=math.radians(_RUN_FOOT["pitch_off_deg"]),
                flat=_RUN_FOOT["flat"],
                heel_off=_RUN_FOOT["heel_off"],
                cop=(cop_start, cop_end),
                ramp=0.0,
                rate_on=_RUN_ROLL_RATE[0],
                rate_off=_RUN_ROLL_RATE[1],
                roll_point="toe",  # runners push off over the toes
            )
        )
    peak = float(np.polynomial.polynomial.polyval(0.5, pulse))

    def load_shape(t):
        idx = np.clip(np.searchsorted(t_on_all, t, side="right") - 1, 0, None)
        u = (t - t_on_all[idx]) / stance
        inside = (u >= 0) & (u <= 1)
        return (
            np.where(inside, np.polynomial.polynomial.polyval(np.clip(u, 0, 1), pulse), 0.0) / peak
        )

    hip = _run_hip_offset(body)
    targets = _run_swing_targets(v)
    lengths = {
        side: (body.segment(f"thigh_{side}").length_m, body.segment(f"leg_{side}").length_m)
        for side in "lr"
    }

    def swing(prev: _Contact, nxt: _Contact, t: np.ndarray):
        """AJC (n, 3) and foot pitch (n,) in swing from toe-off of ``prev`` to touch-down of
        ``nxt``. Sagittal: the thigh angle and knee flexion are quintic splines through the
        targets that join the stance motion at both ends (C2; the ends by inverse kinematics
        about the nominal hip, which moves with the CoM), turned into the ankle by forward
        kinematics; lateral: the quintic between the ends. The pitch is the quintic that joins
        the stance pitch at both ends, lowered in mid-swing so that the foot follows the shank."""
        t_a, t_b = prev.t_off, nxt.t_on
        duration = t_b - t_a
        a_pos, a_vel, a_acc, a_p, a_rate, a_second = _stance_end(prev, body, "off")
        b_pos, b_vel, b_acc, b_p, b_rate, b_second = _stance_end(nxt, body, "on")
        c, cd, cdd = com(np.array([t_a, t_b]))
        side = "l" if prev.foot == 0 else "r"
        hip_at = design.hip_paths[side] if design.hip_paths else None
        # While the hips are only estimated, design with a slightly longer virtual leg, so that
        # no end of the swing is near full extension about the estimate.
        thigh, shank = (x * (1.0 if hip_at else 1.04) for x in lengths[side])

        def hip_state(times):  # the hip (x, z) relative to the CoM and its derivatives
            if hip_at is None:
                zero = np.zeros((len(times), 2))
                return np.broadcast_to(hip, (len(times), 2)), zero, zero
            return hip_at(times)

        hips = hip_state(np.array([t_a, t_b]))
        sagittal = [0, 2]
        ends = [
            _sagittal_leg(
                (pos - c[k])[sagittal] - hips[0][k], (vel - cd[k])[sagittal] - hips[1][k],
                (acc - cdd[k])[sagittal] - hips[2][k], thigh, shank,
            )
            for k, (pos, vel, acc) in enumerate(((a_pos, a_vel, a_acc), (b_pos, b_vel, b_acc)))
        ]  # fmt: skip
        s = (t - t_a) / duration
        angles = []
        for j, via in enumerate(targets):
            start, stop = ends[0][j], ends[1][j]
            spline = interpolate.make_interp_spline(
                [0.0, *(f for f, _, _ in via), 1.0],
                [
                    start[0],
                    *(math.radians(a) + (stop[0] if relative else 0.0) for _, a, relative in via),
                    stop[0],
                ],
                k=5,
                bc_type=(
                    [(1, start[1] * duration), (2, start[2] * duration**2)],
                    [(1, stop[1] * duration), (2, stop[2] * duration**2)],
                ),
            )
            angles.append(spline(s))
        theta, knee = angles
        # Shape corrections chosen by _run_momentum (rad): C2 bumps on both angles, per leg.
        bumps = _swing_bumps(s)
        n_bumps = len(_RUN_SWING_BUMPS)
        own = design.swing_shape[(0 if side == "l" else 2 * n_bumps) :][: 2 * n_bumps]
        theta = theta + bumps @ own[:n_bumps]
        knee = knee + bumps @ own[n_bumps:]
        # The swing knee never straightens: a smooth floor (softplus, width 2 deg) at
        # _RUN_SWING_KNEE_MIN (higher while the hips are only estimated); it leaves the ends
        # (landing and toe-off angles well above it) as they are, to 1e-4 deg.
        floor = math.radians(_RUN_SWING_KNEE_MIN[0 if design.hip_paths else 1])
        width = math.radians(2.0)
        knee = floor + width * np.logaddexp(0.0, (knee - floor) / width)
        lower = theta - knee
        lateral = _hermite2(
            s, a_pos[1:2] - c[0, 1:2], a_vel[1:2] - cd[0, 1:2], a_acc[1:2] - cdd[0, 1:2],
            b_pos[1:2] - c[1, 1:2], b_vel[1:2] - cd[1, 1:2], b_acc[1:2] - cdd[1, 1:2], duration,
        )[:, 0]  # fmt: skip
        hip_now = hip_state(t)[0]
        # The foot lifted clear of the floor after toe-off and before touch-down (C2 bumps).
        early, late = _RUN_LIFT
        lift = body.height_m * (early * _skewed_bump(s, 3, 10) + late * _skewed_bump(s, 8, 3))
        relative = np.column_stack(
            [
                hip_now[:, 0] + thigh * np.sin(theta) + shank * np.sin(lower),
                lateral,
                hip_now[:, 1] - thigh * np.cos(theta) - shank * np.cos(lower) + lift,
            ]
        )
        position = com(t)[0] + relative
        ends_pitch = (
            np.array([a_p]), np.array([a_rate]), np.array([a_second]),
            np.array([b_p]), np.array([b_rate]), np.array([b_second]),
        )  # fmt: skip
        pitch = _hermite2(s, *ends_pitch, duration)[:, 0]
        middle = _hermite2(np.array([0.5]), *ends_pitch, duration)[0, 0]
        return position, pitch + _RUN_FOOT_FOLLOWS_SHANK * (shank_pitch - middle) * _bump(s)

    # Foot pitch in mid-swing: the shank's tilt at mid-swing, the ankle 10 deg dorsiflexed.
    def mid_swing(via) -> float:  # the absolute targets' value half-way through swing, deg
        absolute = [(f, a) for f, a, relative in via if not relative]
        return float(np.interp(0.5, [f for f, _ in absolute], [a for _, a in absolute]))

    shank_pitch = math.radians(mid_swing(targets[0]) - mid_swing(targets[1]) + 10.0)

    treadmill = cfg.scenario == "treadmill-run"
    shift = np.array([0.0 if treadmill else -v * cfg.duration_s / 2, 0.0, 0.0])  # mean c = v t
    design = _Design(
        cfg.scenario, v if treadmill else 0.0, shift, contacts, com,
        _gait_angles("run", stride, phase0, cfg.gesticulation, rng), 0.0,
        load_shape=load_shape, stride_s=stride, phase_s=phase0, swing=swing,
        swing_shape=np.zeros(4 * len(_RUN_SWING_BUMPS)),
    )  # fmt: skip
    return design


# ----------------------------------------------------------------------------------------------
# Pose: angles + feet + leg inverse kinematics + the pelvis placed to put the CoM on c(t)


def _leg_ik(hip, ankle, hint, thigh, shank):
    """Knee position and thigh/shank SCS rotations (n, 3, 3) from hip and ankle centres.

    The knee flexes in the plane of hip, ankle and the forward ``hint``; that plane's normal is
    the knee (and ankle) flexion axis, the Z axis of both SCS (pointing right).
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=1)
    reach = d / (thigh + shank)
    d_used = np.minimum(d, (thigh + shank) * (1 - 1e-12))
    u = d_vec / d[:, None]
    along = (thigh**2 - shank**2 + d_used**2) / (2 * d_used)
    across = np.sqrt(np.clip(thigh**2 - along**2, 0.0, None))
    v = _unit(hint - np.einsum("ij,ij->i", hint, u)[:, None] * u)
    knee = hip + along[:, None] * u + across[:, None] * v
    z = _unit(_cross(u, v))
    y_thigh = _unit(hip - knee)
    y_shank = _unit(knee - ankle)
    r_thigh = np.stack([_cross(y_thigh, z), y_thigh, z], axis=-1)
    r_shank = np.stack([_cross(y_shank, z), y_shank, z], axis=-1)
    return knee, r_thigh, r_shank, reach


def _pose(design: _Design, body: TrueBody, t: np.ndarray, strict: bool = True) -> dict[str, Any]:
    """Segment frames (walkway frame) at times ``t``: R (n, S, 3, 3), origins O (n, S, 3), and the
    feet's contact states; the pelvis is placed so that the CoM is design.com(t)."""
    n = len(t)
    c, _, _ = design.com(t)
    a = design.angles(t)
    idx = {name: i for i, name in enumerate(SEGMENTS)}
    R = np.zeros((n, len(SEGMENTS), 3, 3))
    O = np.zeros((n, len(SEGMENTS), 3))
    site = body.sites
    seg = body.segment

    R_p = _B0 @ _rot(1, a["pelvis_yaw"]) @ _rot(0, a["pelvis_roll"]) @ _rot(2, -a["pelvis_tilt"])
    upright = _rot(2, math.radians(_PELVIC_TILT_DEG))
    R_t = (
        R_p
        @ upright
        @ _rot(1, a["torso_axial"])
        @ _rot(0, a["torso_lateral"])
        @ _rot(2, -a["torso_flex"])
    )
    R_h = R_t @ _rot(1, a["head_yaw"]) @ _rot(0, a["head_roll"]) @ _rot(2, -a["head_nod"])
    R[:, idx["pelvis"]], R[:, idx["torso"]], R[:, idx["head_neck"]] = R_p, R_t, R_h
    cjc = _apply(R_t, -site["LJC_t"][1])  # relative to the LJC (pelvis origin)
    O[:, idx["torso"]] = cjc
    O[:, idx["head_neck"]] = cjc
    for side in "lr":
        zs = _side_sign(side)
        R_a = R_t @ _rot(2, a[f"shoulder_flex_{side}"]) @ _rot(0, -zs * a[f"shoulder_abd_{side}"])
        R_f = R_a @ _rot(2, a[f"elbow_{side}"]) @ _rot(1, zs * a[f"pronation_{side}"])
        R_w = R_f @ _rot(2, a[f"wrist_{side}"])
        sjc = cjc + _apply(R_t, site[f"SJC_{side}"][1])
        ejc = sjc + _apply(R_a, site[f"EJC_{side}"][1])
        wjc = ejc + _apply(R_f, site[f"WJC_{side}"][1])
        for name, rot, origin in (("arm", R_a, sjc), ("forearm", R_f, ejc), ("hand", R_w, wjc)):
            R[:, idx[f"{name}_{side}"]] = rot
            O[:, idx[f"{name}_{side}"]] = origin

    feet = {}
    for foot, side in ((0, "l"), (1, "r")):
        own = [contact for contact in design.contacts if contact.foot == foot]
        rot, ajc, index, cop, share = _foot_states(
            t, own, body, design.clearance, design.hover, design.lift, design.swing
        )
        R[:, idx[f"foot_{side}"]] = rot
        O[:, idx[f"foot_{side}"]] = ajc
        feet[side] = {"contact": index, "cop": cop, "share": share}

    masses = body.masses
    com_local = np.array([s.com_scs_m for s in body.segments])
    rigid = [idx[n] for n in SEGMENTS if not n.startswith(("thigh", "leg", "foot"))]
    legs = [idx[n] for n in SEGMENTS if n.startswith(("thigh", "leg"))]
    feet_idx = [idx["foot_l"], idx["foot_r"]]

    def weighted(indices):
        points = O[:, indices] + np.einsum("nsij,sj->nsi", R[:, indices], com_local[indices])
        return np.einsum("s,nsi->ni", masses[indices], points)

    fixed = weighted(feet_idx)
    rigid_part = weighted(rigid)  # with the pelvis origin at 0
    m_total, m_rigid = masses.sum(), masses[rigid].sum()
    forward = R_p[:, :, 0].copy()
    forward[:, 2] = 0.0
    # First guess: each leg's CoM at 0.6 hip + 0.4 ankle (linear in the pelvis position).
    m_legs = masses[legs].sum()
    hips = sum(_apply(R_p, site[f"HJC_{side}"][1]) for side in "lr") / 2
    ankles = (O[:, idx["foot_l"]] + O[:, idx["foot_r"]]) / 2
    pelvis = (m_total * c - fixed - rigid_part - m_legs * (0.6 * hips + 0.4 * ankles)) / (
        m_rigid + 0.6 * m_legs
    )
    reach = np.zeros((n, 2))

    def place_legs(pelvis_origin):
        for k, side in enumerate("lr"):
            hip = pelvis_origin + _apply(R_p, site[f"HJC_{side}"][1])
            ankle = O[:, idx[f"foot_{side}"]]
            # The foot's heading from its lateral axis (its pitch may pass the vertical in swing).
            heading = _cross([0.0, 0.0, 1.0], R[:, idx[f"foot_{side}"]][:, :, 2])
            heading[:, 2] = 0.0
            hint = _unit(_unit(heading) + _unit(forward))
            thigh, shank = seg(f"thigh_{side}").length_m, seg(f"leg_{side}").length_m
            knee, r_thigh, r_shank, reach[:, k] = _leg_ik(hip, ankle, hint, thigh, shank)
            R[:, idx[f"thigh_{side}"]], O[:, idx[f"thigh_{side}"]] = r_thigh, hip
            R[:, idx[f"leg_{side}"]], O[:, idx[f"leg_{side}"]] = r_shank, knee
        return weighted(legs)

    # Newton iterations; the Jacobian of the legs' part by differences (the knee moves a lot
    # for a small hip displacement when the leg is nearly straight).
    residual_scale = 1e-12 * m_total
    for _ in range(60):
        legs_now = place_legs(pelvis)
        error = m_total * c - fixed - rigid_part - m_rigid * pelvis - legs_now
        if np.max(np.abs(error)) < residual_scale:
            break
        jacobian = np.repeat((m_rigid * np.eye(3))[None], n, axis=0)
        for axis in range(3):
            step = np.zeros(3)
            step[axis] = 1e-6
            jacobian[:, :, axis] += (place_legs(pelvis + step) - legs_now) / 1e-6
        try:
            step = np.linalg.solve(jacobian, error[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            step = error / m_total
        length = np.linalg.norm(step, axis=1, keepdims=True)
        pelvis = pelvis + step * np.minimum(1.0, 0.05 / np.maximum(length, 1e-300))  # <= 5 cm
    else:
        # Only a design whose legs cannot reach (tried while calibrating the CoM height) may fail.
        if strict:
            raise ComfusionError("internal: the pelvis placement did not converge")
        reach[:] = np.inf
    for i in rigid:
        O[:, i] += pelvis
    place_legs(pelvis)
    return {"R": R, "O": O, "feet": feet, "reach": reach, "com": c}


def _calibrated_design(cfg, body, seed_seq, t_start, t_end) -> _Design:
    """The design whose mean CoM height keeps the legs just short of full extension.

    The largest hip-ankle distance is _WALK_REACH x (thigh + shank) for walking, 0.998 standing,
    and for running _RUN_REACH at 3 m/s in stance (the landing knee flexed; less the faster);
    the height is found by a bracketed regula falsi. Walking then alternates: the ZMP lever of
    the current motion's angular momentum, and the height again (the lever changes the CoM path
    a little, and with it the legs' reach). Running: the hips' paths are measured and the swing
    designed about them (twice), then the momentum design (_run_momentum).
    """
    # Running lands on a more flexed knee the faster it goes (the leg shortens faster then).
    run_reach = _RUN_REACH - _RUN_REACH_PER_SPEED * (float(cfg.speed_m_s or 3.0) - 3.0)
    target = {"treadmill-run": run_reach, "standing": 0.998}.get(cfg.scenario, _WALK_REACH)
    walking = cfg.scenario in ("treadmill-walk", "overground-walk")
    if cfg.scenario == "standing":  # slow, non-periodic sway and gestures: the whole trial
        t = np.arange(t_start, t_end, 1 / 25.0)
    elif cfg.scenario == "treadmill-run":  # periodic, fast: one stride, finely sampled
        probe = _design(cfg, body, t_start, t_end, 0.55 * body.height_m, seed_seq)
        t = np.arange(0.0, probe.stride_s, 1 / 500.0)
    else:  # periodic gaits: three strides from the start of the trial tell the largest reach
        probe = _design(cfg, body, t_start, t_end, 0.55 * body.height_m, seed_seq)
        t = np.arange(0.0, min(t_end, 3 * probe.stride_s + 0.1), 1 / 100.0)
    lever = None

    hip_paths = None

    def excess(height: float) -> float:
        design = _design(cfg, body, t_start, t_end, height, seed_seq, lever)
        design.hip_paths = hip_paths
        pose = _pose(design, body, t, strict=False)
        reach = pose["reach"]
        if cfg.scenario == "treadmill-run":
            # The stance legs set the height; the swing paths (relative to the CoM) stay
            # bent by design (checked in _run_momentum).
            stance = np.column_stack([pose["feet"][side]["contact"] >= 0 for side in "lr"])
            reach = np.where(stance, reach, 0.0)
        return min(float(reach.max()), 1.5) - target

    def fit(low: float, high: float) -> tuple[float, float]:
        f_low, f_high = excess(low), excess(high)
        if f_low > 0 or f_high < 0:
            raise ComfusionError(
                "no CoM height lets the legs reach the feet with these settings; try another "
                "step frequency, speed or step width"
            )
        side = 0
        for _ in range(40):
            middle = (low * f_high - high * f_low) / (f_high - f_low)
            f_mid = excess(middle)
            if abs(f_mid) < 1e-4:
                return middle, f_mid + target
            if f_mid < 0:
                low, f_low = middle, f_mid
                if side == -1:
                    f_high /= 2  # Illinois step: keep the stale end from stalling the search
                side = -1
            else:
                high, f_high = middle, f_mid
                if side == 1:
                    f_low /= 2
                side = 1
        return middle, f_mid + target

    # Running: below about 0.47 H the swing paths (designed relative to the CoM) sweep too low.
    low = 0.47 if cfg.scenario == "treadmill-run" else 0.35
    height, reach = fit(low * body.height_m, 0.62 * body.height_m)
    design = _design(cfg, body, t_start, t_end, height, seed_seq, lever)
    if walking:
        for _ in range(2):
            lever = _zmp_lever(design, body, cfg.body_mass_kg)
            height, reach = fit(height - 0.03, height + 0.03)
            design = _design(cfg, body, t_start, t_end, height, seed_seq, lever)
    if cfg.scenario == "treadmill-run":
        # The swing paths are designed relative to the hips: measure where the hips are, design
        # again, twice; then the height once more, and the momentum.
        for _ in range(2):
            hip_paths = _measure_hip_paths(design, body)
            height, reach = fit(height - 0.03, height + 0.03)
            design = _design(cfg, body, t_start, t_end, height, seed_seq, lever)
            design.hip_paths = hip_paths
        design.momentum = _run_momentum(cfg, body, design)
        design.notes.append(
            f"momentum design: {design.momentum.get('iterations', 0)} iterations, L_dot in "
            f"flight <= {design.momentum['flight_L_dot_nm']:.2f} N·m at its collocation points, "
            f"peak |L| {design.momentum['peak_L_kg_m2_s']:.2f} kg·m²/s"
        )
    design.notes.append(f"mean CoM height {height:.4f} m (largest leg extension {reach:.4f})")
    return design


def _measure_hip_paths(design: _Design, body: TrueBody) -> dict[str, _PeriodicSeries]:
    """Each hip centre relative to the CoM over one stride of the design's pose, as periodic
    series of (x, z) with their derivatives (for _Design.hip_paths)."""
    m = 256
    t = design.phase_s + np.arange(m) * design.stride_s / m
    # (not strict: a first design may stretch a swing leg; its hips are still a fair estimate)
    pose = _pose(design, body, t, strict=False)
    c = design.com(t)[0]
    paths = {}
    for side in "lr":
        hip = pose["O"][:, SEGMENTS.index(f"thigh_{side}")] - c
        paths[side] = _PeriodicSeries(design.phase_s, design.stride_s, hip[:, [0, 2]])
    return paths


def _segment_dynamics(R, O, body, h, c, cd, cdd):
    """Angular momentum about the CoM, its rate and the composite inertia, from padded frames.

    ``R`` (n + 8, S, 3, 3), ``O`` (n + 8, S, 3) at spacing ``h``; c, cd, cdd (n, 3) the CoM.
    Returns L (n, 3) kg·m²/s, L_dot (n, 3) N·m, inertia about the CoM (n, 3, 3) kg·m², and the
    segment CoMs (n, S, 3).
    """
    n = len(c)
    L = np.zeros((n, 3))
    L_dot = np.zeros((n, 3))
    inertia = np.zeros((n, 3, 3))
    seg_com = np.zeros((n, len(SEGMENTS), 3))
    for s, segment in enumerate(body.segments):
        r, rd, rdd = _differentiate(O[:, s] + _apply(R[:, s], segment.com_scs_m), h)
        rot, rot_d, rot_dd = _differentiate(R[:, s], h)
        rot_t = np.swapaxes(rot, 1, 2)
        omega = _unskew(rot_d @ rot_t)
        omega_d = _unskew(rot_dd @ rot_t + rot_d @ np.swapaxes(rot_d, 1, 2))
        tensor = rot @ segment.inertia_scs_kg_m2 @ rot_t
        rho = r - c
        m = segment.mass_kg
        spin = _apply(tensor, omega)
        L += m * _cross(rho, rd - cd) + spin
        L_dot += m * _cross(rho, rdd - cdd) + _apply(tensor, omega_d) + _cross(omega, spin)
        inertia += tensor + m * (
            np.einsum("ni,ni->n", rho, rho)[:, None, None] * np.eye(3)
            - rho[:, :, None] * rho[:, None, :]
        )
        seg_com[:, s] = r
    return L, L_dot, inertia, seg_com


def _hermite2(x: np.ndarray, p0, v0, a0, p1, v1, a1, length: float) -> np.ndarray:
    """Quintic on [0, length] matching value, slope and curvature at both ends; (n,) x in [0, 1],
    end values (k,) -> (n, k)."""
    x = x[:, None]
    x2, x3, x4, x5 = x**2, x**3, x**4, x**5
    return (
        (1 - 10 * x3 + 15 * x4 - 6 * x5) * p0
        + (x - 6 * x3 + 8 * x4 - 3 * x5) * length * v0
        + (0.5 * x2 - 1.5 * x3 + 1.5 * x4 - 0.5 * x5) * length**2 * a0
        + (10 * x3 - 15 * x4 + 6 * x5) * p1
        + (-4 * x3 + 7 * x4 - 3 * x5) * length * v1
        + (0.5 * x3 - x4 + 0.5 * x5) * length**2 * a1
    )


# Corrections the running momentum design adds to the joint angles (rad): trunk flexion, lateral
# bend and axial rotation against the pelvis, and an antiphase arm swing (left shoulder flexion
# up, right down). Their sizes in the least-squares cost (rad, and rad/s for the rates).
_RUN_CORRECTIONS = ("torso_flex", "torso_lateral", "torso_axial", "arm_swing")
_RUN_CORRECTION_SCALE = np.radians([3.0, 3.0, 5.0, 10.0])
_RUN_CORRECTION_RATE_SCALE = np.array([0.6, 0.6, 1.0, 2.0])
_RUN_CORRECTION_ACCELERATION_SCALE = np.array([30.0, 30.0, 50.0, 100.0])
_RUN_MOMENTUM_POINTS = 384  # collocation points over one stride
_RUN_HARMONICS = 40  # harmonics of the stride frequency in the corrections
_RUN_SWING_SHAPE_SCALE = math.radians(10.0)  # size of the swing-shape bumps in the cost
_RUN_ITERATIONS = 20
_RUN_STIFFNESS_START = 1.0 / 64  # first weight of the flight condition (continuation)
# Cost scales: L_dot in flight (N·m), the CoP's distance from the CMP in stance, the free moment
# (N·m), and L itself (kg·m^2/s).
_RUN_FLIGHT_LDOT = 0.01
_RUN_CMP_OFFSET = (0.01, 0.012)  # CoP - CMP across and along the foot, m
# Above this share of body weight the CoP is kept this far inside the sole (weight per m).
_RUN_GUARD_LOAD = 0.15
_RUN_GUARD_MARGIN = 0.006
_RUN_GUARD_WEIGHT = 300.0
_RUN_CMP_LOAD = 0.05
_RUN_FREE_MOMENT = 4.0
_RUN_MOMENTUM = 1.0


class _Fourier:
    """Real periodic functions (columns) as a truncated Fourier series: value at times t."""

    def __init__(self, t0: float, period: float, harmonics: int, coefficients: np.ndarray):
        self.t0, self.period, self.harmonics = t0, period, harmonics
        self.coefficients = coefficients  # (2 harmonics + 1, columns): a0, a1, b1, a2, b2, ...

    def basis(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """(n, 2 K + 1) basis functions (or their ``order``-th time derivative) at t."""
        omega = 2 * np.pi / self.period * np.arange(1, self.harmonics + 1)
        phase = np.outer(t - self.t0, omega)
        out = np.zeros((len(t), 2 * self.harmonics + 1))
        out[:, 0] = 1.0 if order == 0 else 0.0
        scale = omega**order
        shift = order * np.pi / 2
        out[:, 1::2] = scale * np.cos(phase + shift)
        out[:, 2::2] = scale * np.sin(phase + shift)
        return out

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.basis(np.asarray(t, dtype=float)) @ self.coefficients


def _with_corrections(angles, series: _Fourier):
    """Joint angles of ``angles`` plus the periodic corrections ``series`` (_RUN_CORRECTIONS)."""

    def corrected(t: np.ndarray) -> dict[str, np.ndarray]:
        a = dict(angles(t))
        q = series(t)
        for j, name in enumerate(_RUN_CORRECTIONS[:3]):
            a[name] = a[name] + q[:, j]
        a["shoulder_flex_l"] = a["shoulder_flex_l"] + q[:, 3]
        a["shoulder_flex_r"] = a["shoulder_flex_r"] - q[:, 3]
        return a

    return corrected


def _periodic_d1(m: int, h: float):
    """(m, m) sparse 8th-order central first difference on a periodic grid of spacing h."""
    from scipy import sparse

    offsets = np.arange(-_PAD, _PAD + 1)
    rows = np.repeat(np.arange(m), len(offsets))
    cols = (rows + np.tile(offsets, m)) % m
    return sparse.csr_matrix((np.tile(_D1, m) / h, (rows, cols)), shape=(m, m))


def _cop_room(design: _Design, body: TrueBody, t: np.ndarray, c, cdd) -> dict[str, np.ndarray]:
    """How far the CoP may move from the CMP (where the contact force's line through the CoM
    meets the floor) while staying on the stance sole, at times t: the foot's heading (n, 2)
    and the room along it (lo, hi) and across it (lo, hi), (n, 2) each, m; NaN in flight."""
    sole = _sole(body)
    half = body.foot["half_width"]
    lift = cdd + np.array([0.0, 0.0, GRAVITY])
    with np.errstate(divide="ignore", invalid="ignore"):
        cmp = c[:, :2] - c[:, 2:3] * lift[:, :2] / lift[:, 2:3]
    heading = np.full((len(t), 2), np.nan)
    along = np.full((len(t), 2), np.nan)
    across = np.full((len(t), 2), np.nan)
    for contact in design.contacts:
        inside = (t >= contact.t_on) & (t <= contact.t_off)
        if not np.any(inside):
            continue
        h = np.array([math.cos(contact.yaw), math.sin(contact.yaw)])
        relative = cmp[inside] - contact.heel[:2]
        a = relative @ h
        b = relative @ np.array([-h[1], h[0]])
        heading[inside] = h
        along[inside] = np.column_stack([-a, sole["length"] - a])
        across[inside] = np.column_stack([-half - b, half - b])
    return {"heading": heading, "along": along, "across": across}


def _run_momentum(cfg: SimulationConfig, body: TrueBody, design: _Design) -> dict[str, float]:
    """Design the trunk, arm and swing-leg motion that keeps the running body's angular momentum
    about its CoM realistic; installs it in ``design`` and returns numbers for the diagnostics.

    Humans keep L small by counter-rotating arms and trunk against the legs and the legs against
    each other (Hinrichs 1987; Herr & Popovic 2008), and in flight L is exactly constant. The
    unknowns are periodic corrections q(t) of trunk and arms (_RUN_CORRECTIONS, a Fourier series
    over one stride) and the shape of the swing (_RUN_SWING_BUMPS on the thigh and knee angle
    profiles of each leg). Least squares (Levenberg-Marquardt, the flight condition stiffened
    over the first iterations): L_dot = 0 in flight (to _RUN_FLIGHT_LDOT), and in stance a CoP
    near the CMP (L_dot_x, L_dot_y = (CoP - CMP) x f) and, above _RUN_GUARD_LOAD body weights,
    on the sole (a one-sided penalty), a small free moment and a small L, against the size,
    speed and acceleration of the corrections. The stance feet are never moved: no slip, no
    floor penetration.

    The trunk and arm corrections enter L as A dq_dot + B dq per sample (A from the segments'
    displacement per unit q, B at a constant offset of q, both from posed perturbations); the
    swing shape by differences of posed L. L_dot is the 8th-order periodic difference of L on
    _RUN_MOMENTUM_POINTS samples; between them, next to touch-down and toe-off, L_dot of the
    segments may leave zero by a few N·m (diagnostics: flight_max_abs_L_dot_fd_nm).
    """
    stride = design.stride_s
    m = _RUN_MOMENTUM_POINTS
    h = stride / m
    t0 = design.phase_s
    grid = t0 + np.arange(-_PAD, m + _PAD) * h
    inner = grid[_PAD:-_PAD]
    c, cd, cdd = design.com(inner)
    mass = cfg.body_mass_kg
    f_z = mass * (cdd[:, 2] + GRAVITY)
    load = design.load_shape(inner)
    flight = load == 0
    # Where loaded, the CoP must stay on the sole (with a safety margin): a one-sided penalty.
    room = _cop_room(design, body, inner, c, cdd)
    guarded = (f_z > _RUN_GUARD_LOAD * mass * GRAVITY) & np.isfinite(room["heading"][:, 0])
    heading = np.where(guarded[:, None], room["heading"], 0.0)
    bands = {
        key: np.where(guarded[:, None], room[key] + [_RUN_GUARD_MARGIN, -_RUN_GUARD_MARGIN], 0.0)
        for key in ("along", "across")
    }
    base = design.angles
    n_q = len(_RUN_CORRECTIONS)
    K = _RUN_HARMONICS
    phi = _Fourier(t0, stride, K, np.zeros((1, 1))).basis(inner)
    phi_dot = _Fourier(t0, stride, K, np.zeros((1, 1))).basis(inner, 1)
    phi_ddot = _Fourier(t0, stride, K, np.zeros((1, 1))).basis(inner, 2)
    n_b = phi.shape[1]
    n_p = len(design.swing_shape)
    D = _periodic_d1(m, h)
    masses = body.masses
    inertia_local = np.array([sg.inertia_scs_kg_m2 for sg in body.segments])

    def evaluate(x: np.ndarray, shape: np.ndarray):
        design.angles = _with_corrections(base, _Fourier(t0, stride, K, x))
        design.swing_shape = shape
        pose = _pose(design, body, grid, strict=False)
        if not np.all(np.isfinite(pose["reach"])) or pose["reach"].max() > 0.999:
            return None, None, None
        L, _, _, seg_com = _segment_dynamics(pose["R"], pose["O"], body, h, c, cd, cdd)
        return L, seg_com, pose["R"][_PAD:-_PAD]

    # Row weights (per sample, time-averaged) of the residual blocks.
    root = math.sqrt(m)
    weights = []
    for k in range(3):
        # The CoP near the CMP: L_dot_x = (CoP - CMP)_y f_z, L_dot_y = -(CoP - CMP)_x f_z, at
        # the load plus _RUN_CMP_LOAD body weights (so that L_dot fades at both ends of stance).
        cost = (
            1.0 / (_RUN_CMP_OFFSET[k] * (f_z + _RUN_CMP_LOAD * mass * GRAVITY)) if k < 2
            else np.full(m, 1.0 / _RUN_FREE_MOMENT)
        )  # fmt: skip
        weights.append(
            (
                np.where(flight, 1.0 / _RUN_FLIGHT_LDOT, 0.0) / root,
                np.where(flight, 0.0, cost) / root,
                np.full(m, 1.0 / (_RUN_MOMENTUM * root)),
            )
        )
    size = 1.0 / (_RUN_CORRECTION_SCALE * root)
    rate = 1.0 / (_RUN_CORRECTION_RATE_SCALE * root)
    curvature = 1.0 / (_RUN_CORRECTION_ACCELERATION_SCALE * root)
    shape_size = 1.0 / _RUN_SWING_SHAPE_SCALE

    def offsets(L_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CoP - CMP along and across the foot, (n,) each, m (0 where not guarded)."""
        load_or_one = np.where(guarded, f_z, 1.0)
        dx = np.where(guarded, -L_dot[:, 1] / load_or_one, 0.0)
        dy = np.where(guarded, L_dot[:, 0] / load_or_one, 0.0)
        return dx * heading[:, 0] + dy * heading[:, 1], -dx * heading[:, 1] + dy * heading[:, 0]

    def excess(value: np.ndarray, band: np.ndarray) -> np.ndarray:
        return np.maximum(value - band[:, 1], 0.0) + np.minimum(value - band[:, 0], 0.0)

    def residual(L: np.ndarray, x: np.ndarray, shape: np.ndarray) -> np.ndarray:
        L_dot = D @ L
        a, b = offsets(L_dot)
        parts = [
            _RUN_GUARD_WEIGHT * excess(a, bands["along"]),
            _RUN_GUARD_WEIGHT * excess(b, bands["across"]),
        ]
        for k in range(3):
            w_flight, w_stance, w_L = weights[k]
            parts += [stiffness * w_flight * L_dot[:, k], w_stance * L_dot[:, k], w_L * L[:, k]]
        q_now, q_rate, q_acc = phi @ x, phi_dot @ x, phi_ddot @ x
        for j in range(n_q):
            parts += [size[j] * q_now[:, j], rate[j] * q_rate[:, j], curvature[j] * q_acc[:, j]]
        parts.append(shape_size * shape)
        return np.concatenate(parts)

    epsilon = 1e-4
    info: dict[str, float] = {}
    x = np.zeros((n_b, n_q))
    shape = np.zeros(n_p)
    L, seg_com, rotations = evaluate(x, shape)
    if L is None:
        raise ComfusionError("internal: the running design cannot be posed")
    stiffness = _RUN_STIFFNESS_START
    r = residual(L, x, shape)
    damping = 1e-3
    for iteration in range(_RUN_ITERATIONS):
        # Continuation: the flight condition stiffens over the first iterations, which keeps the
        # search out of poor local minima.
        previous = stiffness
        stiffness = min(1.0, _RUN_STIFFNESS_START * 4.0**iteration)
        if stiffness != previous:
            r = residual(L, x, shape)
        A = np.zeros((n_q, m, 3))
        B = np.zeros((n_q, m, 3))
        tensors = rotations @ inertia_local @ np.swapaxes(rotations, -1, -2)
        for j in range(n_q):
            step = x.copy()
            step[0, j] += epsilon  # a constant offset of correction j
            L_j, seg_com_j, rotations_j = evaluate(step, shape)
            B[j] = (L_j - L) / epsilon
            moved = (seg_com_j - seg_com) / epsilon
            turned = _unskew((rotations_j - rotations) @ np.swapaxes(rotations, -1, -2)) / epsilon
            A[j] = np.einsum("s,nsi->ni", masses, _cross(seg_com - c[:, None], moved)) + np.einsum(
                "nsij,nsj->ni", tensors, turned
            )
        if iteration % 3 == 0:  # the swing shape acts nearly linearly: refresh now and then
            S_p = np.zeros((n_p, m, 3))
            for k in range(n_p):
                step = shape.copy()
                step[k] += epsilon
                S_p[k] = (evaluate(x, step)[0] - L) / epsilon
        rows = []
        G_dots = []
        for k in range(3):
            # Sensitivity of L[:, k]: sum_j A_jk phi_dot + B_jk phi for q, then the swing shape.
            G = np.hstack(
                [A[j, :, k, None] * phi_dot + B[j, :, k, None] * phi for j in range(n_q)]
                + [S_p[:, :, k].T]
            )
            G_dot = D @ G
            G_dots.append(G_dot)
            w_flight, w_stance, w_L = weights[k]
            rows += [stiffness * w_flight[:, None] * G_dot, w_stance[:, None] * G_dot]
            rows.append(w_L[:, None] * G)
        # The one-sided CoP rows, active where the CoP is off its band.
        a, b = offsets(D @ L)
        inv = np.where(guarded, 1.0 / np.where(guarded, f_z, 1.0), 0.0)
        d_x, d_y = -G_dots[1] * inv[:, None], G_dots[0] * inv[:, None]
        d_a = d_x * heading[:, :1] + d_y * heading[:, 1:]
        d_b = -d_x * heading[:, 1:] + d_y * heading[:, :1]
        active_a = (excess(a, bands["along"]) != 0)[:, None]
        active_b = (excess(b, bands["across"]) != 0)[:, None]
        guard_rows = [_RUN_GUARD_WEIGHT * d_a * active_a, _RUN_GUARD_WEIGHT * d_b * active_b]
        rows = guard_rows + rows
        n_x = n_b * n_q
        for j in range(n_q):
            for basis, scale in ((phi, size[j]), (phi_dot, rate[j]), (phi_ddot, curvature[j])):
                block = np.zeros((m, n_x + n_p))
                block[:, j * n_b : (j + 1) * n_b] = scale * basis
                rows.append(block)
        block = np.zeros((n_p, n_x + n_p))
        block[:, n_x:] = shape_size * np.eye(n_p)
        rows.append(block)
        J = np.vstack(rows)
        normal, gradient = J.T @ J, J.T @ r
        scale = np.diag(normal).copy()
        # Levenberg-Marquardt: damp the step until the true (nonlinear) cost decreases.
        for _ in range(12):
            solution = np.linalg.solve(normal + damping * np.diag(scale), -gradient)
            trial_x = x + solution[:n_x].reshape(n_q, n_b).T
            trial_p = shape + solution[n_x:]
            L_t, seg_t, rot_t = evaluate(trial_x, trial_p)
            if L_t is not None:
                r_t = residual(L_t, trial_x, trial_p)
                if r_t @ r_t < r @ r:
                    damping = max(damping / 4, 1e-9)
                    break
            damping *= 6
        else:
            break
        improvement = 1 - (r_t @ r_t) / (r @ r)
        x, shape, L, seg_com, rotations, r = trial_x, trial_p, L_t, seg_t, rot_t, r_t
        info["iterations"] = iteration + 1
        if stiffness == 1.0 and (improvement < 1e-3 or (improvement < 0.01 and damping < 1e-4)):
            break
    design.angles = _with_corrections(base, _Fourier(t0, stride, K, x))
    design.swing_shape = shape
    L_dot = D @ L
    q = phi @ x
    info["flight_L_dot_nm"] = float(np.abs(L_dot[flight]).max()) if flight.any() else 0.0
    info["peak_L_kg_m2_s"] = float(np.linalg.norm(L, axis=1).max())
    for j, name in enumerate(_RUN_CORRECTIONS):
        info[f"{name}_correction_deg"] = float(np.degrees(np.abs(q[:, j]).max()))
    info["swing_shape_max_deg"] = float(np.degrees(np.abs(shape).max()))
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.hypot(L_dot[:, 0], L_dot[:, 1]) / f_z
    loaded = f_z > 0.2 * mass * GRAVITY
    info["cmp_offset_max_m"] = float(offset[loaded].max()) if loaded.any() else 0.0
    return info


# ----------------------------------------------------------------------------------------------
# Plates, wrench distribution, markers, noise


@dataclass(frozen=True)
class SimulatedPlate:
    """One force plate as written to the C3D file, with its true (noise-free) load.

    ``corners`` (4, 3) m in FORCE_PLATFORM:CORNERS order (plate x = corner 1 - corner 2, y =
    corner 1 - corner 4, z = x cross y, pointing down). ``origin`` (3,) m is FORCE_PLATFORM:ORIGIN
    as Vicon writes it: from the surface centre to the sensor origin in plate axes (z > 0).
    ``signals`` (n_analog, 6) are the channel values in ``channel_units`` (type 2: N and N·mm of
    the reaction on the subject in plate axes, moments about the sensor origin; type 4: volts,
    mapped to [N; N·mm] by ``calibration``). ``force`` and ``moment`` are the true reaction on
    the subject in the lab frame (N) and its moment about the surface centre (N·m), no noise.
    """

    index: int
    type: int
    corners: np.ndarray
    origin: np.ndarray
    calibration: np.ndarray | None
    channel_labels: tuple[str, ...]
    channel_units: tuple[str, ...]
    channel_scale: np.ndarray
    signals: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre of the working surface, m, lab frame."""
        return self.corners.mean(axis=0)

    @property
    def axes(self) -> np.ndarray:
        """(3, 3) plate axes in lab coordinates (columns x, y, z)."""
        x = self.corners[0] - self.corners[1]
        y = self.corners[0] - self.corners[3]
        x, y = x / np.linalg.norm(x), y / np.linalg.norm(y)
        return np.column_stack([x, y, np.cross(x, y)])


def _rectangle(x0: float, x1: float, y0: float, y1: float, flipped: bool) -> np.ndarray:
    """Corners (4, 3) of a plate on the floor; plate x along +x (or -x when ``flipped``)."""
    if flipped:
        points = [(x0, y1), (x1, y1), (x1, y0), (x0, y0)]
    else:
        points = [(x1, y0), (x0, y0), (x0, y1), (x1, y1)]
    return np.array([[px, py, 0.0] for px, py in points])


def _plate_layout(cfg, design: _Design, body: TrueBody) -> list[np.ndarray]:
    """Plate corners (lab frame) for the scenario."""
    n = cfg.n_plates
    if cfg.scenario in ("treadmill-walk", "treadmill-run"):
        if n == 1:
            return [_rectangle(-1.0, 1.0, -0.5, 0.5, False)]
        return [
            _rectangle(-0.9, 0.9, 0.005, 0.505, False),
            _rectangle(-0.9, 0.9, -0.505, -0.005, False),
        ]
    if cfg.scenario == "standing":
        if n == 1:
            return [_rectangle(-0.232, 0.232, -0.254, 0.254, False)]
        return [
            _rectangle(-0.232, 0.232, 0.005, 0.513, False),
            _rectangle(-0.232, 0.232, -0.513, -0.005, True),
        ]
    # Overground: AMTI-sized plates (0.464 x 0.508 m) centred under chosen steps, the rest of
    # the steps on the floor. Pattern: two consecutive steps on plates, one off, ...
    sole = _sole(body)
    steps = [c for c in design.contacts if c.t_on >= 0.05 and c.t_off <= cfg.duration_s - 0.05]
    half_x = 0.232
    centres = []
    for c in steps:
        heading = np.array([math.cos(c.yaw), math.sin(c.yaw), 0.0])
        middle = c.heel + heading * sole["length"] / 2 + design.lab_shift
        centres.append(float(middle[0]))
    step_length = np.median(np.diff(centres)) if len(centres) > 1 else 0.0
    adjacent_ok = step_length > 2 * half_x + 0.02
    pattern = [0, 1] if adjacent_ok else [0]
    period = 3 if adjacent_ok else 2
    chosen = []
    j = 1  # leave the first full step off the plates
    while len(chosen) < n and j < len(centres):
        for offset in pattern:
            if len(chosen) < n and j + offset < len(centres):
                chosen.append(j + offset)
        j += period
    if len(chosen) < n:
        raise ComfusionError(
            f"an overground trial of {cfg.duration_s:g} s has {len(steps)} whole steps, too few "
            f"for {n} plates; lengthen duration_s or lower n_plates"
        )
    return [
        _rectangle(centres[k] - half_x, centres[k] + half_x, -0.254, 0.254, flipped=bool(i % 2))
        for i, k in enumerate(chosen)
    ]


def _in_rectangle(points: np.ndarray, corners: np.ndarray, margin: float = 0.0) -> np.ndarray:
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return (
        (points[..., 0] >= lo[0] - margin)
        & (points[..., 0] <= hi[0] + margin)
        & (points[..., 1] >= lo[1] - margin)
        & (points[..., 1] <= hi[1] + margin)
    )


def _band_noise(rng, n: int, columns: int, low: float, high: float, rate: float) -> np.ndarray:
    """(n, columns) Gaussian noise band-limited to [low, high] Hz, unit SD per column."""
    white = rng.standard_normal((n + 2 * int(rate), columns))  # margin against edge effects
    sos = signal.butter(4, [low, high], btype="bandpass", fs=rate, output="sos")
    band = signal.sosfiltfilt(sos, white, axis=0)[int(rate) : int(rate) + n]
    return band / band.std(axis=0)


_STA_RMS = {  # soft-tissue artefact, vector RMS (m) at soft_tissue_scale = 1, by segment
    "thigh": 0.008, "leg": 0.005, "pelvis": 0.004, "torso": 0.003, "arm": 0.005,
    "forearm": 0.003, "hand": 0.002, "head_neck": 0.001, "foot": 0.002,
}  # fmt: skip


def _distribute(cfg, force, moment, feet):
    """Split the total wrench over the feet in contact.

    Each loaded foot i gets the load share a_i of the force plus, in double support, an internal
    push-apart force along the line between the feet; every foot's CoP is its reference point
    moved by the same vector, so that sum(a_i p_i) is the CoP of the total, and the free moment
    is shared like the load. The per-foot moments about the origin then add up to the total.
    Returns per-foot force (n, 2, 3), CoP (n, 2, 3) (NaN unloaded), free moment (n, 2), load
    share (n, 2) and the total CoP (n, 3).
    """
    n = len(force)
    fz = force[:, 2]
    loaded_total = fz > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-moment[:, 1] / fz, moment[:, 0] / fz, np.zeros(n)])
    cop[~loaded_total] = np.nan
    free = np.nan_to_num(moment[:, 2] - (cop[:, 0] * force[:, 1] - cop[:, 1] * force[:, 0]))
    share = np.stack([feet["l"]["share"], feet["r"]["share"]], axis=1)
    reference = np.stack([feet["l"]["cop"], feet["r"]["cop"]], axis=1)
    in_contact = np.stack([feet["l"]["contact"] >= 0, feet["r"]["contact"] >= 0], axis=1)
    if cfg.scenario == "standing":
        # weight shift follows the lateral CoP
        with np.errstate(divide="ignore", invalid="ignore"):
            left = (cop[:, 1] - reference[:, 1, 1]) / (reference[:, 0, 1] - reference[:, 1, 1])
        left = np.clip(np.nan_to_num(left, nan=0.5), 0.0, 1.0)
        share = np.column_stack([left, 1 - left])
    share = np.where(in_contact & loaded_total[:, None], share, 0.0)
    total_share = share.sum(axis=1)
    ok = total_share > 0
    share[ok] /= total_share[ok, None]
    ref_cop = np.einsum("nk,nki->ni", share, np.nan_to_num(reference))
    shift = np.where(ok[:, None], cop - ref_cop, 0.0)
    foot_cop = np.where(
        (share > 0)[:, :, None], np.nan_to_num(reference) + shift[:, None, :], np.nan
    )
    foot_force = share[:, :, None] * force[:, None, :]
    double = (share[:, 0] > 0) & (share[:, 1] > 0) & (cfg.scenario != "standing")
    if np.any(double):
        # In double support the reactions also push each foot towards the other (braking on the
        # leading foot, propulsion on the trailing one); the pair has no net force or moment.
        between = np.where(double[:, None], foot_cop[:, 1] - foot_cop[:, 0], 1.0)
        between[:, 2] = 0.0
        between = _unit(between)
        push = np.where(double, 0.32 * share[:, 0] * share[:, 1] * fz, 0.0)  # <= 0.08 fz
        foot_force[:, 0] += push[:, None] * between
        foot_force[:, 1] -= push[:, None] * between
    foot_free = share * free[:, None]
    return foot_force, foot_cop, foot_free, share, cop


def _gap_mask(cfg, rng, n_frames: int) -> np.ndarray:
    """(n_frames, n_markers) True where a marker is missing."""
    mask = np.zeros((n_frames, len(MARKERS)), dtype=bool)
    for _ in range(cfg.gaps):
        marker = int(rng.integers(len(MARKERS)))
        length = max(1, round(rng.uniform(cfg.gap_min_s, cfg.gap_max_s) * cfg.point_rate_hz))
        start = int(rng.integers(0, max(1, n_frames - length)))
        mask[start : start + length, marker] = True
    return mask


# ----------------------------------------------------------------------------------------------
# The simulation


@dataclass(frozen=True)
class Simulation:
    """A simulated trial: what the C3D file holds, and the truth behind it (SI, lab frame).

    Analog-rate arrays have ``n_analog`` rows (sample j at t = j / analog rate); point-rate arrays
    ``n_frames`` rows (frame i at t = i / point rate = analog sample i x ratio).

    * markers (n_frames, 36, 3): as measured (noise, soft tissue, NaN gaps); markers_clean: on
      the bone, no noise or gaps. joint_centres (n_frames, J, 3), segment_com (n_frames, S, 3),
      segment_rotation (n_frames, S, 3, 3): the truth.
    * com, com_velocity, com_acceleration (n_analog, 3): m, m/s, m/s²; angular_momentum about
      the CoM (kg·m²/s) and its rate (N·m); force (N, on the subject) and moment (N·m, about the
      lab origin) of the total contact wrench; cop (m, NaN without contact).
    * foot_force, foot_cop (n_analog, 2, 3) and foot_free_moment (n_analog, 2) per foot
      (left, right); contact (n_analog, 2) bool: the foot carries load; wrench_complete
      (n_analog,) bool: every loaded foot stands on a plate.
    """

    config: SimulationConfig
    body: TrueBody
    marker_labels: tuple[str, ...]
    markers: np.ndarray
    markers_clean: np.ndarray
    joint_centre_labels: tuple[str, ...]
    joint_centres: np.ndarray
    segment_com: np.ndarray
    segment_rotation: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray
    angular_momentum_rate: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    foot_force: np.ndarray
    foot_cop: np.ndarray
    foot_free_moment: np.ndarray
    contact: np.ndarray
    wrench_complete: np.ndarray
    plates: tuple[SimulatedPlate, ...]
    events: tuple[tuple[str, str, float], ...]  # (label, context, time s), e.g. Foot Strike, Left
    processing: dict[str, float]  # PROCESSING values written (SI); empty when omitted
    diagnostics: dict[str, Any]

    @property
    def ratio(self) -> int:
        """Analog samples per point frame."""
        return round(self.config.analog_rate_hz / self.config.point_rate_hz)

    @property
    def n_frames(self) -> int:
        return self.markers.shape[0]

    @property
    def point_time_s(self) -> np.ndarray:
        """(n_frames,) s."""
        return np.arange(self.n_frames) / self.config.point_rate_hz

    @property
    def analog_time_s(self) -> np.ndarray:
        """(n_analog,) s."""
        return np.arange(len(self.force)) / self.config.analog_rate_hz

    def at_frames(self, analog: np.ndarray) -> np.ndarray:
        """An analog-rate array sampled at the point frames (no filtering: the instants)."""
        return analog[:: self.ratio][: self.n_frames]


def simulate(config: SimulationConfig | None = None) -> Simulation:
    """Simulate a trial (see the module docstring for the model); seeded by ``config.seed``.

    Raises ComfusionError for an invalid config.
    """
    cfg = (config or SimulationConfig()).resolved()
    streams = np.random.SeedSequence(cfg.seed).spawn(8)
    rng_body, rng_markers, rng_sta, rng_gaps, rng_noise, rng_plates = (
        np.random.default_rng(s) for s in streams[:6]
    )
    design_seed = streams[6]
    body = _build_body(cfg, rng_body)
    ratio = round(cfg.analog_rate_hz / cfg.point_rate_hz)
    n_frames = max(2, round(cfg.duration_s * cfg.point_rate_hz))
    n_analog = n_frames * ratio
    h = 1.0 / cfg.analog_rate_hz
    running = cfg.scenario == "treadmill-run"
    span = (-1.5, n_analog * h + 0.5)
    design = _calibrated_design(cfg, body, design_seed, *span)
    # Padded sample grid: the 8th-order differences need _PAD samples on each side.
    t_pad = np.arange(-_PAD, n_analog + _PAD) * h
    pose = _pose(design, body, t_pad)
    c_ext, cd_ext, cdd_ext = design.com(t_pad)
    R, O = pose["R"], pose["O"]
    diagnostics: dict[str, Any] = {"max_leg_extension": float(pose["reach"].max())}
    if running:
        diagnostics["momentum_design"] = dict(design.momentum)
    feet_ext = pose["feet"]
    t = t_pad[_PAD:-_PAD]
    c, cd, cdd = (x[_PAD:-_PAD] for x in (c_ext, cd_ext, cdd_ext))
    L, L_dot, _, seg_com = _segment_dynamics(R, O, body, h, c, cd, cdd)
    rotations = R[_PAD:-_PAD]
    origins = O[_PAD:-_PAD]
    feet = {side: {k: v[_PAD:-_PAD] for k, v in feet_ext[side].items()} for side in "lr"}

    # Walkway -> lab: the treadmill belt frame moves at -belt_speed along x.
    shift = design.lab_shift[None, :] - np.outer(t, [design.belt_speed, 0.0, 0.0])
    c = c + shift
    cd = cd - np.array([design.belt_speed, 0.0, 0.0])
    origins = origins + shift[:, None, :]
    seg_com = seg_com + shift[:, None, :]
    for side in "lr":
        feet[side]["cop"] = feet[side]["cop"] + shift
    if running:  # exactly ballistic in flight, exactly zero force
        flight = design.load_shape(t) == 0
        cdd[flight] = [0.0, 0.0, -GRAVITY]
    gravity = np.array([0.0, 0.0, GRAVITY])
    force = cfg.body_mass_kg * (cdd + gravity)
    moment = cfg.body_mass_kg * np.cross(c, cdd + gravity) + L_dot
    if running:
        # Zero by construction in flight (the momentum design holds L constant there); the
        # finite differences of the segment motion deviate by a few N·m at most, next to
        # touch-down and toe-off.
        force[flight] = 0.0
        moment[flight] = 0.0
        diagnostics["flight_max_abs_L_dot_fd_nm"] = float(np.abs(L_dot[flight]).max())
        L_dot[flight] = 0.0
    foot_force, foot_cop, foot_free, share, cop = _distribute(cfg, force, moment, feet)
    contact = share > 0

    corners = _plate_layout(cfg, design, body)
    plates, complete, straddle = _make_plates(
        cfg, corners, foot_force, foot_cop, foot_free, contact, rotations, origins, body,
        rng_plates, rng_noise,
    )  # fmt: skip
    diagnostics["straddling_samples"] = float(straddle)
    if straddle and cfg.scenario.startswith("treadmill") and len(corners) == 2:
        raise ComfusionError(
            f"the feet straddle the split of the two treadmill belts (step width "
            f"{cfg.step_width_m:g} m); use a wider step_width_m or n_plates=1"
        )
    markers_clean, joint_centres = _markers(body, rotations[::ratio], origins[::ratio])
    markers = _measured_markers(
        cfg, body, markers_clean, rotations[::ratio], rng_markers, rng_sta, rng_gaps
    )
    events = _events(design, cfg)
    diagnostics.update(
        _diagnostics(
            cfg,
            body,
            design,
            rotations,
            origins,
            c,
            foot_force,
            foot_cop,
            contact,
            L_dot,
            force,
            L,
        )
    )
    processing = dict(body.measurements) if cfg.write_processing else {}
    return Simulation(
        config=cfg,
        body=body,
        marker_labels=MARKERS,
        markers=markers,
        markers_clean=markers_clean,
        joint_centre_labels=JOINT_CENTRES,
        joint_centres=joint_centres,
        segment_com=seg_com[::ratio],
        segment_rotation=rotations[::ratio],
        com=c,
        com_velocity=cd,
        com_acceleration=cdd,
        angular_momentum=L,
        angular_momentum_rate=L_dot,
        force=force,
        moment=moment,
        cop=cop,
        foot_force=foot_force,
        foot_cop=foot_cop,
        foot_free_moment=foot_free,
        contact=contact,
        wrench_complete=complete,
        plates=tuple(plates),
        events=events,
        processing=processing,
        diagnostics=diagnostics,
    )


def _make_plates(
    cfg,
    corners,
    foot_force,
    foot_cop,
    foot_free,
    contact,
    rotations,
    origins,
    body,
    rng_plates,
    rng_noise,
):
    """Per-plate true wrench, channel signals with noise and offsets, and the completeness flag."""
    n = len(foot_force)
    count = len(corners)
    # Each loaded foot's wrench goes to the plate it stands on (its sole centre).
    sole = _sole(body)
    middle = (sole["heel"] + sole["toe"]) / 2
    standing_on = np.stack(
        [
            origins[:, SEGMENTS.index(f"foot_{side}")]
            + _apply(rotations[:, SEGMENTS.index(f"foot_{side}")], middle)
            for side in "lr"
        ],
        axis=1,
    )
    assigned = np.full((n, 2), -1)
    for p, cr in enumerate(corners):
        assigned[contact & _in_rectangle(standing_on, cr)] = p
    complete = np.all(~contact | (assigned >= 0), axis=1)
    # Feet partly on a plate (sole corners off it) would make the split unphysical; the layouts
    # avoid it, and the count is reported.
    half = body.foot["half_width"]
    straddle = 0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        for x in (sole["heel"][0], sole["toe"][0]):
            for z in (-half, half):
                point = origins[:, s] + _apply(rotations[:, s], np.array([x, sole["heel"][1], z]))
                for p, cr in enumerate(corners):
                    on = assigned[:, k] == p
                    straddle += int(np.count_nonzero(on & ~_in_rectangle(point, cr, 0.002)))
    plates = []
    up = np.array([0.0, 0.0, 1.0])
    treadmill = cfg.scenario.startswith("treadmill")
    force_sd = cfg.force_noise_n / math.sqrt(count)
    moment_sd = cfg.moment_noise_nm / math.sqrt(count)
    for p, cr in enumerate(corners):
        centre = cr.mean(axis=0)
        f = np.zeros((n, 3))
        m = np.zeros((n, 3))
        for k in range(2):
            on = assigned[:, k] == p
            f[on] += foot_force[on, k]
            m[on] += (
                np.cross(foot_cop[on, k] - centre, foot_force[on, k]) + foot_free[on, k, None] * up
            )
        x = cr[0] - cr[1]
        y = cr[0] - cr[3]
        axes = np.column_stack(
            [
                x / np.linalg.norm(x),
                y / np.linalg.norm(y),
                np.cross(x, y) / (np.linalg.norm(x) * np.linalg.norm(y)),
            ]
        )
        depth = rng_plates.uniform(45.0, 60.0) if treadmill else rng_plates.uniform(36.0, 42.0)
        origin = (
            np.array([rng_plates.uniform(-1.5, 1.5), rng_plates.uniform(-1.5, 1.5), depth]) * 1e-3
        )
        noise = _band_noise(
            rng_noise, n, 6, cfg.noise_low_hz, cfg.noise_high_hz, cfg.analog_rate_hz
        )
        noise *= np.r_[np.full(3, force_sd), np.full(3, moment_sd)]
        offset = (
            rng_noise.standard_normal(6)
            * np.r_[np.full(3, cfg.force_offset_n), np.full(3, cfg.moment_offset_nm)]
        )
        force_plate = f @ axes + noise[:, :3] + offset[:3]
        moment_centre = m @ axes + noise[:, 3:] + offset[3:]
        moment_sensor = moment_centre + np.cross(force_plate, origin)  # about the sensor origin
        physical = np.column_stack([force_plate, moment_sensor * 1000.0])  # N and N·mm
        labels = tuple(f"{q}{p + 1}" for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
        if cfg.plate_type == 4:
            sensitivity = np.array([500.0, 500.0, 1000.0, 2.0e5, 2.0e5, 1.0e5])  # N/V, N·mm/V
            crosstalk = rng_plates.uniform(-0.015, 0.015, (6, 6))
            np.fill_diagonal(crosstalk, 0.0)
            calibration = sensitivity[:, None] * (np.eye(6) + crosstalk)
            signals = np.linalg.solve(calibration, physical.T).T
            units = ("V",) * 6
            scale = np.full(6, 10.0 / 32768.0)  # a +-10 V, 16-bit converter
        else:
            calibration = None
            signals = physical
            units = ("N", "N", "N", "Nmm", "Nmm", "Nmm")
            scale = np.ones(6)
        plates.append(
            SimulatedPlate(
                index=p + 1,
                type=cfg.plate_type,
                corners=cr,
                origin=origin,
                calibration=calibration,
                channel_labels=labels,
                channel_units=units,
                channel_scale=scale,
                signals=signals,
                force=f,
                moment=m,
            )
        )
    return plates, complete, straddle


def _markers(body: TrueBody, rotations: np.ndarray, origins: np.ndarray):
    """Marker and joint-centre trajectories on the bone, (n, 36, 3) and (n, J, 3), m."""

    def place(label):
        segment, local = body.sites[label]
        s = SEGMENTS.index(segment)
        return origins[:, s] + _apply(rotations[:, s], local)

    markers = np.stack([place(label) for label in MARKERS], axis=1)
    centres = {
        "LJC": "pelvis", "CJC": "torso", "SJC_l": "arm_l", "SJC_r": "arm_r",
        "EJC_l": "forearm_l", "EJC_r": "forearm_r", "WJC_l": "hand_l", "WJC_r": "hand_r",
        "HJC_l": "thigh_l", "HJC_r": "thigh_r", "KJC_l": "leg_l", "KJC_r": "leg_r",
        "AJC_l": "foot_l", "AJC_r": "foot_r",
    }  # fmt: skip
    joints = []
    for label in JOINT_CENTRES:
        joints.append(place(label) if label == "HV" else origins[:, SEGMENTS.index(centres[label])])
    return markers, np.stack(joints, axis=1)


def _measured_markers(cfg, body, clean, rotations, rng_noise, rng_sta, rng_gaps) -> np.ndarray:
    """Markers as a camera system reports them: soft-tissue artefact (band 0.3-3 Hz, moving with
    the segment), white noise, and gaps (NaN)."""
    n = clean.shape[0]
    out = clean.copy()
    if cfg.soft_tissue and cfg.soft_tissue_scale > 0 and n > 10:
        by_segment: dict[str, list[int]] = {}
        for i, label in enumerate(MARKERS):
            by_segment.setdefault(body.sites[label][0], []).append(i)
        for segment, members in by_segment.items():
            rms = _STA_RMS[_TABLE_ROW[segment]] * cfg.soft_tissue_scale / math.sqrt(3)
            common = _band_noise(rng_sta, n, 3, 0.3, 3.0, cfg.point_rate_hz)
            s = SEGMENTS.index(segment)
            for i in members:
                own = _band_noise(rng_sta, n, 3, 0.3, 3.0, cfg.point_rate_hz)
                local = rms * math.sqrt(0.5) * (common + own)
                out[:, i] += _apply(rotations[:, s], local)
    if cfg.marker_noise_m > 0:
        out += cfg.marker_noise_m * rng_noise.standard_normal(out.shape)
    out[_gap_mask(cfg, rng_gaps, n)] = np.nan
    return out


def _events(design: _Design, cfg) -> tuple[tuple[str, str, float], ...]:
    if cfg.scenario == "standing":
        return ()
    events = []
    for c in design.contacts:
        context = "Left" if c.foot == 0 else "Right"
        for label, time in (("Foot Strike", c.t_on), ("Foot Off", c.t_off)):
            if 0.0 <= time < cfg.duration_s:
                events.append((label, context, round(float(time), 6)))
    return tuple(sorted(events, key=lambda e: (e[2], e[1], e[0])))


def _stance_slip(body, design, rotations, origins, contact, cfg) -> float:
    """Largest horizontal travel (m) of a sole point (heel, metatarsal heads, toe tip; both
    edges) over the belt or floor while it touches the floor (within 1 mm) during one contact.
    Walking includes its designed heel slide just after heel strike."""
    sole = _sole(body)
    t = np.arange(len(origins)) / cfg.analog_rate_hz
    worst = 0.0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        edges = np.flatnonzero(np.diff(np.r_[0, contact[:, k].astype(int), 0]))
        for start, stop in zip(edges[0::2], edges[1::2], strict=True):
            for name in ("heel", "pivot", "toe"):
                for z in (-body.foot["half_width"], body.foot["half_width"]):
                    p = origins[start:stop, s] + _apply(
                        rotations[start:stop, s], sole[name] + np.array([0.0, 0.0, z])
                    )
                    on = p[:, 2] < 1e-3
                    if np.count_nonzero(on) > 1:
                        ground = p[on, :2] + np.outer(t[start:stop][on], [design.belt_speed, 0])
                        worst = max(worst, float(np.ptp(ground, axis=0).max()))
    return worst


def _diagnostics(
    cfg, body, design, rotations, origins, com, foot_force, foot_cop, contact, L_dot, force,
    angular_momentum,
):  # fmt: skip
    """Numbers showing that the trial is physical, and the bias a table-based model starts with."""
    out: dict[str, Any] = {}
    ratio = round(cfg.analog_rate_hz / cfg.point_rate_hz)
    table_mass = np.array([s.table_mass_kg for s in body.segments])
    table_com = np.array([s.table_com_scs_m for s in body.segments])
    points = origins[::ratio] + np.einsum("nsij,sj->nsi", rotations[::ratio], table_com)
    nominal = np.einsum("s,nsi->ni", table_mass, points) / table_mass.sum()
    bias = nominal - com[::ratio]
    out["table_com_bias_mean_m"] = [float(v) for v in bias.mean(axis=0)]
    out["table_com_bias_rms_m"] = [float(v) for v in np.sqrt((bias**2).mean(axis=0))]
    # Centre of pressure of each loaded foot relative to its sole outline.
    sole = _sole(body)
    weight = cfg.body_mass_kg * GRAVITY
    worst = 0.0
    ratio_max = 0.0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        loaded = contact[:, k] & (foot_force[:, k, 2] > 0.2 * weight)  # CoP is meaningful
        if not np.any(loaded):
            continue
        local = np.einsum(
            "nji,nj->ni", rotations[loaded, s], foot_cop[loaded, k] - origins[loaded, s]
        )
        x_out = np.maximum(sole["heel"][0] - local[:, 0], local[:, 0] - sole["toe"][0])
        z_out = np.abs(local[:, 2]) - body.foot["half_width"]
        worst = max(worst, float(np.max(np.maximum(np.maximum(x_out, z_out), 0.0))))
        shear = np.linalg.norm(foot_force[loaded, k, :2], axis=1) / foot_force[loaded, k, 2]
        ratio_max = max(ratio_max, float(shear.max()))
    out["foot_cop_outside_sole_max_m"] = worst
    out["friction_ratio_max"] = ratio_max
    # Lowest sole point of either foot over the trial (no floor penetration).
    lowest = np.inf
    for side in "lr":
        s = SEGMENTS.index(f"foot_{side}")
        for point in (sole["heel"], sole["pivot"]):
            for z in (-body.foot["half_width"], body.foot["half_width"]):
                p = origins[:, s] + _apply(rotations[:, s], point + np.array([0, 0, z]))
                lowest = min(lowest, float(p[:, 2].min()))
    out["lowest_sole_point_m"] = lowest
    # The toe tips (a rigid walking foot rolling over the metatarsal heads dips them into the
    # floor; a running foot rolls over them).
    out["lowest_toe_tip_m"] = min(
        float(
            (origins[:, s] + _apply(rotations[:, s], sole["toe"] + np.array([0, 0, z])))[:, 2].min()
        )
        for s in (SEGMENTS.index("foot_l"), SEGMENTS.index("foot_r"))
        for z in (-body.foot["half_width"], body.foot["half_width"])
    )
    out["stance_slip_max_m"] = _stance_slip(body, design, rotations, origins, contact, cfg)
    out["peak_angular_momentum_kg_m2_s"] = float(np.linalg.norm(angular_momentum, axis=1).max())
    flight = ~contact.any(axis=1)
    out["flight_fraction"] = float(flight.mean())
    if np.any(flight):
        out["flight_max_abs_L_dot_nm"] = float(np.abs(L_dot[flight]).max())
        out["flight_max_abs_force_n"] = float(np.abs(force[flight]).max())
    out["notes"] = list(design.notes)
    return out


def write_simulation(sim: Simulation, out_path: str | Path) -> list[Path]:
    """Write ``OUT.c3d``, ``OUT.truth.csv`` and ``OUT.truth.json`` for ``out_path`` (``OUT`` or
    ``OUT.c3d``); returns the three paths. Files are replaced atomically; the same simulation
    always gives the same bytes. Raises ComfusionError when a file cannot be written."""
    from .c3dwrite import output_paths, write_c3d, write_truth_csv, write_truth_json

    c3d_path, csv_path, json_path = output_paths(out_path)
    try:
        write_c3d(sim, c3d_path)
        write_truth_csv(sim, csv_path)
        write_truth_json(sim, json_path, c3d_path.name, csv_path.name)
    except OSError as error:
        raise ComfusionError(f"cannot write {out_path}: {error}") from None
    return [c3d_path, csv_path, json_path]
