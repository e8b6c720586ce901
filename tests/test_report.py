"""The HTML report: reads result files laid out as the output contract says (written here with
pandas and h5py, not by the pipeline), embeds valid PNG figures and shows the right numbers."""

from __future__ import annotations

import base64
import io
import json
import math
import sys
import warnings
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion.app.report import ReportSummary, build_report, summarize_trial
from comfusion.errors import ComfusionError, DataWarning
from comfusion.results.readers import TrialResult, load_results

# The contract's header, spelled out here so that the test checks the contract, not the code.
CONTRACT = [
    *("frame", "time", "com_x", "com_y", "com_z", "kin_x", "kin_y", "kin_z", "cp_x", "cp_y"),
    *("cp_z", "acc_x", "acc_y", "acc_z", "grf_x", "grf_y", "grf_z", "cop_x", "cop_y", "cop_z"),
    *("contact", "wrench_complete"),
]
RATE = 100.0
N = 300
SPEED = 1.3  # m/s along the progression
LATERAL_DRIFT = 0.1  # m over the trial
CLIMB = 0.8  # m over the trial, vertical (a ramp)
FLIGHT = slice(120, 150)  # 30 frames: contact 90 %
INCOMPLETE = slice(200, 260)  # 60 frames: wrench complete 80 %
KIN_GAP = slice(50, 60)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic(vertical: str = "+z", seed: int = 0) -> dict[str, np.ndarray]:
    """A 3 s walking-like result in the contract's arrays, with the lab's vertical ``vertical``
    (+z, +y or -y): progression along x, lateral along the other horizontal axis."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / RATE
    phase = 2 * np.pi * t / t[-1]  # whole periods over the trial: sway is zero at both ends
    progression = 0.4 + SPEED * t + 0.01 * np.sin(4 * phase)
    lateral = 0.05 + LATERAL_DRIFT * t / t[-1] + 0.02 * np.sin(2 * phase)
    height = 0.95 + CLIMB * t / t[-1] + 0.025 * np.sin(4 * phase)
    up = "xyz".index(vertical[-1])
    sign = -1.0 if vertical[0] == "-" else 1.0
    lateral_axis = next(a for a in (1, 2) if a != up)

    def lab(prog, lat, vert):
        out = np.empty((len(prog), 3))
        out[:, 0], out[:, lateral_axis], out[:, up] = prog, lat, sign * vert
        return out

    com = lab(progression, lateral, height)
    kin = com + lab(np.full(N, 0.012), np.full(N, -0.004), np.full(N, 0.021))
    kin += rng.normal(0, 0.002, (N, 3))
    kin[KIN_GAP] = np.nan
    cp = com + rng.normal(0, 0.003, (N, 3))
    contact = np.ones(N, dtype=bool)
    contact[FLIGHT] = False
    wrench_complete = np.ones(N, dtype=bool)
    wrench_complete[INCOMPLETE] = False
    vertical_force = 700 + 180 * np.sin(4 * phase)
    vertical_force[FLIGHT] = rng.normal(0, 3, FLIGHT.stop - FLIGHT.start)
    grf = lab(30 * np.sin(4 * phase), 10 * np.cos(2 * phase), vertical_force)
    cop = lab(
        progression + 0.1 * np.sin(8 * phase), lateral + 0.08 * np.sign(np.sin(8 * phase)), 0 * t
    )
    cop[~contact] = np.nan
    acc = rng.normal(0, 0.5, (N, 3))
    return {
        "frame": np.arange(N) + 17,
        "time": t,
        "com": com,
        "kin": kin,
        "cp": cp,
        "acc": acc,
        "grf": grf,
        "cop": cop,
        "contact": contact,
        "wrench_complete": wrench_complete,
    }


def record(vertical: str = "+z", mass: float = 72.0) -> dict:
    return {
        "comfusion_version": "0.1.0",
        "fingerprint": "abc123",
        "source": "/lab/trial.c3d",
        "source_sha256": "0" * 64,
        "frames": N,
        "mass_kg": mass,
        "mass_source": "--mass",
        "table": "dumas",
        "sex": "male",
        "markerset": "pig",
        "method": "complementary",
        "mode": "zero-phase",
        "crossover": "fixed",
        "f1_hz": 4.0,
        "f2_hz": 0.4,
        "flight_threshold_n": 100.0,
        "zero": None,
        "point_rate_hz": RATE,
        "analog_rate_hz": 1000.0,
        "vertical_axis": vertical,
        "units": {"position": "m", "acceleration": "m/s^2", "force": "N", "time": "s"},
        "notes": ["plate 2 zeroed on the first 0.1 s"],
    }


def write_csv(path: Path, data: dict, sidecar: dict | None) -> Path:
    import pandas as pd

    columns = {"frame": data["frame"], "time": data["time"]}
    for name in ("com", "kin", "cp", "acc", "grf", "cop"):
        for k, axis in enumerate("xyz"):
            columns[f"{name}_{axis}"] = data[name][:, k]
    columns["contact"] = data["contact"].astype(int)
    columns["wrench_complete"] = data["wrench_complete"].astype(int)
    columns["kin_part_x"] = data["kin"][:, 0]  # optional columns may follow
    table = pd.DataFrame(columns)
    assert list(table.columns[:22]) == CONTRACT
    path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(path, index=False, na_rep="NaN")
    if sidecar is not None:
        path.with_name(path.name + ".json").write_text(json.dumps(sidecar))
    return path


def write_hdf5(path: Path, trials: dict[str, tuple[dict, dict | None]]) -> Path:
    import h5py

    with h5py.File(path, "w") as handle:
        for name, (data, attributes) in trials.items():
            group = handle.create_group(name)
            for key, values in data.items():
                group.create_dataset(key, data=np.asarray(values, dtype=float))
            for key, value in (attributes or {}).items():
                if value is None:
                    value = ""
                elif isinstance(value, list):
                    value = "\n".join(value)
                elif isinstance(value, dict):
                    value = str(value)
                group.attrs[key] = value
    return path


def expected(data: dict) -> dict[str, float]:
    """Summary numbers computed from the synthetic construction."""
    duration = (N - 1) / RATE
    excursion = 1000 * (data["com"].max(axis=0) - data["com"].min(axis=0))
    difference = 1000 * np.nanmax(np.abs(data["com"] - data["kin"]), axis=0)
    numbers = {
        "frames": N,
        "duration_s": duration,
        # displacement SPEED * duration along the progression, LATERAL_DRIFT across it
        "speed_m_s": math.hypot(SPEED * duration, LATERAL_DRIFT) / duration,
        "contact_pct": 100 * (N - (FLIGHT.stop - FLIGHT.start)) / N,
        "wrench_complete_pct": 100 * (N - (INCOMPLETE.stop - INCOMPLETE.start)) / N,
    }
    for k, axis in enumerate("xyz"):
        numbers[f"excursion_{axis}_mm"] = excursion[k]
        numbers[f"max_fused_kin_{axis}_mm"] = difference[k]
    return numbers


DIGITS = {"frames": 0, "duration_s": 3, "speed_m_s": 3, "contact_pct": 1, "wrench_complete_pct": 1}


class ReportParser(HTMLParser):
    """Embedded images, and every cell with a data-key, by section (trial-k or study row)."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.cells: dict[tuple[str, str], str] = {}
        self.external: list[str] = []
        self.text: list[str] = []
        self._section = "top"
        self._row: str | None = None
        self._key: str | None = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self._section = attrs["id"]
        if tag == "tr":
            self._row = attrs.get("data-trial")
        if tag == "img":
            self.images.append(attrs["src"])
        if tag in ("link", "script") or (tag == "img" and not attrs["src"].startswith("data:")):
            self.external.append(tag)
        if "data-key" in attrs:
            self._key = attrs["data-key"]
            self.cells[(self._row or self._section, self._key)] = ""

    def handle_endtag(self, tag):
        if tag in ("td", "p"):
            self._key = None
        if tag == "tr":
            self._row = None

    def handle_data(self, data):
        self.text.append(data)
        if self._key is not None:
            where = self._row or self._section
            self.cells[(where, self._key)] += data


def parse(path: Path) -> ReportParser:
    parser = ReportParser()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def check_png(source: str) -> None:
    from matplotlib.image import imread

    assert source.startswith("data:image/png;base64,")
    payload = base64.b64decode(source.split(",", 1)[1], validate=True)
    assert payload[:8] == PNG_SIGNATURE
    assert 5_000 < len(payload) <= 150_000, len(payload)
    pixels = imread(io.BytesIO(payload), format="png")
    height, width = pixels.shape[:2]
    assert 200 <= height <= 1200 and 600 <= width <= 1200
    rgb = pixels[..., :3].reshape(-1, 3)
    assert rgb.std(axis=0).max() > 0.05  # not a blank canvas
    # lines, text, shading (a simple figure keeps ~20 of the palette's 128 colours)
    assert len(np.unique((rgb * 255).astype(np.uint8), axis=0)) > 12


def check_numbers(cells: dict, where: str, numbers: dict[str, float]) -> None:
    for key, value in numbers.items():
        text = cells[(where, key)].strip()
        digits = DIGITS.get(key, 1)  # the mm quantities show 0.1 mm
        assert abs(float(text) - value) <= 0.5 * 10.0**-digits + 1e-9, (where, key, text, value)


def test_csv_report_has_valid_figures_and_the_right_numbers(tmp_path):
    data = synthetic()
    csv = write_csv(tmp_path / "walk.com.csv", data, record())
    output = tmp_path / "out" / "report.html"
    summary = build_report([csv], output, title="Gait lab, subject 7")
    assert isinstance(summary, ReportSummary)
    assert (summary.n_trials, summary.figures, summary.output) == (1, 3, output)
    report = parse(output)
    assert len(report.images) == 3
    for image in report.images:
        check_png(image)
    assert report.external == []  # self-contained
    check_numbers(report.cells, "trial-1", expected(data))
    text = "".join(report.text)
    assert "Gait lab, subject 7" in text
    assert report.cells[("trial-1", "body_mass")].startswith("72.0 kg (from --mass)")
    assert "complementary" in text and "plate 2 zeroed" in text
    assert "settings unknown" not in text
    assert [p.name for p in output.parent.iterdir()] == ["report.html"]  # no temporary left


def test_hdf5_study_uses_each_trials_vertical_axis(tmp_path):
    """A +y-up trial: horizontal is x-z, so the climb along y must not enter the speed."""
    upright, y_up, y_down = synthetic("+z", 1), synthetic("+y", 2), synthetic("-y", 3)
    study = write_hdf5(
        tmp_path / "study.h5",
        {
            "walk_z": (upright, record("+z")),
            "walk_y": (y_up, record("+y", mass=80.0)),
            "walk_minus_y": (y_down, record("-y")),
        },
    )
    output = tmp_path / "study.html"
    summary = build_report([study], output)
    assert (summary.n_trials, summary.figures) == (3, 9)
    report = parse(output)
    for image in report.images:
        check_png(image)
    for name, data in (("walk_z", upright), ("walk_y", y_up), ("walk_minus_y", y_down)):
        study_row = {k: v for k, v in expected(data).items() if k != "frames"}
        check_numbers(report.cells, name, study_row)  # the study table row
    assert report.cells[("walk_y", "mass_kg")].strip() == "80.0"
    # Treating the +y trial as +z would mix the climb into the speed: make sure it would differ.
    wrong = summarize_trial(
        TrialResult(label="w", source="w", settings={"vertical_axis": "+z"}, **_fields(y_up))
    )
    assert abs(wrong.speed_m_s - expected(y_up)["speed_m_s"]) > 0.01


def _fields(data: dict) -> dict:
    return {
        **{k: np.asarray(v, dtype=float) for k, v in data.items()},
        "frame": np.asarray(data["frame"]),
        "contact": np.asarray(data["contact"], dtype=bool),
        "wrench_complete": np.asarray(data["wrench_complete"], dtype=bool),
    }


def test_folder_input_is_searched_recursively(tmp_path):
    folder = tmp_path / "results"
    write_csv(folder / "s1" / "walk1.com.csv", synthetic(seed=4), record())
    write_csv(folder / "s2" / "walk2.com.csv", synthetic(seed=5), None)
    write_hdf5(folder / "s2" / "study.hdf5", {"run": (synthetic(seed=6), record())})
    (folder / "s2" / "notes.csv").write_text("subject,height\n7,1.80\n")  # not a result
    (folder / "s1" / ".walk1.com.csv.tmp.part.csv").write_text("frame,time\n")  # hidden
    output = tmp_path / "report.html"
    with pytest.warns(DataWarning, match="notes.csv"):
        summary = build_report([folder], output)
    assert (summary.n_trials, summary.figures) == (3, 9)
    labels = [trial.label for trial in summary.trials]
    assert labels == ["walk1", "run", "walk2"]  # folder contents in path order
    report = parse(output)
    assert len(report.images) == 9
    assert {row for row, _ in report.cells if not row.startswith("trial-")} == set(labels)


def test_missing_sidecar_says_settings_unknown(tmp_path):
    data = synthetic(seed=7)
    csv = write_csv(tmp_path / "walk.com.csv", data, None)
    output = tmp_path / "report.html"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # +z is right for this trial: no warning either
        summary = build_report([csv], output)
    assert summary.n_trials == 1
    report = parse(output)
    assert "settings unknown" in report.cells[("trial-1", "settings")]
    check_numbers(report.cells, "trial-1", expected(data))


def test_corrupt_sidecar_warns_and_reports(tmp_path):
    csv = write_csv(tmp_path / "walk.com.csv", synthetic(), None)
    csv.with_name(csv.name + ".json").write_text("{not json")
    with pytest.warns(DataWarning, match="sidecar"):
        (trial,) = load_results([csv])
    assert trial.settings is None and "unreadable sidecar" in trial.settings_origin


def test_unrecorded_vertical_that_is_not_z_warns(tmp_path):
    csv = write_csv(tmp_path / "walk.com.csv", synthetic("+y"), None)
    with pytest.warns(DataWarning, match=r"\+y"):
        load_results([csv])


def _bad_header(tmp_path: Path) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("frame,time,x,y,z\n1,0.0,1,2,3\n")
    return path


def _bad_value(tmp_path: Path) -> Path:
    path = write_csv(tmp_path / "bad.com.csv", synthetic(), None)
    lines = path.read_text().splitlines()
    lines[4] = lines[4].replace(",", ",oops,", 1)
    path.write_text("\n".join(lines) + "\n")
    return path


def _not_hdf5(tmp_path: Path) -> Path:
    path = tmp_path / "bad.h5"
    path.write_bytes(b"this is not an HDF5 file at all\n" * 10)
    return path


def _missing_dataset(tmp_path: Path) -> Path:
    data = synthetic()
    del data["cop"]
    return write_hdf5(tmp_path / "bad.h5", {"walk": (data, record())})


def _header_only(tmp_path: Path) -> Path:
    path = tmp_path / "bad.com.csv"
    path.write_text(",".join(CONTRACT) + "\n")
    return path


def _time_backwards(tmp_path: Path) -> Path:
    data = synthetic()
    data["time"] = data["time"][::-1].copy()
    return write_csv(tmp_path / "bad.com.csv", data, None)


def _c3d(tmp_path: Path) -> Path:
    path = tmp_path / "bad.c3d"
    path.write_bytes(b"\x02\x50" + bytes(510))
    return path


@pytest.mark.parametrize(
    ("make", "cause"),
    [
        (_bad_header, "not a comfusion result CSV"),
        (_bad_value, "line 5"),
        (_not_hdf5, "not a readable HDF5 file"),
        (_missing_dataset, "missing datasets cop"),
        (_header_only, "no frames"),
        (_time_backwards, "not increasing"),
        (_c3d, "comfusion run"),
        (lambda tmp_path: tmp_path / "absent.csv", "no such file"),
    ],
)
def test_bad_input_is_a_one_line_error_naming_the_file(tmp_path, make, cause):
    bad = make(tmp_path)
    good = write_csv(tmp_path / "good.com.csv", synthetic(), record())
    output = tmp_path / "report.html"
    with pytest.raises(ComfusionError) as caught:
        build_report([good, bad], output)
    message = str(caught.value)
    assert "\n" not in message
    assert str(bad) in message and cause in message
    assert not output.exists()


def test_empty_folder_is_an_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ComfusionError, match="no result files"):
        build_report([tmp_path / "empty"], tmp_path / "report.html")


def test_missing_matplotlib_is_an_actionable_error(tmp_path, monkeypatch):
    csv = write_csv(tmp_path / "walk.com.csv", synthetic(), record())
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    with pytest.raises(ComfusionError, match=r"pip install 'comfusion\[report\]'"):
        build_report([csv], tmp_path / "report.html")
    assert not (tmp_path / "report.html").exists()


def test_same_stem_in_two_folders_gets_distinct_labels(tmp_path):
    first = write_csv(tmp_path / "a" / "walk.com.csv", synthetic(), None)
    second = write_csv(tmp_path / "b" / "walk.com.csv", synthetic(seed=9), None)
    trials = load_results([first, second, first])  # the repeated file is read once
    assert len(trials) == 2
    assert len({trial.label for trial in trials}) == 2


def test_long_noisy_trial_keeps_figures_light(tmp_path):
    rng = np.random.default_rng(11)
    n = 6000
    data = {
        "frame": np.arange(n),
        "time": np.arange(n) / 200.0,
        **{key: rng.normal(0, 0.3, (n, 3)) for key in ("com", "kin", "cp", "acc", "cop")},
        "grf": rng.normal(600, 300, (n, 3)),
        "contact": rng.random(n) > 0.3,
        "wrench_complete": rng.random(n) > 0.2,
    }
    csv = write_csv(tmp_path / "noisy.com.csv", data, record())
    output = tmp_path / "report.html"
    build_report([csv], output)
    for image in parse(output).images:
        check_png(image)


# ----------------------------------------------------------------------------- summary numbers


def _trial(com, kin=None, vertical="+z", time=None) -> TrialResult:
    n = len(com)
    nan = np.full((n, 3), np.nan)
    return TrialResult(
        label="t",
        source="t",
        time=np.arange(n) * 0.01 if time is None else time,
        frame=np.arange(n),
        com=com,
        kin=com if kin is None else kin,
        cp=nan,
        acc=nan,
        grf=nan,
        cop=nan,
        contact=np.zeros(n, dtype=bool),
        wrench_complete=np.ones(n, dtype=bool),
        settings={"vertical_axis": vertical},
    )


def test_summary_of_a_small_exact_case():
    com = np.array([[0.0, 0.0, 1.0], [0.3, 0.4, 1.2], [np.nan, np.nan, np.nan], [0.6, 0.8, 0.9]])
    kin = com + np.array([[0.001, 0, 0], [0, -0.002, 0], [0, 0, 0], [0, 0, 0.005]])
    summary = summarize_trial(_trial(com, kin, time=np.array([0.0, 0.5, 1.0, 2.0])))
    assert summary.duration_s == 2.0
    assert np.allclose(summary.excursion_mm, [600.0, 800.0, 300.0])
    assert summary.speed_m_s == pytest.approx(0.5)  # 1 m horizontally in 2 s
    assert np.allclose(summary.max_fused_minus_kin_mm, [1.0, 2.0, 5.0])
    assert (summary.contact_pct, summary.wrench_complete_pct) == (0.0, 100.0)


def test_summary_of_an_all_nan_com_is_nan():
    summary = summarize_trial(_trial(np.full((5, 3), np.nan)))
    assert math.isnan(summary.speed_m_s)
    assert all(math.isnan(v) for v in summary.excursion_mm + summary.max_fused_minus_kin_mm)


finite = st.floats(-5, 5, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    velocity=st.tuples(finite, finite, finite),
    start=st.tuples(finite, finite, finite),
    vertical=st.sampled_from(["+x", "-x", "+y", "-y", "+z", "-z"]),
    n=st.integers(2, 50),
)
def test_speed_is_the_horizontal_velocity_of_straight_motion(velocity, start, vertical, n):
    time = np.arange(n) * 0.01
    com = np.asarray(start) + np.outer(time, velocity)
    up = "xyz".index(vertical[-1])
    horizontal = [v for k, v in enumerate(velocity) if k != up]
    summary = summarize_trial(_trial(com, vertical=vertical))
    assert summary.speed_m_s == pytest.approx(math.hypot(*horizontal), rel=1e-6, abs=1e-9)
    ranges = np.abs(np.asarray(velocity)) * time[-1] * 1000
    assert np.allclose(summary.excursion_mm, ranges, rtol=1e-6, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    offset=st.tuples(finite, finite, finite),
    vertical=st.sampled_from(["+y", "+z", "-z"]),
)
def test_summary_does_not_depend_on_the_lab_origin(seed, offset, vertical):
    rng = np.random.default_rng(seed)
    com = rng.normal(0, 0.5, (20, 3))
    kin = com + rng.normal(0, 0.01, (20, 3))
    com[rng.random(20) < 0.2] = np.nan
    moved = summarize_trial(_trial(com + offset, kin + offset, vertical))
    here = summarize_trial(_trial(com, kin, vertical))
    assert np.allclose(moved.excursion_mm, here.excursion_mm, atol=1e-6, equal_nan=True)
    assert np.allclose(
        moved.max_fused_minus_kin_mm, here.max_fused_minus_kin_mm, atol=1e-6, equal_nan=True
    )
    assert math.isclose(moved.speed_m_s, here.speed_m_s, abs_tol=1e-6) or (
        math.isnan(moved.speed_m_s) and math.isnan(here.speed_m_s)
    )
    assert all(v >= 0 for v in here.max_fused_minus_kin_mm if not math.isnan(v))


def test_folder_without_results_is_an_error(tmp_path):
    (tmp_path / "notes.csv").write_text("subject,height\n7,1.80\n")
    with pytest.warns(DataWarning), pytest.raises(ComfusionError, match="no comfusion result"):
        load_results([tmp_path])
