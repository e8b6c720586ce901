"""Tests of comfusion.fusion.spectra, .crossovers, .auto and .bias: error spectra, weights,
crossovers, auto fusion, vertical bias."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from comfusion._shared.arrays import second_difference
from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion import (
    ErrorSpectra,
    FusionWeights,
    choose_crossovers,
    effective_crossovers,
    estimate_error_spectra,
    estimate_vertical_bias,
    fuse_auto,
    fuse_with_weights,
    optimal_weights,
)
from comfusion.fusion.auto import _double_integral
from comfusion.fusion.spectra import _fusion_frame, _omega2

FS = 100.0
SHARED = Path(__file__).resolve().parents[2] / "shared"


def walking_com(fs: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """A gait-like CoM (n, 3) in m (x progresses at 1.3 m/s) and its exact acceleration."""
    t = np.arange(round(duration * fs)) / fs
    parts = [
        (0.2 + 1.3 * t, [(0.9, 0.004, 0.3), (1.8, 0.01, 1.0)]),
        (0.1 + 0 * t, [(0.9, 0.03, 0.2), (2.7, 0.003, 0.5)]),
        (0.95 + 0 * t, [(1.8, 0.025, 0.7), (3.6, 0.004, 0.1)]),
    ]
    com, acc = [], []
    for base, tones in parts:
        c, a = base.copy(), np.zeros_like(t)
        for f, amp, phase in tones:
            w = 2 * np.pi * f
            c += amp * np.sin(w * t + phase)
            a -= w**2 * amp * np.sin(w * t + phase)
        com.append(c)
        acc.append(a)
    return np.stack(com, axis=1), np.stack(acc, axis=1)


def coloured(rng, n: int, band: tuple[float, float] | None, rms: float, fs: float = FS):
    """(n, 3) noise: white, or band-passed (2nd-order Butterworth) with the given RMS (m or
    m/s²), and its exact one-sided PSD as a function of frequency."""
    white = rng.standard_normal((n + 2000, 3))
    if band is None:
        scale = rms
        return scale * white[2000:], lambda f: np.full_like(f, 2.0 * rms**2 / fs)
    sos = signal.butter(2, band, "bandpass", fs=fs, output="sos")
    shaped = signal.sosfilt(sos, white, axis=0)[2000:]
    # the RMS of unit white noise through the filter, from its response
    grid = np.linspace(0, fs / 2, 20001)
    gain2 = np.abs(signal.sosfreqz(sos, grid, fs=fs)[1]) ** 2
    unit_rms = np.sqrt(np.trapezoid(gain2 * 2.0 / fs, grid))
    scale = rms / unit_rms

    def psd(f):
        return scale**2 * 2.0 / fs * np.abs(signal.sosfreqz(sos, f, fs=fs)[1]) ** 2

    return scale * shaped, psd


def synthetic_trial(seed: int = 0, duration: float = 60.0):
    """kin, acc, cp with independent coloured errors of known spectra (lab frame, up = +z).

    kin: soft-tissue-like 0.5-3 Hz, 3 mm RMS, plus 0.2 mm white; acc: 0.02 m/s² white; cp:
    5 mm white horizontally (cp = kin vertically, as the pipeline builds it).
    """
    rng = np.random.default_rng(seed)
    c, cdd = walking_com(FS, duration)
    n = len(c)
    soft, soft_psd = coloured(rng, n, (0.5, 3.0), 0.003)
    white_k, white_k_psd = coloured(rng, n, None, 0.0002)
    e_a, e_a_psd = coloured(rng, n, None, 0.02)
    e_p, e_p_psd = coloured(rng, n, None, 0.005)
    kin = c + soft + white_k
    cp = c + e_p
    cp[:, 2] = kin[:, 2]
    acc = cdd + e_a
    truth = {
        "kin": lambda f: soft_psd(f) + white_k_psd(f),
        "acc": e_a_psd,
        "cp": e_p_psd,
    }
    return c, kin, acc, cp, truth


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("up", "labels"),
    [((0, 0, 1), ("x", "y", "z")), ((0, 0, -1), ("x", "y", "-z")), ((0, 1, 0), ("x", "z", "y"))],
)
def test_fusion_frame_is_a_signed_permutation_for_lab_axes(up, labels):
    frame, names = _fusion_frame(np.array(up, dtype=float))
    assert names == labels
    assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-15)
    assert np.array_equal(frame[2], np.array(up, dtype=float))
    assert set(np.abs(frame).ravel()) == {0.0, 1.0}


@given(st.tuples(*[st.floats(-1, 1) for _ in range(3)]).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_fusion_frame_is_orthonormal_with_up_last(up):
    frame, _ = _fusion_frame(np.array(up))
    assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    assert np.allclose(frame[2], np.array(up) / np.linalg.norm(up), atol=1e-12)


def test_double_integral_inverts_the_central_second_difference():
    rng = np.random.default_rng(3)
    acc = rng.standard_normal((50, 2))
    p = _double_integral(acc, FS)
    assert np.allclose(second_difference(p, FS)[1:-1], acc[1:-1], rtol=0, atol=1e-9)
    assert np.all(p[:2] == 0.0)


def test_omega2_is_minus_the_second_difference_response():
    f = np.array([0.3, 2.0, 17.0])
    t = np.arange(400) / FS
    for freq, om2 in zip(f, _omega2(f, FS), strict=True):
        x = np.cos(2 * np.pi * freq * t)[:, None]
        assert np.allclose(second_difference(x, FS)[1:-1, 0], -om2 * x[1:-1, 0], atol=1e-9)


def test_end_slopes_cubic_matches_the_end_slopes():
    from comfusion.fusion.auto import _end_slopes

    t = np.arange(1000) / FS
    x = np.stack([0.3 * t, 0.01 * (t - 4.0) ** 2], axis=1)
    cubic = _end_slopes(x, FS, 1.0)
    slope = np.diff(cubic, axis=0) * FS  # at half steps: within 1 % of the end slopes
    # slopes of lines fitted over the first and last second
    first = np.polyfit(t[:100], x[:100], 1)[0]
    last = np.polyfit(t[-100:], x[-100:], 1)[0]
    assert np.allclose(slope[0], first, rtol=0, atol=1e-2 * np.abs(first).max())
    assert np.allclose(slope[-1], last, rtol=0, atol=1e-2 * np.abs(last).max())
    assert np.allclose(cubic.mean(axis=0), 0.0, atol=1e-12)


def test_settle_ends_keeps_the_inside_and_levels_the_edges():
    from comfusion.fusion.auto import _settle_ends

    rng = np.random.default_rng(4)
    x = 0.01 + 0.002 * rng.standard_normal((2000, 2))
    settled = _settle_ends(x, FS, np.array([1.0, np.nan]))
    m = 200  # 2 x 1 s
    assert np.array_equal(settled[m:-m, 0], x[m:-m, 0])
    assert np.array_equal(settled[:, 1], x[:, 1])  # NaN: left alone
    # at the edge the value is the local level (the noise is gone), close to the true 0.01
    assert abs(settled[0, 0] - 0.01) < 0.001 and abs(settled[-1, 0] - 0.01) < 0.001
    assert np.std(settled[:20, 0]) < 0.2 * np.std(x[:20, 0])
    constant = np.full((500, 1), 0.3)
    assert np.allclose(_settle_ends(constant, FS, 1.0), constant, atol=1e-15)


def test_bad_inputs_raise():
    _, kin, acc, cp, _ = synthetic_trial(duration=5.0)
    with pytest.raises(ComfusionError, match="shape"):
        fuse_auto(kin[:, :2], acc, cp, FS)
    with pytest.raises(ComfusionError, match="NaN"):
        bad = kin.copy()
        bad[10, 0] = np.nan
        fuse_auto(bad, acc, cp, FS)
    with pytest.raises(ComfusionError, match="strategy"):
        fuse_auto(kin, acc, cp, FS, strategy="best")
    with pytest.raises(ComfusionError, match="zero-phase"):
        fuse_auto(kin, acc, cp, FS, strategy="optimal", mode="causal")
    with pytest.raises(ComfusionError, match="up"):
        fuse_auto(kin, acc, cp, FS, up=(0, 0, 0))
    with pytest.raises(ComfusionError, match="masks"):
        fuse_auto(kin, acc, cp, FS, usable=np.ones(3, bool))


# ----------------------------------------------------------------------------------------------
# error spectra
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trial60():
    return synthetic_trial(seed=1, duration=60.0)


@pytest.fixture(scope="module")
def spectra60(trial60):
    _, kin, acc, cp, _ = trial60
    return estimate_error_spectra(kin, acc, cp, FS)


def realised_band_spectra(error: np.ndarray, spectra: ErrorSpectra) -> np.ndarray:
    """The PSD (m, 3) of an actual error signal, estimated like the errors (Welch, 20 s Hann
    segments) and averaged over the same bands."""
    from comfusion.fusion.spectra import _bands, _pool

    nper = round(20.0 * FS)
    freqs, psd = signal.welch(error, FS, nperseg=nper, axis=0)
    edges, _ = _bands(FS, nper / FS)
    sums, counts = _pool(freqs, psd, edges)
    return sums / counts[:, None]


def test_known_error_spectra_are_recovered(trial60, spectra60):
    """Independent coloured errors of known spectra (60 s).

    Where each is observable -- kin where it dominates the acc - D² kin difference (0.6-20 Hz),
    the acceleration's level below 0.3 Hz (where that difference is the acceleration's), cp
    where it dominates cp - kin (8-40 Hz) -- each band's estimate is within a factor 1.6 in
    power (the acceleration's level: 2) of the spectrum of the errors actually drawn, and over
    the bands the estimates are unbiased against the PSDs they were drawn from: the geometric
    mean of the ratios is within 1.3 of one (a band alone is within 2.5, the draw's own scatter
    with a few tens of degrees of freedom per band)."""
    c, kin, acc, cp, truth = trial60
    s = spectra60
    f = s.freqs_hz
    assert s.duration_s == pytest.approx(60.0, abs=0.05)
    _, cdd = walking_com(FS, 60.0)
    checks = [
        ("kin", s.kin, kin - c, (0.6, 20.0), slice(0, 3), 1.6),
        ("acc", s.acc, acc - cdd, (0.0, 0.3), slice(0, 3), 2.0),
        ("cp", s.cp, cp - c, (8.0, 40.0), slice(0, 2), 1.6),
    ]
    for name, estimate, error, (low, high), axes, factor in checks:
        band = s.resolved & (f >= low) & (f <= high)
        assert band.sum() >= 2
        drawn = realised_band_spectra(error, s)[band][:, axes]
        ratio = estimate[band][:, axes] / drawn
        assert np.all((ratio > 1 / factor) & (ratio < factor)), (name, ratio)
        ratio = estimate[band][:, axes] / truth[name](f[band])[:, None]
        if name == "acc":  # one level (capped by the observed difference): the level itself
            ratio = ratio.max(axis=0, keepdims=True)
        assert np.all((ratio > 1 / 2.5) & (ratio < 2.5)), (name, ratio)
        assert abs(np.mean(np.log(ratio))) < np.log(1.3), (name, ratio)
    # cp is kin along up: no spectrum of its own there
    assert np.all(np.isnan(s.cp[:, 2]))


def test_spectra_only_use_usable_runs(trial60):
    _, kin, acc, cp, _ = trial60
    usable = np.zeros(len(kin), bool)
    usable[1000:2500] = True  # 15 s
    bad = acc.copy()
    bad[~usable] += 50.0  # an unusable wrench must not enter the spectra
    s_bad = estimate_error_spectra(kin, bad, cp, FS, usable)
    s_ref = estimate_error_spectra(kin, acc, cp, FS, usable)
    assert s_bad.duration_s == pytest.approx(15.0)
    assert np.allclose(s_bad.kin, s_ref.kin, equal_nan=True)
    assert np.allclose(s_bad.acc, s_ref.acc, equal_nan=True)


def test_no_usable_run_gives_no_resolved_band(trial60):
    _, kin, acc, cp, _ = trial60
    usable = np.zeros(len(kin), bool)
    usable[::2] = True  # no run of 1 s
    s = estimate_error_spectra(kin, acc, cp, FS, usable)
    assert not s.resolved.any()
    assert s.duration_s == 0.0


# ----------------------------------------------------------------------------------------------
# weights and crossovers
# ----------------------------------------------------------------------------------------------


def test_optimal_weights_sum_to_one_and_follow_the_spectra(spectra60):
    f = np.concatenate([[0.0], np.geomspace(0.005, 49.0, 400)])
    w = optimal_weights(spectra60, f)
    assert np.allclose(w.kin + w.cp + w.acc_position, 1.0, rtol=0, atol=1e-9)
    for part in (w.kin, w.cp, w.acc_position):
        assert np.all(part >= -1e-12) and np.all(part <= 1 + 1e-12)
    # DC: cp horizontally, kin vertically, never the acceleration
    assert np.allclose(w.cp[0], [1, 1, 0]) and np.allclose(w.kin[0], [0, 0, 1])
    assert np.all(w.acc_position[0] == 0)
    # the acceleration's weight vanishes at least like f² towards DC (f⁴ horizontally,
    # where kin's prior error is not the only one growing) ...
    low = (f > 0) & (f < 0.01)
    ratio = w.acc_position[low] / (f[low, None] / 0.01) ** 2
    assert np.all(ratio[0] <= 1.5 * ratio[-1] + 1e-15)  # W_A / f² stays bounded towards DC
    # ... and takes the soft-tissue band, where acc's error is 100x below kin's
    soft = (f > 1.0) & (f < 2.5)
    assert np.all(w.acc_position[soft] > 0.9)
    # cp's 5 mm white error is far worse than kin's 0.2 mm above the soft-tissue band
    high = f > 8.0
    assert np.all(w.cp[high][:, :2] < 0.2)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-12, -3), min_size=9, max_size=9),
    st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
)
def test_weights_of_any_spectra_sum_to_one(logs, slope):
    """For arbitrary (positive) spectra the weights are complementary to 1e-9 and in [0, 1]."""
    centres = np.geomspace(0.1, 40, 12)
    shape = (len(centres), 3)
    base = np.array(logs).reshape(3, 3)

    def make(row, tilt):
        return (10.0**row)[None, :] * (centres[:, None] ** tilt)

    spectra = ErrorSpectra(
        freqs_hz=centres,
        kin=make(base[0], -slope[0]),
        cp=np.concatenate([make(base[1], slope[1])[:, :2], np.full((shape[0], 1), np.nan)], 1),
        acc=make(base[2], slope[2]),
        bins=np.full(len(centres), 10.0),
        frame=np.eye(3),
        axes=("x", "y", "z"),
        fs_hz=FS,
        duration_s=60.0,
        observed_d1=np.zeros(shape),
        observed_d2=np.zeros(shape),
    )
    f = np.concatenate([[0.0], np.geomspace(1e-3, 49.9, 200)])
    w = optimal_weights(spectra, f)
    total = w.kin + w.cp + w.acc_position
    assert np.allclose(total, 1.0, rtol=0, atol=1e-9)
    assert np.all(w.cp[:, 2] == 0)
    assert np.all((w.acc_position >= 0) & (w.acc_position <= 1))


def test_effective_crossovers_of_step_weights():
    f = np.linspace(0, 10, 1001)
    acc = np.where(f >= 0.7, 0.9, 0.0)[:, None] * np.ones(3)
    cp = np.where(f <= 0.15, 0.8, 0.0)[:, None] * np.ones(3)
    cp[:, 2] = 0.0
    weights = FusionWeights(f, 1 - acc - cp, cp, acc)
    crossovers = effective_crossovers(weights)
    assert np.allclose(crossovers[:, 0], 0.7)
    assert np.allclose(crossovers[:2, 1], 0.15)
    assert np.isnan(crossovers[2, 1])


def test_worse_acceleration_moves_f1_up(trial60):
    """A law of the crossover choice: a noisier acceleration is trusted from higher up."""
    _, kin, acc, cp, _ = trial60
    rng = np.random.default_rng(5)
    noisy = acc + 0.3 * rng.standard_normal(acc.shape)
    quiet, _ = choose_crossovers(estimate_error_spectra(kin, acc, cp, FS))
    loud, _ = choose_crossovers(estimate_error_spectra(kin, noisy, cp, FS))
    assert np.all(loud[:, 0] > quiet[:, 0])


# ----------------------------------------------------------------------------------------------
# fusion
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("strategy", ["optimal", "paper", "prior", "fixed"])
def test_true_com_passes(strategy):
    """kin = cp = c: the fused CoM is c. Exactly (1e-10 m) for the optimal weights with acc =
    D² c; for the paper filter with the analytic c'' within its discretisation bound
    (ComplementaryDesign.discretisation_error, zero-phase) away from the ends. The spectra of
    error-free signals are degenerate (floors only): the choice must still be sane."""
    from comfusion.fusion import ComplementaryDesign

    c, cdd = walking_com(FS, 12.0)
    if strategy == "optimal":
        acc = np.empty_like(c)
        acc[1:-1] = second_difference(c, FS)[1:-1]
        acc[0], acc[-1] = acc[1], acc[-2]
    else:
        acc = cdd
    result = fuse_auto(c, acc, c, FS, strategy=strategy)
    assert result.strategy == strategy
    if strategy == "optimal":
        assert np.max(np.abs(result.com - c)) < 1e-10
    else:
        for axis in range(3):
            f1 = result.crossovers_hz[axis, 0]
            design = ComplementaryDesign(f1, f1 / 10.0, FS)
            tones = {0: [(0.9, 0.004), (1.8, 0.01)], 1: [(0.9, 0.03), (2.7, 0.003)],
                     2: [(1.8, 0.025), (3.6, 0.004)]}[axis]  # fmt: skip
            bound = sum(
                amp * design.discretisation_error(np.array([f]), "zero-phase")[0]
                for f, amp in tones
            )
            inside = np.abs(result.com[200:-200, axis] - c[200:-200, axis])
            assert inside.max() <= 1.05 * bound + 1e-9
    assert np.allclose(result.kin_part + result.acc_part + result.cp_part, result.com, atol=1e-12)


def test_fuse_with_weights_passes_the_true_com_for_any_weights():
    c, _ = walking_com(FS, 7.3)
    acc = np.empty_like(c)
    acc[1:-1] = second_difference(c, FS)[1:-1]
    acc[0], acc[-1] = acc[1], acc[-2]

    def arbitrary(f):
        a = (f[:, None] / 0.4) ** 4 / (1 + (f[:, None] / 0.4) ** 4) * np.ones(3)
        p = 0.5 * (1 - a) * np.cos(f[:, None]) ** 2
        return 1 - a - p, p, a

    parts = fuse_with_weights(c, acc, c, FS, arbitrary)
    assert np.max(np.abs(sum(parts) - c)) < 1e-10


def test_ends_have_no_transient(trial60):
    """Optimal weights (mirror extension, DCT): the fused error in the first and last second
    is of the size of the error inside; the paper filter's ends (its own polynomial fits) are
    at least no worse than kin's."""
    c, kin, acc, cp, _ = trial60
    bias = np.array([0.01, -0.008, 0.015])
    kin, cp = kin + bias, cp + bias * [0, 0, 1]  # cp is kin along up
    for strategy in ("optimal", "paper"):
        error = fuse_auto(kin, acc, cp, FS, strategy=strategy).com - c
        error[:, 2] -= 0.015  # the vertical bias is not observable
        inside = np.sqrt(np.mean(error[500:-500] ** 2, axis=0))
        for ends in (slice(0, 100), slice(-100, None)):
            rms = np.sqrt(np.mean(error[ends] ** 2, axis=0))
            if strategy == "optimal":
                assert np.all(rms < 3.0 * inside + 5e-4), (strategy, rms, inside)
            else:
                kin_rms = np.sqrt(np.mean((kin - c - bias)[ends] ** 2, axis=0))
                assert np.all(rms < kin_rms), (strategy, rms, kin_rms)


def test_auto_beats_the_fixed_filter_on_soft_tissue(trial60):
    c, kin, acc, cp, _ = trial60
    fixed = fuse_auto(kin, acc, cp, FS, strategy="fixed")
    auto = fuse_auto(kin, acc, cp, FS)
    rms = {
        name: np.sqrt(np.mean((r.com - c)[200:-200] ** 2, axis=0))
        for name, r in (("fixed", fixed), ("auto", auto))
    }
    assert auto.strategy == "paper"
    assert np.all(rms["auto"] < 0.5 * rms["fixed"])
    # f1 goes down into the soft-tissue band's lower edge
    assert np.all(auto.crossovers_hz[:, 0] < 1.0)
    assert np.isfinite(auto.expected_rms_m).all()


def test_outside_usable_frames_is_kin_and_short_data_takes_the_prior(trial60):
    _, kin, acc, cp, _ = trial60
    n = 900
    usable = np.zeros(n, bool)
    usable[300:500] = True  # 2 s: too little for spectra
    result = fuse_auto(kin[:n], acc[:n], cp[:n], FS, usable)
    assert result.strategy == "prior"
    assert np.allclose(result.crossovers_hz[:, 0], 1.0)
    assert np.array_equal(result.com[~usable], kin[:n][~usable])
    assert any("too little" in note for note in result.notes)


def test_fixed_strategy_is_the_paper_filter(trial60):
    from comfusion.fusion import fuse_zero_phase

    _, kin, acc, cp, _ = trial60
    result = fuse_auto(kin, acc, cp, FS, strategy="fixed", f1=3.0, f2=0.3)
    reference = fuse_zero_phase(kin, acc, cp, FS, f1=3.0, f2=0.3)
    assert np.allclose(result.com, reference.com, atol=1e-12)
    assert result.spectra is None


def test_causal_mode_runs_the_causal_filter(trial60):
    from comfusion.fusion import fuse_causal

    _, kin, acc, cp, _ = trial60
    result = fuse_auto(kin, acc, cp, FS, mode="causal")
    assert result.strategy == "paper"
    for axis in range(2):
        f1, f2 = result.crossovers_hz[axis]
        reference = fuse_causal(kin[:, axis], acc[:, axis], cp[:, axis], FS, f1, f2)
        assert np.allclose(result.com[:, axis], reference.com, atol=1e-12)


def test_down_pointing_up_gives_the_same_fusion(trial60):
    """Flipping the lab's vertical axis (up = -z) flips the result and nothing else."""
    _, kin, acc, cp, _ = trial60
    flip = np.array([1.0, 1.0, -1.0])
    ref = fuse_auto(kin, acc, cp, FS)
    flipped = fuse_auto(kin * flip, acc * flip, cp * flip, FS, up=(0, 0, -1))
    assert flipped.axes == ("x", "y", "-z")
    assert np.allclose(flipped.com * flip, ref.com, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# vertical bias
# ----------------------------------------------------------------------------------------------


def tilted_trial(bias: float, momentum_error: float, seed: int = 0):
    """A CoM whose contact force tilts (horizontal CoM oscillation), kin biased by ``bias``
    along z, and cp the central axis at kin's height plus a horizontal error (m) that is
    either random (momentum_error > 0) or locked to the tilt (momentum_error < 0)."""
    rng = np.random.default_rng(seed)
    c, cdd = walking_com(FS, 30.0)
    kin = c + np.array([0.0, 0.0, bias]) + 0.0005 * rng.standard_normal(c.shape)
    specific = cdd + np.array([0.0, 0.0, GRAVITY])
    tilt = specific[:, :2] / specific[:, 2:]
    cp = c.copy()
    cp[:, :2] += (kin[:, 2] - c[:, 2])[:, None] * tilt
    cp[:, 2] = kin[:, 2]  # the central axis is taken at the height of kin
    if momentum_error > 0:
        cp[:, :2] += momentum_error * rng.standard_normal((len(c), 2))
    else:
        cp[:, :2] += -momentum_error * tilt / np.std(tilt, axis=0)
    return c, kin, cdd, cp


def test_vertical_bias_is_found_when_the_axis_error_is_random():
    c, kin, acc, cp = tilted_trial(bias=0.02, momentum_error=0.002)
    # com = kin: its vertical error is the bias
    estimate = estimate_vertical_bias(kin, kin, acc, cp, FS)
    assert estimate.value_m == pytest.approx(0.02, abs=4 * estimate.standard_error_m)
    assert estimate.standard_error_m < 0.005
    assert estimate.applied_m == estimate.value_m
    result = fuse_auto(kin, acc, cp, FS, bias=True)
    assert result.bias is not None and result.bias.applied_m != 0.0
    assert abs(np.mean(result.com[:, 2] - c[:, 2])) < abs(np.mean(kin[:, 2] - c[:, 2]))


def test_a_tilt_locked_momentum_error_fools_the_bias_estimate():
    """The risk: a cp error proportional to the tilt is indistinguishable from a bias, and the
    standard error does not see it (so the estimator is not applied by default)."""
    _, kin, acc, cp = tilted_trial(bias=0.0, momentum_error=-0.01)
    estimate = estimate_vertical_bias(kin, kin, acc, cp, FS)
    assert abs(estimate.value_m) > 10 * estimate.standard_error_m
    assert abs(estimate.value_m) > 0.05  # far beyond the truth (0) ...
    assert estimate.applied_m == 0.0  # ... and refused as implausible


def test_no_tilt_no_bias_estimate():
    c, kin, acc, cp = tilted_trial(bias=0.02, momentum_error=0.002)
    estimate = estimate_vertical_bias(kin, kin, acc, cp, FS, usable=np.zeros(len(c), bool))
    assert np.isnan(estimate.value_m) and estimate.applied_m == 0.0


# ----------------------------------------------------------------------------------------------
# a real trial (../shared/data)
# ----------------------------------------------------------------------------------------------


@pytest.mark.shared
def test_real_walk_is_more_dynamically_consistent_with_auto():
    path = SHARED / "data" / "bzoo_HC030A05_walk.c3d"
    if not path.exists():
        pytest.skip("../shared/data is absent (real trials from other labs)")
    from comfusion.pipeline import FusionInputs, Options, estimate, hand_over
    from comfusion.study import dynamic_consistency

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        est = estimate(path, Options(method="kinematic"))
    fs = est.point_rate_hz
    inputs = FusionInputs.from_estimate(est)
    scores = {}
    for strategy in ("fixed", "auto"):
        fused = fuse_auto(
            inputs.kin, inputs.acc, inputs.cp, fs, inputs.usable, (0, 0, 1), strategy=strategy
        ).com
        com = hand_over(fused, inputs, causal=False)
        scores[strategy] = dynamic_consistency(
            com[:, 2], est.grf[:, 2], est.mass_kg, fs, est.wrench_complete
        )
    assert scores["auto"][0] >= 0.99
    assert scores["auto"][0] > scores["fixed"][0]
    assert scores["auto"][1] < scores["fixed"][1]


def test_a_run_shorter_than_a_stride_takes_no_cp(trial60):
    """cp's error is locked to the gait cycle: a usable run of 0.4 s between unusable frames
    cannot average it, so there the fused CoM takes its low band from kin (no worse than kin),
    while the long run keeps cp (better than kin)."""
    c, kin, acc, cp, _ = trial60
    n = len(c)
    t = np.arange(n) / FS
    cp = cp.copy()
    cp[:, :2] += 0.06 * np.sin(2 * np.pi * 1.8 * t)[:, None]  # a step-frequency cp error
    usable = np.zeros(n, bool)
    usable[: 40 * 100] = True
    short = slice(50 * 100, 50 * 100 + 40)
    usable[short] = True
    result = fuse_auto(kin, acc, cp, FS, usable, strategy="paper")
    assert result.strategy == "paper"
    kin_error = np.abs(kin[short, :2] - c[short, :2]).max()
    assert np.abs(result.com[short, :2] - c[short, :2]).max() <= kin_error + 0.002
    np.testing.assert_array_equal(result.cp_part[short], 0.0)
    assert np.abs(result.cp_part[: 40 * 100]).max() > 0.1  # cp owns the long run's low band
