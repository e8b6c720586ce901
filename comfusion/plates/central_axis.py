"""The contact wrench as a CoM sensor: points of its central axis (Carpentier et al. 2015,
section II-C, eq. 10 and 12).

Plain functions over (n, 3) arrays in SI units and the lab frame. The total wrench (f, tau) is
the ground reaction on the subject and its moment about the lab origin.
"""

from __future__ import annotations

import numpy as np

__all__ = ["central_axis_at_height", "central_axis_point", "central_axis_projection"]


def central_axis_point(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Point of the central axis closest to the lab origin, (f x tau) / (f . f), eq. (10).

    ``force`` (n, 3) N and ``moment`` (n, 3) N·m about the lab origin; returns (n, 3) m, NaN
    where the force is zero.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.cross(force, moment) / np.einsum("ij,ij->i", force, force)[:, None]


def central_axis_projection(com: np.ndarray, force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Orthogonal projection of ``com`` (n, 3) m onto the central axis, eq. (12):
    c_p = (f x tau)/(f . f) + (c . n) n with n = f / |f|. NaN where the force is zero."""
    with np.errstate(divide="ignore", invalid="ignore"):
        direction = force / np.linalg.norm(force, axis=1, keepdims=True)
    along = np.einsum("ij,ij->i", com, direction)[:, None] * direction
    return central_axis_point(force, moment) + along


def central_axis_at_height(com: np.ndarray, force: np.ndarray, moment: np.ndarray, up: np.ndarray):
    """Point of the central axis at the height of ``com`` (n, 3) m along ``up``: the horizontal
    CoM position the wrench tells, at the height kinematics tells. NaN where the force has no
    vertical component (the axis is then horizontal or undefined)."""
    point = central_axis_point(force, moment)
    with np.errstate(divide="ignore", invalid="ignore"):
        along = ((com - point) @ up) / (force @ up)
        return point + along[:, None] * force
