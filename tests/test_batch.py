"""Batch runs: inputs, outputs, reruns, failures that never stop the others, formats, Dask."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import ezc3d
import h5py
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from sim_trials import simulated

from comfusion.app.batch import Task, expand_inputs, plan_tasks, run_tasks
from comfusion.app.cli import main
from comfusion.errors import ComfusionError
from comfusion.io import read_trial
from comfusion.pipeline import Options
from comfusion.results.contract import CSV_COLUMNS, RECONSTRUCTED_COLUMN


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture
def session(tmp_path):
    """A session folder: two good trials (one in a sub-folder, one with an upper-case
    extension), a corrupt file and a truncated one."""
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    stand, _ = simulated("standing", 3.0, seed=42)
    folder = tmp_path / "session"
    (folder / "day2").mkdir(parents=True)
    shutil.copy(walk, folder / "walk.c3d")
    shutil.copy(stand, folder / "day2" / "STAND.C3D")
    (folder / "corrupt.c3d").write_bytes(b"\x02\x50" + os.urandom(3000))
    (folder / "truncated.c3d").write_bytes(walk.read_bytes()[: len(walk.read_bytes()) // 2])
    (folder / "notes.txt").write_text("not a trial")
    return folder


def test_expand_inputs_files_folders_globs(session):
    found = expand_inputs([str(session)])
    names = sorted(p.name for p, _ in found)
    assert names == ["STAND.C3D", "corrupt.c3d", "truncated.c3d", "walk.c3d"]
    relative = {p.name: r for p, r in found}
    assert relative["STAND.C3D"] == Path("day2/STAND.C3D")
    globbed = expand_inputs([str(session / "*.c3d"), str(session / "walk.c3d")])
    assert sorted(p.name for p, _ in globbed) == ["corrupt.c3d", "truncated.c3d", "walk.c3d"]


def test_output_planning(session, tmp_path):
    trials = expand_inputs([str(session)])
    options = Options()
    beside, _ = plan_tasks(trials, None, "csv", options)
    assert {t.output.name for t in beside} >= {"walk.com.csv", "STAND.com.csv"}
    assert all(t.output.parent == t.trial.parent for t in beside)
    into, _ = plan_tasks(trials, f"{tmp_path}/out/", "csv", options)
    assert tmp_path / "out" / "day2" / "STAND.com.csv" in {t.output for t in into}
    _, study = plan_tasks(trials, str(tmp_path / "study.h5"), "hdf5", options)
    assert study == tmp_path / "study.h5"
    with pytest.raises(ComfusionError, match="one file"):
        plan_tasks(trials, str(tmp_path / "one.csv"), "csv", options)
    with pytest.raises(ComfusionError, match="one trial"):
        plan_tasks(trials, "-", "csv", options)


def test_a_bad_trial_never_stops_the_others(session, tmp_path):
    out = tmp_path / "out"
    log = tmp_path / "log.jsonl"
    result = cli("run", session, "-o", f"{out}/", "--jobs", 2, "--log-json", log)
    assert result.exit_code == 1
    assert (out / "walk.com.csv").exists() and (out / "day2" / "STAND.com.csv").exists()
    assert not (out / "corrupt.com.csv").exists() and not (out / "truncated.com.csv").exists()
    assert not list(out.rglob("*.part"))
    summary = result.stderr.splitlines()
    assert any("2 done, 0 skipped (up to date), 2 failed" in line for line in summary)
    assert any("truncated.c3d: truncated C3D file" in line for line in summary)
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(records) == 4
    keys = {"file", "status", "frames", "mass_kg", "mass_source", "contact_pct", "method"}
    assert keys | {"seconds", "error", "reconstruction"} <= records[0].keys()
    failed = {Path(r["file"]).name for r in records if r["status"] == "failed"}
    assert failed == {"corrupt.c3d", "truncated.c3d"}
    done = next(r for r in records if r["status"] == "done")
    assert {"markers", "frames", "longest_stretch_frames"} <= done["reconstruction"].keys()


def test_csv_contract_and_rerun_skip(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    trial = tmp_path / "walk.c3d"
    shutil.copy(walk, trial)
    assert cli("run", trial).exit_code == 0
    output = tmp_path / "walk.com.csv"
    table = pd.read_csv(output)
    # the contract's header, then the columns that may follow it
    assert list(table.columns)[: len(CSV_COLUMNS)] == CSV_COLUMNS
    assert RECONSTRUCTED_COLUMN in table.columns
    assert set(table[RECONSTRUCTED_COLUMN]) <= {0, 1}
    frames = read_trial(trial).frame_numbers
    np.testing.assert_array_equal(table["frame"], frames)
    assert set(table["contact"].unique()) <= {0, 1}
    provenance = json.loads((tmp_path / "walk.com.csv.json").read_text())
    assert provenance["source_sha256"] and provenance["mass_source"]
    again = cli("run", trial)
    assert again.exit_code == 0 and "1 skipped (up to date)" in again.stderr
    changed = cli("run", trial, "--f1", 3.0)
    assert "1 done" in changed.stderr  # the settings changed: redone
    forced = cli("run", trial, "--f1", 3.0, "--overwrite")
    assert "1 done" in forced.stderr


def test_stdout_output(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    result = cli("run", walk, "-o", "-", "--quiet")
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert lines[0].startswith(",".join(CSV_COLUMNS) + ",")
    assert len(lines) == read_trial(walk).n_frames + 1


def test_hdf5_study_file_round_trip(session, tmp_path):
    study = tmp_path / "study.h5"
    result = cli("run", session, "--format", "hdf5", "-o", study, "--jobs", 2)
    assert result.exit_code == 1  # the two bad trials
    with h5py.File(study) as handle:
        assert set(handle) == {"walk", "STAND"}
        group = handle["walk"]
        for name in ("frame", "time", "com", "kin", "cp", "acc", "grf", "cop"):
            assert name in group
        assert group["com"].shape[1] == 3 and group["com"].attrs["units"] == "m"
        for attr in ("mass_kg", "mass_source", "table", "sex", "markerset", "method", "mode"):
            assert attr in group.attrs
        for attr in ("f1_hz", "f2_hz", "flight_threshold_n", "point_rate_hz", "analog_rate_hz"):
            assert attr in group.attrs
        assert len(group.attrs["source_sha256"]) == 64 and group.attrs["comfusion_version"]
        csv = cli("run", session / "walk.c3d", "-o", "-", "--quiet").stdout
        table = pd.read_csv(pd.io.common.StringIO(csv))
        np.testing.assert_allclose(group["com"][:, 0], table["com_x"], atol=1e-6)


def test_c3d_output_is_readable_by_viewers_and_by_us(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    out = tmp_path / "walk.com.c3d"
    assert cli("run", walk, "--format", "c3d", "-o", out).exit_code == 0
    copy = read_trial(out)
    original = read_trial(walk)
    fused = copy.point("CentreOfMass")
    kin = copy.point("CentreOfMassKin")
    csv = pd.read_csv(pd.io.common.StringIO(cli("run", walk, "-o", "-", "--quiet").stdout))
    np.testing.assert_allclose(fused[:, 2], csv["com_z"], atol=2e-4)  # float32 in mm
    np.testing.assert_allclose(kin[:, 0], csv["kin_x"], atol=2e-4)
    assert copy.n_frames == original.n_frames and len(copy.plates) == len(original.plates)
    labels = ezc3d.c3d(str(out))["parameters"]["POINT"]["LABELS"]["value"]
    assert "CentreOfMass" in labels and "CentreOfMassKin" in labels


def crash_on_corrupt(task: Task):
    """A worker that dies like a segfaulting C library on one trial."""
    from comfusion.app.batch import process_task

    if task.trial.name == "walk.c3d":
        os.abort()
    return process_task(task)


def test_a_worker_that_dies_is_pinned_on_its_trial(session, tmp_path):
    trials = expand_inputs([str(session)])
    tasks, _ = plan_tasks(trials, f"{tmp_path}/out/", "csv", Options())
    results = []
    run_tasks(tasks, 2, results.append, worker=crash_on_corrupt)
    by_name = {Path(r.file).name: r for r in results}
    assert len(results) == 4
    assert by_name["walk.c3d"].status == "failed"
    assert "worker process died" in by_name["walk.c3d"].error
    assert by_name["STAND.C3D"].status == "done"


def test_dask_cluster_gives_the_same_outputs(session, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        result = cli("run", session, "-o", f"{out}/", "--dask", cluster.scheduler_address)
    assert result.exit_code == 1
    local = tmp_path / "local"
    cli("run", session, "-o", f"{local}/", "--jobs", 1)
    for name in ("walk.com.csv", "day2/STAND.com.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(out / name), pd.read_csv(local / name))


def test_interrupted_run_leaves_no_partial_file(tmp_path):
    """Kill a run while it writes: no truncated file may look valid."""
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    folder = tmp_path / "in"
    folder.mkdir()
    for i in range(6):
        shutil.copy(walk, folder / f"t{i}.c3d")
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "comfusion", "run", folder, "-o", f"{out}/", "--jobs", "2"],
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    try:
        process.wait(timeout=2.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    for csv in out.rglob("*.com.csv"):
        table = pd.read_csv(csv)
        assert len(table) == read_trial(walk).n_frames
    # a write cut by SIGKILL can only leave a hidden temporary, never a file that looks valid
    assert all(p.name.startswith(".") for p in out.rglob("*.part"))


def test_a_trial_without_plates_gets_its_kinematic_com_unless_plates_are_required(tmp_path):
    """Plug-in Gait markers but no FORCE_PLATFORM (a static capture, a plate-less room): `run`
    writes kin with a one-line warning and exit 0, recorded as kinematic; --require-plates makes
    it the error; a batch with a plated trial beside it is not failed by it."""
    import json

    from c3d_factory import write_c3d

    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    trial = read_trial(walk)
    folder = tmp_path / "session"
    folder.mkdir()
    path = write_c3d(
        folder / "markers_only.c3d",
        labels=list(trial.labels),
        points=trial.points * 1000.0,
        point_rate=trial.point_rate_hz,
        processing={"Bodymass": 75.0},
    )
    done = cli("run", path, "-o", tmp_path / "a.csv")
    assert done.exit_code == 0, done.stderr
    warned = [line for line in done.stderr.splitlines() if "warning" in line]
    assert warned == [
        f"comfusion: warning: {path}: the trial has no force plates; the estimate is the "
        "kinematic CoM"
    ]
    table = pd.read_csv(tmp_path / "a.csv")
    np.testing.assert_array_equal(table["com_x"], table["kin_x"])
    assert table["grf_z"].isna().all() and (table["contact"] == 0).all()
    assert json.loads((tmp_path / "a.csv.json").read_text())["method"] == "kinematic"
    required = cli("run", path, "-o", tmp_path / "b.csv", "--require-plates")
    assert required.exit_code == 1
    assert "markers_only.c3d: the trial has no force plates (--require-plates)" in required.stderr
    (folder / "walk.c3d").write_bytes(walk.read_bytes())
    batch = cli("run", folder, "-o", f"{tmp_path / 'out'}/")
    assert batch.exit_code == 0 and "2 done" in batch.stderr


def hang_on_walk(task: Task):
    """A worker that never finishes one trial (a C library looping on a corrupt file)."""
    import time as _time

    from comfusion.app.batch import process_task

    if task.trial.name == "walk.c3d":
        _time.sleep(3600)
    return process_task(task)


def test_a_trial_that_hangs_is_stopped_and_the_others_go_on(session, tmp_path, monkeypatch):
    import comfusion.app.batch as batch

    # 10 s: far above a trial's 0.3 s, with room for a machine loaded several times over
    monkeypatch.setattr(batch, "TASK_TIMEOUT_BASE_S", 10.0)
    monkeypatch.setattr(batch, "TASK_TIMEOUT_PER_MB_S", 0.0)
    trials = expand_inputs([str(session)])
    tasks, _ = plan_tasks(trials, f"{tmp_path}/out/", "csv", Options())
    results = []
    run_tasks(tasks, 2, results.append, worker=hang_on_walk)
    by_name = {Path(r.file).name: r for r in results}
    assert len(results) == 4
    assert by_name["walk.c3d"].status == "failed" and "stopped after" in by_name["walk.c3d"].error
    assert by_name["STAND.C3D"].status == "done"


def test_hdf5_rerun_is_skipped_when_every_group_is_current(session, tmp_path):
    folder = tmp_path / "good"
    folder.mkdir()
    shutil.copy(session / "walk.c3d", folder / "walk.c3d")
    shutil.copy(session / "day2" / "STAND.C3D", folder / "STAND.C3D")
    study = tmp_path / "study.h5"
    first = cli("run", folder, "--format", "hdf5", "-o", study, "--jobs", 1)
    assert first.exit_code == 0 and "2 done" in first.stderr
    with h5py.File(study) as handle:
        attributes = dict(handle["walk"].attrs)
    assert attributes["source_mtime_ns"] == (folder / "walk.c3d").stat().st_mtime_ns
    assert len(attributes["source_sha256"]) == 64 and attributes["fingerprint"]
    before = study.read_bytes()
    again = cli("run", folder, "--format", "hdf5", "-o", study)
    assert again.exit_code == 0 and "0 done, 2 skipped (up to date)" in again.stderr
    assert study.read_bytes() == before
    os.utime(folder / "walk.c3d", ns=(1, 10**18))  # touched, same bytes: the SHA says current
    touched = cli("run", folder, "--format", "hdf5", "-o", study)
    assert "0 done, 2 skipped" in touched.stderr
    (folder / "walk.c3d").write_bytes((session / "walk.c3d").read_bytes())  # rewritten
    changed = cli("run", folder, "--format", "hdf5", "-o", study, "--f1", 3.0)
    assert "2 done" in changed.stderr  # new settings: both redone
    one = cli(
        "run", folder / "walk.c3d", "--format", "hdf5", "-o", study, "--f1", 3.0, "--overwrite"
    )
    assert "1 done" in one.stderr
    with h5py.File(study) as handle:
        assert set(handle) == {"walk", "STAND"}  # --overwrite redoes, it keeps the others


def test_per_trial_hdf5_rerun_is_skipped(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    out = tmp_path / "out"
    assert cli("run", walk, "--format", "hdf5", "-o", f"{out}/").exit_code == 0
    again = cli("run", walk, "--format", "hdf5", "-o", f"{out}/")
    assert "1 skipped (up to date)" in again.stderr


def test_hdf5_reads_into_pandas_as_the_readme_says(session, tmp_path):
    """h5py and pandas as documented (pandas.read_hdf reads PyTables' own layout only)."""
    study = tmp_path / "study.h5"
    cli("run", session / "walk.c3d", "--format", "hdf5", "-o", study)
    with h5py.File(study, "r") as h5:
        group = h5["walk"]
        table = pd.DataFrame(
            {f"com_{axis}": group["com"][:, k] for k, axis in enumerate("xyz")},
            index=pd.Index(group["time"][:], name="time"),
        )
        units = group["com"].attrs["units"]
    csv = pd.read_csv(
        pd.io.common.StringIO(cli("run", session / "walk.c3d", "-o", "-", "-q").stdout)
    )
    np.testing.assert_allclose(table["com_x"].to_numpy(), csv["com_x"], atol=1e-6)
    assert units == "m"
