"""The balance measures of one trial in one call: its foot markers, direction of progression and
events turned into the arrays :mod:`.balance` works on.

``balance_measures(trial, events, com, velocity, cop=cop)`` -> :class:`BalanceMeasures`. The CoM
and its velocity come from the caller (the fusion's estimate, or a simulator's truth): nothing
here differentiates a position. Lab frame, SI, one row per point frame of the trial.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._shared.arrays import interpolate_nan
from .._shared.constants import GRAVITY
from .._shared.filtering import lowpass
from ..errors import ComfusionError
from ..io.trial import Trial
from .balance import (
    MarginOfStability,
    extrapolated_com,
    ground_velocity,
    inclination_angles,
    lateral_axis,
    lateral_border,
    margin_of_stability,
    pendulum_length,
    stance_masks,
)
from .gait_event import SIDES, GaitEvent, capture_time
from .landmarks import foot_landmarks, horizontal, pelvis_frame, progression_direction

__all__ = [
    "BalanceMeasures",
    "BaseOfSupport",
    "balance_measures",
    "base_of_support",
    "walking_direction",
]

_HEADING_CUTOFF_HZ = 0.3  # as the pelvis heading of .landmarks


@dataclass(frozen=True)
class BaseOfSupport:
    """The foot-marker boundaries of a trial, per side (n, 3) m, and the stance masks (n,)."""

    toes: dict[str, np.ndarray]
    lateral: dict[str, np.ndarray]
    ankles: np.ndarray  # (n, k, 3) the ankle markers found (both sides)
    stance: dict[str, np.ndarray]


@dataclass(frozen=True)
class BalanceMeasures:
    """XCoM, margins of stability and inclination angles of one trial (SI, lab frame)."""

    length_m: float  # pendulum length l
    omega0_rad_s: float  # sqrt(g / l)
    ground_velocity: np.ndarray  # (3,) m/s, the belt of a treadmill (~0 overground)
    direction: np.ndarray  # (n, 3) unit direction of progression
    xcom: np.ndarray  # (n, 3) m
    margin: MarginOfStability  # .ap, .ml (n,) m
    sagittal_deg: np.ndarray | None  # (n,) CoM-CoP inclination, None without a CoP
    frontal_deg: np.ndarray | None


def walking_direction(trial: Trial, up: np.ndarray) -> np.ndarray:
    """(n, 3) unit horizontal direction of progression: the pelvis's heading, else the feet's
    mean heel-to-toe direction; ComfusionError when neither can be seen."""
    _, anterior = pelvis_frame(trial)
    direction = (
        None if anterior is None else progression_direction(anterior, up, trial.point_rate_hz)
    )
    if direction is not None:
        return direction
    feet = [foot_landmarks(trial, side) for side in SIDES]
    axes = [f.toe - f.heel for f in feet if f.toe is not None and f.heel is not None]
    if axes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            flat = horizontal(np.nanmean(np.stack(axes), axis=0), up)
        if np.isfinite(flat).all(axis=1).any():
            smooth = interpolate_nan(lowpass(flat, trial.point_rate_hz, _HEADING_CUTOFF_HZ))
            return smooth / np.linalg.norm(smooth, axis=1, keepdims=True)
    raise ComfusionError(
        "no direction of progression: neither pelvis (ASIS/PSIS/sacrum) nor heel and toe markers"
    ).with_path(trial.path)


def base_of_support(
    trial: Trial, events: Sequence[GaitEvent], direction: np.ndarray, up: np.ndarray
) -> BaseOfSupport:
    """The toe and lateral-border markers of each foot and when each foot is in stance."""
    left = lateral_axis(direction, up)
    toes, lateral, ankles = {}, {}, []
    for side in SIDES:
        foot = foot_landmarks(trial, side)
        if foot.toe is not None:
            toes[side] = foot.toe
        borders = [p for p in (foot.ankle, foot.met5) if p is not None]
        if borders:
            lateral[side] = lateral_border(np.stack(borders, axis=1), side, left)
        if foot.ankle is not None:
            ankles.append(foot.ankle)
    stance = stance_masks(events, capture_time(trial.frame_numbers, trial.point_rate_hz))
    stacked = np.stack(ankles, axis=1) if ankles else np.empty((trial.n_frames, 0, 3))
    return BaseOfSupport(toes=toes, lateral=lateral, ankles=stacked, stance=stance)


def balance_measures(
    trial: Trial,
    events: Sequence[GaitEvent],
    com: np.ndarray,
    velocity: np.ndarray,
    *,
    cop: np.ndarray | None = None,
    up: np.ndarray | None = None,
    length_m: float | None = None,
    treadmill: bool | None = None,
) -> BalanceMeasures:
    """XCoM, AP/ML margins of stability and CoM-CoP inclination of a trial.

    ``com`` (n, 3) m and ``velocity`` (n, 3) m/s at the trial's point frames; ``cop`` (n, 3) m
    or None; ``up`` (3,) (+z when None); ``length_m`` the pendulum length (default: the CoM's
    mean height above the ankle markers). ``treadmill``: subtract the stance feet's velocity (the
    belt) from the CoM's; None decides from the data (the stance feet move faster than 0.2 m/s).
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    direction = walking_direction(trial, up)
    support = base_of_support(trial, events, direction, up)
    if length_m is None:
        if support.ankles.shape[1] == 0:
            raise ComfusionError("no ankle markers: give the pendulum length").with_path(trial.path)
        length_m = pendulum_length(com, support.ankles, up)
    feet = {side: foot_landmarks(trial, side).all_points() for side in SIDES}
    belt = ground_velocity(feet, support.stance, trial.point_rate_hz, up)
    if treadmill is None:
        treadmill = bool(np.linalg.norm(belt) > 0.2)
    belt = belt if treadmill else np.zeros(3)
    xcom = extrapolated_com(com, velocity, length_m, ground_velocity=belt)
    margin = margin_of_stability(xcom, support.toes, support.lateral, support.stance, direction, up)
    sagittal = frontal = None
    if cop is not None:
        sagittal, frontal = inclination_angles(com, cop, direction, up)
    return BalanceMeasures(
        length_m=float(length_m),
        omega0_rad_s=float(np.sqrt(GRAVITY / length_m)),
        ground_velocity=belt,
        direction=direction,
        xcom=xcom,
        margin=margin,
        sagittal_deg=sagittal,
        frontal_deg=frontal,
    )
