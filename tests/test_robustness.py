"""Numerical robustness: a ten-minute trial in bounded memory, analog and point
rates that are not whole multiples, plates that saturate, and a trial that starts in flight.

Trials come from ``comfusion.sim.simulate``; long and cut trials are derived from a short simulation
by tiling or slicing every time series of the ``Simulation`` (treadmill walking with the stride
period dividing the simulated duration is periodic, so the tiled trial has no seams).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from c3d_factory import patch_parameter
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError, DataWarning
from comfusion.io import read_trial
from comfusion.pipeline import Options, estimate
from comfusion.plates import resample_to_points, saturated_samples
from comfusion.sim import Simulation, SimulationConfig, simulate, write_simulation

# ----------------------------------------------------------------------------------------------
# Deriving trials from a simulation


def _retime(sim: Simulation, frames: np.ndarray) -> Simulation:
    """The simulation restricted to (or repeated over) the point frames ``frames`` (int indices):
    every point-rate array is indexed by ``frames`` and every analog-rate array by the samples of
    those frames. Events are dropped (the pipeline does not read them)."""
    ratio, n_frames, n_analog = sim.ratio, sim.n_frames, len(sim.force)
    samples = (frames[:, None] * ratio + np.arange(ratio)).ravel()

    def pick(value):
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == n_analog:
            return value[samples]
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == n_frames:
            return value[frames]
        return value

    fields = {f.name: pick(getattr(sim, f.name)) for f in dataclasses.fields(sim)}
    fields["plates"] = tuple(
        dataclasses.replace(p, **{f.name: pick(getattr(p, f.name)) for f in dataclasses.fields(p)})
        for p in sim.plates
    )
    fields["events"] = ()
    duration = len(frames) / sim.config.point_rate_hz
    fields["config"] = dataclasses.replace(sim.config, duration_s=duration)
    return dataclasses.replace(sim, **fields)


def _with_channel(sim: Simulation, plate: int, channel: int, values: np.ndarray) -> Simulation:
    """The simulation with one analog channel (in its file units) replaced."""
    signals = sim.plates[plate].signals.copy()
    signals[:, channel] = values
    plates = list(sim.plates)
    plates[plate] = dataclasses.replace(plates[plate], signals=signals)
    return dataclasses.replace(sim, plates=tuple(plates))


def _write(sim: Simulation, path: Path) -> Path:
    return write_simulation(sim, path)[0]


def _quiet_estimate(path: Path, options: Options | None = None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return estimate(path, options)


@pytest.fixture(scope="module")
def walk() -> Simulation:
    """Six seconds of treadmill walking on two plates (1 kHz analog, 100 Hz points)."""
    return simulate(SimulationConfig(duration_s=6.0, seed=2))


# ----------------------------------------------------------------------------------------------
# A ten-minute trial

# Fresh interpreter: the high-water mark of its own memory before and after one estimate (on
# Linux VmHWM; ru_maxrss would keep the parent's peak from before the exec).
_MEMORY_CHILD = r"""
import json, resource, sys, warnings

def peak_mb():
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    if sys.platform == "darwin":
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return None

import numpy as np, scipy.interpolate, scipy.signal, ezc3d
import comfusion.body.model, comfusion.fusion
from comfusion.pipeline import estimate
base = peak_mb()
warnings.simplefilter("ignore")
result = estimate(sys.argv[1])
peak = peak_mb()
print(json.dumps({
    "growth_mb": None if base is None else peak - base,
    "frames": result.n_frames,
    "finite": bool(np.all(np.isfinite(result.com))),
    "max_com_minus_kin_m": float(np.max(np.linalg.norm(result.com - result.kin, axis=1))),
    "complete_fraction": float(np.mean(result.wrench_complete)),
}))
"""


@pytest.mark.slow
def test_ten_minute_trial_runs_in_memory_bounded_by_the_file_size(tmp_path):
    # Two strides (step frequency 2 Hz: a 1 s stride) tiled 300 times: 600 s, 60 000 frames,
    # 600 000 analog samples per channel.
    stride_pair = simulate(SimulationConfig(duration_s=2.0, step_frequency_hz=2.0, seed=5))
    frames = np.tile(np.arange(stride_pair.n_frames), 300)
    path = _write(_retime(stride_pair, frames), tmp_path / "ten_minutes.c3d")
    file_mb = path.stat().st_size / 2**20
    done = subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,  # the installed package, not a source tree in the working directory
    )
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["frames"] == 60_000
    assert report["finite"]
    assert report["complete_fraction"] > 0.95
    assert report["max_com_minus_kin_m"] < 0.05
    if report["growth_mb"] is None:
        pytest.skip("no way to read this platform's peak memory")
    # Raw C3D data are 4-byte floats; every float64 working copy at the analog rate costs about
    # twice its share of the file. 30x leaves room for ezc3d's own copy and the pipeline's
    # intermediates while catching anything quadratic or any per-sample Python object.
    assert report["growth_mb"] < 30 * file_mb, (report, file_mb)


def test_a_long_simulated_trial_with_many_events_can_be_read_back(walk, tmp_path):
    # 300 foot events: what a 83 s simulated walk carries (1.8 steps/s, strike and off each).
    times = np.arange(300) * 0.02
    events = tuple(("Foot Strike", "Left" if i % 2 else "Right", t) for i, t in enumerate(times))
    path = _write(dataclasses.replace(walk, events=events), tmp_path / "many_events.c3d")
    trial = read_trial(path)
    assert trial.n_frames == walk.n_frames


# ----------------------------------------------------------------------------------------------
# Analog and point rates that are not whole multiples


def test_simulator_refuses_an_analog_rate_that_is_not_a_multiple():
    with pytest.raises(ComfusionError, match="whole multiple"):
        simulate(SimulationConfig(point_rate_hz=120.0, analog_rate_hz=1000.0))


@pytest.fixture(scope="module")
def short_walk_file(walk, tmp_path_factory) -> Path:
    """Two seconds of the walk: 200 frames, 10 analog samples per frame."""
    return _write(_retime(walk, np.arange(200)), tmp_path_factory.mktemp("rates") / "rates.c3d")


def _patched_copy(source: Path, folder: Path, analog_rate: float) -> Path:
    path = folder / f"analog_rate_{analog_rate:g}.c3d"
    path.write_bytes(source.read_bytes())
    patch_parameter(path, "ANALOG", "RATE", [analog_rate])
    return path


def test_analog_rate_not_a_multiple_of_the_point_rate_is_a_clear_error(short_walk_file, tmp_path):
    # The file stores 10 analog samples per frame; its ANALOG:RATE says 1050 Hz over 100 Hz
    # points (10.5 per frame): the analog samples cannot be placed in time.
    reference = _quiet_estimate(short_walk_file, Options(method="kinematic"))
    path = _patched_copy(short_walk_file, tmp_path, 1050.0)
    trial = read_trial(path)
    assert trial.plates == ()
    assert "ANALOG:RATE 1050" in trial.plate_error
    with pytest.raises(ComfusionError, match="analog layout is inconsistent") as raised:
        _quiet_estimate(path, Options(require_plates=True))
    assert str(path) in str(raised.value)
    # The markers are intact: the default run warns and writes the kinematic CoM, the same as
    # --method kinematic gives.
    with pytest.warns(DataWarning, match="analog layout is inconsistent.*kinematic CoM"):
        fallback = estimate(path)
    assert fallback.options.method == "kinematic"
    kinematic = _quiet_estimate(path, Options(method="kinematic"))
    np.testing.assert_allclose(kinematic.com, reference.com, atol=1e-9)
    np.testing.assert_array_equal(fallback.com, kinematic.com)


@pytest.mark.parametrize("analog_rate", [1200.0, 900.0])
def test_analog_rate_of_another_whole_multiple_is_an_error_even_for_kinematics(
    short_walk_file, tmp_path, analog_rate
):
    path = _patched_copy(short_walk_file, tmp_path, analog_rate)
    with pytest.raises(ComfusionError, match="analog"):
        _quiet_estimate(path, Options(method="kinematic"))


def _analytic(t: np.ndarray, point_rate: float) -> np.ndarray:
    """A band-limited test signal well below the point Nyquist frequency."""
    return 3.0 * np.sin(2 * np.pi * 2.3 * t + 0.4) + np.cos(2 * np.pi * 0.17 * point_rate * t)


def _resampling_error(analog_rate: float, point_rate: float, duration_s: float = 4.0):
    """|resampled - analytic| at the point frames; the analog input also carries a tone above
    the point Nyquist frequency that must not alias into the result."""
    n_analog = round(duration_s * analog_rate)
    n_frames = int(np.floor((n_analog - 1) * point_rate / analog_rate)) + 1
    t_analog = np.arange(n_analog) / analog_rate
    t_point = np.arange(n_frames) / point_rate
    alias_tone = 2.0 * np.sin(2 * np.pi * 0.3 * analog_rate * t_analog)  # > point Nyquist
    signal = _analytic(t_analog, point_rate) + alias_tone
    resampled = resample_to_points(signal, analog_rate, point_rate, n_frames)
    assert resampled.shape == (n_frames,)
    return np.abs(resampled - _analytic(t_point, point_rate))


@pytest.mark.parametrize(
    ("analog_rate", "point_rate"),
    [(1000, 120), (1000, 150), (2000, 148), (1000, 119.88), (1200, 100.1), (1000, 100)],
)
def test_resampling_at_non_integer_ratios_matches_the_analytic_signal(analog_rate, point_rate):
    error = _resampling_error(analog_rate, point_rate)
    amplitude = 4.0
    # Interior: the polyphase filter is exact to well under 1 % (no delay, no aliasing).
    assert error[3:-8].max() < 0.01 * amplitude
    # The first and last few frames see the filter's edge transient; it must stay bounded.
    assert error.max() < 0.1 * amplitude


@settings(max_examples=20, deadline=None)
@given(
    analog_rate=st.sampled_from([600.0, 960.0, 1000.0, 1080.0, 1200.0, 2000.0, 2400.0]),
    point_rate=st.sampled_from([50.0, 59.94, 60.0, 100.0, 120.0, 148.0, 150.0, 200.0, 250.0]),
)
def test_resampling_is_accurate_for_any_rate_pair(analog_rate, point_rate):
    error = _resampling_error(analog_rate, point_rate, duration_s=3.0)
    assert error[3:-8].max() < 0.04


@pytest.mark.parametrize(("analog_rate", "point_rate"), [(1000, 120), (1000, 150), (2000, 148)])
def test_resampling_marks_only_frames_near_a_gap(analog_rate, point_rate):
    duration_s, gap_s = 4.0, 2.0
    n_analog = round(duration_s * analog_rate)
    n_frames = int(np.floor((n_analog - 1) * point_rate / analog_rate)) + 1
    t_analog = np.arange(n_analog) / analog_rate
    t_point = np.arange(n_frames) / point_rate
    signal = np.column_stack([_analytic(t_analog, point_rate), np.cos(2 * np.pi * t_analog)])
    start = round(gap_s * analog_rate)
    signal[start : start + 5, 0] = np.nan  # 5 samples missing in one column
    resampled = resample_to_points(signal, analog_rate, point_rate, n_frames)
    missing = np.isnan(resampled).any(axis=1)
    assert missing[np.argmin(np.abs(t_point - gap_s))]  # the frame at the gap
    assert np.all(np.abs(t_point[missing] - gap_s) < 0.15)  # and only frames near it
    kept = ~missing
    kept[:3] = kept[-8:] = False
    error = np.abs(resampled[kept, 0] - _analytic(t_point[kept], point_rate))
    assert error.max() < 0.01 * 4.0


def test_resampling_refuses_to_invent_frames():
    with pytest.raises(ComfusionError, match="cover"):
        resample_to_points(np.zeros((1000, 3)), 1000.0, 120.0, 130)


# ----------------------------------------------------------------------------------------------
# Plates that saturate

FZ = 2  # channel index of Fz1 in plate 1 (Fx1, Fy1, Fz1, Mx1, My1, Mz1), N
RAIL_CASES = ("step to the rail", "signal crossing the rail")


def _clipped(walk: Simulation, how: str) -> tuple[Simulation, np.ndarray]:
    """Plate 1's Fz channel clipped at an amplifier rail; also the clipped analog samples.

    "step to the rail": 60 ms around the highest load read the rail, beyond anything the plate
    measured (an overload that drives the amplifier into its rail at once). "signal crossing the
    rail": the rail sits at 85 % of the peak load, so every stance's peak is cut off flat and
    the signal runs into the rail at its own slope (an amplifier range set too low)."""
    fz = walk.plates[0].signals[:, FZ]  # reaction on the subject in plate axes: load < 0
    if how == "step to the rail":
        peak = int(np.argmin(fz))
        clipped = np.zeros(len(fz), dtype=bool)
        clipped[peak - 30 : peak + 30] = True
        values = np.where(clipped, 1.2 * fz.min(), fz)
    else:
        rail = 0.85 * fz.min()
        clipped = fz < rail
        values = np.maximum(fz, rail)
    return _with_channel(walk, 0, FZ, values), clipped


def _frames_of(samples: np.ndarray, ratio: int) -> np.ndarray:
    """Point frames (bool) whose analog samples include a flagged one."""
    return samples[: len(samples) // ratio * ratio].reshape(-1, ratio).any(axis=1)


@pytest.fixture(scope="module")
def clipped_estimates(walk, tmp_path_factory):
    folder = tmp_path_factory.mktemp("saturation")
    out = {}
    for how in RAIL_CASES:
        sim, clipped = _clipped(walk, how)
        path = _write(sim, folder / f"{how.replace(' ', '_')}.c3d")
        out[how] = (sim, clipped, _quiet_estimate(path))
    return out


def test_a_step_to_the_rail_is_detected_as_saturation(walk):
    sim, clipped = _clipped(walk, "step to the rail")
    plate = sim.plates[0]
    flags = saturated_samples(plate.signals * plate.channel_scale, walk.config.analog_rate_hz)
    np.testing.assert_array_equal(flags, clipped)


def test_a_signal_crossing_the_rail_is_detected_as_saturation(walk):
    sim, clipped = _clipped(walk, "signal crossing the rail")
    plate = sim.plates[0]
    flags = saturated_samples(plate.signals * plate.channel_scale, walk.config.analog_rate_hz)
    assert flags[clipped].mean() > 0.9
    assert flags[~clipped].mean() < 0.01


def test_a_coarse_converter_peak_is_not_saturation(walk):
    # 12-bit converters over +-5 kN (forces) and +-2 kN·m (moments, file unit N·mm).
    plate = walk.plates[0]
    step = np.array([1e4, 1e4, 1e4, 4e6, 4e6, 4e6]) / 2**12
    quantised = np.round(plate.signals / step) * step
    flags = saturated_samples(quantised * plate.channel_scale, walk.config.analog_rate_hz)
    assert not flags.any()


def test_frames_at_a_rail_step_are_not_wrench_complete(clipped_estimates, walk):
    sim, clipped, result = clipped_estimates["step to the rail"]
    at_rail = _frames_of(clipped, sim.ratio)
    assert at_rail.sum() >= 5
    assert not result.wrench_complete[at_rail].any()
    assert result.wrench_complete.mean() > 0.8  # the rest of the trial keeps its wrench


def test_frames_at_a_crossed_rail_are_not_wrench_complete(clipped_estimates):
    sim, clipped, result = clipped_estimates["signal crossing the rail"]
    at_rail = _frames_of(clipped, sim.ratio)
    assert at_rail.sum() >= 20
    assert not result.wrench_complete[at_rail].any()


@pytest.mark.parametrize("how", RAIL_CASES)
def test_estimate_at_a_saturated_plate_stays_near_kin(clipped_estimates, how):
    sim, clipped, result = clipped_estimates[how]
    at_rail = _frames_of(clipped, sim.ratio)
    kin_defined = np.all(np.isfinite(result.kin), axis=1)
    assert np.all(np.isfinite(result.com[kin_defined]))
    distance = np.linalg.norm(result.com - result.kin, axis=1)
    assert distance[at_rail].max() < 0.03
    truth = sim.at_frames(sim.com)
    assert np.linalg.norm(result.com - truth, axis=1)[at_rail].max() < 0.06


# ----------------------------------------------------------------------------------------------
# A trial that starts in flight


def _cut_in_flight(run: Simulation) -> Simulation:
    """The running trial from the middle of its second flight phase on."""
    in_flight = ~run.at_frames(run.contact).any(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, in_flight.astype(np.int8), 0]))
    starts, stops = edges[0::2], edges[1::2]
    middle = (starts[1] + stops[1]) // 2
    cut = _retime(run, np.arange(middle, run.n_frames))
    assert not cut.at_frames(cut.contact)[0].any()
    return cut


@pytest.fixture(scope="module")
def flight_start(tmp_path_factory):
    folder = tmp_path_factory.mktemp("flight")
    out = {}
    run = simulate(SimulationConfig(scenario="treadmill-run", duration_s=4.0, seed=3))
    # the same trial without its PROCESSING measurements (no body mass in the file)
    unweighed = dataclasses.replace(
        run, processing={}, config=dataclasses.replace(run.config, write_processing=False)
    )
    for with_mass, sim in ((True, run), (False, unweighed)):
        cut = _cut_in_flight(sim)
        out[with_mass] = (cut, _write(cut, folder / f"flight_start_{with_mass}.c3d"))
    return out


@pytest.mark.parametrize("method", ["complementary", "kalman", "masuya"])
@pytest.mark.parametrize("mode", ["zero-phase", "causal"])
def test_trial_starting_in_flight(flight_start, method, mode):
    sim, path = flight_start[True]
    result = _quiet_estimate(path, Options(method=method, mode=mode))
    fs = result.point_rate_hz
    assert np.all(np.isfinite(result.com))
    # The plates see the flight at the start: no contact, the CoM falls at g.
    first = slice(0, 3)
    assert not result.contact[first].any()
    np.testing.assert_allclose(result.acc[first, 2], -GRAVITY, atol=0.5)
    assert np.linalg.norm(result.com - result.kin, axis=1).max() < 0.04
    # No start-up transient: after removing the estimator's steady bias, the error in the
    # first 0.3 s is no larger than anywhere after the first 0.5 s.
    error = result.com - sim.at_frames(sim.com)
    head, rest = round(0.3 * fs), round(0.5 * fs)
    deviation = np.linalg.norm(error - np.median(error[rest:], axis=0), axis=1)
    assert deviation[:head].max() <= 1.25 * deviation[rest:].max() + 0.002


def test_trial_starting_in_flight_finds_the_body_mass_itself(flight_start):
    sim, path = flight_start[False]
    result = _quiet_estimate(path)
    assert result.mass_source == "trial vertical impulse"
    assert result.mass_kg == pytest.approx(sim.config.body_mass_kg, rel=0.02)
    assert np.all(np.isfinite(result.com))
    assert np.linalg.norm(result.com - result.kin, axis=1).max() < 0.04


# ----------------------------------------------------------------------------------------------
# Degenerate lengths and rates


@pytest.mark.parametrize("frames", [1, 2, 3, 5, 10])
@pytest.mark.parametrize("method", ["complementary", "kalman", "masuya"])
def test_a_trial_too_short_to_fuse_is_its_kinematic_com_with_a_warning(
    walk, tmp_path_factory, frames, method
):
    path = _write(_retime(walk, np.arange(frames)), tmp_path_factory.mktemp("short") / "s.c3d")
    with pytest.warns(DataWarning, match=rf"too short to fuse \({frames} frames"):
        est = estimate(path, Options(method=method))
    assert est.n_frames == frames and est.options.method == "kinematic"
    np.testing.assert_array_equal(est.com, est.kin)
    assert np.isfinite(est.kin).all()


def test_a_trial_shorter_than_a_gait_cycle_is_fused_with_a_note(walk, tmp_path):
    path = _write(_retime(walk, np.arange(50)), tmp_path / "half_second.c3d")
    with pytest.warns(DataWarning, match=r"lasts 0.50 s, less than a gait cycle"):
        est = estimate(path)
    assert est.options.method == "complementary" and est.wrench_complete.any()
    assert np.nanmax(np.abs(est.com - est.kin)) < 0.1


def test_a_25_hz_capture_is_fused(tmp_path):
    sim = simulate(SimulationConfig(duration_s=4.0, seed=8, point_rate_hz=25.0))
    path = _write(sim, tmp_path / "slow.c3d")
    est = _quiet_estimate(path)
    assert est.point_rate_hz == 25.0 and est.options.method == "complementary"
    truth = sim.com[:: sim.ratio][: est.n_frames]
    fused = np.sqrt(np.mean((est.com - truth)[:, :2] ** 2, axis=0))
    kin = np.sqrt(np.mean((est.kin - truth)[:, :2] ** 2, axis=0))
    assert np.all(fused < kin + 0.002)  # horizontally no worse than kin


# ----------------------------------------------------------------------------------------------
# Nothing absurd is written: corrupted plate and subject parameters (the fuzz campaign's cases)


@pytest.fixture(scope="module")
def walk_file(walk, tmp_path_factory) -> Path:
    return _write(walk, tmp_path_factory.mktemp("absurd") / "walk.c3d")


def _patched(source: Path, folder: Path, group: str, name: str, values) -> Path:
    path = folder / f"{group}_{name}_{values[0]:g}.c3d"
    path.write_bytes(source.read_bytes())
    patch_parameter(path, group, name, list(values))
    return path


def _estimate_warning(path: Path, options: Options | None = None):
    """(estimate, the DataWarnings' messages)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DataWarning)
        est = estimate(path, options)
    return est, [str(w.message) for w in caught if issubclass(w.category, DataWarning)]


def _near_kin(est, limit_m: float = 0.05) -> None:
    assert np.all(np.isfinite(est.com[np.all(np.isfinite(est.kin), axis=1)]))
    assert np.nanmax(np.linalg.norm(est.com - est.kin, axis=1)) < limit_m


@pytest.mark.parametrize("z_mm", [1e9, 1e4])
def test_an_absurd_plate_origin_leaves_that_plate_out(walk_file, tmp_path, z_mm):
    path = _patched(walk_file, tmp_path, "FORCE_PLATFORM", "ORIGIN", [0.0, 0.0, z_mm])
    est, said = _estimate_warning(path)
    assert any(
        "force plates left out: plate 1: FORCE_PLATFORM:ORIGIN puts the sensor" in m for m in said
    )
    assert est.options.method == "complementary"  # plate 2 still fuses where it sees every foot
    _near_kin(est)


@pytest.mark.parametrize(
    "group, name, values, cause",
    [
        ("ANALOG", "GEN_SCALE", [1e20], "forces reach"),
        ("ANALOG", "OFFSET", [-32768] * 12, "forces reach"),
        ("FORCE_PLATFORM", "TYPE", [1, 1], "centre of pressure lies off the plate"),
    ],
    ids=["gen-scale-1e20", "offset-32768", "type-2-as-1"],
)
def test_impossible_plate_readings_leave_the_plates_out(
    walk_file, tmp_path, group, name, values, cause
):
    path = _patched(walk_file, tmp_path, group, name, values)
    est, said = _estimate_warning(path)
    assert any("no force plate can be used" in m and cause in m for m in said), said
    assert est.options.method == "kinematic"
    np.testing.assert_array_equal(est.com, est.kin)
    with pytest.raises(ComfusionError, match=cause):
        _quiet_estimate(path, Options(require_plates=True))


def test_moment_channels_labelled_nm_that_hold_n_mm_leave_the_plates_out(walk, tmp_path):
    plates = tuple(dataclasses.replace(p, channel_units=("Nm",) * 6) for p in walk.plates)
    path = _write(dataclasses.replace(walk, plates=plates), tmp_path / "units.c3d")
    est, said = _estimate_warning(path)
    assert any("centre of pressure lies off the plate" in m for m in said), said
    np.testing.assert_array_equal(est.com, est.kin)


def test_a_percent_of_analog_samples_at_minus_1e30_are_invalid_not_integrated(walk, tmp_path):
    rng = np.random.default_rng(1)
    signals = walk.plates[0].signals.copy()
    signals[rng.random(signals.shape) < 0.01] = -1e30
    plates = (dataclasses.replace(walk.plates[0], signals=signals), *walk.plates[1:])
    path = _write(dataclasses.replace(walk, plates=plates), tmp_path / "spikes.c3d")
    est = _quiet_estimate(path)
    _near_kin(est)


@pytest.mark.parametrize("mass_kg", [500.0, 1e6])
def test_a_body_mass_no_person_has_is_not_used(walk_file, tmp_path, mass_kg):
    path = _patched(walk_file, tmp_path, "PROCESSING", "Bodymass", [mass_kg])
    est, said = _estimate_warning(path)
    assert any(f"({mass_kg:g} kg) is not a person's: not used" in m for m in said)
    assert est.mass_source == "trial vertical impulse"
    assert est.mass_kg == pytest.approx(75.0, rel=0.03)
    assert est.wrench_complete.mean() > 0.9  # the wrench is complete again, the fusion works
    _near_kin(est)


def test_a_body_mass_the_plates_contradict_makes_the_estimate_kinematic(walk_file, tmp_path):
    path = _patched(walk_file, tmp_path, "PROCESSING", "Bodymass", [150.0])
    est, said = _estimate_warning(path)
    assert any("the body mass (150 kg" in m and "plates' weighing" in m for m in said), said
    assert est.options.method == "kinematic"
    np.testing.assert_array_equal(est.com, est.kin)


def test_plates_in_another_frame_than_the_markers_are_not_used(walk, tmp_path):
    """Corners rotated to Y-up while the markers stay Z-up: gravity on the plates is +y, the
    body's long axis +z."""
    turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    plates = tuple(dataclasses.replace(p, corners=p.corners @ turn.T) for p in walk.plates)
    path = _write(dataclasses.replace(walk, plates=plates), tmp_path / "frames.c3d")
    est, said = _estimate_warning(path)
    assert any("plates' vertical (gravity, +y) is not the markers' (+z" in m for m in said), said
    assert est.options.method == "kinematic" and est.vertical_axis.label == "+z"
