"""The feet: contacts with the floor, how a planted foot rolls over it, and each foot's pose over
time (stance and swing).

A contact (:class:`Contact`) is one foot on the floor from ``t_on`` to ``t_off``. In contact
the foot rolls over the heel (heel rocker, with an optional short heel slide after heel strike),
lies flat, then rolls over the metatarsal heads (walking) or the toes (running); the stance foot
is never moved otherwise, so there is no slip or floor penetration. Swing paths are quintic (C2
joins), or come from the running design's swing (``swing``). All C2.

Units: m, s, rad; positions in the walkway frame (a treadmill trial is this gait seen from the
belt's moving frame): x forward, y left, z up, the floor at z = 0.

Imports: ``geometry``, ``signals`` and ``truebody`` of the simulator (and ``comfusion.errors``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from .geometry import axis_rotation, facing, heading_vector, rotate
from .signals import bump, early_bump, late_bump, quintic, smoothstep
from .truebody import TrueBody, sole_points

__all__ = ["Contact", "foot_rotation", "foot_states", "roll_ramp", "stance_end"]


@dataclass(frozen=True)
class Contact:
    """One foot contact: timing, placement and how the foot rolls over the floor."""

    foot: int  # 0 left, 1 right
    t_on: float
    t_off: float
    heel: np.ndarray  # (3,) heel point of the sole on the floor (walkway frame), m
    yaw: float  # heading of the foot, rad about +z
    pitch_on: float  # toe-up angle at contact (heel rocker), rad
    pitch_off: float  # heel-up angle at lift-off (rolling over the metatarsal heads), rad
    flat: float  # fraction of the contact at which the foot is flat
    heel_off: float  # fraction at which the heel rises
    cop: tuple[float, float]  # CoP along the sole (fraction of the heel-to-toe length): start, end
    ramp: float  # load hand-over time at both ends (walking double support), s
    slide: float = 0.0  # heel slip after contact, m
    slide_time: float = 0.03  # s
    # Foot rotation rate at touch-down and at toe-off, in units of the mean rate of the heel
    # rocker and of the heel rise (running: the foot turns at both ends, with zero angular
    # acceleration); 0: at rest at both ends (walking).
    rate_on: float = 0.0
    rate_off: float = 0.0
    roll_point: str = "pivot"  # sole point the heel rise turns about: "pivot" or "toe" (running)


def roll_ramp(w: np.ndarray, rate: float) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1]: zero slope and curvature at 0, slope ``rate`` and zero curvature
    at 1 (``rate`` = 0: the smoothstep). Monotonic for 0 <= rate <= 2."""
    w = np.clip(w, 0.0, 1.0)
    return smoothstep(w) + rate * w**3 * (-4.0 + 7.0 * w - 3.0 * w * w)


def foot_rotation(yaw, pitch) -> np.ndarray:
    """Foot SCS -> walkway rotation (..., 3, 3) for a heading ``yaw`` and a pitch (toe up > 0)."""
    return facing(yaw) @ axis_rotation(2, pitch)


def _stance_pitch(c: Contact, u: np.ndarray) -> np.ndarray:
    """Foot pitch (rad, toe up > 0) at stance fraction ``u``: heel rocker, flat, heel rise."""
    w_on = np.clip(u / max(c.flat, 1e-12), 0.0, 1.0)
    w_off = np.clip((u - c.heel_off) / max(1 - c.heel_off, 1e-12), 0.0, 1.0)
    rise = c.pitch_on * roll_ramp(1.0 - w_on, c.rate_on)
    fall = -c.pitch_off * roll_ramp(w_off, c.rate_off)
    return np.where(u > c.heel_off, fall, np.where(u < c.flat, rise, 0.0))


def stance_end(c: Contact, body: TrueBody, end: str) -> tuple[np.ndarray, ...]:
    """The foot at touch-down (``end`` "on") or toe-off ("off") of a contact without heel slide,
    walkway frame: AJC position, velocity, acceleration (3,) and pitch, its rate and its second
    derivative (rad, rad/s, rad/s^2), from the stance rolling of _stance_pitch."""
    sole = sole_points(body)
    dur = c.t_off - c.t_on
    skew = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # d/dp of rot(2, p)
    base = facing(c.yaw)
    if end == "on":  # heel rocker: pitch_on, turning toe-down at rate_on x the mean rate
        p, rate = c.pitch_on, -c.rate_on * c.pitch_on / (c.flat * dur)
        point, local = c.heel, sole["heel"]
    else:  # heel rise, turning heel-up at rate_off x the mean rate
        p, rate = -c.pitch_off, -c.rate_off * c.pitch_off / ((1 - c.heel_off) * dur)
        local = sole[c.roll_point]
        point = c.heel + base @ (local - sole["heel"])
    second = 0.0
    rotation = base @ axis_rotation(2, p)
    position = point - rotation @ local
    velocity = -rotation @ skew @ local * rate
    acceleration = -rotation @ (skew @ skew @ local * rate**2 + skew @ local * second)
    return position, velocity, acceleration, p, rate, second


def _landing_speed(c: Contact) -> float:
    return 1.5 * c.slide / c.slide_time if c.slide > 0 else 0.0


def foot_states(
    t: np.ndarray,
    contacts: list[Contact],
    body: TrueBody,
    clearance: float,
    hover: float = 0.0,
    lift: float = 0.0,
    swing=None,
):
    """Pose of one foot at times ``t`` from its contacts (sorted): rotation (n, 3, 3), AJC (n, 3),
    contact index (n,) (-1 in swing), CoP reference (n, 3), load share (n,) (walkway frame).
    ``swing`` (running) replaces the walking swing path (see Design.swing).

    In contact the foot rolls over the heel, lies flat, then rolls over the metatarsal heads. A
    contact may begin with a short heel slide: the heel lands moving forward at
    1.5 slide / slide_time and stops ``slide`` further on (as real heels do), so that the leg
    does not have to over-extend just before heel strike. Swing paths are quintic (C2 joins).
    """
    sole = sole_points(body)
    on = np.array([c.t_on for c in contacts])
    off = np.array([c.t_off for c in contacts])
    idx = np.searchsorted(on, t, side="right") - 1
    if np.any(idx < 0) or np.any((idx == len(contacts) - 1) & (t > off[-1])):
        raise ComfusionError("internal: foot contacts do not cover the simulated time")
    stance = t <= off[idx]
    n = len(t)
    pitch = np.zeros(n)
    yaw = np.zeros(n)
    ajc = np.zeros((n, 3))
    cop = np.full((n, 3), np.nan)
    share = np.zeros(n)
    for k, c in enumerate(contacts):
        mask = stance & (idx == k)
        if np.any(mask):
            ajc[mask], pitch[mask], cop[mask], share[mask] = _stance_states(c, t[mask], sole)
            yaw[mask] = c.yaw
        in_swing = ~stance & (idx == k)
        if np.any(in_swing):
            ajc[in_swing], pitch[in_swing], yaw[in_swing] = _swing_states(
                c, contacts[k + 1], t[in_swing], sole, (clearance, hover, lift), swing
            )
    contact_index = np.where(stance, idx, -1)
    return foot_rotation(yaw, pitch), ajc, contact_index, cop, share


def _stance_states(c: Contact, t: np.ndarray, sole: dict) -> tuple[np.ndarray, ...]:
    """AJC (n, 3), pitch (n,), CoP reference (n, 3) and load share (n,) of a foot in contact
    ``c`` at times ``t`` within it."""
    dur = c.t_off - c.t_on
    tau = t - c.t_on
    u = tau / dur
    p = _stance_pitch(c, u)
    rotation = foot_rotation(c.yaw, p)
    heel = np.repeat(c.heel[None], len(tau), axis=0)
    if c.slide > 0:
        sliding = quintic(tau / c.slide_time, -c.slide, _landing_speed(c) * c.slide_time, 0.0, 0.0)
        heel = heel + sliding * heading_vector(c.yaw)
    heel_term = heel - rotate(rotation, sole["heel"])
    roll_local = sole[c.roll_point]
    pivot_point = c.heel + facing(c.yaw) @ (roll_local - sole["heel"])
    pivot_term = pivot_point - rotate(rotation, roll_local)
    ajc = np.where((p < 0)[:, None], pivot_term, heel_term)
    roll = smoothstep((u - c.flat) / max(c.heel_off - c.flat, 1e-12))
    along = (c.cop[0] + (c.cop[1] - c.cop[0]) * roll) * sole["length"]
    cop = heel + along[:, None] * heading_vector(c.yaw)
    if c.ramp > 0:
        share = smoothstep(tau / c.ramp) * (1 - smoothstep((tau - dur + c.ramp) / c.ramp))
    else:
        share = 1.0
    return ajc, p, cop, share


def _swing_states(c: Contact, nxt: Contact, t: np.ndarray, sole: dict, lifts, swing):
    """AJC (n, 3), pitch (n,) and yaw (n,) of a foot swinging from contact ``c`` to ``nxt`` at
    times ``t``: the walking quintic lifted by (clearance, hover, lift) m, or ``swing``'s path."""
    duration = nxt.t_on - c.t_off
    a_pitch, b_pitch = -c.pitch_off, nxt.pitch_on
    s = (t - c.t_off) / duration
    blend = smoothstep(s)
    if swing is None:
        clearance, hover, lift = lifts
        roll_local = sole[c.roll_point]
        pivot = c.heel + facing(c.yaw) @ (roll_local - sole["heel"])
        a_pos = pivot - foot_rotation(c.yaw, a_pitch) @ roll_local
        landing = nxt.heel - nxt.slide * heading_vector(nxt.yaw)
        b_pos = landing - foot_rotation(nxt.yaw, b_pitch) @ sole["heel"]
        b_vel = _landing_speed(nxt) * heading_vector(nxt.yaw) * duration
        ajc = quintic(s, a_pos, 0.0, b_pos, b_vel)
        ajc[:, 2] += clearance * bump(s) + hover * late_bump(s) + lift * early_bump(s)
        pitch = a_pitch + blend * (b_pitch - a_pitch)
    else:
        ajc, pitch = swing(c, nxt, t)
    return ajc, pitch, c.yaw + blend * (nxt.yaw - c.yaw)
