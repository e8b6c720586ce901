"""The notebook API: ``comfusion.estimate`` on a path or a read trial, ``Result.to_dataframe``
(time index on the file's clock, units and provenance in ``attrs``), and the README's "Library
use" code blocks, run as written."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest
from sim_trials import simulated

import comfusion
from comfusion.errors import DataWarning
from comfusion.results.contract import CSV_COLUMNS

REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def result():
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return comfusion.estimate(comfusion.read_trial(path), comfusion.Options(balance=True))


def test_estimate_takes_a_path_or_a_trial_and_returns_an_estimate(result):
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        from_path = comfusion.estimate(path, comfusion.Options(balance=True))
    assert isinstance(result, comfusion.Estimate) and isinstance(result, comfusion.Result)
    np.testing.assert_array_equal(from_path.com, result.com)
    np.testing.assert_array_equal(from_path.mos, result.mos)


def test_the_dataframe_is_indexed_by_the_file_clock_with_units(result):
    df = result.to_dataframe()
    assert df.index.name == "time_s"
    np.testing.assert_allclose(df.index, (result.frame - 1) / result.point_rate_hz)
    assert list(df.columns[: len(CSV_COLUMNS)]) == CSV_COLUMNS
    following = list(df.columns[len(CSV_COLUMNS) :])  # the columns that follow the header
    assert [c for c in following if c.startswith("vel_")] == ["vel_x", "vel_y", "vel_z"]
    assert df["reconstructed"].dtype == bool
    np.testing.assert_array_equal(df["com_y"].to_numpy(), result.com[:, 1])
    np.testing.assert_array_equal(df["mos_ml"].to_numpy(), result.mos[:, 1])
    assert df["wrench_complete"].dtype == bool
    units = df.attrs["units"]
    assert set(units) == {"time_s", *df.columns}
    expected = {"com_x": "m", "acc_z": "m/s^2", "grf_y": "N", "vel_x": "m/s", "incl_ap": "rad"}
    assert {k: units[k] for k in expected} == expected
    assert df.attrs["provenance"]["events"] == len(result.events) == len(df.attrs["events"])
    assert df.attrs["provenance"]["velocity_source"] == result.velocity_source


def test_to_dataframe_imports_pandas_only_when_called(tmp_path):
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    code = (
        "import sys, warnings, comfusion\n"
        "warnings.simplefilter('ignore')\n"
        f"r = comfusion.estimate({str(path)!r}, comfusion.Options(balance=True))\n"
        "before = 'pandas' in sys.modules\n"
        "df = r.to_dataframe()\n"
        "print(before, 'pandas' in sys.modules, len(df))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[:2] == ["False", "True"]


def _library_use_blocks() -> list[str]:
    text = (REPO / "README.md").read_text()
    section = text.split("\n## Library use", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_readme_library_use_blocks_run(tmp_path, monkeypatch):
    blocks = _library_use_blocks()
    assert len(blocks) >= 2
    path, _ = simulated("treadmill-walk", 4.0, seed=41)
    shutil.copy(path, tmp_path / "trial.c3d")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        for block in blocks:
            exec(compile(block, "README.md", "exec"), namespace)
    assert (tmp_path / "trial.com.csv").is_file() and (tmp_path / "trial.com.h5").is_file()
    assert namespace["df"].index.name == "time_s"
    assert namespace["com"].shape == namespace["result"].com.shape
