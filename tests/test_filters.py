"""Tests of comfusion.fusion.design and .complementary: design identities, unit gain, bands, ends,
streaming."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion import (
    ComplementaryDesign,
    ComplementaryFilter,
    InitialCondition,
    estimate_initial_condition,
    fuse_causal,
    fuse_zero_phase,
)
from comfusion.fusion.complementary import _warn_if_negative

FUSERS = [fuse_causal, fuse_zero_phase]


def tones(fs, duration, freqs, amps, phases, ramp=(0.0, 0.0)):
    """Ramp plus sinusoids: (t, c, c'') with c in m, c'' exact in m/s²."""
    t = np.arange(round(duration * fs)) / fs
    c = ramp[0] + ramp[1] * t
    cdd = np.zeros_like(t)
    for f, a, p in zip(freqs, amps, phases, strict=True):
        w = 2 * np.pi * f
        c = c + a * np.sin(w * t + p)
        cdd = cdd - w**2 * a * np.sin(w * t + p)
    return t, c, cdd


def gait(fs, duration, seed):
    """Gait-like CoM (walking 1.3 m/s, sway, bounce) and noisy kin, acc, cp of shape (n, 3).

    kin: 1 cm-level bias + 1 mm white noise; acc: bias + 0.1 m/s² white noise; cp: 5 mm of
    band-limited (1-3 Hz, 'gesticulation') error + 2 mm white noise.
    """
    rng = np.random.default_rng(seed)
    axes = [
        ((0.2, 1.3), [0.9, 1.8], [0.004, 0.01], [0.3, 1.0]),
        ((0.1, 0.0), [0.9, 2.7], [0.03, 0.003], [0.2, 0.5]),
        ((0.95, 0.0), [1.8, 3.6], [0.025, 0.004], [0.7, 0.1]),
    ]
    cols = [tones(fs, duration, f, a, p, ramp) for ramp, f, a, p in axes]
    c = np.stack([col[1] for col in cols], axis=1)
    cdd = np.stack([col[2] for col in cols], axis=1)
    n = c.shape[0]
    kin = c + np.array([0.01, -0.005, 0.015]) + 0.001 * rng.standard_normal((n, 3))
    acc = cdd + np.array([0.02, 0.0, 0.08]) + 0.1 * rng.standard_normal((n, 3))
    b, a = signal.butter(2, [1.0, 3.0], "bandpass", fs=fs)
    gest = signal.lfilter(b, a, rng.standard_normal((n + 500, 3)), axis=0)[500:]
    cp = c + 0.005 * gest / gest.std(axis=0) + 0.002 * rng.standard_normal((n, 3))
    return c, kin, acc, cp


design_params = st.tuples(
    st.floats(0.5, 20.0),  # f1
    st.floats(0.02, 0.95),  # f2 / f1
    st.floats(2.5, 200.0),  # fs / f1
).map(lambda p: (p[0], p[0] * p[1], p[0] * p[2]))


# ---------------------------------------------------------------------------------------------
# design
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("f1", "f2", "fs"),
    [(4.0, 0.0, 100.0), (4.0, 4.0, 100.0), (4.0, 5.0, 100.0), (50.0, 0.4, 100.0), (-1, 0.4, 100)],
)
def test_invalid_design_raises(f1, f2, fs):
    with pytest.raises(ComfusionError):
        ComplementaryDesign(f1, f2, fs)


def test_nan_design_raises():
    with pytest.raises(ComfusionError, match="finite"):
        ComplementaryDesign(float("nan"), 0.4, 100.0)


def _identity_error(design: ComplementaryDesign) -> float:
    freqs = np.linspace(0.0, 0.999 * design.fs_hz / 2, 20001)
    r = design.frequency_response(freqs)
    return float(np.max(np.abs(r.h1 + r.d**2 * r.h2 + r.h3 - 1.0)))


@pytest.mark.parametrize(
    ("f1", "f2", "fs"), [(4.0, 0.4, 100.0), (4.0, 0.4, 1000.0), (10.0, 9.5, 30.0), (1.0, 0.02, 5e3)]
)
def test_discrete_set_is_complementary(f1, f2, fs):
    assert _identity_error(ComplementaryDesign(f1, f2, fs)) < 1e-9


@settings(max_examples=40, deadline=None)
@given(design_params)
def test_discrete_set_is_complementary_for_any_design(params):
    assert _identity_error(ComplementaryDesign(*params)) < 1e-9


@settings(max_examples=40, deadline=None)
@given(design_params)
def test_zero_phase_weights_sum_to_one_and_match_squared_filters(params):
    design = ComplementaryDesign(*params)
    freqs = np.linspace(0.0, 0.999 * design.fs_hz / 2, 4001)
    w = design.zero_phase_weights(freqs)
    r = design.frequency_response(freqs)
    assert np.max(np.abs(w.kin + w.acc_position + w.cp - 1)) < 1e-9
    # the acc weight is -|D H2|², and D² times it is the position weight |D² H2|²
    np.testing.assert_allclose(w.acc, -(np.abs(r.d * r.h2) ** 2), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(w.acc_position, np.abs(r.d**2 * r.h2) ** 2, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(w.cp, np.abs(r.h3) ** 2, rtol=1e-9, atol=1e-15)
    assert np.all(w.kin > -1e-9)  # provably >= 0 for f2 < f1


def test_discrete_responses_are_the_warped_continuous_ones():
    design = ComplementaryDesign(4.0, 0.4, 100.0)
    freqs = np.array([0.1, 0.4, 1.0, 4.0, 10.0, 30.0])
    warped = 2 * 100.0 * np.tan(np.pi * freqs / 100.0)
    s = 1j * warped
    t1, t2 = design.tau1_s, design.tau2_s
    r = design.frequency_response(freqs)
    np.testing.assert_allclose(r.d, s, rtol=1e-12)
    np.testing.assert_allclose(r.h2, t1**2 / (1 + s * t1) ** 2, rtol=1e-10)
    np.testing.assert_allclose(r.h3, 1 / (1 + s * t2) ** 2, rtol=1e-10)
    h1 = 1 - (s * t1) ** 2 / (1 + s * t1) ** 2 - 1 / (1 + s * t2) ** 2
    np.testing.assert_allclose(r.h1, h1, rtol=1e-9)


def test_filter_outputs_agree():
    design = ComplementaryDesign(4.0, 0.4, 200.0)
    freqs = np.array([0.05, 0.5, 2.0, 7.0, 40.0])
    for name in ("h1", "h2", "h3", "d2h2", "dh2"):
        get = getattr(design, name)
        h_ba = signal.freqz(*get("ba"), worN=freqs, fs=200.0)[1]
        h_sos = signal.sosfreqz(get("sos"), worN=freqs, fs=200.0)[1]
        h_zpk = signal.freqz_zpk(*get("zpk"), worN=freqs, fs=200.0)[1]
        np.testing.assert_allclose(h_ba, h_zpk, rtol=1e-9)
        np.testing.assert_allclose(h_sos, h_zpk, rtol=1e-9)
    b, a = design.differentiator()
    assert np.allclose(b, [400.0, -400.0]) and np.allclose(a, [1.0, 1.0])


def test_bands_of_the_design():
    design = ComplementaryDesign(4.0, 0.4, 100.0)
    freqs = np.geomspace(0.005, 45.0, 400)
    r = design.frequency_response(freqs)
    h1, hacc, h3 = np.abs(r.h1), np.abs(r.d**2 * r.h2), np.abs(r.h3)
    assert h3[0] > 0.999 and h3[-1] < 1e-3 and np.all(np.diff(h3) < 0)  # low-pass
    assert hacc[0] < 1e-5 and hacc[-1] > 0.98 and np.all(np.diff(hacc) > 0)  # high-pass
    peak = freqs[np.argmax(h1)]
    assert 0.4 < peak < 4.0 and h1[0] < 0.05 and h1[-1] < 0.05  # band-pass in [f2, f1]


def test_negative_kin_weight_warns():
    class Unchecked(ComplementaryDesign):
        def __post_init__(self):  # let f2 > f1 through, to reach the zero-phase check
            pass

    with pytest.warns(DataWarning, match="negative"):
        _warn_if_negative(Unchecked(0.4, 4.0, 100.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _warn_if_negative(ComplementaryDesign(4.0, 3.99, 100.0))


# ---------------------------------------------------------------------------------------------
# what the applied filters do
# ---------------------------------------------------------------------------------------------


def _impulse_spectra(fuse, fs, f1, f2, n):
    """Centred DFT of the response of each input path to a unit impulse at n // 2."""
    zero, impulse = np.zeros(n), np.zeros(n)
    impulse[n // 2] = 1.0
    kw = {"initial": InitialCondition(0.0, 0.0, 0.0)} if fuse is fuse_causal else {}
    paths = [(impulse, zero, zero), (zero, impulse, zero), (zero, zero, impulse)]
    outs = [fuse(*p, fs, f1, f2, **kw).com for p in paths]
    freqs = np.arange(n // 2) * fs / n
    centre = np.exp(2j * np.pi * np.arange(n // 2) * (n // 2) / n)
    return freqs, [np.fft.rfft(o)[: n // 2] * centre for o in outs]


short_memory_designs = st.tuples(
    st.floats(1.0, 10.0),  # f1
    st.floats(0.05, 0.9),  # f2 / f1
    st.floats(5.0, 50.0),  # fs / f1
).map(lambda p: (p[0], p[0] * p[1], p[0] * p[2]))


@settings(max_examples=15, deadline=None)
@given(short_memory_designs)
def test_applied_zero_phase_weights(params):
    f1, f2, fs = params
    design = ComplementaryDesign(f1, f2, fs)
    n = 2 ** int(np.ceil(np.log2(120 * design.tau2_s * fs)))  # impulse responses die out
    freqs, (k, a, c) = _impulse_spectra(fuse_zero_phase, fs, f1, f2, n)
    w = design.zero_phase_weights(freqs)
    for measured in (k, a, c):
        assert np.max(np.abs(measured.imag)) < 1e-9  # zero phase
    np.testing.assert_allclose(k.real, w.kin, atol=1e-9)
    np.testing.assert_allclose(a.real, w.acc, atol=1e-12)
    np.testing.assert_allclose(c.real, w.cp, atol=1e-9)
    d = design.frequency_response(freqs).d
    inner = freqs < 0.9 * fs / 2  # D² grows without bound towards Nyquist
    assert np.max(np.abs(k + d**2 * a + c - 1)[inner]) < 1e-9


@settings(max_examples=15, deadline=None)
@given(short_memory_designs)
def test_applied_causal_filters(params):
    f1, f2, fs = params
    design = ComplementaryDesign(f1, f2, fs)
    n = 2 ** int(np.ceil(np.log2(120 * design.tau2_s * fs)))
    freqs, (k, a, c) = _impulse_spectra(fuse_causal, fs, f1, f2, n)
    r = design.frequency_response(freqs)
    np.testing.assert_allclose(k, r.h1, atol=1e-9)
    np.testing.assert_allclose(a, r.h2, atol=1e-12)
    np.testing.assert_allclose(c, r.h3, atol=1e-9)
    inner = freqs < 0.9 * fs / 2
    assert np.max(np.abs(k + r.d**2 * a + c - 1)[inner]) < 1e-9


@pytest.mark.parametrize("fuse", FUSERS)
def test_contributions_lie_in_their_bands(fuse):
    fs = 400.0
    design = ComplementaryDesign(4.0, 0.4, fs)
    for f in (0.02, 1.2, 30.0):
        t, c, cdd = tones(fs, 120.0 if f < 0.1 else 30.0, [f], [0.01], [0.3])
        r = fuse(c, cdd, c, fs)
        mid = slice(t.size // 3, 2 * t.size // 3)
        gains = {
            name: np.max(np.abs(getattr(r, name)[mid])) / 0.01
            for name in ("kin_part", "acc_part", "cp_part")
        }
        if f < 0.1:  # low band: cp
            assert gains["cp_part"] > 0.98 and gains["kin_part"] < 0.15
            assert gains["acc_part"] < 1e-3
        elif f > 10:  # high band: acc
            assert gains["acc_part"] > 0.9 and gains["cp_part"] < 1e-3
            assert gains["kin_part"] < gains["acc_part"] / 3
        else:  # middle band: kin dominates
            assert gains["kin_part"] > max(gains["cp_part"], gains["acc_part"])
        # and each equals its designed gain
        resp = design.frequency_response(np.array([f]))
        w2 = (2 * np.pi * f) ** 2  # acc is the analytic c'' = -w² c
        if fuse is fuse_causal:
            expect = [abs(resp.h1[0]), w2 * abs(resp.h2[0]), abs(resp.h3[0])]
        else:
            w = design.zero_phase_weights(np.array([f]))
            expect = [abs(w.kin[0]), -w2 * w.acc[0], w.cp[0]]
        got = [gains["kin_part"], gains["acc_part"], gains["cp_part"]]
        np.testing.assert_allclose(got, expect, rtol=0.03, atol=2e-4)


def _psd(x, fs):
    inner = x[round(10 * fs) : -round(10 * fs)]  # the ends are tested on their own
    return signal.welch(inner, fs=fs, nperseg=8192)


@pytest.mark.parametrize("fuse", FUSERS)
def test_noise_in_one_input_is_attenuated_where_that_input_is_untrusted(fuse):
    """White noise in one input only: the fused error's PSD over the input's is the squared
    magnitude of that input's weight, small where the input is untrusted."""
    fs, n = 100.0, 62000
    design = ComplementaryDesign(4.0, 0.4, fs)
    noise = np.random.default_rng(3).standard_normal(n)
    zero = np.zeros(n)
    f, p_in = _psd(noise, fs)
    f = f[:-1]  # the weights are defined below Nyquist
    if fuse is fuse_causal:
        r = design.frequency_response(f)
        weight = {"kin": np.abs(r.h1) ** 2, "acc": np.abs(r.h2) ** 2, "cp": np.abs(r.h3) ** 2}
    else:
        w = design.zero_phase_weights(f)
        weight = {"kin": w.kin**2, "acc": w.acc**2, "cp": w.cp**2}
    untrusted = {
        "kin": [(0.005, 0.06), (16.0, 49.0)],  # below f2, above f1
        "cp": [(1.6, 49.0)],  # above f2
        "acc": [(0.005, 1.0)],  # below f1, where its double integral drifts
    }
    for name, bands in untrusted.items():
        inputs = {"kin": zero, "acc": zero, "cp": zero, name: noise}
        _, p_out = _psd(fuse(inputs["kin"], inputs["acc"], inputs["cp"], fs).com, fs)
        ratio = p_out[:-1] / p_in[:-1]
        for lo, hi in bands:
            sel = (f >= lo) & (f <= hi)
            if name == "acc":  # compared with the naive double integral of acc, PSD / w⁴
                assert np.mean(ratio[sel] * (2 * np.pi * f[sel]) ** 4) < 0.07
            else:
                assert np.mean(ratio[sel]) < 0.07
            if lo > 0.5:  # away from DC, where Welch's leakage is negligible: as designed
                assert np.mean(ratio[sel]) == pytest.approx(np.mean(weight[name][sel]), rel=0.05)
        if name == "kin":  # ... and kin is passed in its own band
            sel = (f >= 0.8) & (f <= 2.0)
            assert np.mean(ratio[sel]) == pytest.approx(np.mean(weight["kin"][sel]), rel=0.05)
            assert np.mean(ratio[sel]) > 0.5


# ---------------------------------------------------------------------------------------------
# unit gain and the discretisation bound
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["causal", "zero-phase"])
@pytest.mark.parametrize("fs", [100.0, 200.0, 1000.0])
def test_single_sinusoid_error_equals_derived_bound(fs, mode):
    fuse = fuse_causal if mode == "causal" else fuse_zero_phase
    design = ComplementaryDesign(4.0, 0.4, fs)
    f = 6.0
    _, c, cdd = tones(fs, 12.0, [f], [0.02], [0.4])
    err = fuse(c, cdd, c, fs).com - c
    mid = slice(round(4 * fs), round(8 * fs))
    bound = 0.02 * design.discretisation_error(np.array([f]), mode)[0]
    measured = np.max(np.abs(err[mid]))
    assert 0.97 * bound <= measured <= 1.01 * bound + 1e-12


@pytest.mark.parametrize("mode", ["causal", "zero-phase"])
@pytest.mark.parametrize("fs", [100.0, 200.0, 1000.0])
def test_true_com_passes_with_unit_gain_and_zero_phase(fs, mode):
    fuse = fuse_causal if mode == "causal" else fuse_zero_phase
    design = ComplementaryDesign(4.0, 0.4, fs)
    freqs = [0.1, 0.45, 1.1, 2.3, 4.0, 8.0]
    amps = [0.05, 0.03, 0.02, 0.005, 0.002, 0.001]
    _, c, cdd = tones(fs, 24.0, freqs, amps, [0.1, 1.0, 2.0, 0.5, 1.5, 2.5], ramp=(0.3, 1.3))
    com = fuse(c, cdd, c, fs).com
    bound = float(np.sum(np.array(amps) * design.discretisation_error(np.array(freqs), mode)))
    steady = slice(round(3 * fs), round(21 * fs))
    assert np.max(np.abs(com - c)[steady]) <= 1.01 * bound
    # the start (and for zero phase the end) add at most a small fraction of the bound
    assert np.max(np.abs(com - c)) <= 3.0 * bound
    # zero phase: no lag between com and c at the dominant components
    lag = np.argmax(
        signal.correlate(com[steady] - com[steady].mean(), c[steady] - c[steady].mean())
    )
    assert lag == steady.stop - steady.start - 1


@pytest.mark.parametrize("fuse", FUSERS)
def test_quadratic_passes_exactly_from_the_first_sample(fuse):
    fs = 120.0
    t = np.arange(300) / fs
    c = np.stack([0.3 + 1.3 * t + 0.2 * t**2, -0.1 + 0.05 * t - 0.3 * t**2], axis=1)
    acc = np.broadcast_to([0.4, -0.6], c.shape)
    r = fuse(c, acc, c, fs)
    np.testing.assert_allclose(r.com, c, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# ends: start-up of the causal filter, both ends of the zero-phase one
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("fs", [100.0, 500.0])
def test_causal_start_up_transient_below_noise(fs):
    """Started from the data at t = 20 s vs. running since t = 0: the first second agrees
    to within the noise, and the error there is no larger than in steady operation."""
    c, kin, acc, cp = gait(fs, 32.0, seed=11)
    s = round(20 * fs)
    long_run = fuse_causal(kin, acc, cp, fs).com
    started = fuse_causal(kin[s:], acc[s:], cp[s:], fs).com
    first = slice(0, round(fs))
    transient = np.max(np.abs(started - long_run[s:])[first])
    steady_err = np.max(np.abs(long_run - c)[round(5 * fs) : s])
    assert transient < 0.0015  # 1.5 sigma of the kin noise
    assert np.max(np.abs(started - c[s:])[first]) < 1.5 * steady_err


@pytest.mark.parametrize("fs", [100.0, 500.0])
def test_zero_phase_ends_have_no_transient(fs):
    """Ramp + sinusoid + noise: the error in the first and last second is no larger than in
    the middle, and agrees with a longer record's to within the noise."""
    rng = np.random.default_rng(5)
    t, c, cdd = tones(fs, 30.0, [1.0, 0.3], [0.02, 0.01], [0.3, 1.1], ramp=(0.5, 1.3))
    n = t.size
    kin = c + 0.001 * rng.standard_normal(n)
    acc = cdd + 0.1 * rng.standard_normal(n)
    cp = c + 0.003 * rng.standard_normal(n)
    s, e = round(10 * fs), round(20 * fs)
    long_run = fuse_zero_phase(kin, acc, cp, fs).com[s:e]
    r = fuse_zero_phase(kin[s:e], acc[s:e], cp[s:e], fs).com
    err = r - c[s:e]
    sec = round(fs)
    middle = np.max(np.abs(err[3 * sec : -3 * sec]))
    for end in (slice(0, sec), slice(-sec, None)):
        assert np.max(np.abs(err[end])) < 1.5 * middle
        assert np.max(np.abs(r - long_run)[end]) < 0.001  # sigma of the kin noise


def test_zero_phase_ends_on_gait_like_signals():
    fs = 100.0
    _, kin, acc, cp = gait(fs, 50.0, seed=4)
    s, e = round(20 * fs), round(30 * fs)
    long_run = fuse_zero_phase(kin, acc, cp, fs).com[s:e]
    r = fuse_zero_phase(kin[s:e], acc[s:e], cp[s:e], fs).com
    for end in (slice(0, 100), slice(-100, None)):
        assert np.max(np.abs(r - long_run)[end]) < 0.0015


# ---------------------------------------------------------------------------------------------
# streaming
# ---------------------------------------------------------------------------------------------


_STREAM_DATA = gait(100.0, 6.0, seed=2)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(1, 120), min_size=1, max_size=40), st.booleans())
def test_streaming_equals_batch_under_any_chunking(sizes, one_channel):
    _, kin, acc, cp = _STREAM_DATA
    if one_channel:
        kin, acc, cp = kin[:, 2], acc[:, 2], cp[:, 2]
    fs = 100.0
    batch = fuse_causal(kin, acc, cp, fs)
    stream = ComplementaryFilter(ComplementaryDesign(4.0, 0.4, fs))
    stream.initialize(kin, acc, cp)
    bounds = np.cumsum([0, *sizes])
    bounds = bounds[bounds < kin.shape[0]].tolist() + [kin.shape[0]]
    parts = []
    for lo, hi in itertools.pairwise(bounds):
        if hi - lo == 1 and lo % 2:  # also feed single samples, without the time axis
            out = stream.update(kin[lo], acc[lo], cp[lo])
            parts.append(out.com[None])
        else:
            parts.append(stream.update(kin[lo:hi], acc[lo:hi], cp[lo:hi]).com)
    np.testing.assert_allclose(np.concatenate(parts), batch.com, rtol=0, atol=1e-12)


def test_streaming_from_an_explicit_initial_condition():
    fs = 100.0
    t = np.arange(200) / fs
    c = np.stack([1.0 + 1.3 * t + 0.1 * t**2, 0.9 - 0.2 * t**2], axis=1)
    acc = np.broadcast_to([0.2, -0.4], c.shape)
    initial = InitialCondition(position=[1.0, 0.9], velocity=[1.3, 0.0], acceleration=[0.2, -0.4])
    stream = ComplementaryFilter(ComplementaryDesign(4.0, 0.4, fs), initial)
    assert stream.channels == (2,)
    out = np.stack([stream.update(k, a, p).com for k, a, p in zip(c, acc, c, strict=True)])
    np.testing.assert_allclose(out, c, atol=1e-11)


def test_update_before_initialisation_and_wrong_shape():
    stream = ComplementaryFilter(ComplementaryDesign(4.0, 0.4, 100.0))
    with pytest.raises(ComfusionError, match="initialise"):
        stream.update(np.zeros(3), np.zeros(3), np.zeros(3))
    stream.set_initial_condition(InitialCondition(np.zeros(3), np.zeros(3), np.zeros(3)))
    with pytest.raises(ComfusionError, match="shape"):
        stream.update(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ComfusionError, match="NaN"):
        stream.update(np.array([0.0, np.nan, 0.0]), np.zeros(3), np.zeros(3))


# ---------------------------------------------------------------------------------------------
# inputs, shapes, results
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("fuse", FUSERS)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_raises(fuse, bad):
    _, kin, acc, cp = gait(100.0, 2.0, seed=0)
    acc = acc.copy()
    acc[17, 1] = bad
    with pytest.raises(ComfusionError, match="acc has 1 NaN/inf"):
        fuse(kin, acc, cp, 100.0)


@pytest.mark.parametrize("fuse", FUSERS)
def test_too_short_input_says_how_many_samples(fuse):
    x = np.zeros((8, 3))
    with pytest.raises(ComfusionError, match="need at least 10"):
        fuse(x, x, x, 100.0)


@pytest.mark.parametrize("fuse", FUSERS)
def test_mismatched_shapes_raise(fuse):
    with pytest.raises(ComfusionError, match="same shape"):
        fuse(np.zeros((100, 3)), np.zeros((100, 2)), np.zeros((100, 3)), 100.0)


@pytest.mark.parametrize("fuse", FUSERS)
def test_channels_are_independent_and_1d_matches_2d(fuse):
    _, kin, acc, cp = gait(100.0, 4.0, seed=1)
    both = fuse(kin, acc, cp, 100.0)
    assert both.com.shape == kin.shape
    for j in range(3):
        one = fuse(kin[:, j], acc[:, j], cp[:, j], 100.0)
        assert one.com.shape == (kin.shape[0],)
        for name in ("com", "kin_part", "acc_part", "cp_part"):
            np.testing.assert_allclose(getattr(one, name), getattr(both, name)[:, j], atol=1e-13)


@pytest.mark.parametrize("fuse", FUSERS)
def test_parts_sum_to_com(fuse):
    _, kin, acc, cp = gait(100.0, 4.0, seed=1)
    r = fuse(kin, acc, cp, 100.0)
    assert np.array_equal(r.kin_part + r.acc_part + r.cp_part, r.com)


def test_estimated_initial_condition_on_a_known_trajectory():
    fs = 200.0
    _, c, cdd = tones(fs, 4.0, [1.8], [0.025], [0.7], ramp=(0.95, 0.4))
    initial = estimate_initial_condition(c, cdd, c + 0.01, ComplementaryDesign(4.0, 0.4, fs))
    w = 2 * np.pi * 1.8
    # to the trapezoidal rule's error, (w T)²/12 per integration of the 2.5 cm oscillation
    assert initial.position == pytest.approx(c[0], abs=3e-5)
    assert initial.velocity == pytest.approx(0.4 + 0.025 * w * np.cos(0.7), abs=2e-3)
    assert initial.acceleration == pytest.approx(cdd[0], abs=0.05 * np.max(np.abs(cdd)))
    assert initial.cp_offset == pytest.approx(0.01, abs=1e-12)
