"""The standing scenario's design: both feet planted for the whole trial, the CoM swaying slowly
(a sum of seeded sines, 0.07-0.61 Hz, a few mm) over the mid-foot, with trunk sway, head turns
and arm gestures.

Units: m, s, rad, walkway frame (= the lab frame: no belt, no shift).

Imports: ``config``, ``feet``, ``motion`` and ``truebody`` of the simulator.
"""

from __future__ import annotations

import math

import numpy as np

from .config import SimulationConfig
from .feet import Contact
from .motion import Design, gait_angles
from .truebody import TrueBody, sole_points

__all__ = ["standing_design"]

_SWAY_HZ = np.array([0.07, 0.17, 0.33, 0.61])
_SWAY_Z_M = np.array([1.5e-3, 0.7e-3, 0, 0])  # vertical sway amplitudes at _SWAY_HZ


def standing_design(
    cfg: SimulationConfig,
    body: TrueBody,
    t_start: float,
    t_end: float,
    height: float,
    rng: np.random.Generator,
) -> Design:
    """Standing for [t_start, t_end] s with a mean CoM height ``height`` (m)."""
    sole = sole_points(body)
    H = body.height_m
    toe_out = math.radians(7.0)
    contacts = []
    for foot, side in ((0, 1.0), (1, -1.0)):
        yaw = side * toe_out
        heel = np.array(
            [
                -body.foot["heel_back"],
                side * cfg.step_width_m / 2 - sole["length"] / 2 * math.sin(yaw),
                0.0,
            ]
        )
        contacts.append(
            Contact(
                foot, t_start - 1.0, t_end + 1.0, heel, yaw, 0.0, 0.0, 0.0, 1.0, (0.45, 0.45), 0.0
            )
        )
    amp_ap = np.array([6.0, 4.0, 2.0, 1.0]) * 1e-3 * H / 1.75
    amp_ml = np.array([3.0, 2.5, 1.5, 0.8]) * 1e-3 * H / 1.75
    phases = rng.uniform(0, 2 * np.pi, (3, 4))
    x_mean = 0.05 * H / 1.75  # over the mid-foot, a little in front of the ankles

    def com(t):
        w = 2 * np.pi * _SWAY_HZ
        arg = np.outer(t, w)
        out = []
        for order in range(3):
            factor = w**order
            shift = order * np.pi / 2
            xs = (amp_ap * factor * np.sin(arg + phases[0] + shift)).sum(axis=1) + (
                x_mean if order == 0 else 0
            )
            ys = (amp_ml * factor * np.sin(arg + phases[1] + shift)).sum(axis=1)
            zs = (_SWAY_Z_M * factor * np.sin(arg + phases[2] + shift)).sum(axis=1)
            zs = zs + (height if order == 0 else 0)
            out.append(np.column_stack([xs, ys, zs]))
        return tuple(out)

    angles = gait_angles("stand", 1.0, 0.0, cfg.gesticulation, rng)
    return Design("standing", 0.0, np.zeros(3), contacts, com, angles, 0.0)
