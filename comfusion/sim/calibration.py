"""The scenario's design, calibrated: the mean CoM height that keeps the legs just short of full
extension, and the refinements that need the posed motion (the ZMP lever of walking, the hips'
paths and the momentum design of running).

The largest hip-ankle distance is _WALK_REACH x (thigh + shank) for walking, 0.998 standing, and
for running _RUN_REACH at 3 m/s in stance (the landing knee flexed; less the faster); the height
is found by a bracketed regula falsi (Illinois). Walking then alternates: the ZMP lever of the
current motion's angular momentum, and the height again (the lever changes the CoM path a
little, and with it the legs' reach). Running: the hips' paths are measured and the swing
designed about them (twice), then the momentum design (``momentum.run_momentum``).

Units: m, s. Imports: ``config``, ``dynamics``, ``momentum``, ``motion``, ``pose``,
``running``, ``signals``, ``standing``, ``truebody`` and ``walking`` of the simulator,
``comfusion._shared.constants``.
"""

from __future__ import annotations

import numpy as np

from .._shared.constants import GRAVITY
from ..errors import ComfusionError
from .config import SimulationConfig
from .dynamics import segment_dynamics
from .momentum import run_momentum
from .motion import Design
from .pose import pose
from .running import running_design
from .signals import PAD, PeriodicSeries
from .standing import standing_design
from .truebody import SEGMENTS, TrueBody
from .walking import ZMP_POINTS, walking_design

__all__ = ["calibrated_design", "scenario_design"]

_WALK_REACH = 0.99  # largest hip-ankle distance / leg length (walking, standing)
_RUN_REACH = 0.96  # largest hip-ankle distance / leg length in stance at 3 m/s (running)
_RUN_REACH_PER_SPEED = 0.015  # ... less per m/s faster


def scenario_design(
    cfg: SimulationConfig,
    body: TrueBody,
    t_start: float,
    t_end: float,
    height: float,
    seed_seq: np.random.SeedSequence,
    lever: np.ndarray | None = None,
) -> Design:
    """The scenario's motion for a mean CoM height ``height`` (m, above the floor); ``lever``
    (walking) is the angular-momentum term of the ZMP equation to design the CoM against.
    Every call with the same ``seed_seq`` makes the same random draws."""
    rng = np.random.default_rng(seed_seq)  # the same draws at every call
    if cfg.scenario == "standing":
        return standing_design(cfg, body, t_start, t_end, height, rng)
    if cfg.scenario in ("treadmill-walk", "overground-walk"):
        return walking_design(cfg, body, t_start, t_end, height, rng, lever)
    return running_design(cfg, body, t_start, t_end, height, rng)


def calibrated_design(cfg, body, seed_seq, t_start, t_end) -> Design:
    """The design whose mean CoM height keeps the legs just short of full extension, with the
    walking lever or the running hips' paths and momentum design (see the module docstring)."""
    fit = _HeightFit(cfg, body, seed_seq, t_start, t_end)
    walking = cfg.scenario in ("treadmill-walk", "overground-walk")
    # Running: below about 0.47 H the swing paths (designed relative to the CoM) sweep too low.
    low = 0.47 if cfg.scenario == "treadmill-run" else 0.35
    height, reach = fit.height(low * body.height_m, 0.62 * body.height_m)
    design = fit.design(height)
    if walking:
        for _ in range(2):
            fit.lever = _zmp_lever(design, body, cfg.body_mass_kg)
            height, reach = fit.height(height - 0.03, height + 0.03)
            design = fit.design(height)
    if cfg.scenario == "treadmill-run":
        # The swing paths are designed relative to the hips: measure where the hips are, design
        # again, twice; then the height once more, and the momentum.
        for _ in range(2):
            fit.hip_paths = _measure_hip_paths(design, body)
            height, reach = fit.height(height - 0.03, height + 0.03)
            design = fit.design(height)
        design.momentum = run_momentum(cfg, body, design)
        design.notes.append(
            f"momentum design: {design.momentum.get('iterations', 0)} iterations, L_dot in "
            f"flight <= {design.momentum['flight_L_dot_nm']:.2f} N·m at its collocation points, "
            f"peak |L| {design.momentum['peak_L_kg_m2_s']:.2f} kg·m²/s"
        )
    design.notes.append(f"mean CoM height {height:.4f} m (largest leg extension {reach:.4f})")
    return design


class _HeightFit:
    """The mean CoM height at which the legs' largest extension is the scenario's target, for
    the current ``lever`` (walking) and ``hip_paths`` (running)."""

    def __init__(self, cfg, body, seed_seq, t_start: float, t_end: float) -> None:
        self.cfg, self.body, self.seed_seq = cfg, body, seed_seq
        self.t_start, self.t_end = t_start, t_end
        self.lever = None
        self.hip_paths = None
        # Running lands on a more flexed knee the faster it goes (the leg shortens faster then).
        run_reach = _RUN_REACH - _RUN_REACH_PER_SPEED * (float(cfg.speed_m_s or 3.0) - 3.0)
        self.target = {"treadmill-run": run_reach, "standing": 0.998}.get(cfg.scenario, _WALK_REACH)
        self.t = self._probe_times()

    def _probe_times(self) -> np.ndarray:
        """The times (s) at which the legs' reach is checked."""
        cfg, body, t_start, t_end = self.cfg, self.body, self.t_start, self.t_end
        if cfg.scenario == "standing":  # slow, non-periodic sway and gestures: the whole trial
            return np.arange(t_start, t_end, 1 / 25.0)
        probe = scenario_design(cfg, body, t_start, t_end, 0.55 * body.height_m, self.seed_seq)
        if cfg.scenario == "treadmill-run":  # periodic, fast: one stride, finely sampled
            return np.arange(0.0, probe.stride_s, 1 / 500.0)
        # periodic gaits: three strides from the start of the trial tell the largest reach
        return np.arange(0.0, min(t_end, 3 * probe.stride_s + 0.1), 1 / 100.0)

    def design(self, height: float) -> Design:
        """The scenario's design at ``height`` with the current lever and hips' paths."""
        design = scenario_design(
            self.cfg, self.body, self.t_start, self.t_end, height, self.seed_seq, self.lever
        )
        design.hip_paths = self.hip_paths
        return design

    def excess(self, height: float) -> float:
        """Largest leg extension at ``height`` (capped at 1.5) minus the target."""
        posed = pose(self.design(height), self.body, self.t, strict=False)
        reach = posed["reach"]
        if self.cfg.scenario == "treadmill-run":
            # The stance legs set the height; the swing paths (relative to the CoM) stay
            # bent by design (checked in run_momentum).
            stance = np.column_stack([posed["feet"][side]["contact"] >= 0 for side in "lr"])
            reach = np.where(stance, reach, 0.0)
        return min(float(reach.max()), 1.5) - self.target

    def height(self, low: float, high: float) -> tuple[float, float]:
        """The height (m) in [low, high] at which excess is 0 (to 1e-4), and the extension
        there; ComfusionError when the bracket holds no solution."""
        f_low, f_high = self.excess(low), self.excess(high)
        if f_low > 0 or f_high < 0:
            raise ComfusionError(
                "no CoM height lets the legs reach the feet with these settings; try another "
                "step frequency, speed or step width"
            )
        side = 0
        for _ in range(40):
            middle = (low * f_high - high * f_low) / (f_high - f_low)
            f_mid = self.excess(middle)
            if abs(f_mid) < 1e-4:
                return middle, f_mid + self.target
            if f_mid < 0:
                low, f_low = middle, f_mid
                if side == -1:
                    f_high /= 2  # Illinois step: keep the stale end from stalling the search
                side = -1
            else:
                high, f_high = middle, f_mid
                if side == 1:
                    f_low /= 2
                side = 1
        return middle, f_mid + self.target


def _zmp_lever(design: Design, body: TrueBody, mass: float) -> np.ndarray:
    """The angular-momentum term of the ZMP (eq. 8), [-L_dot_y, L_dot_x] / (m (c_z_dd + g)),
    over one stride of ``design`` at the collocation points (ZMP_POINTS, 2), m."""
    fine = 2 * ZMP_POINTS
    h = design.stride_s / fine
    t = design.phase_s + np.arange(-PAD, fine + PAD) * h
    posed = pose(design, body, t)
    c, cd, cdd = design.com(t[PAD:-PAD])
    _, L_dot, _, _ = segment_dynamics(posed["R"], posed["O"], body, h, c, cd, cdd)
    load = mass * (cdd[::2, 2] + GRAVITY)
    return np.column_stack([-L_dot[::2, 1], L_dot[::2, 0]]) / load[:, None]


def _measure_hip_paths(design: Design, body: TrueBody) -> dict[str, PeriodicSeries]:
    """Each hip centre relative to the CoM over one stride of the design's pose, as periodic
    series of (x, z) with their derivatives (for Design.hip_paths)."""
    m = 256
    t = design.phase_s + np.arange(m) * design.stride_s / m
    # (not strict: a first design may stretch a swing leg; its hips are still a fair estimate)
    posed = pose(design, body, t, strict=False)
    c = design.com(t)[0]
    paths = {}
    for side in "lr":
        hip = posed["O"][:, SEGMENTS.index(f"thigh_{side}")] - c
        paths[side] = PeriodicSeries(design.phase_s, design.stride_s, hip[:, [0, 2]])
    return paths
