"""Run comfusion's commands before and after a change and report every difference in the outputs.

The proof that a refactoring changed no behaviour (or the list of what it changed on purpose):
``comfusion run`` with every method, mode and crossover choice, the three output formats, the
lower-body/table/hip variants and the example marker sets, on every trial of ``sample_data/`` and
``../shared/data/`` (when present); ``inspect --json`` of every trial; ``simulate`` of every
scenario; ``tables --json``. The "before" code is a git revision checked out into a temporary
worktree; the "after" code is this working tree. Both run with this interpreter and its installed
packages (``python -m comfusion`` with ``PYTHONPATH`` set to the tree), so only comfusion differs.

    python scripts/same_outputs.py --before HEAD~3            # compare, print a summary
    python scripts/same_outputs.py --before v0.1.0 --keep out # keep both output trees

Exit status 0 when every output is identical, 1 otherwise. Output files are compared byte for
byte, except JSON (compared as data, ``comfusion_version`` ignored), HDF5 (every dataset and
attribute) and C3D (every point, analog channel and parameter, via ezc3d); stderr is compared
with the trees' paths replaced by a placeholder.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from comfusion.sim import SCENARIOS  # this tree's; older trees must know them too

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared" / "data"
MARKERSETS = ROOT / "anthropometry" / "markersets"

# (name, extra arguments of `comfusion run`); each runs once over all trials into its own folder.
RUN_VARIANTS = [
    ("default", ["--components", "--segments"]),
    ("fixed", ["--crossover", "fixed", "--components"]),
    ("causal", ["--mode", "causal", "--components"]),
    ("causal-auto", ["--mode", "causal", "--crossover", "auto"]),
    ("kalman", ["--method", "kalman"]),
    ("kalman-causal", ["--method", "kalman", "--mode", "causal"]),
    ("masuya", ["--method", "masuya"]),
    ("masuya-causal", ["--method", "masuya", "--mode", "causal"]),
    ("kinematic", ["--method", "kinematic", "--segments"]),
    ("deleva-davis-female", ["--table", "deleva", "--hip", "davis", "--sex", "female"]),
    ("zero-off-gap", ["--zero", "off", "--max-gap", "1000", "--flight-threshold", "50"]),
    ("c3d", ["--format", "c3d"]),
]
# Trials that need their own marker set (the documented examples).
EXAMPLE_SETS = {
    "pyorerun_running_0002.c3d": "example-qualisys-running.toml",
    "opensim_walking2.c3d": "example-opensim-walking.toml",
}


def trials() -> list[Path]:
    """The trials every variant runs on: the shipped samples and the shared real trials."""
    found = sorted((ROOT / "sample_data").glob("*.c3d"))
    if SHARED.is_dir():
        found += sorted(SHARED.glob("*.c3d"))
    return found


def comfusion(tree: Path, args: list[str], cwd: Path) -> tuple[int, str, str]:
    """Run ``python -m comfusion ARGS`` with the package from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), COLUMNS="100")
    done = subprocess.run(
        [sys.executable, "-m", "comfusion", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    return done.returncode, done.stdout, done.stderr


def jobs_for(out: Path) -> list[tuple[str, list[str]]]:
    """Every command to run, as (label, arguments); outputs go under ``out``."""
    inputs = [str(t) for t in trials()]
    plain = [t for t in inputs if Path(t).name not in EXAMPLE_SETS]
    commands = []
    for name, extra in RUN_VARIANTS:
        dest = out / "run" / name
        commands.append((f"run {name}", ["run", *plain, "-o", f"{dest}/", "--jobs", "1", *extra]))
        for trial, markerset in EXAMPLE_SETS.items():
            path = SHARED / trial
            if path.exists():
                commands.append(
                    (
                        f"run {name} {trial}",
                        [
                            "run",
                            str(path),
                            "-o",
                            f"{dest}/{Path(trial).stem}.com.{'c3d' if name == 'c3d' else 'csv'}",
                            "--markerset",
                            str(MARKERSETS / markerset),
                            *extra,
                        ],
                    )
                )
    commands.append(
        (
            "run hdf5",
            ["run", *plain, "-o", str(out / "study.h5"), "--format", "hdf5", "--jobs", "1"],
        )
    )
    commands.append(
        (
            "run log-json",
            [
                "run",
                *plain,
                "-o",
                f"{out / 'logged'}/",
                "--jobs",
                "1",
                "--quiet",
                "--log-json",
                str(out / "log.jsonl"),
            ],
        )
    )
    for trial in inputs:
        commands.append((f"inspect {Path(trial).name}", ["inspect", trial, "--json"]))
    for scenario in SCENARIOS:
        dest = out / "sim" / f"{scenario}.c3d"
        commands.append(
            (
                f"simulate {scenario}",
                [
                    "simulate",
                    "--scenario",
                    scenario,
                    "--duration",
                    "4",
                    "--seed",
                    "7",
                    "-o",
                    str(dest),
                ],
            )
        )
    for table in ("dumas", "deleva"):
        for sex in ("male", "female"):
            commands.append((f"tables {table} {sex}", ["tables", table, "--sex", sex, "--json"]))
    return commands


def run_all(tree: Path, out: Path, workers: int) -> dict[str, tuple[int, str, str]]:
    """Run every command with the package from ``tree``; returns label -> (status, out, err)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "sim").mkdir(exist_ok=True)
    commands = jobs_for(out)
    with ThreadPoolExecutor(workers) as pool:
        results = pool.map(lambda c: comfusion(tree, c[1], out), commands)
        return {label: r for (label, _), r in zip(commands, results, strict=True)}


def _normalise(text: str, out: Path, tree: Path) -> str:
    text = text.replace(str(out), "<OUT>").replace(str(tree), str(ROOT))
    lines = [line for line in text.splitlines() if '"seconds"' not in line]
    return "\n".join(lines)


def _json_equal(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        keys = (set(a) | set(b)) - {"comfusion_version", "seconds"}
        return all(_json_equal(a.get(k), b.get(k)) for k in keys)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_json_equal(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _h5_differences(a: Path, b: Path) -> list[str]:
    import h5py

    found = []
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        names_a, names_b = [], []
        fa.visit(names_a.append)
        fb.visit(names_b.append)
        if sorted(names_a) != sorted(names_b):
            return [f"objects differ: {sorted(set(names_a) ^ set(names_b))}"]
        for name in [""] + names_a:
            oa, ob = (fa[name] if name else fa), (fb[name] if name else fb)
            attrs_a = {k: v for k, v in oa.attrs.items() if k != "comfusion_version"}
            attrs_b = {k: v for k, v in ob.attrs.items() if k != "comfusion_version"}
            if set(attrs_a) != set(attrs_b):
                found.append(f"{name}: attribute names differ")
            for key in attrs_a.keys() & attrs_b.keys():
                if not np.array_equal(np.asarray(attrs_a[key]), np.asarray(attrs_b[key])):
                    found.append(f"{name}@{key} differs")
            if isinstance(oa, h5py.Dataset) and not np.array_equal(oa[()], ob[()], equal_nan=True):
                found.append(f"{name} differs")
    return found


def _c3d_differences(a: Path, b: Path) -> list[str]:
    import ezc3d

    ca, cb = ezc3d.c3d(str(a)), ezc3d.c3d(str(b))
    found = []
    for key in ("points", "analogs"):
        if not np.array_equal(ca["data"][key], cb["data"][key], equal_nan=True):
            found.append(f"data {key} differ")
    pa, pb = ca["parameters"], cb["parameters"]
    for group in set(pa) | set(pb):
        if group.startswith("__") or not isinstance(pa.get(group), dict):
            continue
        for name in set(pa.get(group, {})) | set(pb.get(group, {})):
            if name.startswith("__"):
                continue
            va = pa.get(group, {}).get(name, {}).get("value")
            vb = pb.get(group, {}).get(name, {}).get("value")
            if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
                same = np.array_equal(np.asarray(va), np.asarray(vb))
            else:
                same = va == vb
            if not same:
                found.append(f"parameter {group}:{name} differs")
    return found


def file_differences(before: Path, after: Path) -> list[str]:
    """Every output file that differs between the two trees, with how."""
    rel_a = {p.relative_to(before) for p in before.rglob("*") if p.is_file()}
    rel_b = {p.relative_to(after) for p in after.rglob("*") if p.is_file()}
    found = [f"only before: {p}" for p in sorted(rel_a - rel_b)]
    found += [f"only after: {p}" for p in sorted(rel_b - rel_a)]
    for rel in sorted(rel_a & rel_b):
        a, b = before / rel, after / rel
        if a.read_bytes() == b.read_bytes():
            continue
        if rel.suffix == ".json":
            same = _json_equal(_load_json(a, before), _load_json(b, after))
            if not same:
                found.append(f"{rel}: JSON differs")
        elif rel.suffix == ".jsonl":
            records_a = [json.loads(x) for x in _text(a, before).splitlines()]
            records_b = [json.loads(x) for x in _text(b, after).splitlines()]
            if not _json_equal(records_a, records_b):
                found.append(f"{rel}: log records differ")
        elif rel.suffix == ".h5":
            found += [f"{rel}: {d}" for d in _h5_differences(a, b)]
        elif rel.suffix == ".c3d":
            found += [f"{rel}: {d}" for d in _c3d_differences(a, b)]
        elif rel.suffix == ".csv":
            found.append(f"{rel}: {_csv_difference(a, b)}")
        else:
            found.append(f"{rel}: bytes differ")
    return found


def _csv_difference(a: Path, b: Path) -> str:
    """How two CSV outputs differ: their headers, or the largest absolute difference per
    column family (com, kin, acc, ...) where the numbers differ."""
    head_a, head_b = a.read_text().split("\n", 1)[0], b.read_text().split("\n", 1)[0]
    if head_a != head_b:
        return "headers differ"
    data_a = np.genfromtxt(a, delimiter=",", skip_header=1, ndmin=2)
    data_b = np.genfromtxt(b, delimiter=",", skip_header=1, ndmin=2)
    if data_a.shape != data_b.shape:
        return f"shapes differ {data_a.shape} -> {data_b.shape}"
    nan_changed = np.isnan(data_a) != np.isnan(data_b)
    delta = np.abs(np.where(nan_changed, np.inf, data_a - data_b))
    delta[np.isnan(delta)] = 0.0
    families: dict[str, float] = {}
    for name, column in zip(head_a.split(","), delta.T, strict=True):
        family = name.rsplit("_", 1)[0] if name.endswith(("_x", "_y", "_z")) else name
        families[family] = max(families.get(family, 0.0), float(column.max(initial=0.0)))
    shown = ", ".join(f"{k} {v:.2g}" for k, v in families.items() if v > 0)
    return f"numbers differ, largest |change| per column: {shown}"


def _text(path: Path, out: Path) -> str:
    return path.read_text().replace(str(out), "<OUT>")


def _load_json(path: Path, out: Path):
    return json.loads(_text(path, out))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", required=True, help="git revision of the 'before' code")
    parser.add_argument("--keep", type=Path, help="keep both output trees in this folder")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="same-outputs-"))
    tree = work / "before-tree"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), args.before],
        check=True,
        capture_output=True,
    )
    try:
        results = {}
        for side, code in (("before", tree), ("after", ROOT)):
            results[side] = run_all(code, work / side, args.workers)
        differences = file_differences(work / "before", work / "after")
        for label in results["before"]:
            rb, ra = results["before"][label], results["after"][label]
            if rb[0] != ra[0]:
                differences.append(f"{label}: exit status {rb[0]} -> {ra[0]}")
            for stream, k in (("stdout", 1), ("stderr", 2)):
                tb = _normalise(rb[k], work / "before", tree)
                ta = _normalise(ra[k], work / "after", ROOT)
                if label.startswith("inspect") and stream == "stdout":
                    same = _json_equal(json.loads(tb or "null"), json.loads(ta or "null"))
                else:
                    same = tb == ta
                if not same:
                    first = next(
                        (
                            f"{x!r} -> {y!r}"
                            for x, y in zip(tb.splitlines(), ta.splitlines(), strict=False)
                            if x != y
                        ),
                        "one is longer",
                    )
                    differences.append(f"{label}: {stream} differs, first: {first[:300]}")
        n_commands = len(results["after"])
        n_files = sum(1 for p in (work / "after").rglob("*") if p.is_file())
        print(f"{n_commands} commands, {n_files} output files compared (before = {args.before})")
        for line in differences:
            print("  DIFF " + line)
        print("identical" if not differences else f"{len(differences)} differences")
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            for side in ("before", "after"):
                shutil.copytree(work / side, args.keep / side, dirs_exist_ok=True)
        return 1 if differences else 0
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
            capture_output=True,
        )
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
