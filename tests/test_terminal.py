"""``comfusion run`` at a terminal: one progress line at the bottom with the trial lines above it
(checked on a real terminal in tmux), -q and -V, a closed pipe, trial lists from standard input
or a file, the log keeps warnings under --quiet, --help stays fast and the progress library is
imported only where a bar is shown."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sim_trials import simulated

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data" / "treadmill_walk.c3d"  # has marker gaps: one warning


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def _run(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "comfusion", "run", *map(str, args)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
        **kwargs,
    )


def test_a_closed_pipe_ends_quietly_with_the_conventional_status():
    """Like `comfusion run x.c3d -o - | head -1`: the reader has gone before we write."""
    read, write = os.pipe()
    os.close(read)
    process = subprocess.run(
        [sys.executable, "-m", "comfusion", "run", str(SAMPLE), "-o", "-"],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        timeout=300,
    )
    os.close(write)
    assert process.returncode == 141
    assert "BrokenPipe" not in process.stderr and "Traceback" not in process.stderr
    assert "Exception ignored" not in process.stderr


def test_head_reads_the_first_line(tmp_path):
    """The shell pipeline itself: `| head -1` prints the header, no error text."""
    if shutil.which("head") is None:
        pytest.skip("no head(1)")
    command = f"'{sys.executable}' -m comfusion run '{SAMPLE}' -o - -q | head -1"
    shell = subprocess.run(
        ["bash", "-c", command + "; echo status=${PIPESTATUS[0]}"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
    )
    first, status = shell.stdout.splitlines()
    assert first.startswith("frame,time,com_x")
    assert status in ("status=0", "status=141")
    assert shell.stderr == ""


def test_trial_paths_from_standard_input_and_from_a_file(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    stand, _ = simulated("standing", 3.0, seed=42)
    for k, spec in enumerate(("-", "@-")):
        out = tmp_path / f"out{k}"
        run = _run(spec, "-o", f"{out}/", "-q", input=f"{walk}\n\n# a comment\n{stand}\n")
        assert run.returncode == 0, run.stderr
        assert sorted(p.name for p in out.glob("*.com.csv")) == sorted(
            [walk.stem + ".com.csv", stand.stem + ".com.csv"]
        )
    listing = tmp_path / "trials.txt"
    listing.write_text(f"{walk}\n")
    run = _run(f"@{listing}", "-o", f"{tmp_path}/list/", "-q")
    assert run.returncode == 0 and (tmp_path / "list" / (walk.stem + ".com.csv")).exists()
    missing = _run(f"@{tmp_path / 'nope.txt'}", "-o", f"{tmp_path}/x/")
    assert missing.returncode == 1
    assert missing.stderr.strip().splitlines() == [
        f"comfusion: error: {tmp_path / 'nope.txt'}: cannot read the list of trials: "
        "No such file or directory"
    ]


def test_quiet_prints_nothing_and_the_log_keeps_the_warnings(tmp_path):
    log = tmp_path / "log.jsonl"
    quiet = _run(SAMPLE, "-o", tmp_path / "q.csv", "-q", "--log-json", log)
    assert quiet.returncode == 0 and quiet.stderr == ""
    (record,) = [json.loads(line) for line in log.read_text().splitlines()]
    assert record["status"] == "done"
    assert any("reconstructed on" in warning for warning in record["warnings"])
    assert record["notes"]
    normal = _run(SAMPLE, "-o", tmp_path / "n.csv")
    assert "comfusion: warning:" in normal.stderr and "note:" not in normal.stderr
    verbose = _run(SAMPLE, "-o", tmp_path / "v.csv", "-V")
    notes = [line for line in verbose.stderr.splitlines() if line.startswith("  note: ")]
    assert notes == [f"  note: {note}" for note in record["notes"]]
    assert " s)" in verbose.stderr.splitlines()[0]  # the trial's time
    both = _run(SAMPLE, "-q", "-V")
    assert both.returncode == 2 and "exclude each other" in both.stderr


def test_help_is_fast():
    times = []
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "comfusion", "--help"], capture_output=True, env=_env()
        )
        times.append(time.perf_counter() - start)
    assert min(times) < 0.3, times


def test_no_progress_library_without_a_bar(tmp_path):
    """Not a terminal (or one trial): tqdm is never imported."""
    code = (
        "import sys; from comfusion.app.cli import main\n"
        f"try: main(['run', {str(SAMPLE)!r}, '-o', {str(tmp_path / 'x.csv')!r}, '-q'])\n"
        "except SystemExit: pass\n"
        "print('tqdm' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=300
    )
    assert out.stdout.strip() == "False", out.stderr


def _pane(session: str, history: bool = False) -> list[str]:
    """The screen's non-empty lines (with ``history``, the scrolled-off ones too)."""
    extra = ["-S", "-"] if history else []
    shown = subprocess.run(
        ["tmux", "capture-pane", "-p", "-t", session, *extra], capture_output=True, text=True
    ).stdout
    return [line for line in shown.splitlines() if line.strip()]


@pytest.mark.slow
def test_one_progress_line_at_the_bottom_in_a_real_terminal(tmp_path):
    """In tmux: while the batch runs, at most one bar, always the last line; trial lines above
    it; when it ends no copy of the bar is left and every trial has its line."""
    if shutil.which("tmux") is None:
        pytest.skip("no tmux")
    walk, _ = simulated("treadmill-walk", 30.0, seed=43)
    folder = tmp_path / "in"
    folder.mkdir()
    for k in range(10):
        shutil.copy(walk, folder / f"T{k}.c3d")
    session = f"comfusion-test-{os.getpid()}"
    command = (
        f"PYTHONPATH={REPO} '{sys.executable}' -m comfusion run {folder} -o {tmp_path}/out/ "
        f"--jobs 2; echo FINISHED"
    )
    subprocess.run(
        [
            "tmux",
            "new-session",
            "-d",
            "-s",
            session,
            "-x",
            "150",
            "-y",
            "40",
            command + "; sleep 60",
        ],
        check=True,
        env=_env(),
    )
    try:
        seen_bar = False
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            lines = _pane(session)
            if any("FINISHED" in line for line in lines):
                break
            bars = [k for k, line in enumerate(lines) if "%|" in line]
            assert len(bars) <= 1, lines
            if bars:
                seen_bar = True
                assert bars[0] == len(lines) - 1, lines  # at the bottom
                assert "trial" in lines[-1] or "/10" in lines[-1]
            time.sleep(0.2)
        lines = _pane(session, history=True)
        assert any("FINISHED" in line for line in lines), lines
        assert seen_bar
        assert not [line for line in lines if "%|" in line]  # no copy left behind
        assert sum(line.startswith("done ") for line in lines) == 10
        assert any("10 done, 0 skipped" in line for line in lines)
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)
