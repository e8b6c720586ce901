"""Velocity from the fusion, the balance outputs (--velocity, --balance), and the events and
strides in every output (CSV sidecars, HDF5 groups, the C3D copy), against exact cases and the
simulator's truth."""

from __future__ import annotations

import json
import warnings

import c3d as c3dpkg
import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sim_trials import simulated

from comfusion import Options, read_trial
from comfusion.errors import DataWarning
from comfusion.events import read_events
from comfusion.events.derived import HIP_HEIGHT_SOURCE, LEG_LENGTH_SOURCE, derived_measures
from comfusion.fusion import ComplementaryDesign
from comfusion.fusion.auto import _paper_weights, fuse_with_weights, velocity_with_weights
from comfusion.fusion.complementary import fuse_causal, fuse_zero_phase
from comfusion.fusion.short_runs import run_velocity, short_run_velocity
from comfusion.pipeline import estimate
from comfusion.results import write_estimate
from comfusion.results.contract import CSV_COLUMNS, events_path, strides_path
from comfusion.results.readers import read_events_csv
from comfusion.sim import read_truth_csv, truth_vector

FS = 100.0


def _signals(t: np.ndarray):
    """A CoM with a ramp and gait-band oscillations, its velocity and acceleration (n, 3)."""
    w = 2 * np.pi * np.array([1.0, 0.5, 2.0])
    amp = np.array([0.02, 0.01, 0.01])
    com = 1.3 * t[:, None] * [1, 0, 0] + amp * np.sin(w * t[:, None]) + [0, 0, 0.9]
    vel = [1.3, 0, 0] + amp * w * np.cos(w * t[:, None])
    acc = -amp * w**2 * np.sin(w * t[:, None])
    return com, vel, acc


# ---------------------------------------------------------------------------------------------
# the derivative filters
# ---------------------------------------------------------------------------------------------


def test_the_velocity_filters_are_the_position_filters_differentiated():
    design = ComplementaryDesign(1.0, 0.4, FS)
    freqs = np.linspace(0.01, 40.0, 200)
    response = design.frequency_response(freqs)
    d = response.d
    from comfusion._shared import dsp

    def resp(ba):
        return dsp.freqz(*ba, worN=freqs, fs=FS)[1]

    np.testing.assert_allclose(resp(design.dh3()), d * response.h3, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(resp(design.dk()), d * (1 - d**2 * response.h2), rtol=1e-9)


@pytest.mark.parametrize("fuse", [fuse_zero_phase, fuse_causal])
def test_a_quadratic_com_gives_its_exact_velocity(fuse):
    t = np.arange(0, 6, 1 / FS)
    com = 0.3 + 1.2 * t + 0.1 * t**2
    result = fuse(com, np.full_like(t, 0.2), com, FS, f1=1.0, f2=0.4, velocity=True)
    np.testing.assert_allclose(result.velocity, 1.2 + 0.2 * t, atol=1e-9)


@pytest.mark.parametrize("fuse", [fuse_zero_phase, fuse_causal])
def test_the_true_com_passes_into_the_velocity(fuse):
    t = np.arange(0, 8, 1 / FS)
    com, vel, acc = _signals(t)
    result = fuse(com, acc, com, FS, f1=1.0, f2=0.4, velocity=True)
    # the discretisation error of the Tustin map at 2 Hz, 100 Hz: below 1e-4 relative
    assert np.abs(result.velocity - vel).max() < 1e-3
    assert result.velocity.shape == com.shape


def test_the_mirror_weights_velocity_is_the_true_one_to_the_ends():
    t = np.arange(0, 10, 1 / FS)
    com, vel, acc = _signals(t)

    def weigh(freqs):
        columns = [_paper_weights(0.3, 0.15, FS, freqs) for _ in range(3)]
        return tuple(np.stack([c[i] for c in columns], axis=1) for i in range(3))

    fused = sum(fuse_with_weights(com, acc, com, FS, weigh))
    velocity = velocity_with_weights(com, acc, com, FS, weigh)
    assert np.abs(fused - com).max() < 2e-5
    error = np.abs(velocity - vel)
    assert error[50:-50].max() < 1e-3  # m/s
    assert error.max() < 0.01  # the ends: no velocity forced to zero by the mirror (0.126 m/s)


@settings(max_examples=60, deadline=None)
@given(
    start=arrays(np.float64, 6, elements=st.floats(-2.0, 2.0)),
    acceleration=arrays(np.float64, 2, elements=st.floats(-5.0, 5.0)),
    line=arrays(np.float64, 4, elements=st.floats(-0.05, 0.05)),
    n=st.integers(3, 150),
)
def test_a_run_velocity_is_exact_under_constant_acceleration_and_takes_kin_s_line(
    start, acceleration, line, n
):
    t = np.arange(n)[:, None] / FS
    p0, v0 = start[:2], start[2:4]
    kin = p0 + v0 * t + 0.5 * acceleration * t**2
    acc = np.broadcast_to(acceleration, kin.shape)
    np.testing.assert_allclose(run_velocity(kin, acc, FS), v0 + acceleration * t, atol=1e-9)
    # a straight line added to kin (an error acc cannot see) moves the velocity by its slope
    moved = run_velocity(kin + line[:2] + line[2:] * t, acc, FS)
    np.testing.assert_allclose(moved, v0 + acceleration * t + line[2:], atol=1e-9)


@pytest.mark.parametrize("up_axis", [2, 1])
def test_short_runs_get_the_run_velocity_horizontally_and_nothing_else_changes(up_axis):
    n = 700
    t = np.arange(n)[:, None] / FS
    acceleration = np.array([0.8, -0.3, 0.5])
    kin = [0.1, 0.2, 0.9] + np.array([1.3, 0.1, -0.2]) * t + 0.5 * acceleration * t**2
    acc = np.broadcast_to(acceleration, kin.shape)
    usable = np.zeros(n, bool)
    usable[50:110] = True  # 0.6 s: shorter than 1 / f1 = 1 s
    usable[200:600] = True  # 4 s: the filter's own
    filtered = np.where(
        usable[:, None], np.full((n, 3), 7.0), np.nan
    )  # stand-in for the filter's velocity
    up = np.eye(3)[up_axis]
    out = short_run_velocity(filtered, kin, acc, FS, usable, up, (1.0, 1.0))
    truth = np.array([1.3, 0.1, -0.2]) + acceleration * t
    horizontal = [a for a in range(3) if a != up_axis]
    np.testing.assert_allclose(out[50:110, horizontal], truth[50:110, horizontal], atol=1e-9)
    assert (out[50:110, up_axis] == 7.0).all() and (out[200:600] == 7.0).all()
    assert np.isnan(out[~usable]).all()
    # a NaN crossover leaves its axis alone, a higher one makes the 0.6 s run a long one
    assert (
        short_run_velocity(filtered, kin, acc, FS, usable, up, (np.nan, 2.0))[usable] == 7
    ).all()


# ---------------------------------------------------------------------------------------------
# the pipeline against the simulator's truth
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def walk():
    path, truth = simulated("treadmill-walk", 8.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(path, Options(balance=True))
        plain = estimate(path)
    return path, truth, result, plain


def test_the_velocity_beats_differentiated_kin_by_half_or_more(walk):
    path, _, result, _ = walk
    true_v = truth_vector(read_truth_csv(path), "vel")[: result.n_frames]
    inner = slice(50, -50)
    fused = np.sqrt(np.nanmean((result.velocity - true_v)[inner] ** 2, axis=0))
    kin = np.gradient(result.kin, axis=0) * result.point_rate_hz
    differentiated = np.sqrt(np.nanmean((kin - true_v)[inner] ** 2, axis=0))
    assert np.all(fused <= 0.5 * differentiated), (fused, differentiated)
    assert result.velocity_source.startswith("complementary derivative filters")


def test_overground_the_velocity_beats_differentiated_kin_by_half_on_complete_frames():
    """Plate strikes of 0.3-0.9 s: the short-run velocity (before it, x 0.53 and y 0.29 of
    kin's on these seeds)."""
    fused, kin = [], []
    for seed in (24, 31, 32):
        path, _ = simulated("overground-walk", 8.0, seed=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            result = estimate(path, Options(velocity=True))
        true_v = truth_vector(read_truth_csv(path), "vel")[: result.n_frames]
        keep = result.wrench_complete.copy()
        keep[:50] = keep[-50:] = False
        fused.append((result.velocity - true_v)[keep])
        kin.append((np.gradient(result.kin, axis=0) * result.point_rate_hz - true_v)[keep])
    fused_rms, kin_rms = (np.sqrt(np.mean(np.concatenate(x) ** 2, axis=0)) for x in (fused, kin))
    assert np.all(fused_rms <= 0.5 * kin_rms), (fused_rms, kin_rms)


def test_the_margin_of_stability_is_within_5_mm_of_the_truth_based_one(walk):
    path, _, result, _ = walk
    trial = read_trial(path)
    columns, n = read_truth_csv(path), result.n_frames
    com, velocity = (truth_vector(columns, name)[:n] for name in ("com", "vel"))
    reference = derived_measures(
        trial, result.events, com, velocity, result.cop, result.vertical_axis.unit
    )
    error = (result.mos - reference.mos)[50:-50]
    stance = np.isfinite(error).all(axis=1)
    assert stance.mean() > 0.9
    assert np.sqrt(np.mean(error[stance] ** 2, axis=0)).max() < 0.005
    assert reference.length_source == LEG_LENGTH_SOURCE
    assert result.leg_length_m == pytest.approx(reference.length_m)


def test_xcom_is_com_plus_velocity_over_omega0(walk):
    _, _, result, _ = walk
    omega0 = np.sqrt(9.80665 / result.leg_length_m)
    belt = (result.xcom - result.com) * omega0 - result.velocity  # the belt's velocity, constant
    finite = np.isfinite(belt).all(axis=1)
    assert np.ptp(belt[finite], axis=0).max() < 1e-9
    assert abs(belt[finite][0, 0]) > 0.2  # a treadmill: relative to the belt


def test_the_derived_outputs_leave_the_com_alone(walk):
    _, _, result, plain = walk
    np.testing.assert_array_equal(result.com, plain.com)
    assert plain.velocity is None and plain.mos is None and plain.xcom is None
    assert plain.events == result.events and len(plain.events) > 10


def test_nan_rules_of_the_derived_columns():
    path, _ = simulated("overground-walk", 6.0, seed=4)
    trial = read_trial(path)
    # the body lost on the first 0.4 s (no marker seen, a gap at the trial's start): com is NaN
    trial.points[:40] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(trial, Options(balance=True))
    missing = ~np.isfinite(result.com).all(axis=1)
    assert missing[:40].all()
    assert np.isnan(result.velocity[missing]).all() and np.isnan(result.xcom[missing]).all()
    assert np.isfinite(result.velocity[~missing]).all()
    no_cop = ~np.isfinite(result.cop).all(axis=1) | ~result.wrench_complete
    assert no_cop.any()  # overground: off the plates
    assert np.isnan(result.inclination[no_cop]).all()
    assert np.isfinite(result.inclination[~no_cop & ~missing]).all()
    assert np.abs(result.inclination[np.isfinite(result.inclination)]).max() < 0.5  # rad
    stance = np.isfinite(result.mos).all(axis=1)
    assert 0.3 < stance.mean() < 1.0  # NaN before the first event and where no foot is known


def test_the_hip_height_stands_in_without_leg_length(walk):
    path, _, result, _ = walk
    trial = read_trial(path)
    trial.subject.measurements.pop("LLegLength", None)
    trial.subject.measurements.pop("RLegLength", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        other = estimate(trial, Options(balance=True))
    assert other.leg_length_source == HIP_HEIGHT_SOURCE
    assert 0.6 < other.leg_length_m < result.leg_length_m


@pytest.mark.parametrize("method", ["kalman", "masuya", "kinematic"])
def test_every_method_gives_a_velocity(method):
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(path, Options(method=method, velocity=True))
    assert result.velocity.shape == result.com.shape and result.mos is None
    assert np.isfinite(result.velocity).all(axis=1).mean() > 0.9
    assert method in result.velocity_source


# ---------------------------------------------------------------------------------------------
# events and strides in every output
# ---------------------------------------------------------------------------------------------


def _same_events(read, expected, source=True):
    assert len(read) == len(expected) > 0
    for a, b in zip(read, sorted(expected, key=lambda e: (e.time_s, e.side, e.kind)), strict=True):
        assert abs(a.time_s - b.time_s) <= 1e-6
        assert (a.frame, a.side, a.kind) == (b.frame, b.side, b.kind)
        assert not source or a.source == b.source


def test_the_csv_gets_its_columns_events_and_strides(walk, tmp_path):
    _, _, result, _ = walk
    out = tmp_path / "walk.com.csv"
    write_estimate(result, out, "csv", "f")
    header = out.read_text().splitlines()[0].split(",")
    assert header[: len(CSV_COLUMNS)] == CSV_COLUMNS
    derived = ["vel_x", "vel_y", "vel_z", "xcom_x", "xcom_y", "xcom_z"]
    derived += ["mos_ap", "mos_ml", "incl_ap", "incl_ml"]
    start = header.index("vel_x")  # after the header and the reconstructed/kin_cal columns
    assert start >= len(CSV_COLUMNS) and header[start : start + 10] == derived
    assert events_path(out).name == "walk.com.events.csv"
    _same_events(read_events_csv(events_path(out)), result.events)
    record = json.loads((tmp_path / "walk.com.csv.json").read_text())
    assert record["events"] == len(result.events) and record["events_source"] == "file"
    assert record["balance_leg_length_source"] == LEG_LENGTH_SOURCE
    assert record["units"]["velocity"] == "m/s" and record["units"]["inclination"] == "rad"
    strides = np.genfromtxt(strides_path(out), delimiter=",", names=True, dtype=None)
    assert set(strides["side"].astype(str)) == {"left", "right"}
    assert len(strides) == 2 * 101
    assert "velocity_sd_z" in strides.dtype.names


def test_the_hdf5_group_holds_events_derived_and_strides(walk, tmp_path):
    _, _, result, _ = walk
    out = tmp_path / "study.h5"
    write_estimate(result, out, "hdf5", "f")
    with h5py.File(out, "r") as h5:
        group = h5[next(iter(h5))]
        for name, unit, shape in [
            ("velocity", "m/s", 3),
            ("xcom", "m", 3),
            ("mos", "m", 2),
            ("inclination", "rad", 2),
        ]:
            assert group[name].shape == (result.n_frames, shape)
            assert group[name].attrs["units"] == unit
        events = group["events"]
        assert events["time_s"].attrs["units"] == "s"
        read = [
            (t, f, s.decode(), k.decode(), o.decode())
            for t, f, s, k, o in zip(
                events["time_s"][:],
                events["frame"][:],
                events["side"][:],
                events["kind"][:],
                events["source"][:],
                strict=True,
            )
        ]
        from comfusion.events import GaitEvent

        _same_events([GaitEvent(*r) for r in read], result.events)
        left = group["strides/left"]
        assert left["com_mean"].shape == (101, 3) and left["velocity_sd"].shape == (101, 3)
        assert int(left["n_strides"][()]) >= 2
        assert group.attrs["events"] == len(result.events)


def test_the_c3d_copy_carries_the_events_for_both_readers(walk, tmp_path):
    _, _, result, _ = walk
    out = tmp_path / "walk.com.c3d"
    write_estimate(result, out, "c3d", "f")
    _same_events(read_events(read_trial(out)), result.events)  # ezc3d
    with open(out, "rb") as handle:
        reader = c3dpkg.Reader(handle)
        times = reader.get("EVENT:TIMES").float_array
        contexts = [s.strip() for s in reader.get("EVENT:CONTEXTS").string_array]
    seconds = np.sort(times[:, 0] * 60 + times[:, 1])
    np.testing.assert_allclose(seconds, sorted(e.time_s for e in result.events), atol=1e-6)
    assert sorted(contexts) == sorted(e.side.capitalize() for e in result.events)


def test_detected_events_go_into_a_c3d_copy_without_events_of_its_own(tmp_path):
    import dataclasses

    from comfusion.sim import SimulationConfig, simulate, write_simulation

    sim = simulate(SimulationConfig(scenario="treadmill-walk", duration_s=3.0, seed=41))
    path = tmp_path / "no_events.c3d"
    write_simulation(dataclasses.replace(sim, events=[]), path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(path)
    assert result.file_events == 0 and result.events
    assert {e.source for e in result.events} <= {"plates", "markers"}
    out = tmp_path / "no_events.com.c3d"
    write_estimate(result, out, "c3d", "f")
    _same_events(read_events(read_trial(out)), result.events, source=False)
    with open(out, "rb") as handle:
        times = c3dpkg.Reader(handle).get("EVENT:TIMES").float_array
    np.testing.assert_allclose(
        np.sort(times[:, 0] * 60 + times[:, 1]), [e.time_s for e in result.events], atol=1e-6
    )


def test_the_files_own_events_section_is_kept_in_the_copy(tmp_path):
    import ezc3d
    from conftest import shared_file

    source = shared_file("c3dorg_mac_sample_jump2.c3d")  # Start, Take-Off, Landing, End
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(source)
    assert result.file_events == 4 and result.events  # gait events detected all the same
    out = tmp_path / "jump.com.c3d"
    write_estimate(result, out, "c3d", "f")
    before = ezc3d.c3d(str(source))["parameters"]["EVENT"]
    after = ezc3d.c3d(str(out))["parameters"]["EVENT"]
    assert list(after["LABELS"]["value"]) == list(before["LABELS"]["value"])
    np.testing.assert_array_equal(after["TIMES"]["value"], before["TIMES"]["value"])
    csv = tmp_path / "jump.com.csv"
    write_estimate(result, csv, "csv", "f")
    _same_events(read_events_csv(events_path(csv)), result.events)


def test_detected_events_round_trip_with_their_source(tmp_path):
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    trial = read_trial(path)
    trial = type(trial)(**{**trial.__dict__, "events": ()})  # no file events: detect them
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(trial)
    assert {e.source for e in result.events} <= {"plates", "markers"} and result.events
    out = tmp_path / "d.com.csv"
    write_estimate(result, out, "csv", "f")
    _same_events(read_events_csv(events_path(out)), result.events)


def test_a_trial_without_events_writes_no_events_file(tmp_path):
    path, _ = simulated("standing", 4.0, seed=41)
    trial = read_trial(path)
    trial = type(trial)(**{**trial.__dict__, "events": ()})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(trial)
    result = type(result)(**{**result.__dict__, "events": ()})
    out = tmp_path / "s.com.csv"
    write_estimate(result, out, "csv", "f")
    assert not events_path(out).exists() and not strides_path(out).exists()
    record = json.loads((tmp_path / "s.com.csv.json").read_text())
    assert record["events"] == 0 and record["events_source"] is None


def test_comfusion_run_balance_writes_everything_and_logs_the_event_count(tmp_path):
    from click.testing import CliRunner

    from comfusion.app.cli import main

    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    log = tmp_path / "log.jsonl"
    args = ["run", str(path), "-o", f"{tmp_path}/", "--balance", "--jobs", "1", "-q"]
    done = CliRunner().invoke(main, [*args, "--log-json", str(log)])
    assert done.exit_code == 0, done.output
    record = json.loads(log.read_text().splitlines()[0])
    out = tmp_path / record["output"] if not record["output"].startswith("/") else None
    out = out or __import__("pathlib").Path(record["output"])
    assert record["events"] == len(read_events_csv(events_path(out))) > 0
    assert "mos_ap" in out.read_text().splitlines()[0].split(",")
    assert strides_path(out).is_file()
