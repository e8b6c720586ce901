"""Writes that survive faults: a full disk for every format (a small tmpfs where mounting is
permitted, and a writer whose writes fail with ENOSPC everywhere), kill -9 at random moments,
two batches writing one study at once, workers that outlive their batch, stale temporaries,
the umask, symbolic links. Each: no partial file under a final name, a one-line error, exit 1,
nothing lost that was already written."""

from __future__ import annotations

import errno
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import ezc3d
import h5py
import numpy as np
import pandas as pd
import pytest
from sim_trials import simulated

from comfusion._shared.files import atomic_path, remove_stale_temporaries, writer_tag
from comfusion.app.batch import Task, expand_inputs, process_task, settings_fingerprint
from comfusion.app.runner import _JsonLog
from comfusion.errors import ComfusionError, DataWarning
from comfusion.options import Options
from comfusion.pipeline import estimate
from comfusion.results import hdf5_writer, write_c3d_copy, write_csv, write_hdf5

REPO = Path(__file__).resolve().parents[1]
FORMATS = ("csv", "c3d", "hdf5")
TEMPORARY_SUFFIXES = (".part", ".tmp.c3d")


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def _comfusion(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "comfusion", *map(str, args)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
        **kwargs,
    )


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Eight 4 s trials (simulated)."""
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    where = tmp_path_factory.mktemp("trials")
    for k in range(8):
        shutil.copy(walk, where / f"t{k}.c3d")
    return where


@pytest.fixture(scope="module")
def big_folder(tmp_path_factory) -> Path:
    """Twenty 10 s trials: their outputs in any format overflow 2 MB."""
    walk, _ = simulated("treadmill-walk", 10.0, seed=44)
    where = tmp_path_factory.mktemp("big")
    for k in range(20):
        shutil.copy(walk, where / f"b{k:02d}.c3d")
    return where


@pytest.fixture(scope="module")
def one_estimate():
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return estimate(walk, Options())


def _temporaries(where: Path) -> list[Path]:
    return [p for p in where.rglob(".*") if p.name.endswith(TEMPORARY_SUFFIXES)]


def _assert_complete(where: Path, n_frames: int) -> int:
    """Every file under a final name is whole: CSVs have every row, C3D copies open in ezc3d
    with every frame, HDF5 files open with every dataset complete. Returns how many."""
    count = 0
    for path in where.rglob("*"):
        if path.name.startswith(".") or not path.is_file():
            continue
        if path.name.endswith(".com.csv"):
            assert len(pd.read_csv(path)) == n_frames, path
        elif path.name.endswith(".json"):
            json.loads(path.read_text())
        elif path.name.endswith(".com.c3d"):
            assert ezc3d.c3d(str(path))["data"]["points"].shape[2] == n_frames, path
        elif path.suffix == ".h5":
            with h5py.File(path, "r") as handle:
                for group in handle.values():
                    assert group["com"].shape == (n_frames, 3), path
        else:
            continue
        count += 1
    return count


# ----------------------------------------------------------------------------------------------
# a full disk, without a mount: writes that fail with ENOSPC half-way
# ----------------------------------------------------------------------------------------------


class _FullDisk(io.RawIOBase):
    """A file whose writes stop with ENOSPC after ``room`` bytes (half of a write lands)."""

    def __init__(self, path, room: int):
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._room = room

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        data = bytes(data)
        if len(data) > self._room:
            self._file.write(data[: self._room])
            self._file.flush()
            self._room = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(data)
        return self._file.write(data)

    def close(self) -> None:
        self._file.close()
        super().close()


def _full_open(room: int):
    real_open = open

    def fake_open(path, mode="r", *args, **kwargs):
        if "w" in mode or "a" in mode:
            raw = _FullDisk(path, room)
            return io.TextIOWrapper(io.BufferedWriter(raw)) if "b" not in mode else raw
        return real_open(path, mode, *args, **kwargs)

    return fake_open


def test_full_disk_csv_leaves_nothing_under_the_final_name(tmp_path, monkeypatch, one_estimate):
    import pathlib

    def write_text(self, text, *args, **kwargs):
        with _full_open(1000)(self, "w") as stream:
            stream.write(text)

    monkeypatch.setattr(pathlib.Path, "write_text", write_text)
    with pytest.raises(OSError, match="No space left"):
        write_csv(one_estimate, tmp_path / "t.com.csv")
    assert list(tmp_path.iterdir()) == []


def test_full_disk_c3d_short_write_is_caught(tmp_path, monkeypatch, one_estimate):
    """ezc3d reports no error on a full disk: it leaves a short file, which must not be renamed
    into place."""
    real_write = ezc3d.c3d.write

    def short_write(self, path, *args, **kwargs):
        real_write(self, path, *args, **kwargs)
        size = os.path.getsize(path)
        os.truncate(path, size // 2)

    monkeypatch.setattr(ezc3d.c3d, "write", short_write)
    with pytest.raises(OSError, match="cut short"):
        write_c3d_copy(one_estimate, tmp_path / "t.com.c3d")
    assert list(tmp_path.iterdir()) == []


def test_full_disk_hdf5_keeps_the_previous_study(tmp_path, monkeypatch, one_estimate):
    study = tmp_path / "study.h5"
    write_hdf5([(one_estimate, "f1")], study)
    before = study.read_bytes()
    other = dataclass_replace_path(one_estimate, tmp_path / "other.c3d")
    monkeypatch.setattr(hdf5_writer, "open", _full_open(4096), raising=False)
    with pytest.raises(OSError, match="No space left"):
        write_hdf5([(other, "f1")], study)
    assert study.read_bytes() == before
    assert _temporaries(tmp_path) == []


def dataclass_replace_path(result, path: Path):
    import dataclasses

    shutil.copy(result.path, path)
    return dataclasses.replace(result, path=path)


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_failed_write_is_one_line_naming_the_output(tmp_path, monkeypatch, fmt):
    """In the worker: a full disk becomes a failed trial with one line, not a traceback."""
    import comfusion.results.writers as writers

    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "x"))

    monkeypatch.setattr(writers, f"write_{'c3d_copy' if fmt == 'c3d' else fmt}", no_space)
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    output = tmp_path / f"t.{fmt}"
    result = process_task(Task(walk, output, fmt, Options(), settings_fingerprint(Options())))
    assert result.status == "failed"
    assert result.error == f"{walk}: cannot write {output}: No space left on device"


def test_full_disk_log_keeps_whole_lines_and_stops(tmp_path, monkeypatch):
    path = tmp_path / "log.jsonl"
    log = _JsonLog(str(path))
    log.write({"file": "a", "status": "done"})
    real_write = os.write

    def half(fd, data):
        real_write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "write", half)
    with pytest.raises(ComfusionError, match="cannot write the log: No space left"):
        log.write({"file": "b", "status": "done"})
    monkeypatch.undo()
    log.close()
    assert [json.loads(line) for line in path.read_text().splitlines()] == [
        {"file": "a", "status": "done"}
    ]


# ----------------------------------------------------------------------------------------------
# a full disk for real: a 2 MB tmpfs
# ----------------------------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs (root, Linux); skipped where mounting is not permitted."""
    where = tmp_path / "small"
    where.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(where)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _assert_one_line_failures(run: subprocess.CompletedProcess) -> None:
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr and "Segmentation" not in run.stderr
    failures = [line for line in run.stderr.splitlines() if line.startswith("FAILED")]
    errors = [line for line in run.stderr.splitlines() if line.startswith("comfusion: error")]
    assert failures or errors
    for line in failures + errors:
        assert "No space left" in line or "cut short" in line, line


@pytest.mark.slow
@pytest.mark.parametrize("fmt", FORMATS)
def test_full_tmpfs_every_format(small_disk, big_folder, fmt):
    n_frames = ezc3d.c3d(str(next(big_folder.glob("*.c3d"))))["data"]["points"].shape[2]
    target = small_disk / "study.h5" if fmt == "hdf5" else f"{small_disk}/out/"
    run = _comfusion("run", big_folder, "-o", target, "--format", fmt, "--jobs", 2, "-q")
    _assert_one_line_failures(run)
    assert _temporaries(small_disk) == []
    written = _assert_complete(small_disk, n_frames)
    if fmt != "hdf5":
        assert written > 0  # what fitted was written, and stays
    # a study that does not fit: the error says the previous file is unchanged (none here)
    if fmt == "hdf5":
        assert "the previous file is unchanged" in run.stderr
        assert not (small_disk / "study.h5").exists()


@pytest.mark.slow
def test_full_tmpfs_per_trial_hdf5_and_log(small_disk, big_folder, folder, tmp_path):
    n_frames = ezc3d.c3d(str(next(big_folder.glob("*.c3d"))))["data"]["points"].shape[2]
    run = _comfusion("run", big_folder, "-o", f"{small_disk}/h5/", "--format", "hdf5", "-q")
    _assert_one_line_failures(run)
    assert _temporaries(small_disk) == [] and _assert_complete(small_disk, n_frames) > 0
    shutil.rmtree(small_disk / "h5")
    filler = small_disk / "filler"
    with pytest.raises(OSError), open(filler, "wb", buffering=0) as stream:
        while True:
            stream.write(b"\0" * 4096)
    log = small_disk / "log.jsonl"
    run = _comfusion("run", folder, "-o", f"{tmp_path}/out/", "--log-json", log, "-q")
    _assert_one_line_failures(run)
    assert "cannot write the log" in run.stderr
    for line in log.read_text().splitlines():
        json.loads(line)


# ----------------------------------------------------------------------------------------------
# kill -9, orphans, concurrent writers
# ----------------------------------------------------------------------------------------------


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(parent, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(args, out_dir: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "comfusion", "run", *map(str, args), "-q"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=_env(),
    )


def _kill_and_wait_for_orphans(process: subprocess.Popen, family: set[int]) -> float:
    process.send_signal(signal.SIGKILL)
    process.wait()
    started = time.monotonic()
    while any(_alive(pid) for pid in family) and time.monotonic() - started < 10:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in family), "workers outlived the batch"
    return time.monotonic() - started


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


@pytest.fixture(scope="module")
def long_folder(tmp_path_factory) -> Path:
    """Twelve 30 s trials: a batch of several seconds, so that a kill lands mid-batch."""
    walk, _ = simulated("treadmill-walk", 30.0, seed=43)
    where = tmp_path_factory.mktemp("long")
    for k in range(12):
        shutil.copy(walk, where / f"L{k:02d}.c3d")
    return where


@needs_proc
@pytest.mark.slow
def test_workers_end_with_the_batch_and_write_nothing_more(long_folder, tmp_path):
    out = tmp_path / "out"
    process = _start([long_folder, "-o", f"{out}/", "--jobs", 2], out)
    deadline = time.monotonic() + 60
    while not list(out.glob("*.com.csv")) and time.monotonic() < deadline:
        time.sleep(0.05)
    family = _descendants(process.pid)
    assert len(family) >= 3  # fork server, workers, resource tracker
    seconds = _kill_and_wait_for_orphans(process, family)
    assert seconds < 5
    written = sorted(p.name for p in out.iterdir())
    time.sleep(2)
    assert sorted(p.name for p in out.iterdir()) == written  # nothing new appears


@needs_proc
@pytest.mark.slow
@pytest.mark.parametrize("fmt", FORMATS)
def test_kill_at_random_moments_leaves_no_partial_file(long_folder, tmp_path, fmt):
    n_frames = ezc3d.c3d(str(next(long_folder.glob("*.c3d"))))["data"]["points"].shape[2]
    rng = random.Random(f"kill-{fmt}")
    target = tmp_path / "study.h5" if fmt == "hdf5" else f"{tmp_path}/out/"
    args = [long_folder, "-o", target, "--format", fmt, "--jobs", 2]
    for _ in range(3):
        process = _start(args, tmp_path)
        time.sleep(rng.uniform(0.3, 6.0))
        family = _descendants(process.pid)
        _kill_and_wait_for_orphans(process, family)
        _assert_complete(tmp_path, n_frames)  # temporaries may remain, hidden and named
    finished = _comfusion("run", *args, "-q")
    assert finished.returncode == 0, finished.stderr
    assert _temporaries(tmp_path) == []  # the dead writers' temporaries were removed
    assert _assert_complete(tmp_path, n_frames) >= (1 if fmt == "hdf5" else 12)
    if fmt == "hdf5":
        with h5py.File(tmp_path / "study.h5") as handle:
            assert len(handle) == 12


@pytest.mark.slow
def test_two_batches_writing_one_study_lose_no_group(folder, tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    for k, trial in enumerate(sorted(folder.glob("*.c3d"))):
        shutil.copy(trial, (first if k % 2 else second) / f"{'ab'[k % 2]}{k}.c3d")
    study = tmp_path / "study.h5"
    runs = [
        subprocess.Popen(
            [sys.executable, "-m", "comfusion", "run", str(f), "-o", str(study), "--format"]
            + ["hdf5", "--jobs", "1", "-q"],
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        for f in (first, second)
    ]
    for run in runs:
        assert run.wait(timeout=300) == 0, run.stderr.read()
    with h5py.File(study) as handle:
        assert sorted(handle) == sorted(p.stem for p in tmp_path.glob("[ab]/*.c3d"))


def test_stale_temporaries_of_dead_writers_are_removed(tmp_path, one_estimate):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".study.h5.{writer_tag(dead.pid)}.abc123.h5.part"
    stale.write_bytes(b"half a study")
    mine = tmp_path / f".study.h5.{writer_tag()}.def456.h5.part"
    mine.write_bytes(b"in progress")
    elsewhere = tmp_path / f".study.h5.{dead.pid}@another-host.ghi789.h5.part"
    elsewhere.write_bytes(b"another machine's, on a shared drive")
    assert remove_stale_temporaries(tmp_path / "study.h5") == [stale]
    assert mine.exists() and elsewhere.exists()
    elsewhere.unlink()
    mine.unlink()
    stale.write_bytes(b"half a study")
    write_hdf5([(one_estimate, "f")], tmp_path / "study.h5")
    assert not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".study.h5.lock", "study.h5"]


# ----------------------------------------------------------------------------------------------
# the umask, symbolic links
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mask", [0o002, 0o022, 0o077])
def test_every_output_honours_the_umask(tmp_path, one_estimate, mask):
    from comfusion.results import write_estimate

    old = os.umask(mask)
    try:
        for fmt in FORMATS:
            write_estimate(one_estimate, tmp_path / f"t.{fmt}", fmt, "f")
        write_hdf5([(one_estimate, "f")], tmp_path / "study.h5")
        with atomic_path(tmp_path / "plain.txt") as temporary:
            temporary.write_text("x")
    finally:
        os.umask(old)
    outputs = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    assert len(outputs) == 9  # csv, c3d, their sidecars, events, strides, h5, study, plain
    for path in outputs:
        assert path.stat().st_mode & 0o777 == 0o666 & ~mask, path


def test_folder_and_dangling_symlinks_are_named(tmp_path, folder):
    session = tmp_path / "session"
    session.mkdir()
    shutil.copy(next(folder.glob("*.c3d")), session / "real.c3d")
    (session / "linked").symlink_to(folder, target_is_directory=True)
    (session / "gone.c3d").symlink_to(tmp_path / "missing.c3d")
    with pytest.warns(DataWarning) as caught:
        found = expand_inputs([str(session)])
    assert [p.name for p, _ in found] == ["real.c3d"]
    messages = sorted(str(w.message) for w in caught)
    assert messages == [
        f"{session / 'gone.c3d'}: a dangling symbolic link, skipped",
        f"{session / 'linked'}: a symbolic link to a folder, not followed",
    ]
    run = _comfusion("run", session, "-o", f"{tmp_path}/out/")
    assert run.returncode == 0
    assert "comfusion: warning: " + f"{session / 'linked'}: a symbolic link" in run.stderr


def test_outputs_of_a_crash_free_run_are_whole(tmp_path, folder):
    """The checker itself: it counts whole outputs and rejects a cut one."""
    n_frames = ezc3d.c3d(str(next(folder.glob("*.c3d"))))["data"]["points"].shape[2]
    run = _comfusion("run", next(folder.glob("*.c3d")), "-o", tmp_path / "t.com.csv", "-q")
    assert run.returncode == 0
    assert _assert_complete(tmp_path, n_frames) == 2
    text = (tmp_path / "t.com.csv").read_text()
    (tmp_path / "t.com.csv").write_text(text[: len(text) // 2].rsplit("\n", 1)[0] + "\n")
    with pytest.raises(AssertionError):
        _assert_complete(tmp_path, n_frames)
    assert np.isfinite(n_frames)
