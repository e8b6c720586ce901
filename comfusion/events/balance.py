"""Balance measures from the CoM: the extrapolated CoM, the margin of stability against the base
of support, and the CoM-CoP inclination angles.

* **XCoM** (Hof, Gazendam & Sinke 2005, J Biomech 38: 1-8): ``xcom = com + v / omega0``,
  ``omega0 = sqrt(g / l)``. ``l``, the length of the inverted pendulum, is taken from the data:
  the mean height of the CoM above the ankle markers (lateral malleoli) over the trial
  (:func:`pendulum_length`); pass your own (e.g. a multiple of leg length) to compare. ``v`` is
  the CoM velocity relative to the ground under the feet: on a treadmill the belt's velocity
  (estimated from the feet in mid-stance, :func:`ground_velocity`) is subtracted; overground it
  is ~0.
* **Margin of stability** (Hof 2005: MoS = u_max - XCoM), along the direction of progression
  (AP) and perpendicular to it in the horizontal plane (ML), positive while the XCoM is inside
  the boundary. Base of support from the foot markers of the feet in stance (between a foot
  strike and the next foot off of that side; see :mod:`.landmarks` for the names):
  AP boundary — the toe marker of the leading stance foot (the most anterior toe); ML boundary —
  the most lateral of the ankle (lateral malleolus) and 5th-metatarsal markers of a stance foot.
  In single support the margin is to the stance foot's lateral border; in double support to the
  nearer of the two feet's lateral borders (the nearer ML edge of the BoS). No foot in stance
  (flight) or unknown stance: NaN.
* **Inclination angles** of the CoP-to-CoM vector from the vertical, degrees: sagittal (positive
  when the CoM is ahead of the CoP along the direction of progression) and frontal (positive when
  the CoM is to the left of the CoP); NaN where the CoP is undefined.

Pure functions over arrays, SI, lab frame: positions (n, 3) m, velocities (n, 3) m/s, ``up`` (3,)
unit, ``direction`` (n, 3) or (3,) unit horizontal direction of progression.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._shared.arrays import runs
from .._shared.constants import GRAVITY
from .gait_event import SIDES, GaitEvent, select_events

__all__ = [
    "MarginOfStability",
    "extrapolated_com",
    "ground_velocity",
    "inclination_angles",
    "lateral_axis",
    "lateral_border",
    "margin_of_stability",
    "pendulum_length",
    "stance_masks",
]


def pendulum_length(com: np.ndarray, ankles: np.ndarray, up: np.ndarray) -> float:
    """Mean height (m) of the CoM (n, 3) above the ankle markers (n, k, 3), along ``up``, over
    the frames where both are seen: the pendulum length ``l`` of the XCoM."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ankle_height = np.nanmean(np.asarray(ankles) @ up, axis=1)
        height = np.asarray(com) @ up - ankle_height
        length = float(np.nanmean(height))
    if not math.isfinite(length) or length <= 0:
        raise ValueError("the CoM is never seen above the ankle markers: no pendulum length")
    return length


def extrapolated_com(
    com: np.ndarray,
    velocity: np.ndarray,
    length_m: float,
    *,
    ground_velocity: np.ndarray | None = None,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """XCoM (n, 3) m: ``com + (velocity - ground_velocity) / sqrt(g / length_m)``; ``velocity``
    (n, 3) m/s, ``ground_velocity`` (3,) or (n, 3) m/s (a treadmill belt; None: at rest)."""
    omega0 = math.sqrt(gravity / length_m)
    v = np.asarray(velocity, dtype=float)
    if ground_velocity is not None:
        v = v - ground_velocity
    return np.asarray(com, dtype=float) + v / omega0


def stance_masks(events: Sequence[GaitEvent], time: np.ndarray) -> dict[str, np.ndarray]:
    """Per side, (n,) bool: the foot is in stance (from a foot strike to the next foot off) at
    ``time`` (s, the events' clock). Before a side's first event the foot is in stance when
    that event is a foot off; rows before the first event of a side with no event at all are
    False (unknown)."""
    time = np.asarray(time, dtype=float)
    out = {}
    for side in SIDES:
        chosen = select_events(events, side=side)
        mask = np.zeros(len(time), dtype=bool)
        if chosen:
            stamps = np.array([e.time_s for e in chosen])
            strike = np.array([e.kind == "foot_strike" for e in chosen])
            last = np.searchsorted(stamps, time, side="right") - 1  # the latest event so far
            mask = np.where(last >= 0, strike[np.clip(last, 0, None)], ~strike[0])
        out[side] = mask
    return out


def _mid_stance(mask: np.ndarray) -> np.ndarray:
    """(n,) bool: the middle third of each stance run (the foot lies flat: no heel rocker or
    heel rise moves its markers)."""
    out = np.zeros(len(mask), dtype=bool)
    for a, b in runs(mask):
        third = (b - a) // 3
        out[a + third : b - third] = True
    return out


def ground_velocity(
    feet: Mapping[str, np.ndarray], stance: Mapping[str, np.ndarray], rate_hz: float, up
) -> np.ndarray:
    """(3,) m/s: the median horizontal velocity of the feet's markers in mid-stance (the middle
    third of each stance) — the belt of a treadmill, ~0 overground. ``feet``: side -> (n, k, 3)
    markers; ``stance``: side -> (n,) bool."""
    samples = []
    for side, points in feet.items():
        if points.size == 0 or side not in stance:
            continue
        velocity = np.gradient(points, axis=0) * rate_hz  # (n, k, 3)
        velocity = velocity - (velocity @ up)[..., None] * up
        samples.append(velocity[_mid_stance(stance[side])].reshape(-1, 3))
    if not samples:
        return np.zeros(3)
    stacked = np.concatenate(samples)
    stacked = stacked[np.isfinite(stacked).all(axis=1)]
    return np.median(stacked, axis=0) if len(stacked) else np.zeros(3)


def lateral_axis(direction: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Unit horizontal axis to the left of the direction of progression, same shape."""
    left = np.cross(up, direction)
    return left / np.linalg.norm(left, axis=-1, keepdims=True)


def lateral_border(points: np.ndarray, side: str, left: np.ndarray) -> np.ndarray:
    """(n, 3): of a foot's lateral markers (n, k, 3), the most lateral one at each frame (the
    leftmost for the left foot, the rightmost for the right), NaN where none is seen."""
    sign = 1.0 if side == "left" else -1.0
    outward = sign * np.einsum("nkj,nj->nk", points, np.broadcast_to(left, (len(points), 3)))
    outward = np.where(np.isfinite(outward), outward, -np.inf)
    best = np.argmax(outward, axis=1)
    chosen = points[np.arange(len(points)), best]
    chosen[~np.isfinite(outward.max(axis=1))] = np.nan
    return chosen


@dataclass(frozen=True)
class MarginOfStability:
    """Margins (n,) m, positive inside the base of support; NaN without a stance foot."""

    ap: np.ndarray  # along the direction of progression, to the leading stance foot's toe
    ml: np.ndarray  # perpendicular, to the nearer lateral border of a stance foot
    double_support: np.ndarray  # (n,) bool, both feet in stance


def margin_of_stability(
    xcom: np.ndarray,
    toes: Mapping[str, np.ndarray],
    lateral: Mapping[str, np.ndarray],
    stance: Mapping[str, np.ndarray],
    direction: np.ndarray,
    up: np.ndarray,
) -> MarginOfStability:
    """AP and ML margins of stability of the XCoM (n, 3) (module docstring). ``toes`` and
    ``lateral``: side -> (n, 3) the toe marker and the lateral border point of that foot (see
    :func:`lateral_border`); ``stance``: side -> (n,) bool."""
    n = len(xcom)
    direction = np.broadcast_to(direction, (n, 3))
    left = lateral_axis(direction, up)
    ap = np.full(n, -np.inf)
    ml = np.full(n, np.inf)
    any_stance = np.zeros(n, dtype=bool)
    for side in SIDES:
        if side not in stance:
            continue
        on = stance[side]
        any_stance |= on
        if side in toes:
            toe_ahead = np.einsum("nj,nj->n", toes[side] - xcom, direction)
            ap = np.where(on & np.isfinite(toe_ahead), np.maximum(ap, toe_ahead), ap)
        if side in lateral:
            sign = 1.0 if side == "left" else -1.0
            margin = sign * np.einsum("nj,nj->n", lateral[side] - xcom, left)
            ml = np.where(on & np.isfinite(margin), np.minimum(ml, margin), ml)
    ap = np.where(any_stance & np.isfinite(ap), ap, np.nan)
    ml = np.where(any_stance & np.isfinite(ml), ml, np.nan)
    both = np.ones(n, dtype=bool)
    for side in SIDES:
        both &= stance.get(side, np.zeros(n, dtype=bool))
    return MarginOfStability(ap=ap, ml=ml, double_support=both)


def inclination_angles(
    com: np.ndarray, cop: np.ndarray, direction: np.ndarray, up: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sagittal, frontal) angles (n,) in degrees of the CoP-to-CoM vector from the vertical
    (module docstring); NaN where ``cop`` (n, 3) is NaN."""
    r = np.asarray(com, dtype=float) - np.asarray(cop, dtype=float)
    direction = np.broadcast_to(direction, r.shape)
    left = lateral_axis(direction, up)
    height = r @ up
    sagittal = np.degrees(np.arctan2(np.einsum("nj,nj->n", r, direction), height))
    frontal = np.degrees(np.arctan2(np.einsum("nj,nj->n", r, left), height))
    return sagittal, frontal
