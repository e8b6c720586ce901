"""Fuzzed inputs: mutated real and simulated C3D files through ``comfusion run`` in one batch.

Every case must end as "done" or as a one-line failure (never an internal exception); the batch
never hangs, never leaves a partial output and is never taken down (the good trial in the same
batch is always written); a done output's CoM lies inside its markers' box enlarged by 0.5 m.
Half the cases are semantic mutations (wrong units, scales, plate parameters, body masses...).
A longer campaign with more cases: ``python benchmarks/fuzz_c3d.py --cases 3000``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from c3d_factory import write_c3d
from c3d_mutations import markers_box, mutate, outside_box, read_com
from conftest import SAMPLE_DATA, SHARED_DATA

CASES = 40
SMALL_REAL = ("pyorerun_running_0002.c3d", "c3dorg_type4.c3d", "c3dorg_mac_sample_jump2.c3d")


def _corpus(tmp_path: Path) -> list[Path]:
    plate = {
        "USED": [1],
        "TYPE": [2],
        "CORNERS": np.array([[464.0, 0, 0], [0, 0, 0], [0, 508, 0], [464, 508, 0]]).T[:, :, None],
        "ORIGIN": np.array([[0.0], [0.0], [40.0]]),
        "CHANNEL": np.arange(1, 7)[:, None],
    }
    analogs = np.zeros((6, 200))
    analogs[2] = -700.0
    corpus = [write_c3d(tmp_path / "tiny.c3d", analogs=analogs, force_platform=plate)]
    corpus += sorted(SAMPLE_DATA.glob("*.c3d"))[:2]
    corpus += [SHARED_DATA / name for name in SMALL_REAL if (SHARED_DATA / name).is_file()]
    return corpus


def test_mutated_files_never_take_the_batch_down(tmp_path):
    corpus = _corpus(tmp_path)
    good = next((p for p in corpus if p.parent == SAMPLE_DATA), None)
    if good is None and (SHARED_DATA / "bzoo_HC030A05_walk.c3d").is_file():
        good = SHARED_DATA / "bzoo_HC030A05_walk.c3d"
    if good is None:
        pytest.skip("no trial to keep as the good one (sample_data/ is empty)")
    rng = np.random.default_rng(20261213)
    inputs = tmp_path / "in"
    inputs.mkdir()
    kinds = {}
    for i in range(CASES):
        base = corpus[int(rng.integers(0, len(corpus)))]
        kind, data = mutate(base.read_bytes(), rng, semantic=0.5)
        name = f"case{i:03d}_{base.stem}.c3d"
        (inputs / name).write_bytes(data)
        kinds[name] = kind
    (inputs / "good.c3d").write_bytes(good.read_bytes())
    out = tmp_path / "out"
    log = tmp_path / "log.jsonl"
    command = [sys.executable, "-m", "comfusion", "run", str(inputs), "-o", f"{out}/"]
    command += ["--jobs", "2", "--quiet", "--log-json", str(log)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode in (0, 1), done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(records) == CASES + 1, "every trial is reported exactly once"
    by_file = {Path(r["file"]).name: r for r in records}
    assert by_file["good.c3d"]["status"] == "done", by_file["good.c3d"]
    for name, record in by_file.items():
        assert record["status"] in ("done", "failed"), record
        if record["status"] == "failed":
            error = record["error"]
            assert name in error and "\n" not in error and len(error) < 2000, (
                kinds.get(name),
                error,
            )
    # no partial output anywhere; every CSV written is complete and parses
    assert not list(out.rglob("*.part")) and not list(out.rglob(".*"))
    for csv in out.rglob("*.com.csv"):  # not the events and strides sidecars
        lines = csv.read_text().splitlines()
        assert lines[0].startswith("frame,time,com_x") and len(lines) > 1
    written = {p.name.removesuffix(".com.csv") + ".c3d" for p in out.rglob("*.com.csv")}
    assert written == {n for n, r in by_file.items() if r["status"] == "done"}
    assert not [r for r in records if ": unexpected " in (r["error"] or "")]
    for name in written - {"good.c3d"}:
        com = np.array(list(read_com(out / (name.removesuffix(".c3d") + ".com.csv")).values()))
        assert not outside_box(com, markers_box(inputs / name)), (kinds[name], name)
