"""Contact and completeness: when the subject touches the ground, and when every contact is on a
plate (the wrench then describes the whole body).

Plain functions over arrays in SI units and the lab frame: the total force (n, 3) N, foot marker
trajectories (n, k, 3) m, plate corners (4, 3) m.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from .._shared.arrays import runs
from ..io.trial import Trial, strip_prefix
from ..options import FLIGHT_THRESHOLD_N

__all__ = [
    "contact_mask",
    "feet_off_plates",
    "feet_still_off_plates",
    "foot_markers",
    "force_deficit",
    "point_in_plate",
]

# Foot marker names (after the side letter) used to tell when a foot is on the floor: heel,
# toe, ankle and the forefoot markers of Plug-in Gait, Oxford foot, CGM2 and common custom sets.
FOOT_MARKERS = (
    "HEE",
    "HEEL",
    "CAL",
    "TOE",
    "ANK",
    "MT1",
    "MT2",
    "MT5",
    "FMH",
    "SMH",
    "VMH",
    "MH1",
    "MH5",
    "P1M",
    "P5M",
    "D1M",
    "D5M",
    "HLX",
    ".TO",
    "TOE1",
    "MTH1",
    "MTH5",
    "PHAL1",
    "PHAL5",
    # Davis / BTS (``r heel``, ``r met``, ``r mall``) and ISB / IOR (``L_FCC``, ``L_FM1``...)
    "MET",
    "MALL",
    "FCC",
    "FM1",
    "FM2",
    "FM5",
    "FAL",
)


def _bare(label: str) -> str:
    """A label without its subject prefix, blanks, underscores, hyphens and dots, upper case."""
    return re.sub(r"[\s_.\-]", "", strip_prefix(label)).upper()


def foot_markers(trial: Trial) -> list[np.ndarray]:
    """Marker trajectories of each foot, (n, k, 3) m, from the usual heel/toe/forefoot labels
    (``L``/``R`` + a name of ``FOOT_MARKERS``, matched as ``Trial.find`` does, else ignoring
    case, blanks, underscores, hyphens and dots: ``r heel``, ``L_FCC``); feet without any such
    marker are left out."""
    bare = [_bare(label) for label in trial.labels]
    gaps = trial.gap_fraction()
    feet = []
    for side in ("L", "R"):
        indices = set()
        for name in FOOT_MARKERS:
            index = trial.find(side + name)
            if index is None:
                found = [i for i, b in enumerate(bare) if b == _bare(side + name)]
                index = min(found, key=lambda i: gaps[i]) if found else None
            if index is not None:
                indices.add(index)
        if indices:
            feet.append(trial.points[:, sorted(indices), :])
    return feet


def contact_mask(force: np.ndarray, threshold_n: float = FLIGHT_THRESHOLD_N) -> np.ndarray:
    """(n,) bool: the subject touches the ground, |f| >= ``threshold_n`` (NaN force: False)."""
    with np.errstate(invalid="ignore"):
        return np.linalg.norm(force, axis=1) >= threshold_n


def point_in_plate(points: np.ndarray, corners: np.ndarray, up: np.ndarray, margin_m):
    """(n,) bool: the vertical projection of ``points`` (n, 3) lies on a plate's top surface
    (a convex quadrilateral ``corners`` (4, 3)) grown by ``margin_m`` (m, scalar or (n,)) on every
    side."""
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
        off |= (low | unknown) & ~_over_a_plate(markers, plate_corners, up, margin_m)
    return off


def feet_still_off_plates(
    foot_points: list[np.ndarray],
    plate_corners: list[np.ndarray],
    up: np.ndarray,
    rate_hz: float,
    *,
    still_speed_m_s: float = 0.2,
    still_s: float = 0.1,
    margin_m: float = 0.03,
) -> np.ndarray:
    """(n,) bool: some foot, not over any plate, is still at whatever height — standing on a
    stair landing, a box, a plate-less step, or held still in the air (which the plates tell
    apart: they then carry the whole weight; the caller checks).

    A foot (``foot_points``: per foot (n, k, 3) m) is still while one of its markers, its point
    of contact, moves slower than ``still_speed_m_s`` in 3-D (over +-20 ms) for at least
    ``still_s``: a foot in flight or in swing is never that still for that long (at the apex of a
    jump for 0.04 s). Runs touching the trial's first or last frame count like any other, so the
    ends have no blind margin. Over a plate: as :func:`feet_off_plates`."""
    n = foot_points[0].shape[0] if foot_points else 0
    off = np.zeros(n, dtype=bool)
    half = max(1, round(0.02 * rate_hz))
    for markers in foot_points:
        still = _standing_still(markers, rate_hz, half, still_speed_m_s, still_s)
        off |= still & ~_over_a_plate(markers, plate_corners, up, margin_m)
    return off


def _over_a_plate(markers, plate_corners, up, margin_m) -> np.ndarray:
    """(n,) bool: some marker (n, k, 3) of a foot projects onto some plate."""
    on_plate = np.zeros(markers.shape[0], dtype=bool)
    for corners in plate_corners:
        for k in range(markers.shape[1]):
            on_plate |= point_in_plate(markers[:, k, :], corners, up, margin_m)
    return on_plate


def _standing_still(
    markers: np.ndarray, rate_hz: float, half: int, speed_m_s: float, min_s: float
) -> np.ndarray:
    """(n,) bool: some marker of the foot (``markers`` (n, k, 3) m) — its point of contact —
    moves slower than ``speed_m_s`` in 3-D (over +-``half`` frames, one-sided at the trial's
    ends) throughout a run of at least ``min_s``."""
    padded = np.pad(markers, ((half, half), (0, 0), (0, 0)), mode="edge")
    step = np.linalg.norm(padded[2 * half :] - padded[: -2 * half], axis=2)  # (n, k)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames where the foot is all NaN
        slow = np.nanmin(step, axis=1) * rate_hz / (2 * half) < speed_m_s
    still = np.zeros(len(markers), dtype=bool)
    for start, stop in runs(slow, max(2, round(min_s * rate_hz))):
        still[start:stop] = True
    return still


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
