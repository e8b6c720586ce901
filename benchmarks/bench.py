"""Benchmarks of comfusion: time as a ratio to the bare ezc3d read, batch
throughput, peak memory versus trial length and the CLI start-up time.

Every trial is simulated here with ``comfusion.sim.simulate`` (treadmill walking with two plates,
1 kHz analog, 100 Hz points) into a temporary folder, or into ``--workdir`` where files that
already exist are reused. In one process, the floor is the bare ``ezc3d.c3d(path)`` read of the
30 s trial (best of 5); each stage of the pipeline is timed by calling the library functions
``comfusion.pipeline.estimate`` calls, in order, best of 5 each:

* read     ``comfusion.io.trial.read_trial`` (ezc3d plus unit conversion and plate extraction)
* plates   ``comfusion.plates.plate_signals`` (zeroing, wrench, resampling to the point rate)
* body     ``comfusion.body.model.compute_kinematic_com`` (the kinematic CoM)
* fusion   the rest of ``estimate_trial``: contact and wrench-complete masks, body mass, force
           offset, the estimator and the hand-over (``estimate_trial`` minus plates and body);
           beside it, what choosing the crossovers per trial adds (``estimate_trial`` with
           ``crossover="auto"`` minus ``"fixed"``) and one complementary filter pass alone
* write    ``comfusion.results.write_estimate`` (the CSV and its provenance sidecar)

Out of process: ``comfusion run`` on the 30 s trial (interpreter start included) against a
subprocess that only imports ezc3d and reads the file; ``comfusion run`` over N copies of the
trial with ``--jobs 1`` and ``--jobs 2`` (trials per second); the peak resident set size of a
fresh interpreter that estimates and writes trials of 10 s to 10 min (a straight line is fitted:
MB per minute of trial and the intercept); ``comfusion --help`` (best of 10).

Usage (from the repository root)::

    python benchmarks/bench.py              # full run, ~3 min on 2 cores
    python benchmarks/bench.py --quick      # ~40 s: shorter trials, fewer repeats
    python benchmarks/bench.py --json bench.json --profile

It prints a markdown table ready for the README and, with ``--json FILE``, the same numbers as
JSON. ``--profile`` adds the hot spots: cProfile of one estimate and write of the 30 s trial
(functions by own time) and tracemalloc's largest allocation sites for the longest trial.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import os
import platform
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

TARGETS = {
    "post_read_over_floor": "< 1 (the processing after the read costs less than the read)",
    "jobs2_speedup": ">= 1.8 (--jobs 2 over --jobs 1, 48 ten-second trials)",
    "run_over_bare_plates": "<= 1.5 (one-trial `comfusion run` process over a bare ezc3d read "
    "with plates, `extract_forceplat_data=True`)",
    "memory_linear_r2": ">= 0.99 (peak RSS linear in the trial length)",
    "help_s": "< 0.3 s (comfusion --help)",
}

# Run in a fresh interpreter: peak RSS before and after one trial. Everything the
# pipeline imports lazily is imported before the baseline so that the growth is the data's.
_MEMORY_CHILD = r"""
import json, resource, sys, warnings
from pathlib import Path

def peak_mb():
    # Linux: the high-water mark of this process's own memory. ru_maxrss is not used there: it
    # keeps the maximum of the parent that forked this interpreter before the exec.
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024

import ezc3d, numpy, pandas, scipy.signal, scipy.interpolate
mode, trial, output = sys.argv[1], sys.argv[2], sys.argv[3]
if mode == "floor":
    base = peak_mb()
    ezc3d.c3d(trial)
elif mode == "numpy":
    sys.path.insert(0, sys.argv[4])
    from bench import numpy_read
    base = peak_mb()
    numpy_read(trial)
else:
    import comfusion.body.model, comfusion.fusion
    from comfusion.results import write_estimate
    from comfusion.pipeline import estimate
    base = peak_mb()
    warnings.simplefilter("ignore")
    result = estimate(trial)
    write_estimate(result, Path(output), "csv", "bench")
print(json.dumps({"baseline_mb": base, "peak_mb": peak_mb()}))
"""


def best_of(function: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Shortest wall time (s) of ``repeats`` calls, and the last result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def numpy_read(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Reference only, not a reader: the data section of an Intel float C3D file read with
    ``numpy.fromfile`` into float64 points (n_frames, n_points, 3) in file units and raw analog
    samples (n_samples, n_channels), unscaled. It shows what the bytes cost without ezc3d."""
    from comfusion.io.layout import check_c3d_layout

    layout = check_c3d_layout(path)
    if not layout.float_data or layout.processor != "Intel":
        raise ValueError("the reference read handles Intel float files only")
    n_frames = layout.frames_in_file()
    width = 4 * layout.n_points + layout.analog_per_frame
    raw = np.fromfile(path, dtype="<f4", offset=layout.data_offset, count=n_frames * width)
    raw = raw.reshape(n_frames, width)
    points = raw[:, : 4 * layout.n_points].reshape(n_frames, layout.n_points, 4)[..., :3]
    analogs = raw[:, 4 * layout.n_points :].reshape(n_frames * layout.analog_samples_per_frame, -1)
    return points.astype(float), analogs.astype(float)


def make_trial(folder: Path, duration_s: float, seed: int = 0) -> Path:
    """Simulate a treadmill walk of ``duration_s`` s with two plates into ``folder`` (reused when
    the file exists); returns the C3D path."""
    from comfusion.sim import SimulationConfig, simulate, write_simulation

    path = folder / f"walk_{duration_s:g}s_seed{seed}.c3d"
    if path.exists():
        return path
    simulation = simulate(SimulationConfig(duration_s=duration_s, seed=seed))
    write_simulation(simulation, path)
    return path


def stage_times(path: Path, out_dir: Path, repeats: int) -> dict[str, float]:
    """Seconds per stage (best of ``repeats``) of one trial, in one process."""
    import ezc3d

    from comfusion.fusion import fuse_zero_phase
    from comfusion.io import read_trial
    from comfusion.pipeline import Options, estimate, estimate_trial, kinematic_com
    from comfusion.plates import plate_signals
    from comfusion.results import write_estimate

    options = Options()
    output = out_dir / "stages.com.csv"
    times: dict[str, float] = {}
    times["floor"], _ = best_of(lambda: ezc3d.c3d(str(path)), repeats)
    times["numpy_read"], _ = best_of(lambda: numpy_read(path), repeats)
    times["read"], trial = best_of(lambda: read_trial(path), repeats)
    times["plates"], signals = best_of(lambda: plate_signals(trial, options.zero), repeats)
    times["body"], _ = best_of(lambda: kinematic_com(trial, options, signals.up), repeats)
    times["estimate_trial"], result = best_of(lambda: estimate_trial(trial, options), repeats)
    times["fusion"] = max(0.0, times["estimate_trial"] - times["plates"] - times["body"])
    # What the per-trial crossover choice (--crossover auto, the zero-phase default) adds.
    fixed = dataclasses.replace(options, crossover="fixed")
    times["estimate_trial_fixed"], _ = best_of(lambda: estimate_trial(trial, fixed), repeats)
    times["crossover_choice"] = max(0.0, times["estimate_trial"] - times["estimate_trial_fixed"])
    times["filter"], _ = best_of(  # one pass at the paper's crossovers, on the same inputs
        lambda: fuse_zero_phase(
            result.kin, result.acc, result.cp, result.point_rate_hz, options.f1_hz, options.f2_hz
        ),
        repeats,
    )
    times["write"], _ = best_of(lambda: write_estimate(result, output, "csv", "bench"), repeats)

    def end_to_end() -> None:
        write_estimate(estimate(path, options), output, "csv", "bench")

    times["end_to_end"], _ = best_of(end_to_end, repeats)
    return times


def _comfusion_command() -> list[str]:
    """The installed console script beside this interpreter, else ``python -m comfusion``."""
    script = Path(sys.executable).with_name("comfusion")
    return [str(script)] if script.exists() else [sys.executable, "-m", "comfusion"]


def _run(command: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {done.stderr.strip()[-500:]}")
    return seconds


def subprocess_times(path: Path, out_dir: Path, repeats: int) -> dict[str, float]:
    """Wall times (s) of fresh interpreters: start-up, bare read, comfusion run, --help."""
    comfusion = _comfusion_command()
    output = out_dir / "subprocess.com.csv"
    read = f"import ezc3d; ezc3d.c3d({str(path)!r})"
    read_plates = f"import ezc3d; ezc3d.c3d({str(path)!r}, extract_forceplat_data=True)"
    run = [*comfusion, "run", str(path), "-o", str(output), "--overwrite", "--quiet"]
    times = {"python_start": [], "bare_read": [], "bare_read_plates": [], "run": []}
    for _ in range(repeats):  # interleaved, so that a busy moment of the machine hits all alike
        times["python_start"].append(_run([sys.executable, "-c", "pass"]))
        times["bare_read"].append(_run([sys.executable, "-c", read]))
        times["bare_read_plates"].append(_run([sys.executable, "-c", read_plates]))
        times["run"].append(_run(run))
    result = {key: min(values) for key, values in times.items()}
    result["help"] = min(_run([*comfusion, "--help"]) for _ in range(10))
    result["run_over_bare_plates"] = result["run"] / result["bare_read_plates"]
    return result


_SCALING_LOOPS = {
    "cpu": "s = 0\nfor i in range(8_000_000): s += i",
    # memory-bound numpy work, like the pipeline's passes over whole arrays
    "memory": "import numpy as np\na = np.ones(4_000_000)\nfor _ in range(60): b = a * 2.0",
}


def machine_scaling(repeats: int) -> dict[str, float]:
    """Throughput of two interpreters at once over one alone, for a CPU-bound Python loop and a
    memory-bound numpy loop (2.0 on two free cores with their own memory bandwidth): the
    ceiling for --jobs 2 on this machine at the time of the batch runs."""

    def wall(code: str, n: int) -> float:
        start = time.perf_counter()
        running = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]
        for process in running:
            process.wait()
        return time.perf_counter() - start

    scaling = {}
    for name, code in _SCALING_LOOPS.items():
        one = min(wall(code, 1) for _ in range(repeats))
        two = min(wall(code, 2) for _ in range(repeats))
        scaling[name] = 2 * one / two
    return scaling


def batch_throughput(trial: Path, n_trials: int, work: Path, repeats: int) -> dict[str, float]:
    """Trials per second of ``comfusion run DIR -o OUT/`` over ``n_trials`` copies of ``trial``
    with --jobs 1 and --jobs 2 (runs interleaved, best of ``repeats``), and from the workers'
    --log-json records the per-trial time (median) and the first trial's (a worker's imports)."""
    folder = work / "batch"
    folder.mkdir(exist_ok=True)
    for i in range(n_trials):
        copy = folder / f"trial_{i:02d}.c3d"
        if not copy.exists():
            shutil.copyfile(trial, copy)
    best: dict[int, float] = {}
    records: dict[int, list[dict]] = {}
    for _ in range(repeats):
        for jobs in (1, 2):
            log = work / f"batch_{jobs}.jsonl"
            log.unlink(missing_ok=True)
            command = [*_comfusion_command(), "run", str(folder), "-o", f"{work / f'out_{jobs}'}/"]
            command += ["--jobs", str(jobs), "--overwrite", "--quiet", "--log-json", str(log)]
            seconds = _run(command)
            if seconds < best.get(jobs, np.inf):
                best[jobs] = seconds
                records[jobs] = [json.loads(line) for line in log.read_text().splitlines()]
    result: dict[str, float] = {"n_trials": n_trials}
    for jobs in (1, 2):
        per_trial = [r["seconds"] for r in records[jobs] if r["status"] == "done"]
        if len(per_trial) != n_trials:
            raise RuntimeError(f"--jobs {jobs}: {n_trials - len(per_trial)} trials failed")
        result[f"jobs{jobs}_s"] = best[jobs]
        result[f"jobs{jobs}_trials_per_s"] = n_trials / best[jobs]
        result[f"jobs{jobs}_trial_median_s"] = float(np.median(per_trial))
        result[f"jobs{jobs}_trial_max_s"] = float(np.max(per_trial))
    result["speedup"] = result["jobs2_trials_per_s"] / result["jobs1_trials_per_s"]
    # Amdahl: wall = fixed + N x per-trial / jobs. The fixed part (CLI start, pool, each worker's
    # imports) does not shrink with --jobs; solve for the batch size that would give 1.8x.
    per_trial = result["jobs1_trial_median_s"]
    fixed = {j: best[j] - n_trials * result[f"jobs{j}_trial_median_s"] / j for j in (1, 2)}
    result["jobs1_fixed_s"], result["jobs2_fixed_s"] = fixed[1], fixed[2]
    result["trials_for_1p8x"] = max(0.0, (1.8 * fixed[2] - fixed[1]) / (0.1 * per_trial))
    return result


def _child_memory(mode: str, trial: Path, output: Path) -> dict[str, float]:
    here = str(Path(__file__).resolve().parent)
    done = subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, mode, str(trial), str(output), here],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(f"memory child failed on {trial}: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def memory_curve(trials: dict[float, Path], out_dir: Path) -> dict[str, Any]:
    """Peak RSS of a fresh interpreter per trial length; a line fitted through (minutes, MB)."""
    rows = []
    for duration, path in sorted(trials.items()):
        run = _child_memory("run", path, out_dir / "memory.com.csv")
        floor = _child_memory("floor", path, out_dir / "unused.csv")
        reference = _child_memory("numpy", path, out_dir / "unused.csv")
        file_mb = path.stat().st_size / 2**20
        rows.append(
            {
                "duration_s": duration,
                "file_mb": file_mb,
                "peak_mb": run["peak_mb"],
                "growth_mb": run["peak_mb"] - run["baseline_mb"],
                "floor_growth_mb": floor["peak_mb"] - floor["baseline_mb"],
                "numpy_growth_mb": reference["peak_mb"] - reference["baseline_mb"],
                "growth_over_file": (run["peak_mb"] - run["baseline_mb"]) / file_mb,
            }
        )
    minutes = np.array([r["duration_s"] / 60 for r in rows])
    peak = np.array([r["peak_mb"] for r in rows])
    slope, intercept = np.polyfit(minutes, peak, 1)
    fitted = slope * minutes + intercept
    total = np.sum((peak - peak.mean()) ** 2)
    r2 = 1.0 - np.sum((peak - fitted) ** 2) / total if total > 0 else 1.0
    return {
        "rows": rows,
        "slope_mb_per_min": float(slope),
        "intercept_mb": float(intercept),
        "r2": float(r2),
    }


def profile_hotspots(trial: Path, longest: Path, out_dir: Path, top: int = 15) -> dict[str, Any]:
    """cProfile (own time) of one estimate + write of ``trial``; tracemalloc's largest
    allocation sites (peak) of one estimate of ``longest``."""
    from comfusion.pipeline import estimate
    from comfusion.results import write_estimate

    output = out_dir / "profile.com.csv"
    profiler = cProfile.Profile()
    profiler.enable()
    write_estimate(estimate(trial), output, "csv", "bench")
    profiler.disable()
    stream = io.StringIO()
    stats = pstats.Stats(profiler, stream=stream)
    entries = []
    for (filename, line, name), (_, calls, own, cumulative, _) in stats.stats.items():
        where = f"{Path(filename).name}:{line}({name})"
        entries.append({"function": where, "calls": calls, "own_s": own, "cum_s": cumulative})
    entries.sort(key=lambda e: e["own_s"], reverse=True)

    memory = stage_memory(longest)
    return {"cprofile_own_time": entries[:top], "tracemalloc_trial": longest.name, **memory}


def stage_memory(path: Path) -> dict[str, Any]:
    """tracemalloc per stage of one estimate (Python and numpy allocations; ezc3d's C++ objects
    are invisible to it): the peak above what was live when the stage began, and what stays."""
    from comfusion.body.model import compute_kinematic_com
    from comfusion.io import read_trial
    from comfusion.pipeline import Options, estimate_trial
    from comfusion.plates import plate_signals

    options = Options()
    stages: dict[str, dict[str, float]] = {}
    tracemalloc.start()
    try:

        def measure(name: str, function: Callable[[], Any]) -> Any:
            before, _ = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            result = function()
            after, peak = tracemalloc.get_traced_memory()
            stages[name] = {
                "peak_above_mb": (peak - before) / 2**20,
                "kept_mb": (after - before) / 2**20,
            }
            return result

        trial = measure("read", lambda: read_trial(path))
        signals = measure("plates", lambda: plate_signals(trial, options.zero))
        up = signals.up.unit if signals.up.detected else None
        del signals  # estimate_trial makes its own
        measure(
            "body",
            lambda: compute_kinematic_com(trial, mass_kg=trial.subject.body_mass_kg, vertical=up),
        )
        measure("estimate_trial", lambda: estimate_trial(trial, options))
        _, overall = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return {"tracemalloc_stages": stages, "tracemalloc_peak_mb": overall / 2**20}


def markdown(results: dict[str, Any]) -> str:
    """The README table."""
    stages = results["stages"]
    floor = stages["floor"]
    lines = [
        f"Trial: simulated treadmill walk, {results['trial_s']:g} s, 2 plates, 100 Hz points, "
        f"1 kHz analog ({results['trial_mb']:.1f} MB). Floor: bare `ezc3d.c3d(path)` read, "
        f"{1000 * floor:.1f} ms (best of {results['repeats']}).",
        "",
        "| stage | ms | x floor |",
        "|---|---:|---:|",
    ]
    for key, label in (
        ("read", "read (`read_trial`)"),
        ("plates", "plates (`plate_signals`)"),
        ("body", "body (`compute_kinematic_com`)"),
        ("fusion", "fusion (masks, mass, estimator, hand-over)"),
        ("crossover_choice", "&nbsp;&nbsp;of which choosing the crossovers (auto)"),
        ("filter", "&nbsp;&nbsp;the complementary filter itself (fixed crossovers)"),
        ("write", "write (CSV + sidecar)"),
        ("post_read", "**after the read** (plates + body + fusion + write)"),
        ("end_to_end", "**end to end** in process (`estimate` + write)"),
        ("numpy_read", "reference: the data section by `numpy.fromfile`"),
    ):
        value = stages[key]
        lines.append(f"| {label} | {1000 * value:.1f} | {value / floor:.2f} |")
    sub = results["subprocess"]
    batch = results["batch"]
    memory = results["memory"]
    lines += [
        "",
        "| measure | value | target | met |",
        "|---|---:|---|:-:|",
    ]
    met = results["targets_met"]

    def row(label: str, value: str, key: str | None = None) -> None:
        target = TARGETS.get(key, "") if key else ""
        mark = ("yes" if met[key] else "**no**") if key else ""
        lines.append(f"| {label} | {value} | {target} | {mark} |")

    row("after the read / floor", f"{stages['post_read'] / floor:.2f}", "post_read_over_floor")
    row("`comfusion run` one trial, subprocess", f"{sub['run']:.2f} s")
    row("bare read in a subprocess (import ezc3d + read)", f"{sub['bare_read']:.2f} s")
    row("bare read with plates (`extract_forceplat_data=True`)", f"{sub['bare_read_plates']:.2f} s")
    row(
        "`comfusion run` / bare read with plates",
        f"{sub['run_over_bare_plates']:.2f}",
        "run_over_bare_plates",
    )
    row("interpreter start (`python -c pass`)", f"{sub['python_start']:.3f} s")
    row(
        f"batch, {batch['n_trials']} trials, --jobs 1",
        f"{batch['jobs1_trials_per_s']:.2f} trials/s",
    )
    row(
        f"batch, {batch['n_trials']} trials, --jobs 2",
        f"{batch['jobs2_trials_per_s']:.2f} trials/s",
    )
    row("--jobs 2 / --jobs 1", f"{batch['speedup']:.2f}x", "jobs2_speedup")
    scaling = batch["machine_scaling"]
    row(
        "the machine's own 2-process scaling: Python loop / numpy loop",
        f"{scaling['cpu']:.2f}x / {scaling['memory']:.2f}x",
    )
    row(
        "one trial in a worker: median / slowest (its imports)",
        f"{batch['jobs1_trial_median_s']:.2f} s / {batch['jobs1_trial_max_s']:.2f} s",
    )
    row(
        "fixed cost of a batch run, --jobs 1 / --jobs 2",
        f"{batch['jobs1_fixed_s']:.2f} s / {batch['jobs2_fixed_s']:.2f} s",
    )
    row("batch size at which --jobs 2 would reach 1.8x", f"{batch['trials_for_1p8x']:.0f} trials")
    row("peak RSS slope", f"{memory['slope_mb_per_min']:.1f} MB per min of trial")
    row("peak RSS intercept", f"{memory['intercept_mb']:.0f} MB")
    row("linearity of the fit (R²)", f"{memory['r2']:.4f}", "memory_linear_r2")
    row("`comfusion --help`", f"{sub['help']:.3f} s", "help_s")
    lines += [
        "",
        "| trial | file MB | peak RSS MB | growth MB | growth / file | bare-read growth MB "
        "| numpy-read growth MB |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in memory["rows"]:
        lines.append(
            f"| {r['duration_s']:g} s | {r['file_mb']:.1f} | {r['peak_mb']:.0f} | "
            f"{r['growth_mb']:.0f} | {r['growth_over_file']:.1f} | {r['floor_growth_mb']:.0f} | "
            f"{r['numpy_growth_mb']:.0f} |"
        )
    load = results["load_average"]
    if load["before"] is not None:
        loads = f"; 1-min load average {load['before']:.2f} before, {load['after']:.2f} after"
    else:
        loads = ""
    lines += ["", f"Machine: {results['machine']}{loads}. Command: `{results['command']}`."]
    if "profile" in results:
        profile = results["profile"]
        lines += ["", "Hot spots (cProfile, own time, one estimate + write):", ""]
        lines += ["| function | calls | own ms | cumulative ms |", "|---|---:|---:|---:|"]
        for e in profile["cprofile_own_time"]:
            lines.append(
                f"| `{e['function']}` | {e['calls']} | {1000 * e['own_s']:.1f} | "
                f"{1000 * e['cum_s']:.1f} |"
            )
        lines += [
            "",
            f"tracemalloc per stage, {profile['tracemalloc_trial']} (Python and numpy "
            "allocations only; ezc3d's C++ objects are not seen):",
            "",
            "| stage | peak above its start MB | kept MB |",
            "|---|---:|---:|",
        ]
        for name, m in profile["tracemalloc_stages"].items():
            lines.append(f"| {name} | {m['peak_above_mb']:.0f} | {m['kept_mb']:.0f} |")
    return "\n".join(lines)


def _load_average() -> float | None:
    """1-minute load average (other work on the machine skews every number here)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return None


def run_benchmarks(args: argparse.Namespace, work: Path) -> dict[str, Any]:
    """Generate the trials, measure, and return every number."""
    quick = args.quick
    repeats = 3 if quick else 5
    trial_s = 10.0 if quick else 30.0
    lengths = (10.0, 30.0, 60.0) if quick else (10.0, 30.0, 120.0, 600.0)
    n_batch = args.batch_trials or (16 if quick else 48)
    trials = {d: make_trial(work, d) for d in sorted({trial_s, *lengths})}
    trial = trials[trial_s]
    out_dir = work / "out"
    out_dir.mkdir(exist_ok=True)
    load_before = _load_average()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stages = stage_times(trial, out_dir, repeats)
    stages["post_read"] = stages["plates"] + stages["body"] + stages["fusion"] + stages["write"]
    subprocesses = subprocess_times(trial, out_dir, 3 if quick else 5)
    scaling = machine_scaling(2 if quick else 3)
    batch = batch_throughput(trials[10.0], n_batch, work, 1 if quick else 3)
    batch["machine_scaling"] = scaling
    memory = memory_curve({d: trials[d] for d in lengths}, out_dir)
    results: dict[str, Any] = {
        "trial_s": trial_s,
        "trial_mb": trial.stat().st_size / 2**20,
        "repeats": repeats,
        "quick": quick,
        "stages": stages,
        "ratios_to_floor": {k: v / stages["floor"] for k, v in stages.items()},
        "subprocess": subprocesses,
        "batch": batch,
        "memory": memory,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, {platform.system()}",
        "command": " ".join(["python", "benchmarks/bench.py", *sys.argv[1:]]),
        "load_average": {"before": load_before, "after": _load_average()},
    }
    results["targets_met"] = {
        "post_read_over_floor": stages["post_read"] < stages["floor"],
        "jobs2_speedup": batch["speedup"] >= 1.8,
        "run_over_bare_plates": subprocesses["run_over_bare_plates"] <= 1.5,
        "memory_linear_r2": memory["r2"] >= 0.99,
        "help_s": subprocesses["help"] < 0.3,
    }
    if args.profile:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results["profile"] = profile_hotspots(trial, trials[max(lengths)], out_dir)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="Shorter trials, fewer repeats.")
    parser.add_argument("--json", type=Path, help="Also write the numbers as JSON to this file.")
    parser.add_argument("--profile", action="store_true", help="Add cProfile/tracemalloc.")
    parser.add_argument(
        "--batch-trials", type=int, help="Trials in the batch runs [16; 8 with --quick]."
    )
    parser.add_argument(
        "--workdir", type=Path, help="Keep (and reuse) the simulated trials here [a temp folder]."
    )
    args = parser.parse_args(argv)
    if args.workdir:
        args.workdir.mkdir(parents=True, exist_ok=True)
        results = run_benchmarks(args, args.workdir)
    else:
        with tempfile.TemporaryDirectory(prefix="comfusion-bench-") as folder:
            results = run_benchmarks(args, Path(folder))
    print(markdown(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
