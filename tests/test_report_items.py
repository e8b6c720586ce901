"""The report's newer items (issue 14 item 6): the optional contract items read back (events,
derived quantities, stride summaries; absent when a file has none), gait-cycle curves against
an exact construction, one shading and event rule on every time panel with one time span, the
CoP only where defined, human-readable settings, the facts at the top, and an end-to-end report
of a real `comfusion` estimate written as the output contract says."""

from __future__ import annotations

import re
import warnings
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from test_report import RATE, parse, record, synthetic, write_csv, write_hdf5

from comfusion.app.report import build_report
from comfusion.app.report import figures as report_figures
from comfusion.app.report.cycles import file_clock, plot_time, trial_cycles
from comfusion.app.report.facts import crossovers_text, settings_rows, trial_facts
from comfusion.errors import DataWarning
from comfusion.events import GaitEvent
from comfusion.results.readers import TrialResult, load_results

FIRST_FRAME = 17  # synthetic()'s first C3D frame: row 0 is at 0.16 s on the file's clock
STRIDE_S = 1.0


def _events(n_strides: int = 2, first_s: float = 0.3) -> list[GaitEvent]:
    """Left strikes every STRIDE_S from first_s (file clock), right ones half a stride later,
    each foot off 60 % into its stride."""
    events = []
    for side, shift in (("left", 0.0), ("right", 0.5)):
        for k in range(n_strides + 1):
            strike = first_s + shift + k * STRIDE_S
            events.append(
                GaitEvent(strike, round(strike * RATE) + 1, side, "foot_strike", "plates")
            )
            off = strike + 0.6 * STRIDE_S
            events.append(GaitEvent(off, round(off * RATE) + 1, side, "foot_off", "markers"))
    return sorted(events, key=lambda e: e.time_s)


def _same_events(read, written) -> bool:
    """Equal events, times to the 1 µs the sidecar writes."""
    key = lambda e: (e.frame, e.side, e.kind, e.source)  # noqa: E731
    return [key(e) for e in read] == [key(e) for e in written] and np.allclose(
        [e.time_s for e in read], [e.time_s for e in written], atol=1e-6, rtol=0
    )


def _write_events_csv(path: Path, events) -> None:
    lines = ["time_s,frame,side,kind,source"]
    lines += [f"{e.time_s:.6f},{e.frame},{e.side},{e.kind},{e.source}" for e in events]
    path.write_text("\n".join(lines) + "\n")


def _with_derived(csv: Path, derived: dict[str, np.ndarray]) -> None:
    """Append the --balance columns after the optional columns already there."""
    names = {"velocity": "vel_{}", "xcom": "xcom_{}", "mos": "mos_{}", "inclination": "incl_{}"}
    lines = csv.read_text().splitlines()
    for key, values in derived.items():
        axes = "xyz" if values.shape[1] == 3 else ("ap", "ml")
        lines[0] += "".join(f",{names[key].format(axis)}" for axis in axes)
        for i in range(1, len(lines)):
            lines[i] += "".join(
                "," + ("NaN" if np.isnan(v) else repr(float(v))) for v in values[i - 1]
            )
    csv.write_text("\n".join(lines) + "\n")


def _derived(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    mos = rng.normal(0, 0.05, (n, 2))
    mos[:5] = np.nan  # no base of support at the start
    return {
        "velocity": rng.normal(0, 1, (n, 3)),
        "xcom": rng.normal(0, 1, (n, 3)),
        "mos": mos,
        "inclination": rng.normal(0, 0.1, (n, 2)),
    }


# ---------------------------------------------------------------------------------- readers


def test_csv_optional_items_round_trip(tmp_path):
    data = synthetic(seed=1)
    csv = write_csv(tmp_path / "walk.com.csv", data, record())
    derived = _derived(len(data["time"]))
    _with_derived(csv, derived)
    events = _events()
    _write_events_csv(tmp_path / "walk.com.events.csv", events)
    percent = np.linspace(0, 100, 101)
    lines = ["side,percent,com_mean_x,com_mean_y,com_mean_z,com_sd_x,com_sd_y,com_sd_z"]
    for side, scale in (("left", 1.0), ("right", 2.0)):
        lines += [f"{side},{p},{scale * p},{-p},{p / 2},0.1,0.2,0.3" for p in percent]
    (tmp_path / "walk.com.strides.csv").write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the sidecars are not "skipped: not a result"
        (trial,) = load_results([tmp_path])
    assert _same_events(trial.events, events)
    assert set(trial.derived) == set(derived)
    for key, values in derived.items():
        np.testing.assert_allclose(trial.derived[key], values, equal_nan=True)
    assert set(trial.strides) == {"left", "right"}
    right = trial.strides["right"]
    np.testing.assert_allclose(right.percent, percent)
    np.testing.assert_allclose(
        right.mean["com"], np.column_stack([2 * percent, -percent, percent / 2])
    )
    np.testing.assert_allclose(right.sd["com"][0], [0.1, 0.2, 0.3])


def test_hdf5_optional_items_round_trip(tmp_path):
    import h5py

    data = synthetic(seed=2)
    study = write_hdf5(tmp_path / "study.h5", {"walk": (data, record())})
    derived, events = _derived(len(data["time"])), _events()
    with h5py.File(study, "a") as handle:
        group = handle["walk"]
        for key, values in derived.items():
            group.create_dataset(key, data=values)
        strings = h5py.string_dtype("utf-8")
        group.create_dataset("events/time_s", data=[e.time_s for e in events])
        group.create_dataset("events/frame", data=[e.frame for e in events])
        for key in ("side", "kind", "source"):
            group.create_dataset(
                f"events/{key}", data=[getattr(e, key) for e in events], dtype=strings
            )
        group.create_dataset("strides/left/com_mean", data=np.ones((101, 3)))
        group.create_dataset("strides/left/com_sd", data=np.zeros((101, 3)))
        group.create_dataset("strides/left/n_strides", data=4)
    (trial,) = load_results([study])
    assert trial.events == tuple(events)
    for key, values in derived.items():
        np.testing.assert_allclose(trial.derived[key], values, equal_nan=True)
    assert list(trial.strides) == ["left"] and trial.strides["left"].n_strides == 4
    np.testing.assert_allclose(trial.strides["left"].mean["com"], 1.0)


def test_absent_items_are_absent_and_bad_rows_are_left_out(tmp_path):
    csv = write_csv(tmp_path / "old.com.csv", synthetic(), record())
    (trial,) = load_results([csv])
    assert (trial.events, trial.derived, trial.strides) == ((), {}, {})
    good = _events(1)
    _write_events_csv(tmp_path / "old.com.events.csv", good)
    with open(tmp_path / "old.com.events.csv", "a") as stream:
        stream.write("1.5,151,middle,foot_strike,plates\nNaN,3,left,foot_off,file\n")
    with pytest.warns(DataWarning, match="2 event row"):
        (trial,) = load_results([csv])
    assert _same_events(trial.events, good)


def test_derived_columns_of_the_wrong_length_are_left_out(tmp_path):
    import h5py

    data = synthetic(seed=3)
    study = write_hdf5(tmp_path / "study.h5", {"walk": (data, record())})
    with h5py.File(study, "a") as handle:
        handle["walk"].create_dataset("velocity", data=np.zeros((10, 3)))
    with pytest.warns(DataWarning, match="velocity has shape"):
        (trial,) = load_results([study])
    assert trial.derived == {}


# ---------------------------------------------------------------------------------- cycles


def _trial(com: np.ndarray, events, **extra) -> TrialResult:
    n = len(com)
    arrays = synthetic()
    arrays = {k: (v[:n] if len(v) >= n else v) for k, v in arrays.items()}
    return TrialResult(
        label="t",
        source="t",
        **{**{k: arrays[k] for k in ("time", "frame", "kin", "cp", "acc", "grf", "cop")}},
        com=com,
        contact=np.asarray(arrays["contact"], dtype=bool),
        wrench_complete=np.asarray(arrays["wrench_complete"], dtype=bool),
        settings=record(),
        events=tuple(events),
        **extra,
    )


def test_gait_cycle_curves_of_an_exact_construction():
    """CoM: progression at 1.3 m/s, a vertical oscillation at twice the stride frequency; on
    the file's clock. About each stride's own position: the progression goes, the oscillation
    stays, with SD 0; the velocity is averaged as it is."""
    n = len(synthetic()["time"])
    time = np.arange(n) / RATE
    clock = time + (FIRST_FRAME - 1) / RATE
    vertical = 0.02 * np.sin(2 * np.pi * 2.0 * (clock - 0.3) / STRIDE_S)
    com = np.column_stack([0.4 + 1.3 * time, np.full(n, 0.05), 0.95 + vertical])
    velocity = np.column_stack([np.full(n, 1.3), np.zeros(n), np.gradient(vertical, time)])
    trial = _trial(com, _events(n_strides=2), derived={"velocity": velocity})
    np.testing.assert_allclose(file_clock(trial), clock)
    np.testing.assert_allclose(plot_time(trial, clock), time)
    cycles = trial_cycles(trial)
    assert set(cycles) == {"left", "right"}
    percent = np.linspace(0, 1, 101)
    left = cycles["left"]
    assert left.n_strides == 2 and left.relative
    assert left.foot_off_pct == pytest.approx(60.0)
    expected = 0.02 * np.sin(2 * np.pi * 2.0 * percent)
    np.testing.assert_allclose(left.mean["com"][:, 2], expected, atol=2e-4)
    np.testing.assert_allclose(left.mean["com"][:, 0], 0.0, atol=1e-9)  # progression removed
    np.testing.assert_allclose(left.sd["com"], 0.0, atol=2e-4)
    np.testing.assert_allclose(left.mean["velocity"][:, 0], 1.3)
    right = cycles["right"]  # half a stride later: the same oscillation (two per stride)
    np.testing.assert_allclose(right.mean["com"][:, 2], expected, atol=2e-4)


def test_no_events_uses_the_files_stride_summaries():
    from comfusion.results.readers import StrideTable

    com = synthetic()["com"]
    table = StrideTable("right", np.linspace(0, 100, 101), {"com": np.ones((101, 3))}, {}, 3)
    cycles = trial_cycles(_trial(com, (), strides={"right": table}))
    assert list(cycles) == ["right"] and not cycles["right"].relative
    assert cycles["right"].n_strides == 3
    assert trial_cycles(_trial(com, ())) == {}


# ----------------------------------------------------------------------- time panels, CoP


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn, kept instead of encoded."""
    figures = []
    monkeypatch.setattr(report_figures, "encode_png", lambda figure: figures.append(figure) or b"")
    return figures


def test_every_time_panel_has_the_events_the_shading_and_one_time_span(drawn):
    data = synthetic(seed=5)
    n = len(data["time"])
    events = _events(n_strides=2)
    trial = _trial(data["com"], events, derived=_derived(n))
    report_figures.trial_time_figures(trial)
    time_axes = [axis for figure in drawn[:2] for axis in figure.axes]
    assert len(time_axes) == 4 + 3  # CoM x, y, z, force; distance, velocity, MoS
    flight, incomplete = report_figures.shading_masks(trial)
    expected_times = sorted(float(plot_time(trial, e.time_s)) for e in events)
    for axis in time_axes:
        assert axis.get_xlim() == (trial.time[0], trial.time[-1])
        lines = [c for c in axis.collections if type(c).__name__ == "LineCollection"]
        shown = sorted(float(segment[0][0]) for c in lines for segment in c.get_segments())
        np.testing.assert_allclose(shown, expected_times)
        bands = [c for c in axis.collections if type(c).__name__ == "PolyCollection"]
        assert len(bands) == int(flight.any()) + int(incomplete.any()) == 2
    # The figures' axes start and end at the same place across figures: they line up.
    lefts = {round(axis.get_position().x0, 6) for axis in time_axes}
    rights = {round(axis.get_position().x1, 6) for axis in time_axes}
    assert len(lefts) == len(rights) == 1


def test_off_plate_frames_without_force_are_shaded_incomplete_not_left_blank():
    """A foot on the floor off the plates with the other in the air: |F| below the threshold
    (no contact) and the wrench incomplete. The issue's force figure left those unshaded."""
    data = synthetic()
    contact = np.ones(len(data["time"]), dtype=bool)
    complete = contact.copy()
    contact[10:20] = complete[10:20] = False  # off the plates
    contact[40:45] = False  # flight
    trial = _trial(data["com"], ())
    trial = TrialResult(**{**_fields(trial), "contact": contact, "wrench_complete": complete})
    flight, incomplete = report_figures.shading_masks(trial)
    assert np.flatnonzero(incomplete).tolist() == list(range(10, 20))
    assert np.flatnonzero(flight).tolist() == list(range(40, 45))


def _fields(trial: TrialResult) -> dict:
    keys = ("label", "source", "time", "frame", "com", "kin", "cp", "acc", "grf", "cop")
    return {k: getattr(trial, k) for k in keys} | {
        "contact": trial.contact,
        "wrench_complete": trial.wrench_complete,
        "settings": trial.settings,
        "events": trial.events,
    }


def test_cop_is_drawn_only_where_it_is_defined(drawn):
    data = synthetic(seed=6)
    trial = _trial(data["com"], ())
    grf, cop = trial.grf.copy(), trial.cop.copy()
    grf[70] = [0.0, 0.0, 60.0]  # a low-force frame in contact: its CoP is 3 m off
    cop[70] = trial.com[70] + [3.0, 0.0, 0.0]
    trial = TrialResult(**{**_fields(trial), "grf": grf, "cop": cop})
    defined = report_figures.cop_defined(trial)
    assert not defined[70] and not defined[205]  # low force; the wrench incomplete
    assert defined[0] and not defined[130]  # contact; flight
    report_figures.trial_time_figures(trial)
    distance = drawn[1].axes[0].lines[0].get_ydata()
    assert np.isnan(distance[70]) and np.nanmax(distance) < 1.0
    top_view = drawn[2].axes[0]
    cop_line = next(line for line in top_view.lines if line.get_label() == "CoP")
    assert np.nanmax(np.abs(cop_line.get_xdata() - trial.com[:, 0])) < 1.0


# ---------------------------------------------------------------------- words and settings


def test_settings_are_labelled_with_units_and_the_crossovers_used():
    settings = record() | {
        "crossover": "auto",
        "crossovers_hz": {"x": [1.0, 0.4], "y": [1.0, 0.4], "z": [1.0, None]},
        "static": None,
        "vertical_bias": False,
        "hip": "harrington",
        "max_gap_frames": 10,
        "balance_leg_length_m": 0.93,
    }
    rows = dict(settings_rows(settings))
    assert rows["crossovers used (f1 / f2)"] == "x 1 / 0.4 Hz, y 1 / 0.4 Hz, z 1 Hz (no f2)"
    assert rows["flight threshold"] == "100 N"
    assert rows["vertical bias removal"] == "off"
    assert rows["gaps filled up to"] == "10 frames"
    assert rows["pendulum length l of ω0 = √(g/l)"] == "0.93 m"
    for label, value in rows.items():
        assert "_" not in label, label  # no raw keys (f1_hz, crossovers_hz, ...)
        assert "None" not in value, (label, value)
    assert crossovers_text(record()) == "f1 4 Hz, f2 0.4 Hz (every axis)"
    kalman = record() | {"method": "kalman", "crossover": "auto", "crossovers_hz": None}
    assert crossovers_text(kalman).startswith("none (a Kalman filter")
    assert dict(settings_rows(kalman))["crossover choice"].startswith("not used by this method")


def test_facts_say_where_the_subject_and_date_come_from(tmp_path):
    trial = _trial(synthetic()["com"], ())
    facts = trial_facts(trial, 80.0)
    assert facts.subject == "not recorded" and facts.date == "unknown"
    assert "not at its recorded path" in facts.date_origin
    source = tmp_path / "walk.c3d"
    source.write_bytes(b"")
    empty_sha256 = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    made_from = record() | {"source": str(source), "source_sha256": empty_sha256}
    facts = trial_facts(TrialResult(**{**_fields(trial), "settings": made_from}), 80.0)
    assert facts.date_origin == "modification date of the trial file walk.c3d"
    assert facts.date == datetime.fromtimestamp(source.stat().st_mtime, UTC).strftime("%Y-%m-%d")
    source.write_bytes(b"another trial")  # a different file at the recorded path: no date
    facts = trial_facts(TrialResult(**{**_fields(trial), "settings": made_from}), 80.0)
    assert facts.date == "unknown" and "SHA-256" in facts.date_origin
    recorded = record() | {"subject": "Jo", "session_date": "2024-03-01"}
    facts = trial_facts(TrialResult(**{**_fields(trial), "settings": recorded}), 30.0)
    assert (facts.subject, facts.date) == ("Jo", "2024-03-01")
    assert "recorded" in facts.subject_origin and "recorded" in facts.date_origin
    assert facts.mass == "72.0 kg (from --mass)"
    assert any("30 %" in flag for flag in facts.flags)  # wrench complete on few frames
    dated = recorded | {"session_date_source": "PROCESSING:Creation date"}
    facts = trial_facts(TrialResult(**{**_fields(trial), "settings": dated}), 30.0)
    assert facts.date_origin == "PROCESSING:Creation date in the trial file"


# ---------------------------------------------------------------------- end to end, real run


@pytest.fixture(scope="module")
def run_output(tmp_path_factory):
    """A real estimate of the shipped treadmill walk written as `comfusion run` writes it, with
    the events sidecar of the shared contract beside it (as the outputs side will write it)."""
    import comfusion
    from comfusion.events import trial_events
    from comfusion.results.writers import write_estimate

    folder = tmp_path_factory.mktemp("run")
    trial = comfusion.read_trial(
        Path(__file__).parent.parent / "sample_data" / "treadmill_walk.c3d"
    )
    estimate = comfusion.estimate(trial)
    csv = folder / "treadmill_walk.com.csv"
    write_estimate(estimate, csv, "csv", "test")
    events = trial_events(trial)
    _write_events_csv(folder / "treadmill_walk.com.events.csv", events)
    return csv, events


@pytest.fixture(scope="module")
def real_report(run_output, tmp_path_factory):
    """The report of the real run and of a copy of it without events (drawn in 2 processes)."""
    csv, _ = run_output
    folder = tmp_path_factory.mktemp("report")
    second = folder / "copy" / "walk2.com.csv"
    second.parent.mkdir()
    second.write_text(csv.read_text())  # a second trial without events nor sidecar
    output = folder / "report.html"
    summary = build_report([csv, second], output, jobs=2)
    return summary, output, [csv, second]


def test_report_of_a_real_run_shows_cycles_overlay_and_words(run_output, real_report, tmp_path):
    _, events = run_output
    summary, output, inputs = real_report
    # trial 1: 3 time figures + gait cycle; trial 2: 3; the study's overlay: 1
    assert summary.figures == 3 + 1 + 3 + 1
    report = parse(output)
    text = "".join(report.text)
    assert report.cells[("treadmill_walk", "events")].strip() == str(len(events))
    strides = report.cells[("trial-1", "strides")]
    assert strides.startswith("L ") and ", R " in strides
    assert report.cells[("trial-1", "body_mass")].startswith("75.0 kg")
    assert "crossovers used (f1 / f2)" in text and "None" not in text
    assert "f1_hz" not in text and "crossovers_hz" not in text  # no raw keys
    assert "Not shown (no gait cycles): walk2" in text
    assert "@page" in output.read_text() and "break-before:page" in output.read_text()
    # Drawn in this process, the same document (but its time stamp).
    again = tmp_path / "again.html"
    build_report(inputs, again, jobs=1)
    strip = lambda path: path.read_text().split("</h1>", 1)[1].split("</p>", 1)[1]  # noqa: E731
    assert strip(again) == strip(output)


def test_study_table_columns_fill_the_page_width(real_report):
    document = real_report[1].read_text()
    table = document.split('<table class="study">', 1)[1]
    widths = [float(w) for w in re.findall(r"width:([\d.]+)%", table.split("</colgroup>")[0])]
    header = table.split("</thead>", 1)[0]
    assert sum(widths) == pytest.approx(100.0, abs=0.05)
    subject = "<th rowspan=2>subject</th>" in header  # a column when a trial records one
    assert len(widths) == 16 + subject == header.count("<th rowspan=2>") + 6  # one per column
