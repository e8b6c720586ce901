"""The running design: the contact force is designed and integrated exactly into the CoM.

Stance forces are flat-topped polynomial pulses, zero in flight, so flight is exactly ballistic
(c_dd = -g). Their line of action passes through the CoM and meets the floor at a CMP that rolls
heel to forefoot; the feet are placed under it. The feet roll over heel and toes turning (not at
rest) at touch-down and toe-off, and the swing follows thigh and knee angle targets from
treadmill-running data about the hips' paths (``Design.hip_paths``, measured by
``calibration``), with shape corrections chosen by ``momentum`` (``Design.swing_shape``).

Units: m, s, rad, N per kg where forces are per unit mass; walkway frame.

Imports: ``config``, ``feet``, ``geometry``, ``motion``, ``signals`` and ``truebody`` of the
simulator, ``comfusion._shared.constants``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import interpolate

from .._shared.constants import GRAVITY
from .config import SimulationConfig
from .feet import Contact, stance_end
from .geometry import axis_rotation, heading_vector
from .motion import Design, gait_angles
from .signals import bump, quintic_c2, skewed_bump
from .truebody import PELVIC_TILT_DEG, TrueBody, sole_points

__all__ = ["running_design"]

_RUN_PULSE_KAPPA = 2.0  # flatness of the running vertical force pulse (see _run_pulse)
_RUN_ROLL_RATE = (1.5, 2.0)  # Contact.rate_on, rate_off when running
# Running foot: heel-strike angle, heel-rise angle at toe-off, fractions of stance at foot flat
# and at heel off.
_RUN_FOOT = {"pitch_on_deg": 8.0, "pitch_off_deg": 40.0, "flat": 0.15, "heel_off": 0.6}
_RUN_DUTY = 0.7  # stance time / step time at 3 m/s
_RUN_COP = (0.2, 0.72)  # the CMP rolls from / to these fractions of the sole from the heel
_RUN_LATE = (4.0, 18.0)  # late swing: thigh and knee angles above their landing values, deg
_RUN_SWING_KNEE_MIN = (12.0, 30.0)  # deg: with measured hip paths, with the nominal hip
_RUN_LIFT = (0.025, 0.012)  # foot lift after toe-off and before touch-down / stature
_RUN_FOOT_FOLLOWS_SHANK = 0.4  # how far the swing foot turns towards the shank's tilt

# Centres and widths (fractions of swing) of the C2 bumps that the momentum design may add to the
# swing thigh angle and knee flexion.
_SWING_BUMPS = ((0.1, 0.2), (0.25, 0.3), (0.5, 0.4), (0.75, 0.3), (0.9, 0.2))


def running_design(
    cfg: SimulationConfig,
    body: TrueBody,
    t_start: float,
    t_end: float,
    height: float,
    rng: np.random.Generator,
) -> Design:
    """Running for [t_start, t_end] s with a mean CoM height ``height`` (m): stance force pulses
    (zero in flight) integrated exactly into the CoM; the feet placed under the centre of
    pressure that force direction implies; the swing feet on paths designed relative to the CoM
    from joint-angle targets (knee flexed in swing)."""
    sole = sole_points(body)
    v = float(cfg.speed_m_s)
    step = 1.0 / cfg.step_frequency_hz
    duty = float(np.clip(_RUN_DUTY * math.sqrt(3.0 / v), 0.45, 0.85))
    stance = duty * step
    stride = 2 * step
    phase0 = -rng.uniform(0, stride)
    force = _stance_force(cfg, body, height, v, stance)
    n0 = math.floor((t_start - stride - phase0) / step) - 2
    n1 = math.ceil((t_end - phase0) / step) + 3
    timing = [(phase0 + n * step, 1 if n % 2 == 0 else 0) for n in range(n0, n1)]  # (t_on, foot)
    acceleration = _com_acceleration(timing, force, stance, step)
    window = (timing[1][0], timing[1][0] + 2 * stride)
    com = _PiecewiseCoM(acceleration, window, [v, 0.0, 0.0], [v * sum(window) / 2, 0.0, height])
    t_on_all = np.array([t for t, _ in timing])
    contacts = _running_contacts(timing, com(t_on_all)[0], stance, sole, force)
    swing = _RunningSwing(body, com, v)
    treadmill = cfg.scenario == "treadmill-run"
    shift = np.array([0.0 if treadmill else -v * cfg.duration_s / 2, 0.0, 0.0])  # mean c = v t
    design = Design(
        cfg.scenario, v if treadmill else 0.0, shift, contacts, com,
        gait_angles("run", stride, phase0, cfg.gesticulation, rng), 0.0,
        load_shape=_load_shape(t_on_all, stance, force.pulse), stride_s=stride, phase_s=phase0,
        swing=swing, swing_shape=np.zeros(4 * len(_SWING_BUMPS)),
    )  # fmt: skip
    swing.design = design
    return design


class _StanceForce(NamedTuple):
    """The stance force per unit mass over the stance fraction u in [0, 1], as polynomials in u
    (coefficients of powers 0, 1, ...): vertical ``pulse`` (unit mean; times g step / stance),
    fore-aft ``pulse_x`` = g(u) pulse, lateral -side ``k_y`` pulse; ``g0`` = g(0)."""

    pulse: np.ndarray
    pulse_x: np.ndarray
    g0: float
    k_y: float


def _stance_force(cfg, body, height: float, v: float, stance: float) -> _StanceForce:
    """The stance force of a runner at ``v`` m/s with a mean CoM height ``height`` (m)."""
    sole = sole_points(body)
    # Vertical acceleration g (step / stance) b(u) - g: the pulses carry the body weight.
    pulse = _run_pulse()
    # Fore-aft force f_x = g(u) f_z, g quadratic: the line of action passes through the CoM and
    # meets the floor at the CMP, which rolls from cop_start to cop_end along the sole while the
    # CoM travels v x stance; the heel lands (0.06 + 0.04 v) x H / 1.75 m ahead of the CoM. The
    # CoM passes over the foot before mid-stance (braking is shorter than propulsion, as
    # measured), and g has no net impulse, so the mean speed stays v.
    cop_start, cop_end = _RUN_COP
    heel_ahead = (0.06 + 0.04 * v) * body.height_m / 1.75
    g0 = -(heel_ahead + cop_start * sole["length"]) / height
    g1 = -(heel_ahead + cop_end * sole["length"] - v * stance) / height
    second = float(np.sum(pulse / (np.arange(len(pulse)) + 3)))  # integral of u^2 b(u)
    a1, a2 = np.linalg.solve([[1.0, 1.0], [0.5, second]], [g1 - g0, -g0])
    pulse_x = np.polynomial.polynomial.polymul([g0, a1, a2], pulse)
    k_y = (cfg.step_width_m / 2) / height  # f_y = -side k_y f_z (side +1 left)
    return _StanceForce(pulse, pulse_x, g0, k_y)


def _com_acceleration(timing, force: _StanceForce, stance: float, step: float):
    """The CoM acceleration as a PPoly over alternating stance and flight intervals."""
    lift = GRAVITY * step / stance
    # Acceleration PPoly over alternating stance / flight intervals (highest power first).
    order = len(force.pulse_x)
    scale = stance ** -np.arange(order)  # u^p = tau^p / stance^p
    b_u = np.r_[force.pulse, np.zeros(order - len(force.pulse))] * scale
    bx_u = force.pulse_x * scale
    breaks, coefficients = [], []
    for t_on, foot in timing:
        side = 1.0 if foot == 0 else -1.0
        cz = lift * b_u
        cz[0] -= GRAVITY
        cx = lift * bx_u
        cy = -side * force.k_y * lift * b_u
        coefficients.append(np.stack([cx, cy, cz], axis=-1)[::-1])
        breaks.append(t_on)
        flight = np.zeros((order, 3))
        flight[-1, 2] = -GRAVITY
        coefficients.append(flight)
        breaks.append(t_on + stance)
    breaks.append(timing[-1][0] + step)
    return interpolate.PPoly(np.stack(coefficients, axis=1), np.array(breaks))


def _running_contacts(timing, c_on, stance: float, sole, force: _StanceForce) -> list[Contact]:
    """One contact per (t_on, foot) of ``timing``, its heel placed so that the CMP at touch-down
    (from the CoM ``c_on`` then, (n, 3)) lies ``_RUN_COP[0]`` of the sole from the heel."""
    contacts = []
    toe_out = math.radians(3.0)
    cop_start, cop_end = _RUN_COP
    for (t_on, foot), c in zip(timing, c_on, strict=True):
        side = 1.0 if foot == 0 else -1.0
        cop = np.array([c[0] - c[2] * force.g0, c[1] + side * c[2] * force.k_y, 0.0])  # CMP u=0
        yaw = side * toe_out
        contacts.append(
            Contact(
                foot=foot,
                t_on=t_on,
                t_off=t_on + stance,
                heel=cop - cop_start * sole["length"] * heading_vector(yaw),
                yaw=yaw,
                pitch_on=math.radians(_RUN_FOOT["pitch_on_deg"]),
                pitch_off=math.radians(_RUN_FOOT["pitch_off_deg"]),
                flat=_RUN_FOOT["flat"],
                heel_off=_RUN_FOOT["heel_off"],
                cop=(cop_start, cop_end),
                ramp=0.0,
                rate_on=_RUN_ROLL_RATE[0],
                rate_off=_RUN_ROLL_RATE[1],
                roll_point="toe",  # runners push off over the toes
            )
        )
    return contacts


def _load_shape(t_on_all: np.ndarray, stance: float, pulse: np.ndarray):
    """Callable t -> vertical load / its peak (0 in flight) for contacts starting at t_on_all."""
    peak = float(np.polynomial.polynomial.polyval(0.5, pulse))

    def load_shape(t):
        idx = np.clip(np.searchsorted(t_on_all, t, side="right") - 1, 0, None)
        u = (t - t_on_all[idx]) / stance
        inside = (u >= 0) & (u <= 1)
        return (
            np.where(inside, np.polynomial.polynomial.polyval(np.clip(u, 0, 1), pulse), 0.0) / peak
        )

    return load_shape


class _PiecewiseCoM:
    """CoM from a piecewise-polynomial acceleration, integrated exactly: c = C2(t) + a + b t."""

    def __init__(
        self,
        acceleration: interpolate.PPoly,
        window: tuple[float, float],
        mean_velocity,
        mean_position,
    ):
        self.c2 = acceleration.antiderivative(2)
        c3 = self.c2.antiderivative()
        t0, t1 = window
        span = t1 - t0
        self.b = np.asarray(mean_velocity) - (self.c2(t1) - self.c2(t0)) / span
        mean_c2 = (c3(t1) - c3(t0)) / span
        self.a = np.asarray(mean_position) - mean_c2 - self.b * (t0 + t1) / 2
        self.acceleration = acceleration

    def __call__(self, t):
        return (
            self.c2(t) + self.a + np.outer(t, self.b),
            self.c2(t, 1) + self.b,
            self.acceleration(t),
        )


def _run_pulse() -> np.ndarray:
    """Unit-mean vertical stance pulse b(u), u in [0, 1]: coefficients of powers 0..6 of u.

    b is proportional to x^2 (1 - kappa x), x = u (1 - u): zero with zero slope at touch-down and
    toe-off (the force rises smoothly from zero), and flatter-topped than x^2 alone, so that the
    peak is 1.64 times the mean (at 3 m/s about 2.4 body weights, as measured) and the CoM sinks
    about 6 cm in stance.
    """
    k = _RUN_PULSE_KAPPA
    raw = np.array([0.0, 0.0, 1.0, -(2.0 + k), 1.0 + 3.0 * k, -3.0 * k, k])
    return raw / (1.0 / 30.0 - k / 140.0)


def _run_swing_targets(speed: float) -> tuple[tuple, tuple]:
    """Sagittal joint angles the swing leg passes through, deg, as (fraction of swing, angle,
    whether the angle is an offset from the touch-down angle): thigh angle from the vertical
    (forward > 0) and knee flexion. From mean curves of treadmill running at 3-4 m/s
    (Novacheck 1998; Fukuchi et al. 2017): after toe-off the knee flexes quickly, to about
    70 + 8 v degrees just after mid-swing, while the thigh swings forward; in late swing the
    thigh is a few degrees ahead of its landing angle and the knee extends onto its landing
    angle (relative to the landing, so that the approach suits every body and speed)."""
    knee = (70.0 + 8.0 * speed) / 95.0
    thigh = ((0.38, 8.0, False), (0.54, 21.0, False), (0.8, _RUN_LATE[0], True))
    flexion = ((0.46, 93.0 * knee, False), (0.62, 85.0 * knee, False), (0.82, _RUN_LATE[1], True))
    return thigh, flexion


def _swing_bumps(s: np.ndarray) -> np.ndarray:
    """(n, B) the swing-shape bumps of _SWING_BUMPS at swing fractions s (peak 1)."""
    return np.column_stack([bump((s - centre) / width + 0.5) for centre, width in _SWING_BUMPS])


def _sagittal_leg(rel: np.ndarray, vel: np.ndarray, acc: np.ndarray, thigh: float, shank: float):
    """Thigh angle and knee flexion (rad) with their first two time derivatives for an ankle at
    ``rel`` (x forward, z up; m) from the hip moving with ``vel``, ``acc``; the knee in front."""
    r = math.hypot(rel[0], rel[1])
    cos_knee = (r * r - thigh * thigh - shank * shank) / (2 * thigh * shank)
    knee = math.acos(min(1.0, max(-1.0, cos_knee)))
    theta = math.atan2(rel[0], -rel[1]) + math.asin(min(1.0, shank * math.sin(knee) / r))
    lower = theta - knee
    jacobian = np.array(
        [
            [thigh * math.cos(theta) + shank * math.cos(lower), -shank * math.cos(lower)],
            [thigh * math.sin(theta) + shank * math.sin(lower), -shank * math.sin(lower)],
        ]
    )
    # (least squares: a leg stretched beyond reach, tried while calibrating, is singular)
    rates = np.linalg.lstsq(jacobian, vel, rcond=None)[0]
    centripetal = thigh * rates[0] ** 2 * np.array([-math.sin(theta), math.cos(theta)]) + shank * (
        rates[0] - rates[1]
    ) ** 2 * np.array([-math.sin(lower), math.cos(lower)])
    seconds = np.linalg.lstsq(jacobian, acc - centripetal, rcond=None)[0]
    return (theta, rates[0], seconds[0]), (knee, rates[1], seconds[1])


def _run_hip_offset(body: TrueBody) -> np.ndarray:
    """Nominal mid-hip position relative to the CoM in running, (x forward, z up), m: the pelvis
    at its running tilt, its origin (LJC) a little behind the CoM (the trunk leans forward)."""
    tilt = math.radians(PELVIC_TILT_DEG + 2.0)
    midh = axis_rotation(2, -tilt) @ body.sites["MIDH"][1]  # SCS: X forward, Y up
    return np.array([midh[0] - 0.017 * body.height_m, midh[1]])


def _mid_swing(via) -> float:
    """The absolute targets' value half-way through swing, deg."""
    absolute = [(f, a) for f, a, relative in via if not relative]
    return float(np.interp(0.5, [f for f, _ in absolute], [a for _, a in absolute]))


class _RunningSwing:
    """The swing of a running design (``Design.swing``): AJC (n, 3) and foot pitch (n,) from
    toe-off of one contact to touch-down of the next.

    Sagittal: the thigh angle and knee flexion are quintic splines through the targets that join
    the stance motion at both ends (C2; the ends by inverse kinematics about the hip, which moves
    with the CoM), turned into the ankle by forward kinematics; lateral: the quintic between the
    ends. The pitch is the quintic that joins the stance pitch at both ends, lowered in mid-swing
    so that the foot follows the shank. Reads ``design.hip_paths`` (None: a nominal hip) and
    ``design.swing_shape`` of the design it belongs to at every call.
    """

    def __init__(self, body: TrueBody, com, speed: float) -> None:
        self.body, self.com = body, com
        self.hip = _run_hip_offset(body)
        self.targets = _run_swing_targets(speed)
        self.lengths = {
            side: (body.segment(f"thigh_{side}").length_m, body.segment(f"leg_{side}").length_m)
            for side in "lr"
        }
        # Foot pitch in mid-swing: the shank's tilt at mid-swing, the ankle 10 deg dorsiflexed.
        self.shank_pitch = math.radians(
            _mid_swing(self.targets[0]) - _mid_swing(self.targets[1]) + 10.0
        )
        self.design: Design | None = None  # set by running_design

    def _hip_state(self, hip_at, times):
        """The hip (x, z) relative to the CoM and its two derivatives at ``times``."""
        if hip_at is None:
            zero = np.zeros((len(times), 2))
            return np.broadcast_to(self.hip, (len(times), 2)), zero, zero
        return hip_at(times)

    def __call__(self, prev: Contact, nxt: Contact, t: np.ndarray):
        t_a, t_b = prev.t_off, nxt.t_on
        duration = t_b - t_a
        a_pos, a_vel, a_acc, a_p, a_rate, a_second = stance_end(prev, self.body, "off")
        b_pos, b_vel, b_acc, b_p, b_rate, b_second = stance_end(nxt, self.body, "on")
        c, cd, cdd = self.com(np.array([t_a, t_b]))
        side = "l" if prev.foot == 0 else "r"
        hip_paths = self.design.hip_paths
        hip_at = hip_paths[side] if hip_paths else None
        # While the hips are only estimated, design with a slightly longer virtual leg, so that
        # no end of the swing is near full extension about the estimate.
        thigh, shank = (x * (1.0 if hip_at else 1.04) for x in self.lengths[side])
        hips = self._hip_state(hip_at, np.array([t_a, t_b]))
        sagittal = [0, 2]
        ends = [
            _sagittal_leg(
                (pos - c[k])[sagittal] - hips[0][k], (vel - cd[k])[sagittal] - hips[1][k],
                (acc - cdd[k])[sagittal] - hips[2][k], thigh, shank,
            )
            for k, (pos, vel, acc) in enumerate(((a_pos, a_vel, a_acc), (b_pos, b_vel, b_acc)))
        ]  # fmt: skip
        s = (t - t_a) / duration
        theta, knee = self._shaped_angles(ends, s, duration, side, bool(hip_paths))
        lower = theta - knee
        lateral = quintic_c2(
            s, a_pos[1:2] - c[0, 1:2], a_vel[1:2] - cd[0, 1:2], a_acc[1:2] - cdd[0, 1:2],
            b_pos[1:2] - c[1, 1:2], b_vel[1:2] - cd[1, 1:2], b_acc[1:2] - cdd[1, 1:2], duration,
        )[:, 0]  # fmt: skip
        hip_now = self._hip_state(hip_at, t)[0]
        # The foot lifted clear of the floor after toe-off and before touch-down (C2 bumps).
        early, late = _RUN_LIFT
        lift = self.body.height_m * (early * skewed_bump(s, 3, 10) + late * skewed_bump(s, 8, 3))
        relative = np.column_stack(
            [
                hip_now[:, 0] + thigh * np.sin(theta) + shank * np.sin(lower),
                lateral,
                hip_now[:, 1] - thigh * np.cos(theta) - shank * np.cos(lower) + lift,
            ]
        )
        position = self.com(t)[0] + relative
        ends_pitch = (
            np.array([a_p]), np.array([a_rate]), np.array([a_second]),
            np.array([b_p]), np.array([b_rate]), np.array([b_second]),
        )  # fmt: skip
        pitch = quintic_c2(s, *ends_pitch, duration)[:, 0]
        middle = quintic_c2(np.array([0.5]), *ends_pitch, duration)[0, 0]
        return position, pitch + _RUN_FOOT_FOLLOWS_SHANK * (self.shank_pitch - middle) * bump(s)

    def _shaped_angles(self, ends, s, duration: float, side: str, measured_hips: bool):
        """Thigh angle and knee flexion (rad, (n,) each) at swing fractions ``s``: the splines
        through the targets between the stance ``ends``, plus the design's shape corrections,
        the knee kept above its floor."""
        angles = []
        for j, via in enumerate(self.targets):
            start, stop = ends[0][j], ends[1][j]
            spline = interpolate.make_interp_spline(
                [0.0, *(f for f, _, _ in via), 1.0],
                [
                    start[0],
                    *(math.radians(a) + (stop[0] if relative else 0.0) for _, a, relative in via),
                    stop[0],
                ],
                k=5,
                bc_type=(
                    [(1, start[1] * duration), (2, start[2] * duration**2)],
                    [(1, stop[1] * duration), (2, stop[2] * duration**2)],
                ),
            )
            angles.append(spline(s))
        theta, knee = angles
        # Shape corrections chosen by the momentum design (rad): C2 bumps on both angles, per leg.
        bumps = _swing_bumps(s)
        n_bumps = len(_SWING_BUMPS)
        own = self.design.swing_shape[(0 if side == "l" else 2 * n_bumps) :][: 2 * n_bumps]
        theta = theta + bumps @ own[:n_bumps]
        knee = knee + bumps @ own[n_bumps:]
        # The swing knee never straightens: a smooth floor (softplus, width 2 deg) at
        # _RUN_SWING_KNEE_MIN (higher while the hips are only estimated); it leaves the ends
        # (landing and toe-off angles well above it) as they are, to 1e-4 deg.
        floor = math.radians(_RUN_SWING_KNEE_MIN[0 if measured_hips else 1])
        width = math.radians(2.0)
        knee = floor + width * np.logaddexp(0.0, (knee - floor) / width)
        return theta, knee
