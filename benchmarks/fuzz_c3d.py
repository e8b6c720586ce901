"""A fuzzing campaign: many mutated C3D files through ``comfusion run`` in batches.

Mutations (tests/c3d_mutations.py): truncations, flipped bytes, absurd parameter values, NaN/inf
in the data section, huge frame counts, sometimes two stacked. Base files: the shipped
sample_data trials and the small real trials of ../shared/data when present. Every batch also
holds one good trial. A case passes when it ends as "done" or as a one-line failure naming its
file, the batch exits with 0 or 1 within the time limit, the good trial is written, and no
partial or invalid output remains. Prints a summary (cases, outcomes, failure causes) and exits
non-zero when any case broke a rule.

    python benchmarks/fuzz_c3d.py --cases 2000 [--batch 100] [--seed 1] [--jobs 2]
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "tests"))

from c3d_mutations import mutate  # noqa: E402

SHARED = REPO.parent / "shared" / "data"
SMALL_REAL = ("pyorerun_running_0002.c3d", "c3dorg_type4.c3d", "c3dorg_mac_sample_jump2.c3d")


def corpus() -> list[Path]:
    files = sorted((REPO / "sample_data").glob("*.c3d"))
    files += [SHARED / name for name in SMALL_REAL if (SHARED / name).is_file()]
    return files


def run_batch(cases: list[tuple[str, bytes]], good: Path, jobs: int, folder: Path, limit: float):
    """Write the cases and the good trial into ``folder``, run them, check every rule; returns
    (records by file name, list of rule violations)."""
    inputs, out = folder / "in", folder / "out"
    inputs.mkdir()
    for name, data in cases:
        (inputs / name).write_bytes(data)
    (inputs / "good.c3d").write_bytes(good.read_bytes())
    log = folder / "log.jsonl"
    command = [sys.executable, "-m", "comfusion", "run", str(inputs), "-o", f"{out}/"]
    command += ["--jobs", str(jobs), "--quiet", "--log-json", str(log)]
    problems = []
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=limit)
    except subprocess.TimeoutExpired:
        return {}, [f"batch hung for more than {limit:.0f} s"]
    if done.returncode not in (0, 1):
        problems.append(f"exit status {done.returncode}: {done.stderr[-300:]}")
    if "Traceback" in done.stderr:
        problems.append("a traceback reached stderr")
    records = {}
    for line in log.read_text().splitlines() if log.exists() else []:
        record = json.loads(line)
        records[Path(record["file"]).name] = record
    if len(records) != len(cases) + 1:
        problems.append(f"{len(records)} trials reported for {len(cases) + 1}")
    if records.get("good.c3d", {}).get("status") != "done":
        problems.append(f"the good trial was not written: {records.get('good.c3d')}")
    for name, record in records.items():
        if record["status"] == "failed":
            error = record["error"] or ""
            if name not in error or "\n" in error:
                problems.append(f"{name}: error not one line naming the file: {error[:200]}")
    if list(out.rglob("*.part")):
        problems.append("partial outputs left behind")
    for csv in out.rglob("*.com.csv"):
        lines = csv.read_text().splitlines()
        if not lines or not lines[0].startswith("frame,time,com_x") or len(lines) < 2:
            problems.append(f"{csv.name}: invalid output")
    return records, problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--batch", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    files = corpus()
    good = next(p for p in files if p.parent.name == "sample_data")
    rng = np.random.default_rng(args.seed)
    outcomes: collections.Counter = collections.Counter()
    causes: collections.Counter = collections.Counter()
    kinds: collections.Counter = collections.Counter()
    violations = []
    slowest: list[tuple[float, str, str]] = []
    start = time.perf_counter()
    made = 0
    while made < args.cases:
        size = min(args.batch, args.cases - made)
        cases = []
        for i in range(size):
            base = files[int(rng.integers(0, len(files)))]
            kind, data = mutate(base.read_bytes(), rng)
            cases.append((f"case{made + i:05d}_{base.stem}.c3d", data))
            kinds[kind.split("+")[0]] += 1
        with tempfile.TemporaryDirectory(prefix="comfusion-fuzz-") as scratch:
            records, problems = run_batch(cases, good, args.jobs, Path(scratch), 60 + 3 * size)
        violations += problems
        for name, record in records.items():
            if name == "good.c3d":
                continue
            outcomes[record["status"]] += 1
            if record["status"] == "failed":
                cause = record["error"].split(": ", 1)[-1]
                causes[re.sub(r"\b\d+(\.\d+)?(e[+-]?\d+)?\b", "N", cause)[:80]] += 1
            slowest.append((record.get("seconds") or 0.0, name, record["status"]))
        made += size
        print(f"{made} cases, {time.perf_counter() - start:.0f} s", file=sys.stderr)
    print(f"cases: {made} ({dict(kinds)}), seed {args.seed}")
    print(f"outcomes: {dict(outcomes)}")
    print("most common failure causes:")
    for cause, count in causes.most_common(15):
        print(f"  {count:5d}  {cause}")
    slowest.sort(reverse=True)
    print("slowest cases: " + ", ".join(f"{n} {t:.1f} s ({st})" for t, n, st in slowest[:5]))
    print(f"rule violations: {len(violations)}")
    for problem in violations[:20]:
        print("  " + problem)
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
