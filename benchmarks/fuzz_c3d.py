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

from c3d_mutations import BOX_MARGIN_M, markers_box, mutate, outside_box, read_com  # noqa: E402

SHARED = REPO.parent / "shared" / "data"
SMALL_REAL = ("pyorerun_running_0002.c3d", "c3dorg_type4.c3d", "c3dorg_mac_sample_jump2.c3d")


def corpus() -> list[Path]:
    files = sorted((REPO / "sample_data").glob("*.c3d"))
    files += [SHARED / name for name in SMALL_REAL if (SHARED / name).is_file()]
    return files


# Lines comfusion itself writes to stderr (with --quiet: failures, warnings and the summary).
_OWN_LINES = ("comfusion: ", "FAILED ", "  failed: ", "done ", "skipped ")


def check_done(name: str, csv: Path, case: Path, base: tuple | None, stats) -> list[str]:
    """The rule on a done output (its CoM inside its own markers' box) and the counts against
    the unmutated base file (``base``: its box and CoM by frame)."""
    com_by_frame = read_com(csv)
    com = np.array(list(com_by_frame.values())).reshape(-1, 3)
    problems = []
    if outside_box(com, markers_box(case)):
        problems.append(f"{name}: the CoM leaves its markers' box by more than {BOX_MARGIN_M} m")
    if base is not None:
        base_box, base_com = base
        if outside_box(com, base_box):
            stats["done outside the base file's markers' box"].append(name)
        common = [f for f in com_by_frame if f in base_com]
        if common:
            gap = np.array([com_by_frame[f] - base_com[f] for f in common])
            far = np.nanmax(np.abs(gap)) if np.isfinite(gap).any() else 0.0
            if far > 0.05:
                stats["done > 5 cm from the base file's result"].append(f"{name} {far:.2g} m")
            if far > 0.5:
                stats["done > 0.5 m from the base file's result"].append(name)
    return problems


def base_result(path: Path) -> tuple | None:
    """The unmutated file's markers' box and its CoM by frame (None when it does not run)."""
    import warnings

    from comfusion.errors import ComfusionError
    from comfusion.pipeline import estimate

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = estimate(path)
    except ComfusionError:
        return None
    return markers_box(path), {int(f): c for f, c in zip(est.frame, est.com, strict=True)}


def run_batch(
    cases: list[tuple[str, bytes]],
    good: Path,
    jobs: int,
    folder: Path,
    limit: float,
    bases: dict[str, tuple | None],
    stats: dict[str, list[str]],
):
    """Write the cases and the good trial into ``folder``, run them, check every rule (also on
    each done output, against its case and its base file ``bases[name]``); returns (records by
    file name, list of rule violations)."""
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
    foreign = [line for line in done.stderr.splitlines() if not line.startswith(_OWN_LINES)]
    if foreign:
        problems.append(f"{len(foreign)} foreign stderr lines, e.g. {foreign[0][:200]!r}")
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
            if ": unexpected " in error:
                problems.append(f"{name}: an internal exception: {error[:200]}")
    partial = [p.name for p in out.rglob("*.part")]
    if partial:
        problems.append(f"partial outputs left behind: {', '.join(partial[:5])}")
    for csv in out.rglob("*.com.csv"):
        lines = csv.read_text().splitlines()
        if not lines or not lines[0].startswith("frame,time,com_x") or len(lines) < 2:
            problems.append(f"{csv.name}: invalid output")
            continue
        name = csv.name.removesuffix(".com.csv") + ".c3d"
        if name != "good.c3d":
            problems += check_done(name, csv, inputs / name, bases.get(name), stats)
    return records, problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--batch", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--semantic", type=float, default=0.5, help="fraction of semantic cases")
    args = parser.parse_args()
    files = corpus()
    good = next(p for p in files if p.parent.name == "sample_data")
    base_results = {p.stem: base_result(p) for p in files}
    rng = np.random.default_rng(args.seed)
    outcomes: collections.Counter = collections.Counter()
    causes: collections.Counter = collections.Counter()
    examples: dict[str, str] = {}  # a case of each failure cause
    by_kind: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    stats: dict[str, list[str]] = collections.defaultdict(list)
    violations = []
    slowest: list[tuple[float, str, str]] = []
    start = time.perf_counter()
    made = 0
    while made < args.cases:
        size = min(args.batch, args.cases - made)
        cases, kinds, bases = [], {}, {}
        for i in range(size):
            base = files[int(rng.integers(0, len(files)))]
            kind, data = mutate(base.read_bytes(), rng, semantic=args.semantic)
            name = f"case{made + i:05d}_{base.stem}.c3d"
            cases.append((name, data))
            kinds[name], bases[name] = kind.split("+")[0], base_results[base.stem]
        with tempfile.TemporaryDirectory(prefix="comfusion-fuzz-") as scratch:
            records, problems = run_batch(
                cases, good, args.jobs, Path(scratch), 60 + 3 * size, bases, stats
            )
        violations += problems
        for name, record in records.items():
            if name == "good.c3d":
                continue
            outcomes[record["status"]] += 1
            by_kind[kinds[name]][record["status"]] += 1
            if record["status"] == "failed":
                cause = record["error"].split(": ", 1)[-1]
                short = re.sub(r"\b\d+(\.\d+)?(e[+-]?\d+)?\b", "N", cause)
                short = short if short.startswith("the worker") else short[:80]
                causes[short] += 1
                examples.setdefault(short, f"{name}, {kinds[name]}")
            elif record.get("method") == "kinematic":
                by_kind[kinds[name]]["done, kinematic"] += 1
            slowest.append((record.get("seconds") or 0.0, name, record["status"]))
        made += size
        print(f"{made} cases, {time.perf_counter() - start:.0f} s", file=sys.stderr)
    print(f"cases: {made}, seed {args.seed}, semantic fraction {args.semantic:g}")
    print(f"outcomes: {dict(outcomes)}")
    print("| mutation | cases | done | of which kinematic | failed |")
    print("|---|---:|---:|---:|---:|")
    for kind in sorted(by_kind):
        row = by_kind[kind]
        total = row["done"] + row["failed"]
        print(f"| {kind} | {total} | {row['done']} | {row['done, kinematic']} | {row['failed']} |")
    print("most common failure causes:")
    for cause, count in causes.most_common(20):
        print(f"  {count:5d}  {cause}  (e.g. {examples[cause]})")
    for key in (
        "done outside the base file's markers' box",
        "done > 0.5 m from the base file's result",
        "done > 5 cm from the base file's result",
    ):
        found = stats.get(key, [])
        print(f"{key}: {len(found)}" + (f" ({', '.join(found[:8])})" if found else ""))
    died = [c for c in causes if c.startswith("the worker process died")]
    for cause in died:
        print(f"worker deaths: {causes[cause]} x {cause} (e.g. {examples[cause]})")
    slowest.sort(reverse=True)
    print("slowest cases: " + ", ".join(f"{n} {t:.1f} s ({st})" for t, n, st in slowest[:5]))
    print(f"rule violations: {len(violations)}")
    for problem in violations[:20]:
        print("  " + problem)
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
