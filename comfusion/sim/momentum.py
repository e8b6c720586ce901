"""The running momentum design: trunk, arm and swing-leg motion that keeps the running body's
angular momentum about its CoM realistic.

Humans keep L small by counter-rotating arms and trunk against the legs and the legs against
each other (Hinrichs 1987; Herr & Popovic 2008), and in flight L is exactly constant. The
unknowns are periodic corrections q(t) of trunk and arms (_RUN_CORRECTIONS, a Fourier series
over one stride) and the shape of the swing (the bumps of ``running`` on the thigh and knee
angle profiles of each leg, ``Design.swing_shape``). Least squares (Levenberg-Marquardt, the
flight condition stiffened over the first iterations): L_dot = 0 in flight (to
_RUN_FLIGHT_LDOT), and in stance a CoP near the CMP (L_dot_x, L_dot_y = (CoP - CMP) x f) and,
above _RUN_GUARD_LOAD body weights, on the sole (a one-sided penalty), a small free moment and
a small L, against the size, speed and acceleration of the corrections. The stance feet are
never moved: no slip, no floor penetration.

The trunk and arm corrections enter L as A dq_dot + B dq per sample (A from the segments'
displacement per unit q, B at a constant offset of q, both from posed perturbations); the swing
shape by differences of posed L. L_dot is the 8th-order periodic difference of L on
_RUN_MOMENTUM_POINTS samples; between them, next to touch-down and toe-off, L_dot of the
segments may leave zero by a few N·m (diagnostics: flight_max_abs_L_dot_fd_nm).

Units: rad for the corrections, m, s, N, N·m, kg·m²/s.

Imports: ``config``, ``dynamics``, ``geometry``, ``motion``, ``pose``, ``signals`` and
``truebody`` of the simulator, ``comfusion._shared.constants``.
"""

from __future__ import annotations

import math

import numpy as np

from .._shared.constants import GRAVITY
from ..errors import ComfusionError
from .config import SimulationConfig
from .dynamics import segment_dynamics
from .geometry import cross, unskew
from .motion import Design
from .pose import pose
from .signals import PAD, FourierSeries, periodic_first_difference
from .truebody import TrueBody, sole_points

__all__ = ["run_momentum"]

# Corrections the running momentum design adds to the joint angles (rad): trunk flexion, lateral
# bend and axial rotation against the pelvis, and an antiphase arm swing (left shoulder flexion
# up, right down). Their sizes in the least-squares cost (rad, and rad/s for the rates).
_RUN_CORRECTIONS = ("torso_flex", "torso_lateral", "torso_axial", "arm_swing")
_RUN_CORRECTION_SCALE = np.radians([3.0, 3.0, 5.0, 10.0])
_RUN_CORRECTION_RATE_SCALE = np.array([0.6, 0.6, 1.0, 2.0])
_RUN_CORRECTION_ACCELERATION_SCALE = np.array([30.0, 30.0, 50.0, 100.0])
_RUN_MOMENTUM_POINTS = 384  # collocation points over one stride
_RUN_HARMONICS = 40  # harmonics of the stride frequency in the corrections
_RUN_SWING_SHAPE_SCALE = math.radians(10.0)  # size of the swing-shape bumps in the cost
_RUN_ITERATIONS = 20
_RUN_STIFFNESS_START = 1.0 / 64  # first weight of the flight condition (continuation)
# Cost scales: L_dot in flight (N·m), the CoP's distance from the CMP in stance, the free moment
# (N·m), and L itself (kg·m^2/s).
_RUN_FLIGHT_LDOT = 0.01
_RUN_CMP_OFFSET = (0.01, 0.012)  # CoP - CMP across and along the foot, m
# Above this share of body weight the CoP is kept this far inside the sole (weight per m).
_RUN_GUARD_LOAD = 0.15
_RUN_GUARD_MARGIN = 0.006
_RUN_GUARD_WEIGHT = 300.0
_RUN_CMP_LOAD = 0.05
_RUN_FREE_MOMENT = 4.0
_RUN_MOMENTUM = 1.0
_EPSILON = 1e-4  # perturbation of the unknowns for the sensitivities


def run_momentum(cfg: SimulationConfig, body: TrueBody, design: Design) -> dict[str, float]:
    """Design the trunk, arm and swing-leg motion of a running ``design`` (see the module
    docstring); installs it in ``design`` (its angles and swing shape) and returns numbers for
    the diagnostics."""
    problem = _MomentumProblem(cfg, body, design)
    info: dict[str, float] = {}
    x = np.zeros((problem.n_b, problem.n_q))
    shape = np.zeros(problem.n_p)
    L, seg_com, rotations = problem.evaluate(x, shape)
    if L is None:
        raise ComfusionError("internal: the running design cannot be posed")
    r = problem.residual(L, x, shape)
    damping = 1e-3
    for iteration in range(_RUN_ITERATIONS):
        # Continuation: the flight condition stiffens over the first iterations, which keeps the
        # search out of poor local minima.
        previous = problem.stiffness
        problem.stiffness = min(1.0, _RUN_STIFFNESS_START * 4.0**iteration)
        if problem.stiffness != previous:
            r = problem.residual(L, x, shape)
        A, B = problem.correction_sensitivity(x, shape, L, seg_com, rotations)
        if iteration % 3 == 0:  # the swing shape acts nearly linearly: refresh now and then
            S_p = problem.shape_sensitivity(x, shape, L)
        J = problem.jacobian(A, B, S_p, L)
        accepted, damping = _damped_step(problem, J, r, x, shape, damping)
        if accepted is None:
            break
        r_t = accepted[-1]
        improvement = 1 - (r_t @ r_t) / (r @ r)
        x, shape, L, seg_com, rotations, r = accepted
        info["iterations"] = iteration + 1
        if problem.stiffness == 1.0 and (
            improvement < 1e-3 or (improvement < 0.01 and damping < 1e-4)
        ):
            break
    problem.install(x, shape)
    info.update(problem.summary(x, shape, L))
    return info


def _damped_step(problem: _MomentumProblem, J, r, x, shape, damping: float):
    """Levenberg-Marquardt: damp the step until the true (nonlinear) cost decreases. Returns
    ((x, shape, L, segment CoMs, rotations, residual) of the accepted step, or None after 12
    tries, and the new damping)."""
    n_x = problem.n_b * problem.n_q
    normal, gradient = J.T @ J, J.T @ r
    scale = np.diag(normal).copy()
    for _ in range(12):
        solution = np.linalg.solve(normal + damping * np.diag(scale), -gradient)
        trial_x = x + solution[:n_x].reshape(problem.n_q, problem.n_b).T
        trial_p = shape + solution[n_x:]
        L_t, seg_t, rot_t = problem.evaluate(trial_x, trial_p)
        if L_t is not None:
            r_t = problem.residual(L_t, trial_x, trial_p)
            if r_t @ r_t < r @ r:
                return (trial_x, trial_p, L_t, seg_t, rot_t, r_t), max(damping / 4, 1e-9)
        damping *= 6
    return None, damping


def _with_corrections(angles, series: FourierSeries):
    """Joint angles of ``angles`` plus the periodic corrections ``series`` (_RUN_CORRECTIONS)."""

    def corrected(t: np.ndarray) -> dict[str, np.ndarray]:
        a = dict(angles(t))
        q = series(t)
        for j, name in enumerate(_RUN_CORRECTIONS[:3]):
            a[name] = a[name] + q[:, j]
        a["shoulder_flex_l"] = a["shoulder_flex_l"] + q[:, 3]
        a["shoulder_flex_r"] = a["shoulder_flex_r"] - q[:, 3]
        return a

    return corrected


def _cop_room(design: Design, body: TrueBody, t: np.ndarray, c, cdd) -> dict[str, np.ndarray]:
    """How far the CoP may move from the CMP (where the contact force's line through the CoM
    meets the floor) while staying on the stance sole, at times t: the foot's heading (n, 2)
    and the room along it (lo, hi) and across it (lo, hi), (n, 2) each, m; NaN in flight."""
    sole = sole_points(body)
    half = body.foot["half_width"]
    lift = cdd + np.array([0.0, 0.0, GRAVITY])
    with np.errstate(divide="ignore", invalid="ignore"):
        cmp = c[:, :2] - c[:, 2:3] * lift[:, :2] / lift[:, 2:3]
    heading = np.full((len(t), 2), np.nan)
    along = np.full((len(t), 2), np.nan)
    across = np.full((len(t), 2), np.nan)
    for contact in design.contacts:
        inside = (t >= contact.t_on) & (t <= contact.t_off)
        if not np.any(inside):
            continue
        h = np.array([math.cos(contact.yaw), math.sin(contact.yaw)])
        relative = cmp[inside] - contact.heel[:2]
        a = relative @ h
        b = relative @ np.array([-h[1], h[0]])
        heading[inside] = h
        along[inside] = np.column_stack([-a, sole["length"] - a])
        across[inside] = np.column_stack([-half - b, half - b])
    return {"heading": heading, "along": along, "across": across}


def _excess(value: np.ndarray, band: np.ndarray) -> np.ndarray:
    """How far ``value`` (n,) lies outside its band (n, 2) (lo, hi); 0 inside."""
    return np.maximum(value - band[:, 1], 0.0) + np.minimum(value - band[:, 0], 0.0)


class _MomentumProblem:
    """The least-squares problem of run_momentum over one stride of ``design``: the unknowns
    x (Fourier coefficients of the corrections, (n_b, n_q)) and the swing shape (n_p,), the
    residual and its Jacobian. Posing a trial installs it in ``design``."""

    def __init__(self, cfg: SimulationConfig, body: TrueBody, design: Design) -> None:
        self.body, self.design = body, design
        stride = design.stride_s
        m = _RUN_MOMENTUM_POINTS
        self.m, self.h, self.t0, self.stride = m, stride / m, design.phase_s, stride
        self.grid = self.t0 + np.arange(-PAD, m + PAD) * self.h
        inner = self.grid[PAD:-PAD]
        self.c, self.cd, self.cdd = design.com(inner)
        self.mass = mass = cfg.body_mass_kg
        self.f_z = mass * (self.cdd[:, 2] + GRAVITY)
        self.flight = design.load_shape(inner) == 0
        # Where loaded, the CoP must stay on the sole (with a safety margin): a one-sided penalty.
        room = _cop_room(design, body, inner, self.c, self.cdd)
        self.guarded = (self.f_z > _RUN_GUARD_LOAD * mass * GRAVITY) & np.isfinite(
            room["heading"][:, 0]
        )
        self.heading = np.where(self.guarded[:, None], room["heading"], 0.0)
        self.bands = {
            key: np.where(
                self.guarded[:, None], room[key] + [_RUN_GUARD_MARGIN, -_RUN_GUARD_MARGIN], 0.0
            )
            for key in ("along", "across")
        }
        self.base = design.angles
        self.n_q = len(_RUN_CORRECTIONS)
        basis = FourierSeries(self.t0, stride, _RUN_HARMONICS, np.zeros((1, 1)))
        self.phi = basis.basis(inner)
        self.phi_dot = basis.basis(inner, 1)
        self.phi_ddot = basis.basis(inner, 2)
        self.n_b = self.phi.shape[1]
        self.n_p = len(design.swing_shape)
        self.D = periodic_first_difference(m, self.h)
        self.masses = body.masses
        self.inertia_local = np.array([sg.inertia_scs_kg_m2 for sg in body.segments])
        self._weigh(m)
        self.stiffness = _RUN_STIFFNESS_START

    def _weigh(self, m: int) -> None:
        """Row weights (per sample, time-averaged) of the residual blocks, and the constant
        rows of the corrections' and the swing shape's size in the Jacobian."""
        root = math.sqrt(m)
        mass, f_z, flight = self.mass, self.f_z, self.flight
        self.weights = []
        for k in range(3):
            # The CoP near the CMP: L_dot_x = (CoP - CMP)_y f_z, L_dot_y = -(CoP - CMP)_x f_z, at
            # the load plus _RUN_CMP_LOAD body weights (so that L_dot fades at both ends of
            # stance).
            cost = (
                1.0 / (_RUN_CMP_OFFSET[k] * (f_z + _RUN_CMP_LOAD * mass * GRAVITY)) if k < 2
                else np.full(m, 1.0 / _RUN_FREE_MOMENT)
            )  # fmt: skip
            self.weights.append(
                (
                    np.where(flight, 1.0 / _RUN_FLIGHT_LDOT, 0.0) / root,
                    np.where(flight, 0.0, cost) / root,
                    np.full(m, 1.0 / (_RUN_MOMENTUM * root)),
                )
            )
        self.size = 1.0 / (_RUN_CORRECTION_SCALE * root)
        self.rate = 1.0 / (_RUN_CORRECTION_RATE_SCALE * root)
        self.curvature = 1.0 / (_RUN_CORRECTION_ACCELERATION_SCALE * root)
        self.shape_size = 1.0 / _RUN_SWING_SHAPE_SCALE
        n_x, n_p, n_b = self.n_b * self.n_q, self.n_p, self.n_b
        self.size_rows = []
        for j in range(self.n_q):
            for basis, scale in (
                (self.phi, self.size[j]),
                (self.phi_dot, self.rate[j]),
                (self.phi_ddot, self.curvature[j]),
            ):
                block = np.zeros((m, n_x + n_p))
                block[:, j * n_b : (j + 1) * n_b] = scale * basis
                self.size_rows.append(block)
        block = np.zeros((n_p, n_x + n_p))
        block[:, n_x:] = self.shape_size * np.eye(n_p)
        self.size_rows.append(block)

    def install(self, x: np.ndarray, shape: np.ndarray) -> None:
        """Put the corrections ``x`` and the swing ``shape`` into the design."""
        series = FourierSeries(self.t0, self.stride, _RUN_HARMONICS, x)
        self.design.angles = _with_corrections(self.base, series)
        self.design.swing_shape = shape

    def evaluate(self, x: np.ndarray, shape: np.ndarray):
        """L (m, 3), segment CoMs (m, S, 3) and rotations (m, S, 3, 3) of the design with the
        corrections x and the swing shape installed; (None, None, None) where a leg would be
        (nearly) straight."""
        self.install(x, shape)
        posed = pose(self.design, self.body, self.grid, strict=False)
        if not np.all(np.isfinite(posed["reach"])) or posed["reach"].max() > 0.999:
            return None, None, None
        L, _, _, seg_com = segment_dynamics(
            posed["R"], posed["O"], self.body, self.h, self.c, self.cd, self.cdd
        )
        return L, seg_com, posed["R"][PAD:-PAD]

    def offsets(self, L_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CoP - CMP along and across the foot, (n,) each, m (0 where not guarded)."""
        guarded, heading = self.guarded, self.heading
        load_or_one = np.where(guarded, self.f_z, 1.0)
        dx = np.where(guarded, -L_dot[:, 1] / load_or_one, 0.0)
        dy = np.where(guarded, L_dot[:, 0] / load_or_one, 0.0)
        return dx * heading[:, 0] + dy * heading[:, 1], -dx * heading[:, 1] + dy * heading[:, 0]

    def residual(self, L: np.ndarray, x: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """The weighted residual vector of the least-squares cost."""
        L_dot = self.D @ L
        a, b = self.offsets(L_dot)
        parts = [
            _RUN_GUARD_WEIGHT * _excess(a, self.bands["along"]),
            _RUN_GUARD_WEIGHT * _excess(b, self.bands["across"]),
        ]
        for k in range(3):
            w_flight, w_stance, w_L = self.weights[k]
            parts += [
                self.stiffness * w_flight * L_dot[:, k],
                w_stance * L_dot[:, k],
                w_L * L[:, k],
            ]
        q_now, q_rate, q_acc = self.phi @ x, self.phi_dot @ x, self.phi_ddot @ x
        for j in range(self.n_q):
            parts += [
                self.size[j] * q_now[:, j],
                self.rate[j] * q_rate[:, j],
                self.curvature[j] * q_acc[:, j],
            ]
        parts.append(self.shape_size * shape)
        return np.concatenate(parts)

    def correction_sensitivity(self, x, shape, L, seg_com, rotations):
        """A and B (n_q, m, 3): L changes by A_j dq_j_dot + B_j dq_j for a change dq_j of
        correction j."""
        A = np.zeros((self.n_q, self.m, 3))
        B = np.zeros((self.n_q, self.m, 3))
        tensors = rotations @ self.inertia_local @ np.swapaxes(rotations, -1, -2)
        for j in range(self.n_q):
            step = x.copy()
            step[0, j] += _EPSILON  # a constant offset of correction j
            L_j, seg_com_j, rotations_j = self.evaluate(step, shape)
            B[j] = (L_j - L) / _EPSILON
            moved = (seg_com_j - seg_com) / _EPSILON
            turned = unskew((rotations_j - rotations) @ np.swapaxes(rotations, -1, -2)) / _EPSILON
            A[j] = np.einsum(
                "s,nsi->ni", self.masses, cross(seg_com - self.c[:, None], moved)
            ) + np.einsum("nsij,nsj->ni", tensors, turned)
        return A, B

    def shape_sensitivity(self, x, shape, L) -> np.ndarray:
        """(n_p, m, 3) the change of L per unit change of each swing-shape amplitude."""
        S_p = np.zeros((self.n_p, self.m, 3))
        for k in range(self.n_p):
            step = shape.copy()
            step[k] += _EPSILON
            S_p[k] = (self.evaluate(x, step)[0] - L) / _EPSILON
        return S_p

    def jacobian(self, A, B, S_p, L) -> np.ndarray:
        """The Jacobian of the residual (rows in its order) with respect to (x, shape)."""
        rows = []
        G_dots = []
        for k in range(3):
            # Sensitivity of L[:, k]: sum_j A_jk phi_dot + B_jk phi for q, then the swing shape.
            phi, phi_dot = self.phi, self.phi_dot
            G = np.hstack(
                [A[j, :, k, None] * phi_dot + B[j, :, k, None] * phi for j in range(self.n_q)]
                + [S_p[:, :, k].T]
            )
            G_dot = self.D @ G
            G_dots.append(G_dot)
            w_flight, w_stance, w_L = self.weights[k]
            rows += [self.stiffness * w_flight[:, None] * G_dot, w_stance[:, None] * G_dot]
            rows.append(w_L[:, None] * G)
        # The one-sided CoP rows, active where the CoP is off its band.
        guarded, heading = self.guarded, self.heading
        a, b = self.offsets(self.D @ L)
        inv = np.where(guarded, 1.0 / np.where(guarded, self.f_z, 1.0), 0.0)
        d_x, d_y = -G_dots[1] * inv[:, None], G_dots[0] * inv[:, None]
        d_a = d_x * heading[:, :1] + d_y * heading[:, 1:]
        d_b = -d_x * heading[:, 1:] + d_y * heading[:, :1]
        active_a = (_excess(a, self.bands["along"]) != 0)[:, None]
        active_b = (_excess(b, self.bands["across"]) != 0)[:, None]
        guard_rows = [_RUN_GUARD_WEIGHT * d_a * active_a, _RUN_GUARD_WEIGHT * d_b * active_b]
        return np.vstack(guard_rows + rows + self.size_rows)

    def summary(self, x: np.ndarray, shape: np.ndarray, L: np.ndarray) -> dict[str, float]:
        """The diagnostics of the solution: flight L_dot, peak L, correction sizes, CMP offset."""
        info: dict[str, float] = {}
        L_dot = self.D @ L
        q = self.phi @ x
        flight, f_z = self.flight, self.f_z
        info["flight_L_dot_nm"] = float(np.abs(L_dot[flight]).max()) if flight.any() else 0.0
        info["peak_L_kg_m2_s"] = float(np.linalg.norm(L, axis=1).max())
        for j, name in enumerate(_RUN_CORRECTIONS):
            info[f"{name}_correction_deg"] = float(np.degrees(np.abs(q[:, j]).max()))
        info["swing_shape_max_deg"] = float(np.degrees(np.abs(shape).max()))
        with np.errstate(divide="ignore", invalid="ignore"):
            offset = np.hypot(L_dot[:, 0], L_dot[:, 1]) / f_z
        loaded = f_z > 0.2 * self.mass * GRAVITY
        info["cmp_offset_max_m"] = float(offset[loaded].max()) if loaded.any() else 0.0
        return info
