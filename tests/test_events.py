"""comfusion.events: gait events from the file, the plates and the markers; strides and
gait-cycle normalisation; XCoM, margins of stability, inclination angles.

Small exact cases, end-to-end cases against the simulator's truth (true events from the truth
JSON, true CoM and velocity from the truth CSV), and the real trials of ../shared/data.
"""

from __future__ import annotations

import itertools
import json
import math
import warnings
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from conftest import shared_file
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_trials import simulated

import comfusion
from comfusion._shared.constants import GRAVITY
from comfusion.events import (
    GaitEvent,
    alternating,
    capture_time,
    detect_events,
    event_frame,
    extrapolated_com,
    frame_errors,
    gait_event_from_file,
    inclination_angles,
    margin_of_stability,
    match_events,
    normalise_cycle,
    pendulum_length,
    plate_contacts,
    read_events,
    stance_masks,
    stride_summaries,
    strides,
    trial_events,
)
from comfusion.events.from_markers import local_extrema
from comfusion.events.measures import balance_measures
from comfusion.io.events import FileEvent, file_events
from comfusion.io.trial import ForcePlate, SubjectInfo, Trial
from comfusion.sim import TRUTH_CSV_COLUMNS, read_truth_csv, truth_vector

UP = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------------------------
# the type and its clock
# ----------------------------------------------------------------------------------------------


def test_gait_event_rejects_unknown_values():
    GaitEvent(1.0, 101, "left", "foot_strike", "plates")
    for side, kind, source in (("l", "foot_strike", "file"), ("left", "strike", "file")):
        with pytest.raises(ValueError):
            GaitEvent(1.0, 101, side, kind, source)
    with pytest.raises(ValueError):
        GaitEvent(1.0, 101, "left", "foot_off", "guess")


@given(st.integers(1, 10**6), st.sampled_from([50.0, 100.0, 120.0, 200.0, 250.0, 1000.0]))
def test_event_frame_inverts_capture_time(frame, rate):
    assert event_frame(float(capture_time(np.array([frame]), rate)[0]), rate) == frame


# ----------------------------------------------------------------------------------------------
# from the file
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("label", "context", "expected"),
    [
        ("Foot Strike", "Left", ("left", "foot_strike")),
        ("Foot Off", "Right", ("right", "foot_off")),
        ("foot_strike", "left", ("left", "foot_strike")),
        ("Heel Strike", "Right", ("right", "foot_strike")),
        ("Toe Off", "Left", ("left", "foot_off")),
        ("LHS", "", ("left", "foot_strike")),
        ("RTO", "", ("right", "foot_off")),
        ("RFS", "", ("right", "foot_strike")),
        ("L_FO", "", ("left", "foot_off")),
        ("Left Foot Off", "", ("left", "foot_off")),
        ("Foot Strike", "General", None),
        ("Start", "", None),
        ("Take-Off", "", None),
        ("", "Landing", None),
    ],
)
def test_file_event_spellings(label, context, expected):
    event = gait_event_from_file(FileEvent(label, context, 2.0), 100.0)
    if expected is None:
        assert event is None
    else:
        assert (event.side, event.kind, event.source, event.frame) == (*expected, "file", 201)


def test_file_events_from_the_event_group_and_the_header():
    params = {
        "EVENT": {
            "USED": {"value": [3]},
            "LABELS": {"value": ["Foot Strike", "Foot Off", "Foot Strike"]},
            "CONTEXTS": {"value": ["Right", "Right", "Left"]},
            # (minutes, seconds) as the standard writes them: (2, n)
            "TIMES": {"value": np.array([[0.0, 1.0, 0.0], [3.5, 0.25, 4.0]])},
        }
    }
    events = file_events(params, {})
    assert [(e.label, e.context, e.time_s) for e in events] == [
        ("Foot Strike", "Right", 3.5),
        ("Foot Strike", "Left", 4.0),
        ("Foot Off", "Right", 60.25),
    ]
    header = {"events": {"events_time": (0.5, 1.25, 0.0), "events_label": ("RHS ", "LTO", "")}}
    from_header = file_events({"EVENT": {"USED": {"value": [0]}}}, header)
    assert [(e.label, e.time_s, e.origin) for e in from_header] == [
        ("RHS", 0.5, "header"),
        ("LTO", 1.25, "header"),
    ]


def test_malformed_event_parameters_give_no_events_rather_than_an_error():
    assert file_events({"EVENT": {"USED": {"value": ["many"]}}}, {}) == ()
    times = np.array([[0.0, 0.0, 0.0], [1.5, np.nan, 2.0]])
    params = {"EVENT": {"USED": {"value": [5]}, "TIMES": {"value": times}, "LABELS": {"value": []}}}
    assert [(e.label, e.time_s) for e in file_events(params, {})] == [("", 1.5), ("", 2.0)]


def test_read_events_keeps_the_file_clock_and_drops_events_outside(tmp_path):
    trial = _plate_trial(np.zeros(1000))
    shifted = Trial(
        **{
            **trial.__dict__,
            "first_frame": 51,
            "events": (
                FileEvent("Foot Strike", "Left", 0.7),  # frame 71: row 20
                FileEvent("Foot Off", "Left", 0.2),  # frame 21: before the trial's first frame
            ),
        }
    )
    with pytest.warns(comfusion.DataWarning, match="outside"):
        events = read_events(shifted)
    assert [(e.frame, e.time_s, e.side, e.kind) for e in events] == [
        (71, 0.7, "left", "foot_strike")
    ]


@pytest.mark.shared
@pytest.mark.parametrize("name", ["bzoo_HC030A05_walk.c3d", "ezc3dtest_Qualisys.c3d"])
def test_real_file_events_read_as_written(name):
    path = shared_file(name)
    raw = ezc3d.c3d(str(path))["parameters"]["EVENT"]
    times = np.asarray(raw["TIMES"]["value"])
    seconds = times[0] * 60 + times[1]
    rate = 100.0 if name.startswith("bzoo") else 200.0
    expected = sorted(int(np.floor(t * rate + 0.5)) + 1 for t in seconds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        events = read_events(comfusion.read_trial(path))
    assert sorted(e.frame for e in events) == expected
    assert {e.source for e in events} == {"file"}
    assert {e.side for e in events} == {"left", "right"}


@pytest.mark.shared
@pytest.mark.parametrize(
    ("name", "plate_frames", "marker_frames"),
    [("bzoo_HC030A05_walk.c3d", 2, 3), ("ezc3dtest_Qualisys.c3d", 2, 3)],
)
def test_real_detected_events_agree_with_the_files(name, plate_frames, marker_frames):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = comfusion.read_trial(shared_file(name))
    own = read_events(trial)
    matches = match_events(detect_events(trial), own)
    assert all(m.detected is not None for m in matches), "a file event was not detected"
    plates, markers = frame_errors(matches, "plates"), frame_errors(matches, "markers")
    assert len(plates) >= 3
    assert np.all(np.abs(plates) <= plate_frames)
    assert np.all(np.abs(markers) <= marker_frames)
    assert trial_events(trial) == own  # the file's own win


@pytest.mark.shared
@pytest.mark.parametrize("name", ["qtm_cgm2_gait_type5_raw.c3d", "opensim_walking2.c3d"])
def test_real_trials_without_events_get_detected_ones(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = comfusion.read_trial(shared_file(name))
    assert read_events(trial) == ()
    events = trial_events(trial)
    assert {e.source for e in events} == {"plates", "markers"}
    for side in ("left", "right"):
        kinds = [e.kind for e in events if e.side == side]
        assert len(kinds) >= 3
        assert all(a != b for a, b in itertools.pairwise(kinds))


@pytest.mark.parametrize(
    ("folder", "name"),
    [("sample", "standing.c3d"), ("shared", "bzoo_HC030A01_static.c3d")],  # sway, arm gestures
)
def test_standing_sway_is_not_gait(folder, name):
    """Standing, the heel moves a few cm against the pelvis (sway, weight shifts): the marker
    rule must find no steps there (it found 3 "events" on the standing sample before the
    absolute excursion floor), and with no events there are no strides."""
    sample = Path(__file__).parent.parent / "sample_data" / name
    path = sample if folder == "sample" else shared_file(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = comfusion.read_trial(path)
    assert trial_events(trial) == ()


def test_a_two_footed_jump_gets_take_off_and_landing_not_steps():
    """The jump trial's crouch moves both heels forward against the pelvis together: the marker
    rule took that for two foot strikes (0.32 s, both sides within 10 ms) before the bilateral
    rule; what is left are the plates' take-off and landing, next to the file's own."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = comfusion.read_trial(shared_file("c3dorg_mac_sample_jump2.c3d"))
    detected = detect_events(trial)
    assert [(e.kind, e.source) for e in detected] == [("foot_off", "plates")] * 2 + [
        ("foot_strike", "plates")
    ] * 2
    take_off = next(e.time_s for e in trial.events if e.context == "Take-Off")
    landing = next(e.time_s for e in trial.events if e.context == "Landing")
    assert all(abs(e.time_s - take_off) < 0.03 for e in detected[:2])
    assert all(abs(e.time_s - landing) < 0.03 for e in detected[2:])


# ----------------------------------------------------------------------------------------------
# plates: an exact synthetic contact
# ----------------------------------------------------------------------------------------------


def _plate_trial(load_n: np.ndarray, *, foot_x: float = 0.0) -> Trial:
    """A 1 kHz trial with one type-2 plate (0.5 m square at the origin) carrying ``load_n``
    at its centre, and a left foot standing on it (the right one 1 m away), 100 Hz markers."""
    n = len(load_n)
    signals = np.zeros((n, 6))
    signals[:, 2] = -load_n  # plate axes point down: the reaction on the subject reads negative
    corners = np.array([[0.25, 0.25, 0], [-0.25, 0.25, 0], [-0.25, -0.25, 0], [0.25, -0.25, 0]])
    plate = ForcePlate(1, 2, corners, np.zeros(3), tuple(range(6)), signals)
    frames = n // 10
    foot = np.array([[-0.05, 0, 0.05], [0.12, 0, 0.03], [0.0, 0.03, 0.08]])  # heel, toe, ankle
    points = np.concatenate([foot + [foot_x, 0, 0], foot + [foot_x, -1.0, 0]])
    return Trial(
        path=comfusion.io.trial.Path("synthetic.c3d"),
        point_rate_hz=100.0,
        analog_rate_hz=1000.0,
        first_frame=1,
        labels=("LHEE", "LTOE", "LANK", "RHEE", "RTOE", "RANK"),
        points=np.broadcast_to(points, (frames, 6, 3)).copy(),
        plates=(plate,),
        plate_error=None,
        n_analog_samples=n,
        analog_labels=tuple(f"ch{i}" for i in range(6)),
        subject=SubjectInfo(),
    )


def _trapezoid(n=1000, on=300, off=800, ramp=50, peak=700.0):
    t = np.arange(n, dtype=float)
    return peak * np.clip(np.minimum((t - on) / ramp, (off - t) / ramp), 0.0, 1.0)


def test_plate_contact_is_timed_at_half_the_threshold_with_the_side_of_the_foot():
    trial = _plate_trial(_trapezoid())
    events = detect_events(trial, use_markers=False)
    # the load crosses 10 N (half of 20 N) 10/700 of the 50-sample ramp after its start
    strike, off = 0.300 + 0.050 * 10 / 700, 0.800 - 0.050 * 10 / 700
    assert [(e.kind, e.side, e.source) for e in events] == [
        ("foot_strike", "left", "plates"),
        ("foot_off", "left", "plates"),
    ]
    assert events[0].time_s == pytest.approx(strike, abs=1e-9)
    assert events[1].time_s == pytest.approx(off, abs=1e-9)
    assert [e.frame for e in events] == [event_frame(strike, 100.0), event_frame(off, 100.0)]


def test_plate_noise_below_the_threshold_makes_no_contact_and_loaded_ends_no_event():
    rng = np.random.default_rng(3)
    load = _trapezoid() + np.clip(rng.normal(0, 5, 1000), -15, 15)  # never 20 N off the foot
    load[:200] = 18.0  # up to 18 N: not a contact
    assert [e.kind for e in detect_events(_plate_trial(load), use_markers=False)] == [
        "foot_strike",
        "foot_off",
    ]
    starts_loaded = _trapezoid(on=-100)  # loaded at the first sample: no strike can be told
    events = detect_events(_plate_trial(starts_loaded), use_markers=False)
    assert [e.kind for e in events] == ["foot_off"]


def test_plate_contact_without_a_foot_over_it_has_no_side():
    trial = _plate_trial(_trapezoid(), foot_x=2.0)  # both feet far from the CoP
    (contact,) = plate_contacts(trial, _wrenches(trial), UP)
    assert contact.strike_side is None and contact.off_side is None
    assert detect_events(trial, use_markers=False) == ()


def _wrenches(trial):
    from comfusion.events import plate_wrenches

    return plate_wrenches(trial)


# ----------------------------------------------------------------------------------------------
# markers: extrema, alternation
# ----------------------------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(st.floats(0.6, 1.4), st.floats(0.0, 1.0))
def test_local_extrema_find_a_sinusoids_peaks_between_samples(period_s, phase):
    rate = 100.0
    t = np.arange(600) / rate
    signal = np.cos(2 * np.pi * (t / period_s - phase))
    found = local_extrema(signal, round(0.5 * rate), 0.5) / rate
    true = (phase + np.arange(-2, 12)) * period_s
    # near the ends a peak may lack the prominence to be told (its other side is not recorded)
    clear = true[(true > period_s / 4) & (true < t[-1] - period_s / 4)]
    error = np.abs(found[:, None] - true[None, :]).min(axis=1)
    assert np.max(error) < 0.02 / rate  # a parabola on a cosine's top
    assert all(np.abs(found - peak).min() < 0.02 / rate for peak in clear)


def test_alternating_prefers_plate_events_and_drops_repeats():
    def e(t, kind, source):
        return GaitEvent(t, event_frame(t, 100.0), "left", kind, source)

    events = [
        e(0.1, "foot_strike", "markers"),
        e(0.12, "foot_strike", "plates"),
        e(0.7, "foot_off", "plates"),
        e(1.1, "foot_strike", "plates"),
        e(1.5, "foot_strike", "markers"),
    ]
    assert [(x.time_s, x.source) for x in alternating(events)] == [
        (0.12, "plates"),
        (0.7, "plates"),
        (1.1, "plates"),
    ]


# ----------------------------------------------------------------------------------------------
# simulated trials: detection against the truth
# ----------------------------------------------------------------------------------------------


def _truth(path):
    """True events (GaitEvents), true CoM and velocity (n, 3) of a simulated trial."""
    document = json.loads(path.with_name(path.stem + ".truth.json").read_text())
    events = [
        gait_event_from_file(FileEvent(e["label"], e["context"], e["time_s"]), 100.0)
        for e in document["events"]
    ]
    columns = read_truth_csv(path)
    assert list(columns) == list(TRUTH_CSV_COLUMNS)
    com, velocity = truth_vector(columns, "com"), truth_vector(columns, "vel")
    return [e for e in events if e is not None], com, velocity


def _inner(events, duration_s, margin_s=0.3):
    return [e for e in events if margin_s < e.time_s < duration_s - margin_s]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["treadmill-walk", "overground-walk", "treadmill-run"])
@pytest.mark.parametrize("seed", [1, 2])
def test_detected_events_match_the_simulated_truth(scenario, seed):
    path, _ = simulated(scenario, 8.0, seed)
    trial = comfusion.read_trial(path)
    truth, _, _ = _truth(path)
    assert len(read_events(trial)) == len(truth)  # the simulator writes its events to the file
    matches = match_events(detect_events(trial), _inner(truth, trial.duration_s))
    found = [m for m in matches if m.detected is not None]
    assert len(found) >= 0.95 * len(matches)
    plates, markers = frame_errors(matches, "plates"), frame_errors(matches, "markers")
    assert len(plates) > 0
    assert np.mean(np.abs(plates) <= 2) >= 0.95
    if len(markers):
        assert np.mean(np.abs(markers) <= 3) >= 0.95
    if scenario == "overground-walk":
        assert len(markers) > len(plates)  # most steps miss the plates


@pytest.mark.slow
def test_marker_rule_alone_finds_every_event_with_its_known_bias():
    path, _ = simulated("treadmill-walk", 8.0, 1)
    trial = comfusion.read_trial(path)
    truth, _, _ = _truth(path)
    matches = match_events(detect_events(trial, use_plates=False), _inner(truth, trial.duration_s))
    assert all(m.detected is not None and m.detected.source == "markers" for m in matches)
    strikes = frame_errors([m for m in matches if m.reference.kind == "foot_strike"])
    offs = frame_errors([m for m in matches if m.reference.kind == "foot_off"])
    # Zeni's rule: foot strikes early, foot offs late (README); the plates calibrate it away
    assert -5 <= np.median(strikes) < 0 < np.median(offs) <= 8


# ----------------------------------------------------------------------------------------------
# cycles
# ----------------------------------------------------------------------------------------------


def _events(side, strikes, offs, source="file"):
    made = [GaitEvent(t, event_frame(t, 100.0), side, "foot_strike", source) for t in strikes]
    made += [GaitEvent(t, event_frame(t, 100.0), side, "foot_off", source) for t in offs]
    return made


def test_strides_from_events():
    events = _events("left", [1.0, 2.1, 3.0, 7.0], [1.6, 2.7]) + _events("right", [1.5], [2.2])
    chosen = strides(events, "left")
    assert [(s.start_s, s.end_s, s.foot_off_s) for s in chosen] == [
        (1.0, 2.1, 1.6),
        (2.1, 3.0, 2.7),
    ]  # 3.0 -> 7.0 is longer than a stride: an event is missing
    assert chosen[0].stance_percent == pytest.approx(100 * 0.6 / 1.1)
    assert strides(events, "right") == ()


def test_normalise_cycle_is_exact_for_a_linear_signal_and_nan_outside():
    time = np.arange(0, 3, 0.01)
    values = np.column_stack([2 * time + 1, -time])
    curve = normalise_cycle(time, values, 0.505, 1.705)
    instants = np.linspace(0.505, 1.705, 101)
    np.testing.assert_allclose(curve, np.column_stack([2 * instants + 1, -instants]), atol=1e-12)
    assert np.isnan(normalise_cycle(time, values, 2.5, 3.5)).all()
    gappy = values.copy()
    gappy[100, 0] = np.nan
    assert np.isnan(normalise_cycle(time, gappy, 0.5, 1.7)).all()


def test_stride_summaries_average_a_periodic_curve():
    time = np.arange(0, 10, 0.01)
    period = 1.1
    curve = np.sin(2 * np.pi * time / period)[:, None] * np.array([1.0, 2.0, 3.0])
    starts = list(np.arange(0.5, 9.0, period))
    events = _events("left", starts, [s + 0.6 for s in starts])
    summary = stride_summaries(events, time, {"com": curve})
    assert set(summary) == {"left"}
    left = summary["left"]
    assert left.n_strides == len(starts) - 1 == left.complete("com")
    expected = np.sin(2 * np.pi * (np.linspace(0, period, 101) + 0.5) / period)
    np.testing.assert_allclose(left.mean["com"][:, 2], 3 * expected, atol=2e-3)
    assert np.max(left.sd["com"]) < 2e-3
    assert left.curves["com"].shape == (len(starts) - 1, 101, 3)
    np.testing.assert_array_equal(left.percent, np.arange(101.0))


# ----------------------------------------------------------------------------------------------
# balance: exact cases
# ----------------------------------------------------------------------------------------------


def test_xcom_and_pendulum_length():
    com = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.02]])
    ankles = np.array([[[0.0, 0.1, 0.08], [0.0, -0.1, 0.1]]] * 2)
    length = pendulum_length(com, ankles, UP)
    assert length == pytest.approx(0.92)
    velocity = np.array([[1.0, 0.2, 0.0], [1.2, -0.1, 0.1]])
    omega0 = math.sqrt(GRAVITY / length)
    np.testing.assert_allclose(extrapolated_com(com, velocity, length), com + velocity / omega0)
    belt = np.array([-1.0, 0.0, 0.0])
    np.testing.assert_allclose(
        extrapolated_com(com, velocity, length, ground_velocity=belt),
        com + (velocity - belt) / omega0,
    )


def test_margin_of_stability_single_double_and_flight():
    # x forward, y left; three frames: left single support, double support, flight
    xcom = np.array([[0.0, 0.02, 1.0]] * 3)
    toes = {"left": np.array([[0.10, 0.1, 0.03]] * 3), "right": np.array([[0.35, -0.1, 0.03]] * 3)}
    lateral = {"left": np.array([[0, 0.14, 0.0]] * 3), "right": np.array([[0, -0.13, 0.0]] * 3)}
    stance = {"left": np.array([True, True, False]), "right": np.array([False, True, False])}
    mos = margin_of_stability(xcom, toes, lateral, stance, np.array([1.0, 0, 0]), UP)
    np.testing.assert_allclose(mos.ap[:2], [0.10, 0.35])  # the leading stance toe
    np.testing.assert_allclose(mos.ml[:2], [0.12, 0.12])  # nearer border: left 0.12, right 0.15
    assert np.isnan(mos.ap[2]) and np.isnan(mos.ml[2])
    np.testing.assert_array_equal(mos.double_support, [False, True, False])
    # walking along -y: forward is -y, left is +x
    turned = margin_of_stability(
        xcom[:1] * [0, 0, 1],
        {"left": np.array([[0.1, -0.2, 0.0]])},
        {"left": np.array([[0.15, 0.0, 0.0]])},
        {"left": np.array([True])},
        np.array([0.0, -1.0, 0.0]),
        UP,
    )
    np.testing.assert_allclose([turned.ap[0], turned.ml[0]], [0.2, 0.15])


def test_stance_masks():
    events = _events("left", [1.0, 2.0], [0.4, 1.6]) + _events("right", [0.5], [])
    time = np.array([0.0, 0.5, 1.0, 1.5, 1.7, 2.5])
    masks = stance_masks(events, time)
    np.testing.assert_array_equal(masks["left"], [True, False, True, True, False, True])
    np.testing.assert_array_equal(masks["right"], [False, True, True, True, True, True])


def test_inclination_angles():
    com = np.array([[1.0, 0.0, 1.0], [0.0, -1.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    cop = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [np.nan] * 3])
    sagittal, frontal = inclination_angles(com, cop, np.array([1.0, 0.0, 0.0]), UP)
    np.testing.assert_allclose(sagittal[:3], [45.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(frontal[:3], [0.0, -45.0, 0.0], atol=1e-12)
    assert np.isnan(sagittal[3]) and np.isnan(frontal[3])


# ----------------------------------------------------------------------------------------------
# balance on a simulated trial: the estimated CoM against the truth
# ----------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_margin_of_stability_from_the_estimate_is_within_5_mm_of_the_truth():
    path, _ = simulated("treadmill-walk", 8.0, 1)
    trial = comfusion.read_trial(path)
    _, com, velocity = _truth(path)
    estimate = comfusion.estimate(trial)
    events = detect_events(trial)
    truth = balance_measures(trial, events, com, velocity, up=estimate.vertical_axis.unit)
    # the same pendulum length: the error is the CoM's own
    fused = balance_measures(trial, events, estimate.com, velocity, up=UP, length_m=truth.length_m)
    assert np.linalg.norm(truth.ground_velocity - [-1.25, 0, 0]) < 0.05  # the belt
    inner = slice(50, trial.n_frames - 50)
    for axis in ("ap", "ml"):
        a, b = getattr(fused.margin, axis)[inner], getattr(truth.margin, axis)[inner]
        ok = np.isfinite(a) & np.isfinite(b)
        assert ok.mean() > 0.95
        assert np.mean(np.abs(a - b)[ok] <= 0.005) >= 0.95
    # the XCoM moves the AP margin by v / omega0 against the CoM's
    summaries = stride_summaries(
        events,
        capture_time(trial.frame_numbers, trial.point_rate_hz),
        {"mos_ap": truth.margin.ap, "com": com},
    )
    assert set(summaries) == {"left", "right"}
    assert summaries["left"].complete("com") >= 5
