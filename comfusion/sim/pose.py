"""The pose of the body at any time of a design: segment frames that put the CoM on c(t).

Trunk, head and arm joint angles are analytic (``Design.angles``), the feet come from their
contacts (``feet.foot_states``), the legs are solved by inverse kinematics from the hip to the
designed ankle (the knee flexing in the plane of hip, ankle and the forward direction), and the
pelvis is placed by Newton iteration so that the whole-body CoM equals the design's CoM to
1e-12 m at every sample.

Units: m and rad; frames R (n, S, 3, 3) map each segment's SCS to the walkway frame, origins O
(n, S, 3) are its proximal joint centre (the pelvis's: the LJC), in SEGMENTS order.

Imports: ``feet``, ``geometry``, ``motion`` and ``truebody`` of the simulator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ComfusionError
from .feet import foot_states
from .geometry import SCS_TO_LAB, axis_rotation, cross, rotate, unit
from .motion import Design
from .truebody import PELVIC_TILT_DEG, SEGMENTS, TrueBody, side_sign

__all__ = ["pose"]

_INDEX = {name: i for i, name in enumerate(SEGMENTS)}
# Segments that move with the pelvis origin (their frames relative to it are given), the legs
# (solved by inverse kinematics) and the feet (placed by their contacts).
_RIGID = [_INDEX[n] for n in SEGMENTS if not n.startswith(("thigh", "leg", "foot"))]
_LEGS = [_INDEX[n] for n in SEGMENTS if n.startswith(("thigh", "leg"))]
_FEET = [_INDEX["foot_l"], _INDEX["foot_r"]]


def pose(design: Design, body: TrueBody, t: np.ndarray, strict: bool = True) -> dict[str, Any]:
    """Segment frames (walkway frame) at times ``t``: R (n, S, 3, 3), origins O (n, S, 3), and the
    feet's contact states; the pelvis is placed so that the CoM is design.com(t).

    Also returns each leg's hip-ankle distance / leg length ("reach", (n, 2)) and the CoM. With
    ``strict`` a pelvis placement that does not converge raises ComfusionError.
    """
    n = len(t)
    c, _, _ = design.com(t)
    R = np.zeros((n, len(SEGMENTS), 3, 3))
    O = np.zeros((n, len(SEGMENTS), 3))
    R_p = _upper_body_frames(design.angles(t), body.sites, R, O)
    feet = {}
    for foot, side in ((0, "l"), (1, "r")):
        own = [contact for contact in design.contacts if contact.foot == foot]
        rot, ajc, index, cop, share = foot_states(
            t, own, body, design.clearance, design.hover, design.lift, design.swing
        )
        R[:, _INDEX[f"foot_{side}"]] = rot
        O[:, _INDEX[f"foot_{side}"]] = ajc
        feet[side] = {"contact": index, "cop": cop, "share": share}
    reach = _PelvisPlacement(body, R, O, R_p).place(c, strict)
    return {"R": R, "O": O, "feet": feet, "reach": reach, "com": c}


def _upper_body_frames(a: dict[str, np.ndarray], site, R: np.ndarray, O: np.ndarray):
    """Write the frames of pelvis, torso, head and arms into R and O (origins relative to the
    pelvis origin, the LJC) from the joint angles ``a``; returns the pelvis rotation (n, 3, 3)."""
    rot = axis_rotation
    R_p = (
        SCS_TO_LAB @ rot(1, a["pelvis_yaw"]) @ rot(0, a["pelvis_roll"]) @ rot(2, -a["pelvis_tilt"])
    )
    upright = rot(2, math.radians(PELVIC_TILT_DEG))
    R_t = (
        R_p
        @ upright
        @ rot(1, a["torso_axial"])
        @ rot(0, a["torso_lateral"])
        @ rot(2, -a["torso_flex"])
    )
    R_h = R_t @ rot(1, a["head_yaw"]) @ rot(0, a["head_roll"]) @ rot(2, -a["head_nod"])
    R[:, _INDEX["pelvis"]], R[:, _INDEX["torso"]], R[:, _INDEX["head_neck"]] = R_p, R_t, R_h
    cjc = rotate(R_t, -site["LJC_t"][1])  # relative to the LJC (pelvis origin)
    O[:, _INDEX["torso"]] = cjc
    O[:, _INDEX["head_neck"]] = cjc
    for side in "lr":
        zs = side_sign(side)
        R_a = R_t @ rot(2, a[f"shoulder_flex_{side}"]) @ rot(0, -zs * a[f"shoulder_abd_{side}"])
        R_f = R_a @ rot(2, a[f"elbow_{side}"]) @ rot(1, zs * a[f"pronation_{side}"])
        R_w = R_f @ rot(2, a[f"wrist_{side}"])
        sjc = cjc + rotate(R_t, site[f"SJC_{side}"][1])
        ejc = sjc + rotate(R_a, site[f"EJC_{side}"][1])
        wjc = ejc + rotate(R_f, site[f"WJC_{side}"][1])
        for name, frame, origin in (("arm", R_a, sjc), ("forearm", R_f, ejc), ("hand", R_w, wjc)):
            R[:, _INDEX[f"{name}_{side}"]] = frame
            O[:, _INDEX[f"{name}_{side}"]] = origin
    return R_p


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
    v = unit(hint - np.einsum("ij,ij->i", hint, u)[:, None] * u)
    knee = hip + along[:, None] * u + across[:, None] * v
    z = unit(cross(u, v))
    y_thigh = unit(hip - knee)
    y_shank = unit(knee - ankle)
    r_thigh = np.stack([cross(y_thigh, z), y_thigh, z], axis=-1)
    r_shank = np.stack([cross(y_shank, z), y_shank, z], axis=-1)
    return knee, r_thigh, r_shank, reach


class _PelvisPlacement:
    """The pelvis origin that puts the whole-body CoM on c: the rigid segments move with it, the
    legs follow by inverse kinematics to the (placed) ankles. Writes into R and O."""

    def __init__(self, body: TrueBody, R: np.ndarray, O: np.ndarray, R_p: np.ndarray) -> None:
        self.body, self.R, self.O, self.R_p = body, R, O, R_p
        self.masses = body.masses
        self.com_local = np.array([s.com_scs_m for s in body.segments])
        self.forward = R_p[:, :, 0].copy()
        self.forward[:, 2] = 0.0
        self.reach = np.zeros((len(R), 2))

    def weighted(self, indices) -> np.ndarray:
        """(n, 3) sum of mass x CoM of the segments ``indices`` in their current frames."""
        R, O = self.R, self.O
        points = O[:, indices] + np.einsum("nsij,sj->nsi", R[:, indices], self.com_local[indices])
        return np.einsum("s,nsi->ni", self.masses[indices], points)

    def place_legs(self, pelvis_origin: np.ndarray) -> np.ndarray:
        """Thighs and shanks for the pelvis at ``pelvis_origin`` (n, 3); their weighted CoM."""
        R, O, site = self.R, self.O, self.body.sites
        for k, side in enumerate("lr"):
            hip = pelvis_origin + rotate(self.R_p, site[f"HJC_{side}"][1])
            ankle = O[:, _INDEX[f"foot_{side}"]]
            # The foot's heading from its lateral axis (its pitch may pass the vertical in swing).
            heading = cross([0.0, 0.0, 1.0], R[:, _INDEX[f"foot_{side}"]][:, :, 2])
            heading[:, 2] = 0.0
            hint = unit(unit(heading) + unit(self.forward))
            thigh = self.body.segment(f"thigh_{side}").length_m
            shank = self.body.segment(f"leg_{side}").length_m
            knee, r_thigh, r_shank, self.reach[:, k] = _leg_ik(hip, ankle, hint, thigh, shank)
            R[:, _INDEX[f"thigh_{side}"]], O[:, _INDEX[f"thigh_{side}"]] = r_thigh, hip
            R[:, _INDEX[f"leg_{side}"]], O[:, _INDEX[f"leg_{side}"]] = r_shank, knee
        return self.weighted(_LEGS)

    def place(self, c: np.ndarray, strict: bool) -> np.ndarray:
        """Place the pelvis, the rigid segments and the legs for the CoM ``c`` (n, 3); returns
        the legs' reach (n, 2)."""
        n = len(c)
        masses, site = self.masses, self.body.sites
        fixed = self.weighted(_FEET)
        rigid_part = self.weighted(_RIGID)  # with the pelvis origin at 0
        m_total, m_rigid = masses.sum(), masses[_RIGID].sum()
        # First guess: each leg's CoM at 0.6 hip + 0.4 ankle (linear in the pelvis position).
        m_legs = masses[_LEGS].sum()
        hips = sum(rotate(self.R_p, site[f"HJC_{side}"][1]) for side in "lr") / 2
        ankles = (self.O[:, _INDEX["foot_l"]] + self.O[:, _INDEX["foot_r"]]) / 2
        pelvis = (m_total * c - fixed - rigid_part - m_legs * (0.6 * hips + 0.4 * ankles)) / (
            m_rigid + 0.6 * m_legs
        )
        # Newton iterations; the Jacobian of the legs' part by differences (the knee moves a lot
        # for a small hip displacement when the leg is nearly straight).
        residual_scale = 1e-12 * m_total
        for _ in range(60):
            legs_now = self.place_legs(pelvis)
            error = m_total * c - fixed - rigid_part - m_rigid * pelvis - legs_now
            if np.max(np.abs(error)) < residual_scale:
                break
            jacobian = np.repeat((m_rigid * np.eye(3))[None], n, axis=0)
            for axis in range(3):
                step = np.zeros(3)
                step[axis] = 1e-6
                jacobian[:, :, axis] += (self.place_legs(pelvis + step) - legs_now) / 1e-6
            try:
                step = np.linalg.solve(jacobian, error[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                step = error / m_total
            length = np.linalg.norm(step, axis=1, keepdims=True)
            pelvis = pelvis + step * np.minimum(1.0, 0.05 / np.maximum(length, 1e-300))  # <= 5 cm
        else:
            # Only a design whose legs cannot reach (tried while calibrating the CoM height) may
            # fail.
            if strict:
                raise ComfusionError("internal: the pelvis placement did not converge")
            self.reach[:] = np.inf
        for i in _RIGID:
            self.O[:, i] += pelvis
        self.place_legs(pelvis)
        return self.reach
