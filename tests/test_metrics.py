"""Tests of comfusion.study.metrics: small exact cases for every metric (MAME, RMSE, band RMS,
flight phases, mid-flight acceleration, contact-transition jump, dynamic consistency, method
scores)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError
from comfusion.study import (
    BANDS,
    band_rms,
    dynamic_consistency,
    flight_phases,
    mame,
    mid_flight_acceleration_error,
    rmse,
    score_method,
    transition_spike,
)

FS = 100.0

# ------------------------------------------------------------------------------------------
# Metrics (Masuya & Sugihara eq. 31-32)
# ------------------------------------------------------------------------------------------


def test_metrics_small_exact_cases():
    one = np.array([[1.0, 2.0, -3.0], [3.0, -2.0, -1.0]])
    np.testing.assert_allclose(mame([one]), [2.0, 0.0, 2.0])
    np.testing.assert_allclose(rmse([one]), [np.sqrt(5.0), 2.0, np.sqrt(5.0)])
    other = np.array([[-1.0, 0.0, 1.0]])
    np.testing.assert_allclose(mame([one, other]), [1.5, 0.0, 1.5])
    np.testing.assert_allclose(rmse([one, other]), np.sqrt([3.0, 2.0, 3.0]))
    with_gap = np.array([[1.0, np.nan, 2.0], [3.0, 4.0, np.nan]])
    np.testing.assert_allclose(mame([with_gap]), [2.0, 4.0, 2.0])


def test_metrics_reject_bad_input():
    with pytest.raises(ComfusionError, match="empty"):
        mame([])
    with pytest.raises(ComfusionError, match=r"errors\[1\]"):
        rmse([np.zeros((3, 3)), np.zeros((3, 2))])
    with pytest.raises(ComfusionError, match="list"):
        rmse(np.zeros((4, 3)))


trial_errors = st.lists(
    arrays(np.float64, st.tuples(st.integers(1, 20), st.just(3)), elements=st.floats(-1e3, 1e3)),
    min_size=1,
    max_size=5,
)


@given(trial_errors)
def test_rmse_bounds_mame(errors):
    assert np.all(rmse(errors) >= mame(errors) * (1 - 1e-12) - 1e-12)


@given(trial_errors, st.floats(-10.0, 10.0))
def test_metrics_scale_with_the_error(errors, scale):
    scaled = [scale * e for e in errors]
    np.testing.assert_allclose(mame(scaled), abs(scale) * mame(errors), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rmse(scaled), abs(scale) * rmse(errors), rtol=1e-9, atol=1e-9)


normal_floats = st.floats(-1e3, 1e3).filter(lambda v: v == 0 or abs(v) > 1e-100)


@given(arrays(np.float64, 3, elements=normal_floats), st.integers(1, 30))
def test_constant_error_gives_its_magnitude(constant, n):
    errors = [np.tile(constant, (n, 1))]
    np.testing.assert_allclose(mame(errors), np.abs(constant), rtol=1e-12)
    np.testing.assert_allclose(rmse(errors), np.abs(constant), rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Band RMS (the paper's Fig. 6 bands)
# ------------------------------------------------------------------------------------------


def test_band_rms_puts_each_tone_in_its_band():
    # 10 s at 100 Hz: whole periods, so no leakage between bins
    n = 1000
    t = np.arange(n) / FS
    error = np.column_stack(
        [
            np.full(n, -0.5),  # a constant bias belongs below f2
            2.0 * np.sin(2 * np.pi * 2.0 * t),  # 2 Hz: between f2 and f1, RMS 2 / sqrt(2)
            3.0 * np.cos(np.pi * np.arange(n)),  # Nyquist (not doubled): above f1, RMS 3
        ]
    )
    bands = band_rms(error, FS, f1=4.0, f2=0.4)
    assert set(bands) == set(BANDS)
    expected = {
        "below_f2": [0.5, 0.0, 0.0],
        "f2_to_f1": [0.0, np.sqrt(2.0), 0.0],
        "above_f1": [0.0, 0.0, 3.0],
    }
    for band, values in expected.items():
        np.testing.assert_allclose(bands[band], values, atol=1e-12)


def test_band_rms_parts_add_up_to_the_total_rms_and_skip_nan_frames():
    rng = np.random.default_rng(1)
    error = rng.standard_normal((301, 3))
    bands = band_rms(error, FS, 4.0, 0.4)
    total = np.sqrt(sum(bands[band] ** 2 for band in BANDS))
    np.testing.assert_allclose(total, np.sqrt(np.mean(error**2, axis=0)), rtol=1e-12)
    with_gaps = np.concatenate([error, np.full((5, 3), np.nan)])
    for band in BANDS:
        np.testing.assert_array_equal(band_rms(with_gaps, FS, 4.0, 0.4)[band], bands[band])
    assert all(np.isnan(v).all() for v in band_rms(error[:3], FS, 4.0, 0.4).values())


# ------------------------------------------------------------------------------------------
# Flight phases and the mid-flight acceleration
# ------------------------------------------------------------------------------------------


def test_flight_phases_are_bounded_by_contact_and_complete():
    contact = np.array([0, 0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 1, 0, 0, 1, 1], dtype=bool)
    # the first run touches the trial's start; the last is shorter than min_frames
    assert flight_phases(contact) == [(8, 13)]
    assert flight_phases(contact, min_frames=2) == [(8, 13), (14, 16)]
    complete = np.ones_like(contact)
    complete[10] = False  # a foot off the plates: not a verified flight
    assert flight_phases(contact, complete, min_frames=2) == [(14, 16)]
    assert flight_phases(np.ones(10, dtype=bool)) == []


def test_a_ballistic_parabola_has_no_mid_flight_error():
    t = np.arange(100) / FS
    contact = np.ones(100, dtype=bool)
    contact[40:70] = False
    ballistic = 1.0 + 1.2 * t - 0.5 * GRAVITY * t**2
    assert mid_flight_acceleration_error(ballistic, FS, contact) == pytest.approx(0.0, abs=1e-9)
    # 10 % more curvature than gravity gives 10 % of g
    steeper = 1.0 - 0.55 * GRAVITY * t**2
    assert mid_flight_acceleration_error(steeper, FS, contact) == pytest.approx(10.0, rel=1e-9)
    assert mid_flight_acceleration_error(ballistic, FS, np.ones(100, dtype=bool)) is None


# ------------------------------------------------------------------------------------------
# Contact-transition jump
# ------------------------------------------------------------------------------------------


def test_transition_jump_of_a_step_is_half_the_step():
    # a step at the touch-down against its own 0.1 s centred moving average: half of it at the
    # step sample (window of 10 frames, 5 before and 5 from the step)
    contact = np.zeros(200, dtype=bool)
    contact[100:] = True
    error = np.zeros((200, 3))
    error[100:, 0] = 0.02
    assert transition_spike(error, FS, contact) == pytest.approx(0.01, rel=1e-12)
    # along two axes the jump is the norm of the deviation
    error[100:, 1] = 0.02
    assert transition_spike(error, FS, contact) == pytest.approx(0.01 * np.sqrt(2), rel=1e-12)


def test_a_smooth_bias_has_no_transition_jump():
    contact = np.zeros(200, dtype=bool)
    contact[100:] = True
    assert transition_spike(np.full((200, 3), 0.3), FS, contact) == pytest.approx(0.0, abs=1e-12)
    assert transition_spike(np.zeros((200, 3)), FS, np.ones(200, dtype=bool)) is None


# ------------------------------------------------------------------------------------------
# Dynamic consistency
# ------------------------------------------------------------------------------------------


def test_dynamic_consistency_of_an_exact_trajectory_is_one():
    # a CoM and the force that moves it: a 1 Hz vertical oscillation, whole periods (the filters'
    # odd extension continues it exactly at both ends)
    mass = 70.0
    t = np.arange(600) / FS
    w = 2 * np.pi * 1.0
    height = 0.9 + 0.02 * np.sin(w * t)
    force = mass * (GRAVITY - 0.02 * w**2 * np.sin(w * t))
    mask = np.ones(600, dtype=bool)
    correlation, rms = dynamic_consistency(height, force, mass, FS, mask)
    assert correlation == pytest.approx(1.0, abs=1e-4)
    assert rms < 0.005 * 0.02 * w**2
    # a wrong mass scales the force's acceleration: still correlated, no longer consistent
    correlation, wrong = dynamic_consistency(height, force, 1.1 * mass, FS, mask)
    assert correlation == pytest.approx(1.0, abs=1e-4)
    assert wrong > 100 * rms
    # too few usable frames
    assert dynamic_consistency(height, force, mass, FS, np.arange(600) < 20) == (None, None)


# ------------------------------------------------------------------------------------------
# Method scores
# ------------------------------------------------------------------------------------------


def test_score_of_constant_errors():
    n = 500
    errors = [np.tile([0.001, -0.002, 0.0], (n, 1)), np.tile([0.003, 0.002, 0.0], (n, 1))]
    score = score_method("m", errors, FS, 4.0, 0.4, flight_errors=[1.0, None, 3.0])
    assert score.method == "m" and score.n_trials == 2
    np.testing.assert_allclose(score.mame_mm, [2.0, 2.0, 0.0], rtol=1e-12)
    np.testing.assert_allclose(score.rmse_mm, [np.sqrt(5.0), 2.0, 0.0], rtol=1e-12)
    # a constant is all below f2; the band RMS pools the trials' mean squares
    np.testing.assert_allclose(score.band_rms_mm["below_f2"], score.rmse_mm, rtol=1e-12)
    np.testing.assert_allclose(score.band_rms_mm["above_f1"], 0.0, atol=1e-12)
    assert score.flight_acc_error_pct_g == pytest.approx(2.0)
    assert score_method("m", errors, FS, 4.0, 0.4).flight_acc_error_pct_g is None
