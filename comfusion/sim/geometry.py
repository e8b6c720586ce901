"""Small vectorised geometry of the simulator: rotations about coordinate axes, stacked
rotation of vectors, cross products, unit vectors, and the upright segment frame.

Everything works on stacks: arrays of shape (..., 3) and (..., 3, 3), broadcast over the leading
axes. Angles in rad; lengths in whatever unit the vectors carry (m throughout the simulator).
Segment coordinate systems (SCS) follow Dumas 2007 (X anterior, Y superior, Z to the right); the
lab frame has x forward, y left, z up.

Imports: numpy only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "SCS_TO_LAB",
    "axis_rotation",
    "cross",
    "facing",
    "heading_vector",
    "rotate",
    "unit",
    "unskew",
]

# SCS (X forward, Y up, Z right) -> lab (x forward, y left, z up) for an upright subject.
SCS_TO_LAB = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def axis_rotation(axis: int, angle: np.ndarray | float) -> np.ndarray:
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


def rotate(rotation: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """R v for stacks: (..., 3, 3) and (..., 3) or (3,)."""
    return np.einsum("...ij,...j->...i", rotation, vector)


def unskew(matrix: np.ndarray) -> np.ndarray:
    """Axial vector of the antisymmetric part of (..., 3, 3)."""
    return 0.5 * np.stack(
        [
            matrix[..., 2, 1] - matrix[..., 1, 2],
            matrix[..., 0, 2] - matrix[..., 2, 0],
            matrix[..., 1, 0] - matrix[..., 0, 1],
        ],
        axis=-1,
    )


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` (..., 3) divided by its length."""
    return v / np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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


def heading_vector(yaw: float) -> np.ndarray:
    """(3,) horizontal unit vector at ``yaw`` (rad about +z from +x)."""
    return np.array([math.cos(yaw), math.sin(yaw), 0.0])


def facing(yaw: np.ndarray | float) -> np.ndarray:
    """SCS -> lab rotation of an upright segment facing ``yaw`` (rad about +z), (..., 3, 3)."""
    return SCS_TO_LAB @ axis_rotation(1, yaw)
