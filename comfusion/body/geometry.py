"""Geometry of the body model: vector helpers, frames, the Plug-in Gait chord function, rotations.

Owns the pure, vectorised building blocks every other stage uses: unit vectors, dot products and
norms over the last axis, frames stacked as rotation matrices, the generic limb frame, the ISB
pelvis frame, the chord function and the wand rotation of Plug-in Gait.

Units and frames: points are (..., 3) arrays in metres in the lab frame of the file (any frame
works; nothing here knows which way is up); frames are (..., 3, 3) arrays whose columns are the
X, Y, Z unit vectors; angles are radians. NaN propagates; a zero-length vector has a NaN direction.

May import: numpy and the standard library only (no other module of comfusion).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "chord_joint_centre",
    "chord_with_wand_offset",
    "dot",
    "frame_from_y",
    "mid",
    "norm",
    "pelvis_axes",
    "rotate_about",
    "stack_axes",
    "unit",
]


# --------------------------------------------------------------------------------------------
# Vector helpers (arrays of shape (..., 3))


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` / |v| over the last axis; NaN where |v| = 0."""
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, v / length, np.nan)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis: (..., 3), (..., 3) -> (...)."""
    return np.einsum("...i,...i->...", a, b)


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean length over the last axis: (..., 3) -> (...)."""
    return np.linalg.norm(v, axis=-1)


def mid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Midpoint of two points."""
    return 0.5 * (a + b)


# --------------------------------------------------------------------------------------------
# Frames


def stack_axes(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Stack unit vectors as the columns of (..., 3, 3) rotation matrices."""
    x, y, z = np.broadcast_arrays(x, y, z)
    return np.stack([x, y, z], axis=-1)


def frame_from_y(y: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Axes with Y = unit(y), X = unit(Y x right), Z = X x Y (the generic limb frame)."""
    y_axis = unit(y)
    x_axis = unit(np.cross(y_axis, right))
    return stack_axes(x_axis, y_axis, np.cross(x_axis, y_axis))


def pelvis_axes(
    lasi: np.ndarray, rasi: np.ndarray, sacr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mid-ASIS origin (..., 3) and ISB pelvis axes (..., 3, 3), columns X anterior, Y up, Z right.

    Z = unit(RASI - LASI); Y is normal to the plane (RASI, LASI, SACR) and points up; X = Y x Z.
    ``sacr`` is the sacral marker or the midpoint of the posterior superior iliac spines.
    """
    lasi, rasi, sacr = (np.asarray(a, dtype=float) for a in (lasi, rasi, sacr))
    z_axis = unit(rasi - lasi)
    y_axis = unit(np.cross(rasi - sacr, lasi - sacr))
    return mid(lasi, rasi), stack_axes(np.cross(y_axis, z_axis), y_axis, z_axis)


# --------------------------------------------------------------------------------------------
# The chord function and rotations


def chord_joint_centre(
    proximal: np.ndarray, reference: np.ndarray, marker: np.ndarray, offset: float | np.ndarray
) -> np.ndarray:
    """Plug-in Gait chord function: the joint centre at ``offset`` from ``marker``.

    The centre lies in the plane of ``proximal`` (the joint centre above, e.g. HJC), ``reference``
    (a wand marker, e.g. THI) and ``marker`` (on the joint axis, e.g. KNE), on the side of the line
    proximal-marker away from ``reference``, with the angle proximal-centre-marker = 90 degrees.
    Points (..., 3) m, offset m (scalar or (...)); returns (..., 3) m, NaN where the offset exceeds
    the proximal-marker distance or the three points are collinear.
    """
    proximal, reference, marker = (
        np.asarray(a, dtype=float) for a in (proximal, reference, marker)
    )
    to_proximal = proximal - marker
    distance = norm(to_proximal)
    along = unit(to_proximal)
    normal = unit(np.cross(reference - marker, to_proximal))
    across = np.cross(normal, along)  # in the plane, perpendicular to along, away from reference
    offset = np.asarray(offset, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = offset / distance
        sine = np.sqrt(1.0 - cosine**2)
    return marker + offset[..., None] * (cosine[..., None] * along + sine[..., None] * across)


def rotate_about(points: np.ndarray, origin: np.ndarray, axis: np.ndarray, angle: float):
    """Rotate points (..., 3) by ``angle`` rad about the line through ``origin`` along ``axis``."""
    k = unit(axis)
    v = points - origin
    cos, sin = math.cos(angle), math.sin(angle)
    return origin + v * cos + np.cross(k, v) * sin + k * (dot(k, v)[..., None] * (1.0 - cos))


def chord_with_wand_offset(proximal, wand, marker, offset, angle: float) -> np.ndarray:
    """Chord function with the Plug-in Gait wand rotation offset (ThighRotation/ShankRotation).

    The wand is turned by ``angle`` (already mirrored for the left side) about the segment's long
    axis, proximal -> joint centre; as that axis depends on the result, the fixed point is found
    by iteration (it converges to < 1 nm in four steps; six are run).
    """
    centre = chord_joint_centre(proximal, wand, marker, offset)
    if angle == 0.0:
        return centre
    for _ in range(6):
        turned = rotate_about(wand, proximal, proximal - centre, angle)
        centre = chord_joint_centre(proximal, turned, marker, offset)
    return centre
