"""A motion design (:class:`Design`), and the analytic joint angles of pelvis, trunk, head and
arms it carries.

A design is everything the pose needs at any time t: the foot contacts, the imposed CoM c(t)
with its first two derivatives, the joint angles, the swing-foot lifts, and, for running, the
load shape, the swing path and the momentum design's corrections. It lives in the walkway
frame; ``belt_speed`` and ``lab_shift`` take it to the lab. The scenario modules (``standing``,
``walking``, ``running``) make designs; ``calibration`` and ``momentum`` refine them.

Units: m, s, rad; joint angles are functions t (s) -> dict of (n,) arrays in rad.

Imports: ``feet`` and ``truebody`` of the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .feet import Contact
from .truebody import PELVIC_TILT_DEG

__all__ = ["Design", "gait_angles"]


@dataclass
class Design:
    """The motion of a scenario (walkway frame); see the module docstring."""

    scenario: str
    belt_speed: float  # lab x = walkway x - belt_speed t (treadmills)
    lab_shift: np.ndarray  # (3,) added to walkway positions
    contacts: list[Contact]
    com: Any  # callable t -> (c, c_d, c_dd) in the walkway frame
    angles: Any  # callable t -> dict of joint-angle arrays (rad)
    clearance: float  # swing-foot lift of the ankle at mid-swing, m
    hover: float = 0.0  # extra lift in late swing (the heel comes down at the end), m
    lift: float = 0.0  # extra lift in early swing (the heel rises as the knee flexes), m
    load_shape: Any = None  # running: callable t -> vertical load / peak (0 in flight)
    stride_s: float = 0.0
    phase_s: float = 0.0  # a right-foot contact time, s
    swing: Any = None  # running: callable (contact, next contact, t) -> AJC (n, 3), pitch (n,)
    momentum: dict[str, float] = field(default_factory=dict)  # running: run_momentum's numbers
    swing_shape: Any = None  # running: swing thigh and knee bump amplitudes (rad), see running
    hip_paths: Any = None  # running: side -> periodic (x, z) of its hip centre relative to the CoM
    notes: list[str] = field(default_factory=list)


_DEG = math.pi / 180


def gait_angles(kind: str, stride: float, t_ref: float, g: float, rng) -> Any:
    """Joint-angle trajectories (rad) as a function of time: pelvis, trunk, head and arms.

    ``kind`` "walk", "run" or "stand"; ``stride`` s, ``t_ref`` a right-foot contact (s);
    ``g`` the gesticulation scale. Draws the phases of the non-periodic gestures from ``rng``.
    """
    slow = rng.uniform(0, 2 * np.pi, 8)  # phases of the non-periodic gestures
    kinds = {"walk": _walking_angles, "run": _running_angles}
    angles_of = kinds.get(kind, _standing_angles)

    def angles(t: np.ndarray) -> dict[str, np.ndarray]:
        th = 2 * np.pi * (t - t_ref) / stride  # stride phase, 0 at right foot contact
        return angles_of(t, th, g, slow)

    return angles


def _walking_angles(t, th, g, slow) -> dict[str, np.ndarray]:
    deg = _DEG
    z = np.zeros_like(t)
    a: dict[str, np.ndarray] = {}
    a["pelvis_yaw"] = 4 * deg * np.cos(th)
    a["pelvis_roll"] = -3 * deg * np.sin(th)
    a["pelvis_tilt"] = PELVIC_TILT_DEG * deg + 1.5 * deg * np.cos(2 * th)
    a["torso_axial"] = -a["pelvis_yaw"] - g * 3 * deg * np.cos(th)
    a["torso_lateral"] = g * 2 * deg * np.sin(th)
    a["torso_flex"] = 3 * deg + g * 1 * deg * np.cos(2 * th + 0.4)
    a["head_yaw"] = g * (3 * deg * np.cos(th) + 8 * deg * np.sin(2 * np.pi * 0.12 * t + slow[0]))
    a["head_roll"] = z
    a["head_nod"] = g * 2 * deg * np.cos(2 * th)
    for side, sign in (("r", -1.0), ("l", 1.0)):
        a[f"shoulder_flex_{side}"] = 5 * deg + g * 18 * deg * sign * np.cos(th)
        a[f"shoulder_abd_{side}"] = 8 * deg + g * 2 * deg * np.cos(2 * th)
        a[f"elbow_{side}"] = 25 * deg + g * 10 * deg * sign * np.cos(th - 0.3)
        a[f"pronation_{side}"] = 70 * deg + z
        a[f"wrist_{side}"] = g * 5 * deg * np.sin(th + (0 if sign > 0 else np.pi))
    return a


def _running_angles(t, th, g, slow) -> dict[str, np.ndarray]:
    deg = _DEG
    z = np.zeros_like(t)
    a: dict[str, np.ndarray] = {}
    a["pelvis_yaw"] = 6 * deg * np.cos(th)
    a["pelvis_roll"] = -4 * deg * np.sin(th)
    a["pelvis_tilt"] = (PELVIC_TILT_DEG + 2) * deg + 2 * deg * np.cos(2 * th)
    a["torso_axial"] = -a["pelvis_yaw"] - g * 6 * deg * np.cos(th)
    a["torso_lateral"] = g * 2 * deg * np.sin(th)
    a["torso_flex"] = 8 * deg + g * 2 * deg * np.cos(2 * th + 0.4)
    # Periodic with the stride (the momentum design of run_momentum needs it).
    a["head_yaw"] = g * 6 * deg * np.cos(th)
    a["head_roll"] = z
    a["head_nod"] = g * 3 * deg * np.cos(2 * th)
    for side, sign in (("r", -1.0), ("l", 1.0)):
        a[f"shoulder_flex_{side}"] = 10 * deg + g * 35 * deg * sign * np.cos(th)
        a[f"shoulder_abd_{side}"] = 10 * deg + g * 3 * deg * np.cos(2 * th)
        a[f"elbow_{side}"] = 85 * deg + g * 20 * deg * sign * np.cos(th - 0.4)
        a[f"pronation_{side}"] = 60 * deg + z
        a[f"wrist_{side}"] = g * 5 * deg * np.sin(th)
    return a


def _standing_angles(t, th, g, slow) -> dict[str, np.ndarray]:
    """Slow sway of the trunk, head turns and arm gestures (not periodic)."""
    deg = _DEG
    z = np.zeros_like(t)
    a: dict[str, np.ndarray] = {}
    w = 2 * np.pi * t
    a["pelvis_yaw"] = 2 * deg * np.sin(0.11 * w + slow[1])
    a["pelvis_roll"] = 1 * deg * np.sin(0.08 * w + slow[2])
    a["pelvis_tilt"] = PELVIC_TILT_DEG * deg + 1 * deg * np.sin(0.09 * w + slow[3])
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
