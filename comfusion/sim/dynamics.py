"""Whole-body dynamics from segment motion: angular momentum about the CoM, its rate, the
composite inertia, and the contact wrench of the Newton-Euler equations.

L about the CoM comes from all segments, their inertia tensors included, by 8th-order central
differences of the segment frames at the sample spacing. The contact wrench (Carpentier et al.
2015, eq. 3-6): f = m (c_dd + g), tau = m c x (c_dd + g) + L_dot about the lab origin.

Units: m, s, kg; L in kg·m²/s, L_dot and moments in N·m, forces in N (on the subject). Works
on frames, not on designs: it knows nothing of the motion that made them.

Imports: ``geometry``, ``signals`` and ``truebody`` of the simulator,
``comfusion._shared.constants``.
"""

from __future__ import annotations

import numpy as np

from .._shared.constants import GRAVITY
from .geometry import cross, rotate, unskew
from .signals import differentiate
from .truebody import SEGMENTS, TrueBody

__all__ = ["contact_wrench", "segment_dynamics"]


def segment_dynamics(R, O, body: TrueBody, h: float, c, cd, cdd):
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
        r, rd, rdd = differentiate(O[:, s] + rotate(R[:, s], segment.com_scs_m), h)
        rot, rot_d, rot_dd = differentiate(R[:, s], h)
        rot_t = np.swapaxes(rot, 1, 2)
        omega = unskew(rot_d @ rot_t)
        omega_d = unskew(rot_dd @ rot_t + rot_d @ np.swapaxes(rot_d, 1, 2))
        tensor = rot @ segment.inertia_scs_kg_m2 @ rot_t
        rho = r - c
        m = segment.mass_kg
        spin = rotate(tensor, omega)
        L += m * cross(rho, rd - cd) + spin
        L_dot += m * cross(rho, rdd - cdd) + rotate(tensor, omega_d) + cross(omega, spin)
        inertia += tensor + m * (
            np.einsum("ni,ni->n", rho, rho)[:, None, None] * np.eye(3)
            - rho[:, :, None] * rho[:, None, :]
        )
        seg_com[:, s] = r
    return L, L_dot, inertia, seg_com


def contact_wrench(
    mass: float,
    c: np.ndarray,
    cdd: np.ndarray,
    L_dot: np.ndarray,
    flight: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Total contact force (n, 3) N and its moment about the lab origin (n, 3) N·m for a body of
    ``mass`` kg with CoM ``c`` (m), acceleration ``cdd`` (m/s²) and L_dot (N·m); exactly zero
    where ``flight`` (n,) bool is True."""
    gravity = np.array([0.0, 0.0, GRAVITY])
    force = mass * (cdd + gravity)
    moment = mass * np.cross(c, cdd + gravity) + L_dot
    if flight is not None:
        force[flight] = 0.0
        moment[flight] = 0.0
    return force, moment
