"""The walking design (treadmill and overground): planted feet, a CoP reference that rolls heel
to toe under the stance feet and hands over smoothly in double support, and the horizontal CoM
that is the periodic solution of the ZMP equation for that reference (Carpentier et al. 2015,
eq. 8, angular-momentum term included: ``calibration`` iterates it against the motion); the
vertical CoM oscillates at the step frequency.

A treadmill trial is this gait seen from the belt's moving frame (``Design.belt_speed``); an
overground trial is centred on the lab origin at mid-trial.

Units: m, s, rad, walkway frame. Imports: ``config``, ``feet``, ``motion``, ``signals`` and
``truebody`` of the simulator, ``comfusion._shared.constants``.
"""

from __future__ import annotations

import math

import numpy as np

from .._shared.constants import GRAVITY
from .config import SimulationConfig
from .feet import Contact, foot_states
from .motion import Design, gait_angles
from .signals import PeriodicSeries
from .truebody import TrueBody, sole_points

__all__ = ["ZMP_POINTS", "walking_design"]

ZMP_POINTS = 512  # collocation points of the periodic ZMP solution over one stride
_WALK_HOVER = 0.01  # late-swing foot lift / stature
_WALK_LIFT = 0.04  # early-swing foot lift / stature
_WALK_SLIDE = 0.008  # heel slip after heel strike / stature
_WALK_HEEL_OFF = 0.55  # fraction of stance at which the heel rises
_WALK_COP_START = 0.06  # CoP at foot flat, fraction of the sole from the heel
_WALK_BOUNCE = 0.013  # vertical CoM amplitude / stature (+-2.3 cm; Gard et al. 2004: 2-2.5 cm)
_WALK_PITCH_ON = 22.0  # heel-strike foot angle, deg


def walking_design(
    cfg: SimulationConfig,
    body: TrueBody,
    t_start: float,
    t_end: float,
    height: float,
    rng: np.random.Generator,
    lever: np.ndarray | None = None,
) -> Design:
    """Walking for [t_start, t_end] s with a mean CoM height ``height`` (m): the horizontal CoM
    puts the zero-moment point of the whole body, including the rate of its angular momentum
    (``lever``, (ZMP_POINTS, 2) m over one stride, or None to ignore it), on the CoP reference."""
    H = body.height_m
    v = float(cfg.speed_m_s)
    stride = 2.0 / cfg.step_frequency_hz
    phase0 = -rng.uniform(0, stride)
    amplitude_z = _WALK_BOUNCE * H
    ds = 0.11 * stride
    t_mid = phase0 + ds / 2  # lowest CoM in the middle of double support
    angles = gait_angles("walk", stride, phase0, cfg.gesticulation, rng)

    def com_z(t):
        w = 4 * np.pi / stride
        arg = w * (t - t_mid)
        return (
            height - amplitude_z * np.cos(arg),
            amplitude_z * w * np.sin(arg),
            amplitude_z * w * w * np.cos(arg),
        )

    # Heel strikes land about half a step length ahead of the body.
    contacts = _walk_contacts(
        cfg, body, t_start, t_end, phase0, stride, lambda t_on: v * t_on + 0.25 * v * stride
    )
    treadmill = cfg.scenario == "treadmill-walk"
    t_grid = phase0 + np.arange(ZMP_POINTS) * stride / ZMP_POINTS
    target = _cop_reference(t_grid, contacts, body)
    if lever is not None:
        target[:, :2] -= lever
    series = _zmp_com(target, phase0, stride, v, com_z)

    def com(t):
        c, cd, cdd = series(t)
        z, zd, zdd = com_z(t)
        return (
            np.column_stack([c[:, 0] + v * t, c[:, 1], z]),
            np.column_stack([cd[:, 0] + v, cd[:, 1], zd]),
            np.column_stack([cdd[:, 0], cdd[:, 1], zdd]),
        )

    mean_x = float(series.coefficients[0, 0].real)
    if treadmill:
        shift = np.array([-mean_x, 0.0, 0.0])
    else:  # overground: centred on the lab origin at mid-trial
        shift = np.array([-(mean_x + v * cfg.duration_s / 2), 0.0, 0.0])
    return Design(
        cfg.scenario, v if treadmill else 0.0, shift, contacts, com, angles,
        0.012 * H, hover=_WALK_HOVER * H, lift=_WALK_LIFT * H, stride_s=stride, phase_s=phase0,
    )  # fmt: skip


def _cop_reference(t: np.ndarray, contacts: list[Contact], body: TrueBody) -> np.ndarray:
    """(n, 3) the load-weighted CoP reference of the stance feet at times ``t``, m."""
    total = np.zeros((len(t), 3))
    for foot in (0, 1):
        own = [c for c in contacts if c.foot == foot]
        _, _, index, cop, share = foot_states(t, own, body, 0.0)
        total += np.where((index >= 0)[:, None], share[:, None] * np.nan_to_num(cop), 0.0)
    return total


def _walk_contacts(cfg, body, t_start, t_end, phase0, stride, x_of_time) -> list[Contact]:
    """Alternating walking contacts covering [t_start, t_end] (walkway frame)."""
    sole = sole_points(body)
    ds = 0.11 * stride  # each double support, s
    stance = stride / 2 + ds
    toe_out = math.radians(7.0)
    contacts = []
    n0 = math.floor((t_start - stance - phase0) / stride) - 1
    n1 = math.ceil((t_end - phase0) / stride) + 2
    for n in range(n0, n1):
        for foot, offset, side in ((1, 0.0, -1.0), (0, 0.5, 1.0)):
            t_on = phase0 + (n + offset) * stride
            yaw = side * toe_out
            heel_x = x_of_time(t_on)
            heel_y = side * cfg.step_width_m / 2 - sole["length"] / 2 * math.sin(yaw)
            contacts.append(
                Contact(
                    foot=foot,
                    t_on=t_on,
                    t_off=t_on + stance,
                    heel=np.array([heel_x, heel_y, 0.0]),
                    yaw=yaw,
                    pitch_on=math.radians(_WALK_PITCH_ON),
                    pitch_off=math.radians(40.0),
                    flat=0.15,
                    heel_off=_WALK_HEEL_OFF,
                    cop=(
                        _WALK_COP_START,
                        float((sole["pivot"][0] - sole["heel"][0]) / sole["length"]),
                    ),
                    ramp=ds,
                    slide=_WALK_SLIDE * cfg.height_m,
                )
            )
    return sorted(contacts, key=lambda c: c.t_on)


def _zmp_com(target: np.ndarray, t0: float, stride: float, speed: float, com_z) -> PeriodicSeries:
    """Horizontal CoM that is the periodic solution of c - c_z c_dd / (c_z_dd + g) = target.

    ``target`` (ZMP_POINTS, >= 2) samples the right-hand side over one stride from ``t0`` (walkway
    frame); it advances by speed x stride per stride. The periodic part is solved by Fourier
    collocation; the series returned is c - (speed t, 0).
    """
    m = len(target)
    t = t0 + np.arange(m) * stride / m
    z = np.array(target[:, :2], dtype=float)
    z[:, 0] -= speed * t
    cz, _, czdd = com_z(t)
    gain = cz / (czdd + GRAVITY)
    omega = 2 * np.pi * np.fft.fftfreq(m, d=stride / m)
    second = np.real(np.fft.ifft(-(omega**2)[:, None] * np.fft.fft(np.eye(m), axis=0), axis=0))
    system = np.eye(m) - gain[:, None] * second
    periodic = np.linalg.solve(system, z)
    return PeriodicSeries(t0, stride, periodic)
