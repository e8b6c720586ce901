"""The contact wrench as a CoM sensor: central axis, projection, contact and completeness masks.

Plain functions over (n, 3) arrays in SI units and the lab frame (paper: Carpentier et al. 2015,
section II-C). The total wrench (f, tau) is the ground reaction on the subject and its moment
about the lab origin.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = [
    "FLIGHT_THRESHOLD_N",
    "central_axis_at_height",
    "central_axis_point",
    "central_axis_projection",
    "contact_mask",
    "feet_off_plates",
    "force_deficit",
    "point_in_plate",
]

# |f| below this (N) is flight: the central axis is undefined (paper, section VI-B).
FLIGHT_THRESHOLD_N = 100.0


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


def contact_mask(force: np.ndarray, threshold_n: float = FLIGHT_THRESHOLD_N) -> np.ndarray:
    """(n,) bool: the subject touches the ground, |f| >= ``threshold_n`` (NaN force: False)."""
    with np.errstate(invalid="ignore"):
        return np.linalg.norm(force, axis=1) >= threshold_n


def point_in_plate(points: np.ndarray, corners: np.ndarray, up: np.ndarray, margin_m: float):
    """(n,) bool: the vertical projection of ``points`` (n, 3) lies on a plate's top surface
    (a convex quadrilateral ``corners`` (4, 3)) grown by ``margin_m`` on every side."""
    # 2-D coordinates in the horizontal plane
    helper = np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(up, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    quad = np.column_stack([corners @ e1, corners @ e2])
    pts = np.column_stack([points @ e1, points @ e2])
    centre = quad.mean(axis=0)
    # orient the polygon counter-clockwise
    area = np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1])
    if area < 0:
        quad = quad[::-1]
    inside = np.ones(len(pts), dtype=bool)
    for a, b in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # outward for CCW
        if (centre - a) @ normal > 0:
            normal = -normal
        with np.errstate(invalid="ignore"):
            inside &= (pts - a) @ normal <= margin_m
    return inside


def feet_off_plates(
    foot_points: list[np.ndarray],
    plate_corners: list[np.ndarray],
    up: np.ndarray,
    rate_hz: float,
    *,
    contact_height_m: float = 0.04,
    planted_speed_m_s: float = 0.4,
    margin_m: float = 0.03,
) -> np.ndarray:
    """(n,) bool: some foot is on the floor but not over any force plate.

    ``foot_points`` holds, per foot, an (n, k, 3) array of its markers (heel, toe, ankle...). A
    foot is on the floor while its lowest marker is within ``contact_height_m`` of the floor
    level, taken as the lowest height any foot marker reaches in the trial (markers sit a few cm
    above the sole, so the stance foot's lowest marker is that close to it), and moves vertically
    slower than ``planted_speed_m_s`` (a foot skimming the floor in swing is rising or falling;
    the speed is taken over +-20 ms so that marker noise does not count). It is over a plate
    when any of its markers projects onto a plate grown by ``margin_m``. A foot whose markers are
    all missing counts as "could be on the floor": the estimator then falls back to kinematics,
    the safe side.
    """
    n = foot_points[0].shape[0] if foot_points else 0
    off = np.zeros(n, dtype=bool)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames where a foot is all NaN
        lowest = [np.nanmin(markers @ up, axis=1) for markers in foot_points] if n else []
        floor = np.nanpercentile(np.concatenate(lowest), 1) if lowest else np.nan
    half = max(1, round(0.02 * rate_hz))
    for markers, low_marker in zip(foot_points, lowest, strict=True):
        padded = np.pad(low_marker, half, mode="edge")
        speed = np.abs(padded[2 * half :] - padded[: -2 * half]) * rate_hz / (2 * half)
        with np.errstate(invalid="ignore"):
            low = (low_marker - floor < contact_height_m) & ~(speed > planted_speed_m_s)
        unknown = np.isnan(low_marker)
        on_plate = np.zeros(n, dtype=bool)
        for corners in plate_corners:
            for k in range(markers.shape[1]):
                on_plate |= point_in_plate(markers[:, k, :], corners, up, margin_m)
        off |= (low | unknown) & ~on_plate
    return off


def force_deficit(
    vertical_force: np.ndarray,
    expected_vertical_force: np.ndarray,
    body_weight_n: float,
    *,
    tolerance: float = 0.25,
) -> np.ndarray:
    """(n,) bool: the plates carry clearly less than the body needs (a foot off the plates).

    ``vertical_force`` is the measured total (N, along up), ``expected_vertical_force`` is
    m (z_dd + g) from kinematics (N), both smoothed to the gait band by the caller. A deficit
    larger than ``tolerance`` x body weight is more than marker-derived acceleration errors explain.
    """
    with np.errstate(invalid="ignore"):
        return expected_vertical_force - vertical_force > tolerance * body_weight_n
