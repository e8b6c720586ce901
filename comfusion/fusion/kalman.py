"""Kalman estimators of the whole-body CoM, offered next to the complementary filter.

Two estimators, both fed the signals of one trial at the point rate ``fs`` (lab frame, SI, time on
axis 0, shape (n, 3)):

- :func:`classical_kalman`: the "classical" Kalman filter that Carpentier et al. (2015, section
  V-C) compare their complementary filter against. Per lab axis, state ``[c, c_d, c_dd]`` driven
  by white jerk (their eq. 13-14); ``kin``, ``acc`` and ``cp`` are measurements of ``c``,
  ``c_dd`` and ``c`` corrupted by white noise.
- :func:`masuya_kalman`: Masuya & Sugihara's filter (eq. 15-23). State ``[p, v]`` (6), input
  ``u = acc`` (f/m - g), measurements ``[kin, kin velocity, tau]`` with the moment equation
  ``-[f x] p = tau`` as the third block of ``C_k``.

``smooth=True`` adds a Rauch-Tung-Striebel pass (the zero-phase mode for files); ``smooth=False``
is the causal filter. Frames where a measurement is unavailable (NaN kin; no contact for ``cp`` and
``tau``; an incomplete wrench for ``acc``, ``cp`` and ``tau``) contribute nothing on that frame.
Noise settings default to values derived from the trial itself (:func:`.noise.estimate_noise`):
each signal's error level as measured by its disagreement with the plate signals in the bands
where those are trusted, so that both filters weigh kin against the plates instead of following
it.

Owns the two models, their priors and :class:`KalmanResult`; the filter/smoother recursion is
:mod:`.linear_kalman`'s, the noise settings :mod:`.noise`'s, kin's velocity and the input checks
:mod:`.kalman_inputs`'. The error metrics of Masuya & Sugihara (eq. 31-32) are
:mod:`comfusion.study.metrics`'.

Imports: numpy, :mod:`.kalman_inputs`, :mod:`.linear_kalman`, :mod:`.noise`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kalman_inputs import (
    _as_mask,
    _as_signal,
    _check_common,
    _kin_velocity,
    _moment_frames,
    _slope_weights,
    _velocity_window,
)
from .linear_kalman import _linear_kalman
from .noise import KalmanNoise, _white_noise_var, estimate_noise

__all__ = ["KalmanResult", "classical_kalman", "masuya_kalman"]


@dataclass(frozen=True, eq=False)
class KalmanResult:
    """Output of :func:`classical_kalman` and :func:`masuya_kalman`.

    Attributes:
        com: estimated CoM position, (n, 3), m, lab frame.
        velocity: estimated CoM velocity, (n, 3), m/s, lab frame.
        com_std: posterior standard deviation of each position component, (n, 3), m (filtered
            or smoothed, as ``com``); it is the model's own uncertainty, valid insofar as the
            white-noise assumptions hold.
        noise: the noise settings used (estimated from the trial or passed in).
        smoothed: True when the Rauch-Tung-Striebel pass ran (zero-phase), False for the
            causal filter.
    """

    com: NDArray[np.float64]
    velocity: NDArray[np.float64]
    com_std: NDArray[np.float64]
    noise: KalmanNoise
    smoothed: bool


def classical_kalman(
    kin: ArrayLike,
    acc: ArrayLike,
    cp: ArrayLike,
    fs: float,
    contact: ArrayLike,
    wrench_complete: ArrayLike,
    noise: KalmanNoise | None = None,
    smooth: bool = False,
) -> KalmanResult:
    """The "classical" Kalman filter of Carpentier et al. 2015 (section V-C), per lab axis.

    Args:
        kin: geometric CoM (n, 3), m, lab frame; NaN where it could not be computed.
        acc: plate CoM acceleration f/m - g (n, 3), m/s².
        cp: projection of kin on the central axis of the contact wrench (n, 3), m.
        fs: point rate, Hz.
        contact: (n,) bool, |f| above the flight threshold.
        wrench_complete: (n,) bool, False where a foot is on the floor off the plates.
        noise: noise settings; None estimates them from the trial (:func:`estimate_noise`).
        smooth: run the Rauch-Tung-Striebel smoother after the filter (zero phase).

    Model, independently on each lab axis: state ``[c, c_d, c_dd]`` with white jerk of density
    :attr:`KalmanNoise.jerk_psd` (eq. 13-14 of the paper, discretised exactly), measurements
    ``kin = c + w``, ``acc = c_dd + w``, ``cp = c + w`` with white noise of variances ``kin_var``,
    ``acc_var`` and ``cp_var``. A measurement is skipped on frames where it is unavailable: kin
    where NaN; acc where the wrench is incomplete (in flight acc = -g is used); cp without contact
    or with an incomplete wrench. Where acc is skipped the jerk model alone carries the
    acceleration, so the estimate follows kin and cannot drift in free fall.

    The default variances are each signal's whole error level per sample (:func:`estimate_noise`),
    as a white-noise design would set them. At low frequency the filter then averages kin and cp
    with weights 1 / kin_var and 1 / cp_var; cp's variance is dominated by its gait-frequency
    error, so most of kin's bias stays (the paper's point against this filter), while acc is
    used wherever its noise floor beats kin's error level.

    The model is time invariant, so the gain is the fixed point of the Riccati recursion within
    every stretch of identical measurement availability; those stretches (and the smoother's) are
    solved in modal form with ``scipy.signal.lfilter``, the transients between them exactly.

    Returns:
        KalmanResult with com, velocity and com_std of shape (n, 3).
    """
    kin_a, acc_a, dt = _check_common(kin, acc, fs)
    n = kin_a.shape[0]
    cp_a = _as_signal("cp", cp, n)
    contact_m = _as_mask("contact", contact, n)
    complete_m = _as_mask("wrench_complete", wrench_complete, n)
    if noise is None:
        noise = estimate_noise(kin_a, acc_a, cp_a, None, None, fs, contact_m, complete_m)
    acc_ok = complete_m & np.isfinite(acc_a).all(axis=1)
    cp_ok = contact_m & complete_m & np.isfinite(cp_a).all(axis=1)
    noise.require(_classical_needs(acc_ok, cp_ok), "classical_kalman")

    transition, jerk_cov = _jerk_model(dt)
    rows = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # kin, acc, cp
    available = np.stack(
        [np.isfinite(kin_a), np.repeat(acc_ok[:, None], 3, 1), np.repeat(cp_ok[:, None], 3, 1)],
        axis=2,
    )  # (n, axis, measurement)
    measured = np.stack([kin_a, acc_a, cp_a], axis=2)
    variances = np.nan_to_num(
        np.column_stack([noise.kin_var, noise.acc_var, noise.cp_var]), nan=1.0
    )
    x0, p0 = _classical_prior(kin_a, acc_a, acc_ok, dt, noise)
    state, cov = _linear_kalman(
        transition,
        np.broadcast_to(noise.jerk_psd[:, None, None] * jerk_cov, (n, 3, 3, 3)),
        np.broadcast_to(rows, (n, 3, 3, 3)),
        available,
        measured,
        variances,
        np.zeros((n, 3, 3)),
        x0,
        p0,
        smooth,
    )
    com = state[:, :, 0].copy()
    velocity = state[:, :, 1].copy()
    std = np.sqrt(cov[:, :, 0, 0])
    return KalmanResult(com=com, velocity=velocity, com_std=std, noise=noise, smoothed=smooth)


def _classical_needs(acc_ok: NDArray[np.bool_], cp_ok: NDArray[np.bool_]) -> list[str]:
    """The noise settings the classical filter uses on this trial: acc's and cp's only where
    that measurement is available on some frame."""
    needed = ["kin_var", "motion_acc_var", "motion_time"]
    needed += ["acc_var"] if acc_ok.any() else []
    needed += ["cp_var"] if cp_ok.any() else []
    return needed


def _jerk_model(dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact discretisation of the white-jerk model of state ``[c, c_d, c_dd]`` over ``dt`` (s)
    (Carpentier et al. eq. 13-14): the transition (3, 3) and the process covariance (3, 3) per
    unit jerk density."""
    transition = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    jerk_cov = np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    return transition, jerk_cov


def _classical_prior(
    kin: NDArray[np.float64],
    acc: NDArray[np.float64],
    acc_ok: NDArray[np.bool_],
    dt: float,
    noise: KalmanNoise,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Prior state (3 axes, 3) ``[c, c_d, c_dd]`` at frame 0 and its covariance (3, 3, 3): the
    first finite kin and acc (0 without acc) and the initial velocity, with the trial's own
    excursion from them plus the measurement noise as variances."""
    velocity0, velocity_var = _initial_velocity(kin, dt, noise)
    x0 = np.empty((3, 3))
    p0 = np.zeros((3, 3, 3))
    for axis in range(3):
        kin_first, kin_spread = _first_and_spread(kin[:, axis])
        acc_first, acc_spread = _first_and_spread(np.where(acc_ok, acc[:, axis], np.nan))
        if math.isnan(acc_first):
            acc_first, acc_spread = 0.0, noise.motion_acc_var[axis]
        else:
            acc_spread += noise.acc_var[axis]
        x0[axis] = (kin_first, velocity0[axis], acc_first)
        p0[axis] = np.diag([kin_spread + noise.kin_var[axis], velocity_var[axis], acc_spread])
    return x0, p0


def masuya_kalman(
    kin: ArrayLike,
    acc: ArrayLike,
    force: ArrayLike,
    moment: ArrayLike,
    fs: float,
    contact: ArrayLike,
    wrench_complete: ArrayLike,
    noise: KalmanNoise | None = None,
    smooth: bool = False,
) -> KalmanResult:
    """Masuya & Sugihara's Kalman filter fusing kinematics, plate force and moment (eq. 15-23).

    Args:
        kin: geometric CoM (n, 3), m, lab frame; NaN where it could not be computed.
        acc: plate CoM acceleration f/m - g (n, 3), m/s² (the input u).
        force: total ground reaction on the subject (n, 3), N, lab frame.
        moment: total contact moment about the lab origin (n, 3), N·m (tau of eq. 13).
        fs: point rate, Hz.
        contact: (n,) bool, |f| above the flight threshold.
        wrench_complete: (n,) bool, False where a foot is on the floor off the plates.
        noise: noise settings; None estimates them from the trial (:func:`estimate_noise`).
        smooth: run the Rauch-Tung-Striebel smoother after the filter (zero phase).

    Model: state ``x = [p, v]``; forward-difference time update ``x_{k+1} = A x_k + u_k`` with
    ``A = [[I, dt I], [0, I]]``, ``u_k = [0, dt acc_k+1]`` (eq. 17, 22-23; the acceleration at
    t_k+1 because v_k is the mean velocity over [t_k, t_k+1], so v_k+1 - v_k integrates acc
    over [t_k + dt/2, t_k+1 + dt/2]: with acc_k the reported velocity lagged by half a frame
    to a frame, 57 mm/s vertical RMSE on a simulated run, 8.5 mm/s now); measurements
    ``y_k = [kin, kin velocity, tau] = C_k x_k + w`` with ``C_k = [[I, 0], [0, I], [-[f_k x], 0]]``
    (eq. 18) and the measurement update of eq. 19-21 (in Joseph form, for symmetry).

    - Kin velocity: the derivative of a local quadratic least-squares fit of kin
      (Savitzky-Golay: a low-pass and a central difference in one FIR), over an odd window of
      about one acceleration correlation time (``motion_time``, at least 5 samples): a quadratic
      is exact over a span in which the acceleration barely changes, and a longer window would
      only bias it. Centred (zero phase) when ``smooth``, trailing (causal, fitted to samples up
      to k) otherwise. The slope is taken at ``t_k + dt/2`` because the forward difference of
      eq. 17 makes ``v_k`` the mean velocity over ``[t_k, t_k+1]``; without that shift the
      velocity and position measurements disagree by ``acc dt / 2`` (2.5 cm/s in flight at
      200 Hz). Windows that touch a gap give no velocity. Its variance is
      ``kin_velocity_var`` (for the trailing window plus kin's white noise times the extra gain
      sum(h²) of its weights h), or ``kin_var * sum(h²)`` when that field is NaN.
    - Measurement variances: ``kin_var`` for kin, ``moment_var`` for tau (see
      :func:`estimate_noise` for why the moment's is its low-band level).
    - Process noise Q_s (cov of w_s dt): velocity ``input_var dt²`` (acc's error integrated over
      one step; ``acc_var`` when NaN) and position ``(dt²/2)² motion_acc_var`` (the
      acceleration term the forward difference drops).
    - Unavailable measurements are skipped: kin and its velocity where NaN; tau without contact
      or with an incomplete wrench. Where the wrench is incomplete (or acc is NaN) acc is wrong:
      the input is set to zero and Q_s becomes the exact white-acceleration covariance of
      density :attr:`KalmanNoise.blind_acc_psd`, so the estimate follows kin and its velocity
      without free-fall drift. In flight (no contact, complete wrench) u = acc = -g is used.

    The gain depends on f_k, so this runs a loop over frames with 6 x 6 and 9 x 9 matrices.

    Returns:
        KalmanResult with com, velocity and com_std of shape (n, 3); the velocity reported at
        t_k is ``v_k - u_k / 2`` (see above).
    """
    kin_a, acc_a, dt = _check_common(kin, acc, fs)
    n = kin_a.shape[0]
    force_a = _as_signal("force", force, n)
    moment_a = _as_signal("moment", moment, n)
    contact_m = _as_mask("contact", contact, n)
    complete_m = _as_mask("wrench_complete", wrench_complete, n)
    if noise is None:
        noise = estimate_noise(kin_a, acc_a, None, force_a, moment_a, fs, contact_m, complete_m)
    acc_ok = complete_m & np.isfinite(acc_a).all(axis=1)
    tau_ok = _moment_frames(contact_m, complete_m, force_a, moment_a)
    noise.require(_masuya_needs(noise, acc_ok, tau_ok), "masuya_kalman")

    # Forward differences (eq. 17) make v_k the mean velocity over [t_k, t_k+1], i.e. the
    # velocity at t_k + dt/2: measure kin's velocity there, and report v_k - u_k/2 below.
    kin_velocity, gain = _kin_velocity(kin_a, dt, noise.motion_time, causal=not smooth, lead=0.5)
    kin_var = np.asarray(noise.kin_var)
    velocity_var = _masuya_velocity_var(kin_a, kin_var * gain, gain, noise, smooth, dt)
    variances = np.concatenate([kin_var, velocity_var, np.nan_to_num(noise.moment_var, nan=1.0)])
    rows, measured, available = _masuya_measurements(kin_a, kin_velocity, force_a, moment_a, tau_ok)
    transition, process, inputs = _masuya_process(acc_a, acc_ok, noise, dt)
    x0, p0 = _masuya_prior(kin_a, kin_var, dt, noise)
    state, cov = _linear_kalman(
        transition,
        process[:, None],
        rows[:, None],
        available[:, None],
        measured[:, None],
        variances[None],
        inputs[:, None],
        x0[None],
        p0[None],
        smooth,
    )
    state, cov = state[:, 0], cov[:, 0]
    std = np.sqrt(np.diagonal(cov[:, 0:3, 0:3], axis1=1, axis2=2))
    return KalmanResult(
        com=state[:, 0:3].copy(),
        velocity=state[:, 3:6] - inputs[:, 3:6] / 2,
        com_std=std.copy(),
        noise=noise,
        smoothed=smooth,
    )


def _masuya_needs(
    noise: KalmanNoise, acc_ok: NDArray[np.bool_], tau_ok: NDArray[np.bool_]
) -> list[str]:
    """The noise settings Masuya's filter uses on this trial: acc's white level only where acc
    is used and ``input_var`` (which stands for it) was not estimated, the moment's only where
    the moment equation holds on some frame."""
    needed = ["kin_var", "motion_acc_var", "motion_time"]
    needed += ["acc_var"] if acc_ok.any() and np.isnan(noise.input_var).any() else []
    needed += ["moment_var"] if tau_ok.any() else []
    return needed


def _masuya_velocity_var(
    kin: NDArray[np.float64],
    velocity_var: NDArray[np.float64],
    gain: NDArray[np.float64],
    noise: KalmanNoise,
    smooth: bool,
    dt: float,
) -> NDArray[np.float64]:
    """Error variance (3,) (m/s)² of kin's velocity measurement: ``kin_velocity_var`` where it
    was estimated (for the trailing window plus kin's white noise times the extra gain of its
    weights), else ``velocity_var`` (kin_var times the noise gain ``gain`` of the weights)."""
    n = kin.shape[0]
    estimated = np.isfinite(noise.kin_velocity_var)
    if estimated.any():
        velocity_var = np.where(estimated, noise.kin_velocity_var, velocity_var)
        if not smooth:
            # kin_velocity_var holds for the centred window; the trailing one passes kin's
            # white noise with the larger gain of its weights
            centred_gain = np.array(
                [
                    float(w @ w)
                    for w in (
                        _slope_weights(_velocity_window(time, dt, n), False, 0.5, dt)
                        for time in noise.motion_time
                    )
                ]
            )
            white = np.nan_to_num(_white_noise_var(kin), nan=0.0)
            velocity_var = velocity_var + np.where(
                estimated, white * np.maximum(gain - centred_gain, 0.0), 0.0
            )
    return velocity_var


def _masuya_measurements(
    kin: NDArray[np.float64],
    kin_velocity: NDArray[np.float64],
    force: NDArray[np.float64],
    moment: NDArray[np.float64],
    tau_ok: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Measurement model of Masuya's filter (eq. 18): ``C_k = [[I, 0], [0, I], [-[f_k x], 0]]``
    per frame (n, 9, 6), the measurements ``[kin, kin velocity, tau]`` (n, 9) (m, m/s, N·m) and
    their availability (n, 9) (finite kin and velocity; tau on ``tau_ok`` frames)."""
    n = kin.shape[0]
    measured = np.concatenate([kin, kin_velocity, moment], axis=1)
    available = np.concatenate(
        [np.isfinite(kin), np.isfinite(kin_velocity), np.repeat(tau_ok[:, None], 3, axis=1)],
        axis=1,
    )
    rows = np.zeros((n, 9, 6))
    rows[:, 0:3, 0:3] = np.eye(3)
    rows[:, 3:6, 3:6] = np.eye(3)
    rows[:, 6:9, 0:3] = -_skew(np.where(tau_ok[:, None], force, 0.0))
    return rows, measured, available


def _masuya_prior(
    kin: NDArray[np.float64], kin_var: NDArray[np.float64], dt: float, noise: KalmanNoise
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Prior state ``[p, v]`` (6,) at frame 0 and its covariance (6, 6): the first finite kin
    and the initial velocity, with the trial's own excursion from them (plus kin's noise) as
    variances."""
    pos_first, pos_spread = zip(*(_first_and_spread(kin[:, a]) for a in range(3)), strict=True)
    vel_first, vel_spread = _initial_velocity(kin, dt, noise)
    x0 = np.concatenate([pos_first, vel_first])
    p0 = np.diag(np.concatenate([np.asarray(pos_spread) + kin_var, vel_spread]))
    return x0, p0


def _masuya_process(
    acc: NDArray[np.float64], acc_ok: NDArray[np.bool_], noise: KalmanNoise, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Time update of Masuya's filter (eq. 17, 22-23): the transition (6, 6), the process
    covariance per frame (n, 6, 6) (driven by acc where it is usable, the blind white-acceleration
    covariance elsewhere) and the inputs (n, 6) ``[0, dt acc_k+1]`` (zero where acc is
    unusable)."""
    n = acc.shape[0]
    eye = np.eye(3)
    transition = np.block([[eye, dt * eye], [0 * eye, eye]])
    driven = np.zeros((6, 6))
    driven[0:3, 0:3] = np.diag((dt**2 / 2) ** 2 * np.asarray(noise.motion_acc_var))
    input_var = np.where(np.isnan(noise.input_var), noise.acc_var, noise.input_var)
    driven[3:6, 3:6] = np.diag(dt**2 * np.nan_to_num(input_var, nan=0.0))
    q = noise.blind_acc_psd
    blind = np.block(
        [
            [np.diag(q * dt**3 / 3), np.diag(q * dt**2 / 2)],
            [np.diag(q * dt**2 / 2), np.diag(q * dt)],
        ]
    )
    # v_k is the mean velocity over [t_k, t_k+1] (eq. 17), so v_k+1 - v_k is the acceleration
    # integral over [t_k + dt/2, t_k+1 + dt/2]: by the midpoint rule acc at t_k+1, not t_k
    # (where acc at t_k+1 is unusable, the step is blind)
    ahead_acc = np.concatenate([acc[1:], acc[-1:]])
    ahead_ok = np.concatenate([acc_ok[1:], acc_ok[-1:]])
    process = np.where(ahead_ok[:, None, None], driven, blind)
    inputs = np.zeros((n, 6))
    inputs[:, 3:6] = np.where(ahead_ok[:, None], dt * np.nan_to_num(ahead_acc), 0.0)
    return transition, process, inputs


def _initial_velocity(
    kin: NDArray[np.float64], dt: float, noise: KalmanNoise
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Prior velocity at frame 0 and its variance, each (3,) (m/s, (m/s)²).

    The mean is the slope at the first finite kin sample of a quadratic least-squares fit over
    the following velocity window (the filters' only look-ahead: a start-up value, like the
    complementary filter's initialisation). The variance is that fit's noise variance plus the
    mean square deviation of the trial's causal kin velocity from it, so the prior is
    uninformative at the scale of the motion (or, without any kin velocity, the mean square speed
    needed to cover kin's excursion within the trial).
    """
    n = kin.shape[0]
    causal_velocity, _ = _kin_velocity(kin, dt, noise.motion_time, causal=True)
    first = np.zeros(3)
    spread = np.empty(3)
    for axis in range(3):
        finite = np.flatnonzero(np.isfinite(kin[:, axis]))
        window = _velocity_window(noise.motion_time[axis], dt, n)
        used = finite[finite < finite[0] + window] if finite.size else finite
        if used.size >= 3:
            tau = (used - used[0]) * dt
            design = np.column_stack([np.ones_like(tau), tau, tau**2])
            coefficients, *_ = np.linalg.lstsq(design, kin[used, axis], rcond=None)
            first[axis] = coefficients[1]
            fit_var = noise.kin_var[axis] * np.linalg.inv(design.T @ design)[1, 1]
        else:
            fit_var = 0.0
        velocities = causal_velocity[np.isfinite(causal_velocity[:, axis]), axis]
        if velocities.size:
            spread[axis] = np.mean((velocities - first[axis]) ** 2) + fit_var
        else:
            excursion = np.nanmax(kin[:, axis]) - np.nanmin(kin[:, axis])
            spread[axis] = (excursion**2 + noise.kin_var[axis]) / (n * dt) ** 2 + fit_var
    return first, spread


def _first_and_spread(x: NDArray[np.float64]) -> tuple[float, float]:
    """First finite value of a 1-D signal and the mean square deviation from it (NaN, 0 if none).

    The prior of a state is its first measured value with the variance of the trial's own
    excursion from it: uninformative at the scale of the motion, exact for a static signal.
    """
    finite = np.flatnonzero(np.isfinite(x))
    if finite.size == 0:
        return math.nan, 0.0
    first = float(x[finite[0]])
    return first, float(np.mean((x[finite] - first) ** 2))


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross-product matrices [v x] of vectors (n, 3) -> (n, 3, 3)."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out
