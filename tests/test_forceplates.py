"""Force plates: synthetic point loads for every plate type, ezc3d cross-check, zeroing,
resampling, vertical axis, total wrench."""

from __future__ import annotations

import warnings

import ezc3d
import numpy as np
import pytest
from c3d_factory import write_c3d
from conftest import shared_file, shared_trials, unstated_outcome
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion.errors import ComfusionError
from comfusion.io import read_trial
from comfusion.plates import (
    combined_cop,
    detect_unloaded,
    plate_axes,
    plate_wrench,
    resample_to_points,
    total_wrench,
    vertical_axis,
    zero_plate,
)

# An AMTI-like plate 464 x 508 mm, corners in the Vicon order (plate z axis points down).
FLAT_CORNERS_MM = np.array([[464.0, 0, 0], [0, 0, 0], [0, 508.0, 0], [464.0, 508.0, 0]])


def tilted_raised_corners_mm() -> np.ndarray:
    """The flat plate rotated 15 degrees about lab x and raised 180 mm (a stair step)."""
    angle = np.radians(15)
    rot = np.array(
        [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
    )
    return FLAT_CORNERS_MM @ rot.T + np.array([1000.0, 200.0, 180.0])


def plate_channels(plate_type, corners_mm, origin_param_mm, force, point_mm, free_moment, n):
    """Channels (n_ch, n) a plate of ``plate_type`` reads under a point load.

    ``force`` (N, lab) is the reaction on the subject applied at ``point_mm`` (on the surface) with
    ``free_moment`` (N·m) about the outward normal. Channels hold the reaction in plate axes (as
    real files do), moments in N·mm. Returns (channels, extra FORCE_PLATFORM parameters).
    """
    corners = corners_mm / 1000.0
    axes = plate_axes(corners)
    centre = corners.mean(axis=0)
    f_p = axes.T @ np.asarray(force, float)
    p_p = axes.T @ (np.asarray(point_mm, float) / 1000.0 - centre)
    assert abs(p_p[2]) < 1e-9, "the load point must lie on the working surface"
    tz_p = -free_moment  # about the plate z axis, which points into the plate
    m_c = np.cross(p_p, f_p) + np.array([0, 0, tz_p])  # N·m about the surface centre
    origin = np.asarray(origin_param_mm, float) / 1000.0
    r = -origin if origin[2] > 0 else origin  # sensor origin -> surface centre
    extra = {}
    if plate_type == 1:
        values = np.r_[f_p, p_p[:2] * 1000.0, tz_p * 1000.0]
    elif plate_type in (2, 4, 5):
        m_o = m_c - np.cross(f_p, r)
        wrench = np.r_[f_p, m_o * 1000.0]  # N, N·mm
        if plate_type == 2:
            values = wrench
        else:
            rng = np.random.default_rng(plate_type)
            k = 6 if plate_type == 4 else 8
            cal = np.eye(6, k) * np.r_[np.full(3, 500.0), np.full(3, 80000.0)][:, None]
            cal += rng.normal(0, 5.0, (6, k))
            values = np.linalg.lstsq(cal, wrench, rcond=None)[0]
            assert np.allclose(cal @ values, wrench)
            extra["CAL_MATRIX"] = cal[:, :, None]
    elif plate_type == 3:
        a, b, az0 = abs(r[0]), abs(r[1]), -abs(r[2])
        m_s = (m_c - np.cross(f_p, [0, 0, az0])) * 1000.0  # N·mm at the sensor plane
        a_mm, b_mm = a * 1000.0, b * 1000.0
        # unknowns fx12 fx34 fy14 fy23 fz1 fz2 fz3 fz4
        design = np.array(
            [
                [1, 1, 0, 0, 0, 0, 0, 0],
                [0, 0, 1, 1, 0, 0, 0, 0],
                [0, 0, 0, 0, 1, 1, 1, 1],
                [0, 0, 0, 0, b_mm, b_mm, -b_mm, -b_mm],
                [0, 0, 0, 0, -a_mm, a_mm, a_mm, -a_mm],
                [-b_mm, b_mm, a_mm, -a_mm, 0, 0, 0, 0],
            ]
        )
        values = np.linalg.lstsq(design, np.r_[f_p, m_s], rcond=None)[0]
    else:
        raise ValueError(plate_type)
    return np.tile(values[:, None], (1, n)), extra


def write_plate_trial(tmp_path, plate_type, corners_mm, origin_mm, force, point_mm, free, **kw):
    n_frames, ratio = 10, 10
    channels, extra = plate_channels(
        plate_type, corners_mm, origin_mm, force, point_mm, free, n_frames * ratio
    )
    n_ch = channels.shape[0]
    moment_units = kw.pop("moment_units", "Nmm")
    if plate_type == 1:
        units = ["N"] * 3 + ["mm"] * 2 + [moment_units]
    elif plate_type == 3:
        units = ["N"] * 8
    elif plate_type == 2:
        units = ["N"] * 3 + [moment_units] * 3
        if moment_units == "Nm":
            channels[3:6] /= 1000.0
    else:
        units = ["V"] * n_ch
    fp = {
        "USED": [1],
        "TYPE": [plate_type],
        "CORNERS": np.asarray(corners_mm, float).T[:, :, None],
        "ORIGIN": np.asarray(origin_mm, float)[:, None],
        "CHANNEL": np.arange(1, n_ch + 1)[:, None],
        **extra,
    }
    path = write_c3d(
        tmp_path / f"plate{plate_type}.c3d",
        n_frames=n_frames,
        analog_rate=100.0 * ratio,
        analogs=channels,
        analog_units=units,
        force_platform=fp,
    )
    return path


LOAD = np.array([35.0, -22.0, 710.0])  # N on the subject: up and slightly forward
FREE = 1.7  # N·m about the outward normal


@pytest.mark.parametrize("plate_type", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("geometry", ["flat", "tilted-raised"])
def test_point_load_returns_its_force_and_cop(tmp_path, plate_type, geometry):
    corners = FLAT_CORNERS_MM if geometry == "flat" else tilted_raised_corners_mm()
    axes = plate_axes(corners / 1000)
    centre_mm = corners.mean(axis=0)
    point = centre_mm + axes @ np.array([60.0, -45.0, 0.0])  # on the surface, off centre
    force = LOAD if geometry == "flat" else axes @ (axes.T @ LOAD)
    origin = [210.0, 250.0, -45.0] if plate_type == 3 else [1.2, -0.8, 40.3]
    path = write_plate_trial(tmp_path, plate_type, corners, origin, force, point, FREE)
    trial = read_trial(path)
    (plate,) = trial.plates
    w = plate_wrench(plate)
    # channels are stored as float32: exact to single precision
    np.testing.assert_allclose(w.force, np.tile(force, (len(w.force), 1)), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(w.cop, np.tile(point / 1000, (len(w.cop), 1)), atol=1e-5)
    np.testing.assert_allclose(w.free_moment, FREE, rtol=1e-3, atol=2e-3)
    # the moment about the lab origin is the moment of the point load plus the free moment
    expected = np.cross(point / 1000, force) + FREE * w.normal
    np.testing.assert_allclose(w.moment_at_origin[0], expected, rtol=1e-5, atol=2e-3)
    assert np.allclose(w.normal @ (force / np.linalg.norm(force)), np.cos(np.radians(0)), atol=0.1)


@pytest.mark.parametrize("plate_type", [2, 3, 4])
def test_ezc3d_agrees_on_supported_types(tmp_path, plate_type):
    origin = [210.0, 250.0, -45.0] if plate_type == 3 else [1.2, -0.8, 40.3]
    point = FLAT_CORNERS_MM.mean(axis=0) + [40.0, 30.0, 0.0]
    path = write_plate_trial(tmp_path, plate_type, FLAT_CORNERS_MM, origin, LOAD, point, FREE)
    ours = plate_wrench(read_trial(path).plates[0])
    ref = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    np.testing.assert_allclose(ours.force, ref["force"].T, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours.cop, ref["center_of_pressure"].T / 1000, atol=1e-9)


def test_ezc3d_type1_moment_has_the_wrong_sign(tmp_path):
    """Pinned difference (README): ezc3d returns F x CoP - Tz for type 1."""
    point = FLAT_CORNERS_MM.mean(axis=0) + [40.0, 30.0, 0.0]
    path = write_plate_trial(tmp_path, 1, FLAT_CORNERS_MM, [0, 0, 40.0], LOAD, point, FREE)
    ours = plate_wrench(read_trial(path).plates[0])
    ref = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    np.testing.assert_allclose(ours.force, ref["force"].T, rtol=1e-9)
    np.testing.assert_allclose(ours.moment, -ref["moment"].T / 1000, rtol=1e-6, atol=1e-6)


def test_moment_channels_in_newton_metres_are_converted(tmp_path):
    point = FLAT_CORNERS_MM.mean(axis=0) + [40.0, 30.0, 0.0]
    origin = [1.2, -0.8, 40.3]
    path = write_plate_trial(
        tmp_path, 2, FLAT_CORNERS_MM, origin, LOAD, point, FREE, moment_units="Nm"
    )
    w = plate_wrench(read_trial(path).plates[0])
    np.testing.assert_allclose(w.cop[0], point / 1000, atol=1e-5)


def test_cop_is_nan_below_threshold_and_free_moment_too(tmp_path):
    point = FLAT_CORNERS_MM.mean(axis=0)
    path = write_plate_trial(tmp_path, 2, FLAT_CORNERS_MM, [0, 0, 40.0], [1.0, 0, 5.0], point, 0)
    w = plate_wrench(read_trial(path).plates[0])
    assert np.all(np.isnan(w.cop)) and np.all(np.isnan(w.free_moment))
    assert np.all(np.isfinite(w.force))


def make_plate(signals, plate_type=2, origin=(0.0, 0.0, -0.04)):
    from comfusion.io.trial import ForcePlate

    return ForcePlate(
        index=1,
        type=plate_type,
        corners=FLAT_CORNERS_MM / 1000,
        origin=np.asarray(origin),
        channels=tuple(range(signals.shape[1])),
        signals=signals,
    )


def test_zeroing_removes_a_constant_offset_from_a_detected_unloaded_period():
    rate = 1000.0
    n = 3000
    signals = np.zeros((n, 6))
    signals[:, 2] = -np.where((np.arange(n) > 1000) & (np.arange(n) < 2000), 700.0, 0.0)
    offset = np.array([3.0, -2.0, 19.0, 0.5, -0.4, 0.1])
    plate = make_plate(signals + offset)
    runs = detect_unloaded(plate, rate)
    assert len(runs) == 2
    offsets, how = zero_plate(plate, rate)
    assert "drift" in how
    w = plate_wrench(plate, offsets=offsets)
    expected = plate_wrench(make_plate(signals))
    np.testing.assert_allclose(w.force, expected.force, atol=1e-9)


def test_zeroing_follows_a_linear_drift_between_unloaded_periods():
    rate, n = 1000.0, 6000
    t = np.arange(n) / rate
    loaded = (np.sin(2 * np.pi * 1.5 * t) > -0.3).astype(float)  # running-like flights
    signals = np.zeros((n, 6))
    signals[:, 2] = -1500.0 * loaded
    drift = np.outer(t / t[-1], [0, 0, 30.0, 0, 0, 0])
    plate = make_plate(signals + drift)
    offsets, _ = zero_plate(plate, rate)
    w = plate_wrench(plate, offsets=offsets)
    truth = plate_wrench(make_plate(signals))
    assert np.max(np.abs(w.force[:, 2] - truth.force[:, 2])) < 1.5  # 30 N of drift removed


def test_zero_window_and_never_unloaded():
    plate = make_plate(np.tile([0, 0, -700.0, 0, 0, 0], (500, 1)))
    offsets, how = zero_plate(plate, 1000.0)
    assert offsets is None and "never" in how
    offsets, how = zero_plate(plate, 1000.0, window_s=(0.1, 0.2))
    np.testing.assert_allclose(offsets, [0, 0, -700.0, 0, 0, 0])
    with pytest.raises(ComfusionError):
        zero_plate(plate, 1000.0, window_s=(5.0, 6.0))


def test_resampling_rejects_aliasing_and_keeps_the_band():
    analog, point = 1000.0, 100.0
    t = np.arange(10_000) / analog
    slow = np.sin(2 * np.pi * 3.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 97.0 * t)  # would alias to 3 Hz by plain decimation
    out = resample_to_points(slow + fast, analog, point, 1000)
    decimated = (slow + fast)[::10]
    interior = slice(50, 950)
    assert np.max(np.abs(out[interior] - slow[::10][interior])) < 0.01
    assert np.max(np.abs(decimated[interior] - slow[::10][interior])) > 0.3


@given(st.sampled_from([(1000.0, 100.0), (2000.0, 250.0), (1000.0, 120.0), (600.0, 120.0)]))
@settings(max_examples=8, deadline=None)
def test_resampling_any_rational_ratio_keeps_timing(rates):
    analog, point = rates
    t = np.arange(int(analog * 4)) / analog
    signal = np.cos(2 * np.pi * 1.3 * t)
    n_frames = int(point * 4) - 2
    out = resample_to_points(signal, analog, point, n_frames)
    expected = np.cos(2 * np.pi * 1.3 * np.arange(n_frames) / point)
    assert np.max(np.abs(out[5:-5] - expected[5:-5])) < 2e-3


def test_resampling_marks_frames_near_nan_samples():
    analog, point = 1000.0, 100.0
    signal = np.ones(2000)
    signal[1000:1005] = np.nan
    out = resample_to_points(signal, analog, point, 200)
    assert np.isnan(out[100]) and np.isfinite(out[50]) and np.isfinite(out[150])


def test_vertical_axis_detection():
    force = np.tile([3.0, -690.0, 20.0], (100, 1))
    axis = vertical_axis(force)
    assert axis.label == "-y" and axis.detected
    assert vertical_axis(np.zeros((10, 3))).detected is False
    assert vertical_axis(None).label == "+z"


def test_total_wrench_sums_plates_at_the_origin_and_combines_the_cop():
    up = np.array([0.0, 0, 1])
    left = make_plate(np.tile([0, 0, -400.0, 0, 0, 0], (10, 1)))
    wl = plate_wrench(left)
    from comfusion.io.trial import ForcePlate

    shifted = ForcePlate(
        index=2,
        type=2,
        corners=FLAT_CORNERS_MM / 1000 + [0.6, 0, 0],
        origin=np.array([0, 0, -0.04]),
        channels=tuple(range(6)),
        signals=np.tile([0, 0, -200.0, 0, 0, 0], (10, 1)),
    )
    wr = plate_wrench(shifted)
    total = total_wrench([wl, wr], 1000.0, up)
    np.testing.assert_allclose(total.force[0], [0, 0, 600.0])
    expected_cop = (wl.cop[0] * 400 + wr.cop[0] * 200) / 600
    np.testing.assert_allclose(total.cop[0], expected_cop, atol=1e-12)
    tau = np.cross(wl.cop[0], wl.force[0]) + np.cross(wr.cop[0], wr.force[0])
    np.testing.assert_allclose(total.moment[0], tau, atol=1e-9)


def test_combined_cop_on_a_raised_plane():
    force = np.array([[10.0, 5.0, 700.0]])
    point = np.array([0.3, 0.2, 0.18])
    moment = np.cross(point, force[0])[None] + 2.0 * np.array([0, 0, 1.0])
    cop = combined_cop(force, moment, np.array([0, 0, 1.0]), 0.18)
    np.testing.assert_allclose(cop[0], point, atol=1e-12)


# What the ezc3d cross-check finds on each real trial of ../shared/data: "agree" (force to 1e-6
# relative, CoP to 1 mm where |Fz| > 50 N, moment to 1e-6 N·m), "agree, type 1" (the same, with
# ezc3d's type-1 moment the negative of ours, README), "ezc3d refuses type 5" (ours reads it),
# "no plates: <cause>", or the cause the reader refuses the file for. A file added to the folder
# gets only the general law (read, or a one-line error) until its outcome is stated here.
PLATE_OUTCOMES = {
    "bzoo_HC030A01_static.c3d": "agree",
    "bzoo_HC030A05_walk.c3d": "agree",
    "c3dorg_evart_badfp.c3d": "inconsistent analog layout",
    "c3dorg_mac_sample_jump2.c3d": "agree",
    "c3dorg_type4.c3d": "agree",
    "ezc3dtest_FP_Type1.c3d": "agree, type 1",
    "ezc3dtest_FP_Type3.c3d": "agree",
    "ezc3dtest_Kistler.c3d": "agree",
    "ezc3dtest_Qualisys.c3d": "agree",
    "ezc3dtest_read_NOTworking2.c3d": "no plates",
    "opensim_walking2.c3d": "agree",
    "pyorerun_running_0002.c3d": "agree",
    "qtm_cgm2_gait_type5_raw.c3d": "ezc3d refuses type 5",
}


def _real_names() -> list[str]:
    return sorted(set(PLATE_OUTCOMES) | {p.name for p in shared_trials()})


@pytest.mark.parametrize("name", _real_names())
def test_real_trials_agree_with_ezc3d(name):
    """Every real trial against ezc3d's plate extraction, or refused for its stated cause
    (README: types ezc3d refuses, ezc3d's type-1 moment sign, the Kistler CoP-corrected moment)."""
    path = shared_file(name)
    if name not in PLATE_OUTCOMES:  # a new file: the general law until its outcome is stated
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            unstated_outcome(path, read_trial)
        return
    expected = PLATE_OUTCOMES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if not expected.startswith(("agree", "no plates", "ezc3d refuses")):
            with pytest.raises(ComfusionError, match=expected):
                read_trial(path)
            return
        trial = read_trial(path)
    if expected.startswith("no plates"):
        assert not trial.plates
        cause = expected.removeprefix("no plates").strip(": ")
        assert cause in (trial.plate_error or "")
        return
    assert trial.plates, trial.plate_error
    if expected == "ezc3d refuses type 5":
        with pytest.raises(RuntimeError, match="Type 5"):
            ezc3d.c3d(str(path), extract_forceplat_data=True)
        assert all(p.type == 5 for p in trial.plates)
        return
    reference = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    for plate, ref in zip(trial.plates, reference, strict=True):
        ours = plate_wrench(plate)
        # ezc3d's lengths are in the file's units (its unit label says "m" when POINT:UNITS is
        # missing); ours in m: the ratio of the corners is the file's length unit
        length = np.linalg.norm(plate.corners) / np.linalg.norm(ref["corners"])
        force = ref["force"].T
        assert np.max(np.abs(ours.force - force)) <= 1e-6 * np.max(np.abs(force)) + 1e-9
        loaded = np.abs(ours.force @ ours.normal) > 50
        if loaded.any():
            error = np.linalg.norm(
                ours.cop[loaded] - ref["center_of_pressure"].T[loaded] * length, axis=1
            )
            assert np.max(error) < 1e-3
        sign = -1.0 if expected == "agree, type 1" else 1.0
        if plate.cop_polynomial is None:
            np.testing.assert_allclose(ours.moment, sign * ref["moment"].T * length, atol=1e-6)
