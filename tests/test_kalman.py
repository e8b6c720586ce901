"""Tests of comfusion.fusion.kalman and .noise: both Kalman estimators and their noise estimation
(the metrics are tested in test_metrics.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import signal

from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion import (
    ComplementaryDesign,
    KalmanNoise,
    classical_kalman,
    estimate_noise,
    masuya_kalman,
)

GRAVITY = np.array([0.0, 0.0, -9.81])
MASS = 70.0
BIAS = np.array([0.01, -0.015, 0.02])


def synthetic(
    fs: float = 100.0,
    duration: float = 10.0,
    seed: int = 0,
    kin_sd: float = 0.003,
    acc_sd: float = 0.05,
    cp_sd: float = 0.01,
    tau_sd: float = 0.5,
    bias: np.ndarray = BIAS,
    vertical_force: bool = False,
    vertical_amplitude: float = 0.03,
) -> dict:
    """A trial with a known CoM: ramp + sinusoids, white noise on every signal, biased kin."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration * fs)) / fs
    if vertical_force:  # the CoM moves only vertically, so f stays vertical
        w = 2 * np.pi * 1.5
        a = vertical_amplitude
        c = np.column_stack([np.full_like(t, 0.3), np.full_like(t, -0.2), 0.9 + a * np.sin(w * t)])
        c_dd = np.column_stack([0 * t, 0 * t, -a * w**2 * np.sin(w * t)])
    else:
        w1, w2, w3 = 2 * np.pi * 1.0, 2 * np.pi * 0.5, 2 * np.pi * 2.0
        c = np.column_stack(
            [1.2 * t + 0.03 * np.sin(w1 * t), 0.04 * np.sin(w2 * t), 0.95 + 0.02 * np.sin(w3 * t)]
        )
        c_dd = np.column_stack(
            [
                -0.03 * w1**2 * np.sin(w1 * t),
                -0.04 * w2**2 * np.sin(w2 * t),
                -0.02 * w3**2 * np.sin(w3 * t),
            ]
        )
    n = t.size
    force = MASS * (c_dd - GRAVITY)
    return {
        "t": t,
        "c": c,
        "c_dd": c_dd,
        "kin": c + bias + kin_sd * rng.standard_normal((n, 3)),
        "acc": c_dd + acc_sd * rng.standard_normal((n, 3)),
        "cp": c + cp_sd * rng.standard_normal((n, 3)),
        "force": force,
        "moment": np.cross(c, force) + tau_sd * rng.standard_normal((n, 3)),
        "contact": np.ones(n, dtype=bool),
        "complete": np.ones(n, dtype=bool),
        "fs": fs,
    }


def run_classical(d: dict, **kwargs):
    return classical_kalman(
        d["kin"], d["acc"], d["cp"], d["fs"], d["contact"], d["complete"], **kwargs
    )


def run_masuya(d: dict, **kwargs):
    return masuya_kalman(
        d["kin"], d["acc"], d["force"], d["moment"], d["fs"], d["contact"], d["complete"], **kwargs
    )


def rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(x**2, axis=0))


# ------------------------------------------------------------------------------------------
# Noise estimation
# ------------------------------------------------------------------------------------------


def white_gains(fs: float = 100.0):
    """Variance gains mean(W²) over [0, fs/2) of the plate reference's zero-phase weights W
    (kin, cp, acc) and of kin's complement 1 - W_kin, for white noise on each input."""
    freqs = np.linspace(0.0, fs / 2, 1 << 14, endpoint=False)
    w = ComplementaryDesign(4.0, 0.4, fs).zero_phase_weights(freqs)
    return {
        "kin": np.mean(w.kin**2),
        "not_kin": np.mean((1 - w.kin) ** 2),
        "cp": np.mean(w.cp**2),
        "not_cp": np.mean((1 - w.cp) ** 2),
        "acc": np.mean(w.acc**2),
    }


def noise_of(d: dict, use_cp: bool = True, **kwargs):
    cp = d["cp"] if use_cp else None
    force, moment = (None, None) if use_cp else (d["force"], d["moment"])
    return estimate_noise(
        d["kin"], d["acc"], cp, force, moment, d["fs"], d["contact"], d["complete"], **kwargs
    )


@pytest.mark.parametrize("slow_error", ["bias", "drift"])
def test_kin_var_is_kins_error_outside_the_kin_band(slow_error):
    # kin - r = (1 - W_kin) e_kin - W_cp e_cp - W_acc e_acc: a constant passes whole (W_kin(0)
    # = 0), a 0.1 Hz drift with (1 - W_kin(0.1 Hz))², white noise with mean((1 - W_kin)²).
    kin_sd, cp_sd, acc_sd, drift = 0.003, 0.01, 0.05, 0.005
    bias = BIAS if slow_error == "bias" else np.zeros(3)
    d = synthetic(duration=30.0, kin_sd=kin_sd, cp_sd=cp_sd, acc_sd=acc_sd, bias=bias)
    g = white_gains()
    expected = bias**2 + kin_sd**2 * g["not_kin"] + cp_sd**2 * g["cp"] + acc_sd**2 * g["acc"]
    if slow_error == "drift":
        d["kin"] = d["kin"] + drift * np.sin(2 * np.pi * 0.1 * d["t"])[:, None]
        w = ComplementaryDesign(4.0, 0.4, 100.0).zero_phase_weights(np.array([0.1])).kin[0]
        expected = expected + drift**2 / 2 * (1 - w) ** 2
    np.testing.assert_allclose(noise_of(d).kin_var, expected, rtol=0.15)
    assert np.all(expected > kin_sd**2)  # the rule, not its floor (kin's white noise), is tested


def test_cp_var_is_cps_error_above_f2_and_ignores_kins_bias():
    kin_sd, cp_sd, acc_sd = 0.003, 0.02, 0.05
    d = synthetic(duration=30.0, kin_sd=kin_sd, cp_sd=cp_sd, acc_sd=acc_sd)
    g = white_gains()
    expected = cp_sd**2 * g["not_cp"] + kin_sd**2 * g["kin"] + acc_sd**2 * g["acc"]
    np.testing.assert_allclose(noise_of(d).cp_var, expected, rtol=0.15)


def test_acc_var_is_the_white_noise_floor_and_input_var_the_low_band_level():
    d = synthetic(duration=240.0, acc_sd=0.05, kin_sd=0.0005)
    noise = noise_of(d, use_cp=False)
    np.testing.assert_allclose(noise.acc_var, 0.05**2, rtol=0.3)
    # white noise has the same level in every band; below 0.4 Hz, 240 s hold ~190 degrees of
    # freedom, less after the taper: 3 standard deviations ~ 35 %
    np.testing.assert_allclose(noise.input_var, 0.05**2, rtol=0.35)


def test_plate_noise_above_the_gait_band_is_no_drift():
    d = synthetic(duration=60.0, acc_sd=0.0, kin_sd=0.0005)
    rng = np.random.default_rng(4)
    high = signal.butter(4, 5.0, btype="highpass", fs=d["fs"], output="sos")
    d["acc"] = d["acc"] + 0.1 * signal.sosfiltfilt(
        high, rng.standard_normal(d["acc"].shape), axis=0
    )
    noise = noise_of(d, use_cp=False)
    assert np.all(np.asarray(noise.acc_var) > 0.2 * 0.1**2)  # the floor sees the noise
    assert np.all(np.asarray(noise.input_var) < 0.01 * np.asarray(noise.acc_var))


def test_kin_velocity_var_is_the_velocity_of_kins_slow_error_not_of_its_bias():
    amplitude, omega = 0.003, 2 * np.pi * 1.5  # soft tissue: a 1.5 Hz wobble of 3 mm
    variances = []
    for bias in (BIAS, np.zeros(3)):
        d = synthetic(duration=30.0, kin_sd=1e-4, bias=bias)
        d["kin"] = d["kin"] + amplitude * np.sin(omega * d["t"] + 0.3)[:, None]
        variances.append(np.asarray(noise_of(d, use_cp=False).kin_velocity_var))
    # (A w)² / 2, less the slight attenuation of the Savitzky-Golay window at 1.5 Hz
    np.testing.assert_allclose(variances[0], (amplitude * omega) ** 2 / 2, rtol=0.15)
    np.testing.assert_allclose(variances[0], variances[1], rtol=0.05)


@pytest.mark.parametrize("stance", ["always", "0.3 s in 0.6 s"])
def test_moment_var_is_the_moment_error_below_f2(stance):
    tau_sd = 2.0
    # standing still: f constant and vertical (a varying f would mix an M_G at gait frequency
    # down into the low band, a real low-frequency error of the moment equation)
    base = synthetic(duration=240.0, vertical_force=True, vertical_amplitude=0.0, tau_sd=tau_sd)
    if stance != "always":  # as in running: the moment is absent in flight, acc is not
        base["contact"] = (base["t"] % 0.6) < 0.3
    noise = noise_of(base, use_cp=False)
    # tau_z is along f: it does not move the central axis, so its white error shows whole
    np.testing.assert_allclose(noise.moment_var[2], tau_sd**2, rtol=0.35)
    # an angular-momentum term at gait frequency, 40 N m on the horizontal axes, one period
    # per stance (zero mean over each), adds 800 (N m)² per frame but next to nothing below f2
    gait = dict(base)
    wobble = 40.0 * np.sin(2 * np.pi * base["t"] / 0.3)
    gait["moment"] = base["moment"] + np.column_stack([wobble, wobble, 0 * wobble])
    with_gait = np.asarray(noise_of(gait, use_cp=False).moment_var)
    assert np.all(with_gait[:2] < np.asarray(noise.moment_var)[:2] + 0.01 * 40.0**2 / 2)


def test_low_band_levels_need_one_period_of_f2():
    d = synthetic(duration=2.0)  # shorter than 1 / f2 = 2.5 s
    noise = noise_of(d, use_cp=False)
    assert np.isnan(noise.input_var).all()  # Masuya's filter then uses acc_var
    residual = d["moment"] - np.cross(d["c"], d["force"])
    # the moment's whole variance instead (its error and kin's, here white)
    assert np.all(np.asarray(noise.moment_var) > 0.5 * residual.var(axis=0))
    assert np.isfinite(
        masuya_kalman(
            d["kin"], d["acc"], d["force"], d["moment"], d["fs"], d["contact"], d["complete"]
        ).com
    ).all()


def test_trusted_bands_are_validated():
    d = synthetic(duration=3.0)
    with pytest.raises(ComfusionError, match="0 < f2 < f1"):
        noise_of(d, f1=0.3, f2=0.4)


def test_estimate_noise_ignores_unusable_frames():
    d = synthetic()
    base = estimate_noise(
        d["kin"], d["acc"], d["cp"], d["force"], d["moment"], 100.0, d["contact"], d["complete"]
    )
    off = (d["t"] > 3) & (d["t"] < 4.5)
    d["complete"][off] = False
    d2 = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in d.items()}
    rng = np.random.default_rng(1)
    for key in ("acc", "cp", "moment"):
        d2[key][off] += 50 * rng.standard_normal((off.sum(), 3))
    a = estimate_noise(
        d["kin"], d["acc"], d["cp"], d["force"], d["moment"], 100.0, d["contact"], d["complete"]
    )
    b = estimate_noise(
        d2["kin"],
        d2["acc"],
        d2["cp"],
        d2["force"],
        d2["moment"],
        100.0,
        d2["contact"],
        d2["complete"],
    )
    assert a == b
    assert a != base  # fewer frames: the statistics did change, but not with the garbage


def test_estimate_noise_without_plate_data_warns_and_uses_kin():
    d = synthetic(duration=5.0)
    none = np.zeros_like(d["complete"])
    with pytest.warns(DataWarning, match="kin derivatives"):
        noise = estimate_noise(d["kin"], d["acc"], None, None, None, 100.0, none, none)
    assert np.isnan(noise.cp_var).all() and np.isnan(noise.moment_var).all()
    assert np.isfinite(noise.motion_acc_var).all() and np.isfinite(noise.motion_time).all()
    with pytest.warns(DataWarning):
        result = classical_kalman(d["kin"], d["acc"], d["cp"], 100.0, none, none)
    assert np.isfinite(result.com).all()


# ------------------------------------------------------------------------------------------
# Accuracy where the theory says
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("smooth", [False, True])
def test_classical_beats_kin_and_keeps_the_predicted_share_of_the_bias(smooth):
    d = synthetic()
    result = run_classical(d, smooth=smooth)
    error = result.com - d["c"]
    assert np.all(rms(error) < rms(d["kin"] - d["c"]))
    # White-noise model: constant kin and cp measurements of c are averaged with weights 1/var,
    # so kin's constant bias survives in the proportion w = (1/r_kin) / (1/r_kin + 1/r_cp).
    r_kin, r_cp = np.asarray(result.noise.kin_var), np.asarray(result.noise.cp_var)
    share = (1 / r_kin) / (1 / r_kin + 1 / r_cp)
    settled = d["t"] > 2.0
    np.testing.assert_allclose(error[settled].mean(axis=0), share * BIAS, atol=0.1 * 0.02)


@pytest.mark.parametrize("method", [run_classical, run_masuya])
def test_smoother_beats_filter_and_is_more_certain(method):
    d = synthetic(bias=np.zeros(3))
    causal = method(d, smooth=False)
    smooth = method(d, smooth=True)
    assert not causal.smoothed and smooth.smoothed
    assert np.all(rms(smooth.com - d["c"]) < rms(causal.com - d["c"]))
    assert np.all(smooth.com_std <= causal.com_std * (1 + 1e-9))
    assert np.all(rms(causal.com - d["c"]) < rms(d["kin"] - d["c"]))


def test_masuya_moment_removes_horizontal_bias_but_not_bias_along_force():
    d = synthetic(vertical_force=True)
    for smooth in (False, True):
        result = run_masuya(d, smooth=smooth)
        mean_error = (result.com - d["c"])[d["t"] > 2.0].mean(axis=0)
        # Horizontal: the CoM lies on the central axis. With f = (0, 0, fz), tau_y = -x fz and
        # tau_x = y fz measure x and y with variances r_tau / fz², so kin's bias survives only in
        # the proportion w = (1/r_kin) / (1/r_kin + fz²/r_tau) of a weighted mean.
        fz2 = np.mean(d["force"][:, 2] ** 2)
        r_kin = np.asarray(result.noise.kin_var)[:2]
        r_tau = np.asarray(result.noise.moment_var)[[1, 0]]
        share = (1 / r_kin) / (1 / r_kin + fz2 / r_tau)
        assert np.all(share < 0.3)
        np.testing.assert_allclose(mean_error[:2], share * BIAS[:2], atol=0.1 * 0.01)
        # Along f (vertical here) -[f x] has no rank: kin's bias stays whole.
        assert abs(mean_error[2] - BIAS[2]) < 0.1 * abs(BIAS[2])
        assert np.all(rms((result.com - d["c"])[:, :2]) < rms((d["kin"] - d["c"])[:, :2]) / 3)


def test_masuya_removes_the_bias_despite_a_large_gait_frequency_moment_error():
    # Standing still, kin 1-1.5 cm off; the moment equation is wrong by an angular-momentum
    # term of 40 N m at 1.8 Hz (5.8 cm of central axis) but right on average.
    d = synthetic(duration=30.0, vertical_force=True, vertical_amplitude=0.0, tau_sd=1.0)
    wobble = 40.0 * np.sin(2 * np.pi * 1.8 * d["t"])
    d["moment"] = d["moment"] + np.column_stack([wobble, -wobble, 0 * wobble])
    settled = d["t"] > 3.0
    result = run_masuya(d, smooth=True)
    left = (result.com - d["c"])[settled].mean(axis=0)[:2]
    assert np.all(np.abs(left) < 0.2 * np.abs(BIAS[:2]))
    # with the moment's whole variance per frame, the white-noise filter keeps most of the bias
    residual = d["moment"] - np.cross(d["c"], d["force"])
    per_frame = replace(result.noise, moment_var=tuple(residual.var(axis=0)))
    kept = (run_masuya(d, smooth=True, noise=per_frame).com - d["c"])[settled].mean(axis=0)[:2]
    assert np.all(np.abs(kept) > 0.7 * np.abs(BIAS[:2]))


# ------------------------------------------------------------------------------------------
# Masks, flight, gaps
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", [run_classical, run_masuya])
@pytest.mark.parametrize("smooth", [False, True])
def test_incomplete_wrench_frames_are_not_used_and_do_not_drift(method, smooth):
    d = synthetic()
    off = (d["t"] >= 4.0) & (d["t"] < 5.5)
    d["complete"][off] = False
    clean = method(d, smooth=smooth)
    rng = np.random.default_rng(7)
    wild = dict(d)
    for key in ("acc", "cp", "moment", "force"):
        wild[key] = d[key].copy()
        wild[key][off] = 1e3 * rng.standard_normal((off.sum(), 3))
    wild["acc"][off] -= 9.81  # a "free fall" the filter must not follow
    perturbed = method(wild, smooth=smooth)
    np.testing.assert_allclose(perturbed.com, clean.com, rtol=0, atol=1e-9)
    np.testing.assert_allclose(perturbed.com_std, clean.com_std, rtol=0, atol=1e-12)
    # propagated with kin only: no worse than kin there (1.5 s of free fall would be 11 m)
    error = np.abs(clean.com - d["c"])[off]
    assert np.all(error.max(axis=0) < np.abs(d["kin"] - d["c"])[off].max(axis=0) + 0.01)


@pytest.mark.parametrize("method", ["classical", "masuya"])
@pytest.mark.parametrize("smooth", [False, True])
def test_flight_frames_give_a_ballistic_estimate(method, smooth):
    fs, n = 200.0, 160
    t = np.arange(n) / fs
    c = np.array([0.1, 0.2, 1.0]) + np.outer(t, [1.5, -0.3, 1.2]) + 0.5 * np.outer(t**2, GRAVITY)
    rng = np.random.default_rng(3)
    kin = c + 0.003 * rng.standard_normal((n, 3))
    acc = np.tile(GRAVITY, (n, 1))
    no_contact = np.zeros(n, dtype=bool)
    complete = np.ones(n, dtype=bool)
    if method == "classical":
        result = classical_kalman(kin, acc, kin, fs, no_contact, complete, smooth=smooth)
    else:
        zeros = np.zeros((n, 3))
        result = masuya_kalman(kin, acc, zeros, zeros, fs, no_contact, complete, smooth=smooth)
    velocity = np.array([1.5, -0.3, 1.2]) + np.outer(t, GRAVITY)
    if smooth:  # the whole trial at once: exactly a parabola of curvature g
        second_difference = np.diff(result.com, n=2, axis=0) * fs**2
        np.testing.assert_allclose(second_difference, np.tile(GRAVITY, (n - 2, 1)), atol=0.01)
        assert np.all(rms(result.com - c) < 0.003 / 4)
    else:  # causal: converging on the parabola, the error shrinking well below kin's noise
        late = slice(n // 2, None)
        assert np.all(rms((result.com - c)[late]) < 0.003 / 4)
        assert np.all(rms((result.velocity - velocity)[late]) < 0.03)


@pytest.mark.parametrize("smooth", [True, False])
def test_masuya_velocity_is_on_the_frame_clock(smooth):
    """v_k is the mean velocity over [t_k, t_k+1]: its step takes acc at t_k+1, and the
    velocity reported at t_k is v_k - dt acc / 2. With acc at t_k it lagged half a frame to a
    frame (17 mm/s on this 1.5 Hz, 2.7 m/s² vertical oscillation; 7.9 at half a frame)."""
    d = synthetic(vertical_force=True, vertical_amplitude=0.03, duration=6.0)
    velocity = run_masuya(d, smooth=smooth).velocity[:, 2]
    w = 2 * np.pi * 1.5

    def error(shift_frames: float) -> float:
        true = 0.03 * w * np.cos(w * (d["t"] + shift_frames / d["fs"]))
        return float(rms((velocity - true)[50:-50]))

    assert error(0.0) < 0.005  # m/s
    assert error(0.0) < 0.5 * min(error(-0.5), error(0.5))


@pytest.mark.parametrize("method", [run_classical, run_masuya])
def test_nan_kin_frames_are_bridged(method):
    d = synthetic(bias=np.zeros(3))
    gap = (d["t"] >= 5.0) & (d["t"] < 5.3)
    d["kin"][gap] = np.nan
    d["cp"][gap] = np.nan
    for smooth in (False, True):
        result = method(d, smooth=smooth)
        assert np.isfinite(result.com).all() and np.isfinite(result.velocity).all()
        assert np.all(np.abs(result.com - d["c"])[gap].max(axis=0) < 0.01)
    causal = method(d, smooth=False)
    before = np.flatnonzero(gap)[0] - 1
    assert np.all(causal.com_std[np.flatnonzero(gap)[-1]] > causal.com_std[before])


# ------------------------------------------------------------------------------------------
# Laws and a reference implementation
# ------------------------------------------------------------------------------------------


@settings(max_examples=8, deadline=None)
@given(offset=arrays(np.float64, 3, elements=st.floats(-5.0, 5.0)))
def test_translation_moves_the_estimate_by_the_same_offset(offset):
    d = synthetic(duration=3.0)
    moved = dict(d)
    moved["kin"] = d["kin"] + offset
    moved["cp"] = d["cp"] + offset
    moved["moment"] = d["moment"] + np.cross(offset, d["force"])  # same wrench, moved CoM
    for method in (run_classical, run_masuya):
        for smooth in (False, True):
            a, b = method(d, smooth=smooth), method(moved, smooth=smooth)
            np.testing.assert_allclose(b.com, a.com + offset, rtol=0, atol=1e-7)
            np.testing.assert_allclose(b.velocity, a.velocity, rtol=0, atol=1e-6)
            np.testing.assert_allclose(b.com_std, a.com_std, rtol=1e-6)


def reference_kalman(kin, acc, cp, fs, contact, complete, noise, smooth):
    """Textbook per-axis Kalman filter + RTS smoother, one frame at a time, no shortcuts."""
    dt = 1 / fs
    f = np.array([[1, dt, dt**2 / 2], [0, 1, dt], [0, 0, 1]])
    q0 = np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    n = kin.shape[0]
    out = np.empty((n, 3))
    for axis in range(3):
        q = noise.jerk_psd[axis] * q0
        x = np.array([kin[0, axis], 0.0, 0.0])
        p = np.diag([1.0, 10.0, 100.0])
        xs_f, ps_f, xs_p, ps_p = [], [], [], []
        for k in range(n):
            rows, values, variances = [], [], []
            if np.isfinite(kin[k, axis]):
                rows.append([1, 0, 0]), values.append(kin[k, axis])
                variances.append(noise.kin_var[axis])
            if complete[k]:
                rows.append([0, 0, 1]), values.append(acc[k, axis])
                variances.append(noise.acc_var[axis])
            if complete[k] and contact[k]:
                rows.append([1, 0, 0]), values.append(cp[k, axis])
                variances.append(noise.cp_var[axis])
            xs_p.append(x), ps_p.append(p)
            if rows:
                h = np.array(rows, dtype=float)
                s = h @ p @ h.T + np.diag(variances)
                gain = p @ h.T @ np.linalg.inv(s)
                x = x + gain @ (np.array(values) - h @ x)
                p = (np.eye(3) - gain @ h) @ p
            xs_f.append(x), ps_f.append(p)
            x, p = f @ x, f @ p @ f.T + q
        xs = list(xs_f)
        if smooth:
            for k in range(n - 2, -1, -1):
                g = ps_f[k] @ f.T @ np.linalg.inv(ps_p[k + 1])
                xs[k] = xs_f[k] + g @ (xs[k + 1] - xs_p[k + 1])
        out[:, axis] = np.array(xs)[:, 0]
    return out


@pytest.mark.parametrize("smooth", [False, True])
def test_classical_equals_a_textbook_kalman_filter(smooth):
    d = synthetic(duration=10.0)
    d["complete"][(d["t"] > 2.5) & (d["t"] < 3.4)] = False
    d["contact"][(d["t"] > 5.0) & (d["t"] < 5.4)] = False
    d["kin"][(d["t"] > 6.0) & (d["t"] < 6.2)] = np.nan
    d["kin"][400, 1] = np.nan  # a single-axis hole
    ours = run_classical(d, smooth=smooth)
    reference = reference_kalman(
        d["kin"], d["acc"], d["cp"], d["fs"], d["contact"], d["complete"], ours.noise, smooth
    )
    settled = d["t"] > 4.5  # the priors differ; their influence has died out by then
    np.testing.assert_allclose(ours.com[settled], reference[settled], rtol=0, atol=1e-7)


# ------------------------------------------------------------------------------------------
# Shapes and errors
# ------------------------------------------------------------------------------------------


def test_result_shapes_and_units():
    d = synthetic(duration=2.0)
    for result in (run_classical(d), run_masuya(d, smooth=True)):
        for array in (result.com, result.velocity, result.com_std):
            assert array.shape == d["kin"].shape and np.isfinite(array).all()
        assert np.all(result.com_std > 0)
        np.testing.assert_allclose(result.velocity[100:, 0].mean(), 1.2, atol=0.05)


def test_bad_inputs_raise_comfusion_errors():
    d = synthetic(duration=2.0)
    n = d["t"].size
    with pytest.raises(ComfusionError, match=r"shape \(n, 3\)"):
        classical_kalman(d["kin"][:, :2], d["acc"], d["cp"], 100.0, d["contact"], d["complete"])
    with pytest.raises(ComfusionError, match="frames but kin has"):
        classical_kalman(d["kin"], d["acc"][:-1], d["cp"], 100.0, d["contact"], d["complete"])
    with pytest.raises(ComfusionError, match="fs must be"):
        masuya_kalman(d["kin"], d["acc"], d["force"], d["moment"], 0.0, d["contact"], d["complete"])
    with pytest.raises(ComfusionError, match="contact must be"):
        classical_kalman(d["kin"], d["acc"], d["cp"], 100.0, d["contact"][:-1], d["complete"])
    with pytest.raises(ComfusionError, match="no finite value"):
        classical_kalman(
            np.full((n, 3), np.nan), d["acc"], d["cp"], 100.0, d["contact"], d["complete"]
        )
    with pytest.raises(ComfusionError, match="infinite"):
        bad = d["acc"].copy()
        bad[3, 1] = np.inf
        classical_kalman(d["kin"], bad, d["cp"], 100.0, d["contact"], d["complete"])
    with pytest.raises(ComfusionError, match="at least"):
        estimate_noise(
            d["kin"][:6], d["acc"][:6], None, None, None, 100.0, d["contact"][:6], d["complete"][:6]
        )


def test_noise_settings_are_validated_and_required():
    with pytest.raises(ComfusionError, match="kin_var"):
        KalmanNoise(
            kin_var=-1.0, acc_var=1, cp_var=1, moment_var=1, motion_acc_var=1, motion_time=1
        )
    with pytest.raises(ComfusionError, match="3 numbers"):
        KalmanNoise(
            kin_var=(1, 2), acc_var=1, cp_var=1, moment_var=1, motion_acc_var=1, motion_time=1
        )
    scalar = KalmanNoise(
        kin_var=1e-6,
        acc_var=1e-3,
        cp_var=np.nan,
        moment_var=np.nan,
        motion_acc_var=1.0,
        motion_time=0.1,
    )
    assert scalar.kin_var == (1e-6,) * 3
    np.testing.assert_allclose(scalar.jerk_psd, 10.0)
    np.testing.assert_allclose(scalar.blind_acc_psd, 0.1)
    d = synthetic(duration=2.0)
    with pytest.raises(ComfusionError, match="cp_var"):
        run_classical(d, noise=scalar)
    with pytest.raises(ComfusionError, match="moment_var"):
        run_masuya(d, noise=scalar)
    # without contact neither cp nor tau is used, so the NaN fields are not needed
    d["contact"][:] = False
    assert np.isfinite(run_classical(d, noise=scalar).com).all()
    assert np.isfinite(run_masuya(d, noise=replace(scalar)).com).all()
