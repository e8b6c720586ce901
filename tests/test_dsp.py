"""comfusion._shared.dsp against its scipy oracles.

Tolerance: ``|ours - scipy| <= 1e-10 * scale``, scale the largest finite magnitude of scipy's
result (1 when that is 0), with NaN and infinities exactly where scipy has them; 1e-12 for the
filter designs and for filtfilt against sosfiltfilt. Where scipy's own lfilter is inexact (poles
near 1) ours is also checked against a long-double recursion. ``WORST`` keeps the largest relative
error seen per function in the session.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.fft
import scipy.interpolate
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion._shared import dsp

RTOL = 1e-10
REPO = Path(__file__).resolve().parents[1]
WORST: dict[str, float] = {}


def assert_matches(name, ours, ref, rtol=RTOL):
    """ours == ref to rtol of ref's scale; non-finite values identical in place and kind."""
    ours, ref = np.asarray(ours), np.asarray(ref)
    assert ours.shape == ref.shape, (name, ours.shape, ref.shape)
    for kind in (np.isnan, np.isposinf, np.isneginf):
        assert np.array_equal(kind(ours.real), kind(ref.real)), (name, kind.__name__)
        assert np.array_equal(kind(ours.imag), kind(ref.imag)), (name, kind.__name__)
    finite = np.isfinite(ref)
    if not finite.any():
        return
    scale = float(np.abs(ref[finite]).max()) or 1.0
    error = float(np.abs(ours[finite] - ref[finite]).max()) / scale
    WORST[name] = max(WORST.get(name, 0.0), error)
    assert error <= rtol, (name, error)


@st.composite
def stable_filters(draw, max_order=4):
    """(b, a): poles drawn inside the unit circle (radius <= 0.995, conjugate pairs), random zeros
    and gain, numerator of 1 .. order + 2 taps, both scaled so that a[0] != 1."""
    order = draw(st.integers(1, max_order))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    poles = []
    while len(poles) < order:
        radius = rng.uniform(0, 0.995)
        if order - len(poles) >= 2 and rng.random() < 0.6:
            poles += list(radius * np.exp(np.array([1j, -1j]) * rng.uniform(0.01, np.pi)))
        else:
            poles.append(radius * rng.choice([-1.0, 1.0]))
    a = np.real(np.poly(poles))
    b = rng.standard_normal(draw(st.integers(1, order + 2)))
    scale = rng.uniform(0.2, 5.0) * rng.choice([-1.0, 1.0])
    return b * scale, a * scale


@st.composite
def butterworths(draw):
    """Butterworth (b, a) of order 1-4 at 0.01 .. 0.45 fs: clustered poles near 1."""
    order, ratio = draw(st.integers(1, 4)), draw(st.floats(0.01, 0.45))
    return scipy.signal.butter(order, 2 * ratio, draw(st.sampled_from(["lowpass", "highpass"])))


signals = st.tuples(st.integers(1, 5000), st.integers(1, 3), st.integers(0, 2**32 - 1))


# lfilter ----------------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    st.one_of(stable_filters(), butterworths()),
    signals,
    st.booleans(),
    st.sampled_from(["2d", "1d", "3d-axis1"]),
)
def test_lfilter_matches_scipy(filt, sig, with_zi, layout):
    b, a = filt
    n, channels, seed = sig
    rng = np.random.default_rng(seed)
    order = max(len(a), len(b)) - 1
    x = rng.standard_normal((n, channels)) * 10 ** rng.uniform(-3, 3)
    zi = rng.standard_normal((order, channels))
    axis = 0
    if layout == "1d":
        x, zi = x[:, 0], zi[:, 0]
    elif layout == "3d-axis1":
        x, zi, axis = x.T[:, :, None], zi.T[:, :, None], 1
    if not with_zi:
        assert_matches("lfilter", dsp.lfilter(b, a, x, axis), scipy.signal.lfilter(b, a, x, axis))
        return
    y, zf = dsp.lfilter(b, a, x, axis, zi)
    y_ref, zf_ref = scipy.signal.lfilter(b, a, x, axis, zi)
    assert_matches("lfilter", y, y_ref)
    assert_matches("lfilter", zf, zf_ref)


@settings(max_examples=60, deadline=None)
@given(stable_filters(), signals, st.integers(1, 4))
def test_lfilter_non_finite_propagates_forward_only(filt, sig, n_bad):
    b, a = filt
    n, channels, seed = sig
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, channels))
    rows, cols = rng.integers(0, n, n_bad), rng.integers(0, channels, n_bad)
    x[rows, cols] = rng.choice([np.nan, np.inf, -np.inf], n_bad)
    zi = rng.standard_normal((max(len(a), len(b)) - 1, channels))
    zi[:, rng.integers(0, channels)] = np.where(rng.random(len(zi)) < 0.3, np.nan, 1.0)
    with np.errstate(invalid="ignore"):
        for ours, ref in zip(
            dsp.lfilter(b, a, x, 0, zi), scipy.signal.lfilter(b, a, x, 0, zi), strict=True
        ):
            assert_matches("lfilter", ours, ref)
        assert_matches("lfilter", dsp.lfilter(b, a, x), scipy.signal.lfilter(b, a, x, 0))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 7), st.floats(0.1, 10), signals, st.booleans())
def test_lfilter_fir_path(taps, a0, sig, with_nan):
    n, channels, seed = sig
    rng = np.random.default_rng(seed)
    b, x = rng.standard_normal(taps), rng.standard_normal((n, channels))
    if with_nan:
        x[rng.integers(0, n), rng.integers(0, channels)] = np.nan
    zi = rng.standard_normal((taps - 1, 1))  # broadcast over channels, as scipy allows
    y, zf = dsp.lfilter(b, [a0], x, 0, zi)
    y_ref, zf_ref = scipy.signal.lfilter(b, [a0], x, 0, zi)
    assert_matches("lfilter", y, y_ref)
    assert_matches("lfilter", zf, zf_ref)


def test_lfilter_impulse_through_first_order_filter():
    # y[n] = x[n] + 0.5 y[n-1]: the impulse response is 0.5**n, exactly in binary.
    y = dsp.lfilter([1.0], [1.0, -0.5], np.eye(1, 300, 0)[0])
    np.testing.assert_array_equal(y, 0.5 ** np.arange(300))
    y, zf = dsp.lfilter([2.0], [2.0, -1.0], [0.0, 0.0], zi=[3.0])  # zi is in normalised units
    np.testing.assert_array_equal(y, [3.0, 1.5])
    np.testing.assert_array_equal(zf, [0.75])


@pytest.mark.parametrize(
    ("b", "a"),
    [
        ([1.0, -0.5], [1.0, -0.5]),  # a pole cancelled by a zero: H = 1
        (np.convolve([1.0, -0.9], [1.0, 0.3]), [1.0, -0.9]),
        ([2.0, 0.0, 0.0], [1.0, 0.0, 0.0]),  # poles at 0
        ([1.0, 2.0, 3.0, 4.0], [1.0, -0.5]),  # more zeros than poles
        ([0.0, 0.0, 1.0], [1.0, -1.6, 0.64]),  # a double pole, a delayed input
        ([1 + 1j, 0.5, 0.2j], [1.0, -0.5 + 0.3j, 0.1]),  # complex coefficients
    ],
)
def test_lfilter_special_filters(b, a):
    rng = np.random.default_rng(6)
    x, zi = rng.standard_normal((700, 2)), rng.standard_normal((max(len(a), len(b)) - 1, 2))
    for ours, ref in zip(
        dsp.lfilter(b, a, x, 0, zi), scipy.signal.lfilter(b, a, x, 0, zi), strict=True
    ):
        assert_matches("lfilter", ours, ref)


def test_lfilter_broadcast_zi_and_shape_errors():
    rng = np.random.default_rng(1)
    b, a = dsp.butter(3, 5.0, 100.0)
    x = rng.standard_normal((4, 500, 2))
    zi = rng.standard_normal((1, 3, 2))  # singleton off-axis dimension
    for ours, ref in zip(
        dsp.lfilter(b, a, x, 1, zi), scipy.signal.lfilter(b, a, x, 1, zi), strict=True
    ):
        assert_matches("lfilter", ours, ref)
    for bad in (np.zeros((2, 2)), np.zeros((4, 2, 2)), np.zeros(3)):
        with pytest.raises(ValueError):
            scipy.signal.lfilter(b, a, x, 1, bad)
        with pytest.raises(ValueError):
            dsp.lfilter(b, a, x, 1, bad)


def test_lfilter_streaming_equals_one_shot():
    rng = np.random.default_rng(2)
    b, a = dsp.butter(2, 6.0, 100.0)
    x = rng.standard_normal((700, 3))
    zi = dsp.lfilter_zi(b, a)[:, None] * x[:1]
    y_ref, zf_ref = scipy.signal.lfilter(b, a, x, 0, zi)
    state, chunks = zi, []
    for start, stop in [(0, 1), (1, 2), (2, 17), (17, 80), (80, 81), (81, 700)]:
        y, state = dsp.lfilter(b, a, x[start:stop], 0, state)
        chunks.append(y)
    assert_matches("lfilter", np.concatenate(chunks), y_ref)
    assert_matches("lfilter", state, zf_ref)
    y, zf = dsp.lfilter(b, a, x[:0], 0, zi)  # no samples: the state passes through
    assert y.shape == (0, 3) and np.array_equal(zf, zi)


@settings(max_examples=60, deadline=None)
@given(stable_filters(max_order=6))
def test_lfilter_zi_is_scipys_step_steady_state(filt):
    b, a = filt
    zi = dsp.lfilter_zi(b, a)
    assert_matches("lfilter_zi", zi, scipy.signal.lfilter_zi(b, a))
    y, _ = dsp.lfilter(b, a, np.ones(50), zi=zi)
    np.testing.assert_allclose(y, np.sum(b) / np.sum(a), rtol=1e-8)


def exact_lfilter(b, a, x, zi):
    """The DF2T recursion in long double (64-bit mantissa on x86-64): a reference to ~1e-18."""
    ld = np.longdouble
    b, a = np.asarray(b, ld) / ld(a[0]), np.asarray(a, ld) / ld(a[0])
    state, y = np.asarray(zi, ld), np.empty(len(x), ld)
    for k, xk in enumerate(np.asarray(x, ld)):
        y[k] = state[0] + b[0] * xk
        state = np.append(state[1:], 0) + b[1:] * xk - a[1:] * y[k]
    return y.astype(float), state.astype(float)


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason="needs an extended long double")
@pytest.mark.parametrize(
    ("order", "ratio", "btype"),
    [(2, 0.0004, "lowpass"), (2, 0.0004, "highpass"), (4, 0.006, "lowpass"), (4, 0.006, "high")],
)
def test_lfilter_near_dc_is_closer_to_exact_than_scipy(order, ratio, btype):
    # Poles near 1 make the companion form (scipy's DF2T) cancel: scipy's own error is 5e-13 ..
    # 1e-10 here. The internal basis keeps ours within 1e-11 of the exact result (1e-13 from a
    # steady state; chunking adds the rounding of zf in DF2T coordinates).
    btype = "highpass" if btype == "high" else btype
    b, a = scipy.signal.butter(order, 2 * ratio, btype)
    x = np.random.default_rng(order).standard_normal(4000) + 3.0
    zi = dsp.lfilter_zi(b, a) * x[0]
    y_ref, zf_ref = exact_lfilter(b, a, x, zi)
    y, zf = dsp.lfilter(b, a, x[:2500], zi=zi)
    y2, zf = dsp.lfilter(b, a, x[2500:], zi=zf)
    assert_matches("lfilter (vs exact)", np.concatenate((y, y2)), y_ref, 1e-11)
    assert_matches("lfilter (vs exact)", zf, zf_ref, 1e-11)
    ours, scipys = dsp.lfilter(b, a, x, zi=zi)[0], scipy.signal.lfilter(b, a, x, zi=zi)[0]
    assert np.abs(ours - y_ref).max() < np.abs(scipys - y_ref).max()
    assert_matches("lfilter (near DC, vs scipy)", ours, scipys)


# filtfilt ---------------------------------------------------------------------------------


@settings(max_examples=120, deadline=None)
@given(
    st.one_of(stable_filters(), butterworths()),
    signals,
    st.sampled_from(["odd", "even", "constant", None]),
    st.one_of(st.none(), st.integers(0, 60)),
)
def test_filtfilt_matches_scipy(filt, sig, padtype, padlen):
    b, a = filt
    n, channels, seed = sig
    x = np.random.default_rng(seed).standard_normal((channels, n))  # along the last axis
    edge = 0 if padtype is None else 3 * max(len(a), len(b)) if padlen is None else padlen
    if n <= edge:
        for f in (dsp.filtfilt, scipy.signal.filtfilt):
            with pytest.raises(ValueError, match="padlen"):
                f(b, a, x, axis=-1, padtype=padtype, padlen=padlen)
        return
    ours = dsp.filtfilt(b, a, x, axis=-1, padtype=padtype, padlen=padlen)
    ref = scipy.signal.filtfilt(b, a, x, axis=-1, padtype=padtype, padlen=padlen)
    assert_matches("filtfilt", ours, ref)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.005, 0.45), st.sampled_from([100.0, 200.0, 1000.0]), signals)
def test_filtfilt_of_butter2_equals_sosfiltfilt(ratio, fs, sig):
    n, channels, seed = sig
    x = np.random.default_rng(seed).standard_normal((n + 9, channels))
    ours = dsp.filtfilt(*dsp.butter(2, ratio * fs, fs), x)
    sos = scipy.signal.butter(2, ratio * fs, fs=fs, output="sos")
    assert_matches("filtfilt=sosfiltfilt", ours, scipy.signal.sosfiltfilt(sos, x, axis=0), 1e-12)


# design and responses ---------------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 8), st.floats(0.001, 0.499), st.sampled_from([1.0, 100.0, 148.0, 2000.0]))
def test_butter_matches_scipy(order, ratio, fs):
    for btype in ("lowpass", "highpass"):
        b, a = dsp.butter(order, ratio * fs, fs, btype)
        b_ref, a_ref = scipy.signal.butter(order, ratio * fs, btype, fs=fs)
        assert_matches("butter", b, b_ref, 1e-12)
        assert_matches("butter", a, a_ref, 1e-12)
    with pytest.raises(ValueError):
        dsp.butter(order, fs / 2, fs)


def conjugate_roots(rng, count, real_sign):
    """count roots closed under conjugation (pairs and reals), real parts of sign real_sign."""
    roots = []
    while len(roots) < count:
        re = real_sign * rng.uniform(0.1, 50)
        if count - len(roots) >= 2 and rng.random() < 0.6:
            roots += [re + 1j * (im := rng.uniform(0.1, 50)), re - 1j * im]
        else:
            roots.append(re)
    return np.array(roots)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 6), st.integers(0, 3), st.integers(0, 2**32 - 1))
def test_zpk_transforms_and_responses_match_scipy(n_poles, n_fewer_zeros, seed):
    rng = np.random.default_rng(seed)
    p = conjugate_roots(rng, n_poles, -1.0)
    z = conjugate_roots(rng, max(n_poles - n_fewer_zeros, 0), rng.choice([-1.0, 1.0]))
    k, fs = rng.uniform(0.1, 10), rng.uniform(10, 2000)
    digital, digital_ref = dsp.bilinear_zpk(z, p, k, fs), scipy.signal.bilinear_zpk(z, p, k, fs)
    for ours, ref in zip(digital, digital_ref, strict=True):
        assert_matches("bilinear_zpk", ours, ref)
    for ours, ref in zip(dsp.zpk2tf(*digital), scipy.signal.zpk2tf(*digital), strict=True):
        assert np.asarray(ours).dtype == np.asarray(ref).dtype
        assert_matches("zpk2tf", ours, ref)
    freqs = np.concatenate(([0.0, fs / 2], rng.uniform(0, fs / 2, 40)))
    b, a = scipy.signal.zpk2tf(*digital)
    for ours, ref in zip(
        dsp.freqz(b, a, freqs, fs), scipy.signal.freqz(b, a, freqs, fs=fs), strict=True
    ):
        assert_matches("freqz", ours, ref)
    for ours, ref in zip(
        dsp.freqz_zpk(*digital, freqs, fs),
        scipy.signal.freqz_zpk(*digital, freqs, fs=fs),
        strict=True,
    ):
        assert_matches("freqz_zpk", ours, ref)


# resample_poly ----------------------------------------------------------------------------


@settings(max_examples=120, deadline=None)
@given(
    st.integers(1, 40),
    st.integers(1, 40),
    st.integers(1, 3000),
    st.integers(1, 3),
    st.sampled_from(["line", "constant"]),
    st.integers(0, 2**32 - 1),
)
def test_resample_poly_matches_scipy(up, down, n, channels, padtype, seed):
    x = np.random.default_rng(seed).standard_normal((n, channels)) + 3.0
    with np.errstate(divide="ignore", invalid="ignore"):  # 1 sample and "line": NaN in both
        ours = dsp.resample_poly(x, up, down, padtype=padtype)
    ref = scipy.signal.resample_poly(x, up, down, axis=0, padtype=padtype)
    assert_matches("resample_poly", ours, ref)


@pytest.mark.parametrize(("up", "down"), [(1, 10), (3, 25), (1000, 1001), (10, 1), (147, 160)])
def test_resample_poly_large_ratios_and_axes(up, down):
    x = np.random.default_rng(3).standard_normal((3, 2500, 2))
    for padtype in ("line", "constant"):
        ours = dsp.resample_poly(x, up, down, axis=1, padtype=padtype)
        ref = scipy.signal.resample_poly(x, up, down, axis=1, padtype=padtype)
        assert ours.shape[1] == -(-2500 * up // down)
        assert_matches("resample_poly", ours, ref)


@pytest.mark.parametrize("down", [2, 5, 10])
def test_resample_poly_line_padding_keeps_constants_and_lines(down):
    # Decimation: every output is the full unit-gain, symmetric filter applied to the extended
    # signal, so a constant and a line come out exact (to rounding) up to the ends.
    t = np.arange(3000.0)
    for x in (np.full(3000, 2.5), 0.3 + 0.01 * t):
        y = dsp.resample_poly(x, 1, down)
        np.testing.assert_allclose(y, x[::down], rtol=0, atol=1e-12 * np.abs(x).max())
        assert_matches("resample_poly", y, scipy.signal.resample_poly(x, 1, down, padtype="line"))


# welch, hann ------------------------------------------------------------------------------


@settings(max_examples=120, deadline=None)
@given(
    st.integers(1, 300),
    st.floats(0, 0.95),
    st.integers(0, 2000),
    st.sampled_from(["constant", False, "callable"]),
    st.integers(0, 2**32 - 1),
)
def test_welch_matches_scipy(nperseg, overlap, extra, detrend, seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((nperseg + extra, 2)) + 1.0
    window = rng.uniform(0.1, 1.0, nperseg)
    noverlap = min(int(overlap * nperseg), nperseg - 1)
    if detrend == "callable":

        def detrend(segment):
            assert segment.shape == (2, nperseg)  # segments come with the samples last
            return segment - segment[..., :1]

    fs = rng.uniform(1, 1000)
    freqs, pxx = dsp.welch(x, fs, window, nperseg, noverlap, detrend=detrend)
    freqs_ref, pxx_ref = scipy.signal.welch(
        x, fs, window, nperseg, noverlap, detrend=detrend, axis=0
    )
    assert_matches("welch", freqs, freqs_ref)
    assert_matches("welch", pxx, pxx_ref)


def test_welch_hann_by_name_and_short_input():
    x = np.random.default_rng(4).standard_normal((3, 1000))
    for ours, ref in zip(
        dsp.welch(x, 100.0, "hann", 128, axis=-1),
        scipy.signal.welch(x, 100.0, "hann", 128),
        strict=True,
    ):
        assert_matches("welch", ours, ref)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # nperseg cut to the signal's length
        ours = dsp.welch(x[:, :50], 100.0, "hann", 128, axis=-1)
        ref = scipy.signal.welch(x[:, :50], 100.0, "hann", 128)
    assert_matches("welch", ours[1], ref[1])


@pytest.mark.parametrize("n", [0, 1, 2, 3, 10, 64, 127, 600])
def test_hann_is_scipys(n):
    np.testing.assert_array_equal(dsp.hann(n), scipy.signal.get_window("hann", n) if n else [])
    np.testing.assert_array_equal(dsp.hann(n, sym=True), scipy.signal.windows.hann(n))


# dct1, pchip ------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 2000), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_dct1_and_idct1_match_scipy(n, channels, seed):
    x = np.random.default_rng(seed).standard_normal((channels, n))
    for axis, xa in ((1, x), (0, x.T)):
        assert_matches("dct1", dsp.dct1(xa, axis), scipy.fft.dct(xa, type=1, axis=axis))
        assert_matches("idct1", dsp.idct1(xa, axis), scipy.fft.idct(xa, type=1, axis=axis))
        assert_matches("idct1", dsp.idct1(dsp.dct1(xa, axis), axis), xa)


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 300), st.integers(1, 3), st.integers(0, 2**32 - 1), st.booleans())
def test_pchip_matches_scipy(n, channels, seed, plateaus):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.01, 2.0, n)) - 5.0
    y = rng.standard_normal((n, channels))
    if plateaus:  # equal neighbours and sign changes exercise the flat-slope rules
        y = np.round(y)
    x_new = np.concatenate((rng.uniform(x[0] - 1, x[-1] + 1, 500), x, [np.nan]))
    ref = scipy.interpolate.PchipInterpolator(x, y, axis=0, extrapolate=False)(x_new)
    assert_matches("pchip", dsp.pchip_interpolate(x, y, x_new), ref)
    grid = x_new[:500].reshape(20, 25)  # N-d x_new, y interpolated along its last axis
    ref = scipy.interpolate.PchipInterpolator(x, y.T, axis=1, extrapolate=False)(grid)
    assert_matches("pchip", dsp.pchip_interpolate(x, y.T, grid, axis=1), ref)


def test_pchip_keeps_monotone_data_monotone():
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.uniform(0.1, 3.0, 40))
    y = np.cumsum(rng.uniform(0.0, 2.0, 40) * (rng.random(40) < 0.7))  # with flat stretches
    fine = np.linspace(x[0], x[-1], 20001)
    values = dsp.pchip_interpolate(x, y, fine)
    assert np.all(np.diff(values) >= 0)
    assert values.min() >= y[0] and values.max() <= y[-1] * (1 + 1e-14)  # no overshoot
    np.testing.assert_allclose(dsp.pchip_interpolate(x, y, x), y, rtol=1e-14)
    two = dsp.pchip_interpolate([0.0, 2.0], [1.0, 5.0], [-1.0, 0.5, 2.0, 3.0])
    np.testing.assert_array_equal(two, [np.nan, 2.0, 5.0, np.nan])  # linear, NaN outside


# start-up cost ----------------------------------------------------------------------------


def test_import_does_not_load_scipy():
    code = (
        "import sys, comfusion._shared.dsp as d; "
        "print(d.__file__); print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env, cwd=REPO
    )
    where, loaded = out.stdout.splitlines()
    assert Path(where).resolve().is_relative_to(REPO)
    assert loaded == "[]"
