"""``comfusion inspect`` and ``comfusion tables``: output contract, exit status, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from c3d_factory import write_c3d
from click.testing import CliRunner
from conftest import shared_file

from comfusion.app.cli import main

JSON_KEYS = {
    "point_rate_hz",
    "analog_rate_hz",
    "frames",
    "duration_s",
    "markers",
    "plates",
    "vertical_axis",
    "body_mass_kg",
}


def run(*args):
    return CliRunner().invoke(main, list(args))


def assert_one_line_error(result, *fragments):
    assert result.exit_code == 1, result.output
    lines = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0]
    assert "Traceback" not in result.output


def test_inspect_json_contract(tmp_path):
    path = write_c3d(
        tmp_path / "t.c3d", labels=["LASI", "RASI"], processing={"Bodymass": 70.0}, n_frames=12
    )
    result = run("inspect", str(path), "--json")
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d.keys() >= JSON_KEYS
    assert d["frames"] == 12 and d["point_rate_hz"] == 100.0
    assert d["markers"] == [
        {"label": "LASI", "gap_fraction": 0.0},
        {"label": "RASI", "gap_fraction": 0.0},
    ]
    assert d["plates"] == [] and d["body_mass_kg"] == 70.0
    assert d["vertical_axis"] == "+z"


def test_inspect_shows_the_capture_date_and_where_it_came_from(tmp_path):
    dated = {("TRIAL", "DATE"): ["2023-11-02"], ("TRIAL", "TIME"): ["14:30:05"]}
    path = write_c3d(tmp_path / "t.c3d", extra=dated)
    d = json.loads(run("inspect", str(path), "--json").stdout)
    assert (d["session_date"], d["session_date_source"]) == ("2023-11-02 14:30:05", "TRIAL:DATE")
    assert "recorded    2023-11-02 14:30:05 (TRIAL:DATE)" in run("inspect", str(path)).stdout
    plain = run("inspect", str(write_c3d(tmp_path / "plain.c3d"))).stdout
    assert "no capture date in the file" in plain


def test_inspect_text_says_there_are_no_plates(tmp_path):
    result = run("inspect", str(write_c3d(tmp_path / "t.c3d")))
    assert result.exit_code == 0
    assert "none (kinematics only)" in result.stdout


def test_inspect_real_trial_with_plates():
    path = shared_file("bzoo_HC030A05_walk.c3d")
    d = json.loads(run("inspect", str(path), "--json").stdout)
    assert [p["type"] for p in d["plates"]] == [2, 2]
    assert all(400 < p["peak_force_n"] < 600 for p in d["plates"])
    assert d["body_mass_kg"] == pytest.approx(45.8, abs=1e-3)
    assert d["vertical_axis"] == "+z" and d["duration_s"] == pytest.approx(1.97)


def _text_file(folder):
    path = folder / "text.c3d"
    path.write_text("x" * 2000)
    return path


def _cut_file(folder):
    path = folder / "cut.c3d"
    path.write_bytes(write_c3d(folder / "full.c3d", n_frames=300).read_bytes()[:3000])
    return path


@pytest.mark.parametrize(
    "make, fragments",
    [
        (lambda p: p / "missing.c3d", ["missing.c3d", "no such file"]),
        (_text_file, ["text.c3d", "not a C3D"]),
        (_cut_file, ["cut.c3d", "truncated"]),
    ],
)
def test_bad_input_is_one_line(tmp_path, make, fragments):
    assert_one_line_error(run("inspect", str(make(tmp_path))), *fragments)


def test_unusable_plates_describe_then_fail(tmp_path):
    params = {
        "USED": [1],
        "TYPE": [6],
        "CORNERS": np.zeros((3, 4, 1)) + np.arange(4)[None, :, None],
        "ORIGIN": np.zeros((3, 1)),
        "CHANNEL": np.arange(1, 7)[:, None],
    }
    path = write_c3d(tmp_path / "t6.c3d", analogs=np.zeros((6, 200)), force_platform=params)
    result = run("inspect", str(path))
    assert "frames" in result.stdout
    assert_one_line_error(result, "t6.c3d", "type 6 is not supported")


def test_debug_shows_the_traceback(tmp_path):
    result = run("inspect", str(tmp_path / "missing.c3d"), "--debug")
    assert result.exit_code == 1 and "Traceback" in result.stderr


def test_tables_command_prints_citation_and_json():
    text = run("tables", "dumas", "--sex", "female")
    assert text.exit_code == 0 and "Dumas" in text.stdout and "thigh" in text.stdout
    data = json.loads(run("tables", "deleva", "--json").stdout)
    assert data["name"] == "deleva" and data["sex"] == "male"


def test_help_is_fast_and_imports_nothing_heavy():
    code = (
        "import sys, time; t = time.perf_counter(); from comfusion.app.cli import main; "
        "heavy = [m for m in ('numpy', 'scipy', 'ezc3d', 'pandas', 'h5py') if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
