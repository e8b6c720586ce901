"""Evidence for the data-driven fusion: the fixed paper filter against ``--crossover auto``,
the Kalman methods and kinematics, on simulated trials with truth and on the real trials.

Simulated (every scenario, seeds 1..N): RMSE and MAME per axis (mm), the error RMS below 0.4 Hz,
0.4-4 Hz and above 4 Hz, the mid-flight vertical-acceleration error (% g) on trials with flight,
and, for the auto fusion, the crossovers it chose and the vertical bias estimate against the true
bias. Real (../shared/data): the dynamic consistency of each method (correlation and RMS of the
vertical CoM acceleration against F/m - g, 6 Hz, wrench-complete frames).

The auto fusion is computed here from the pipeline's own fusion inputs (the same gap-filled kin,
acc and cp, usable mask and hand-over as ``comfusion.pipeline`` uses), so this script does not
depend on ``--crossover auto`` being wired into the pipeline; the other methods run through the
pipeline unchanged.

    python scripts/compare_fusion.py [--seeds 3] [--duration 15] [--scenario S ...] [--jobs 2]
                                     [--no-real] [--no-sim] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion import fuse_auto
from comfusion.pipeline import FusionInputs, Options, estimate, hand_over
from comfusion.study import (
    SCENARIOS,
    dynamic_consistency,
    mid_flight_acceleration_error,
    score_method,
)

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_data_report import EXAMPLE_SETS  # noqa: E402

# variants computed from the pipeline's fusion inputs: name -> fuse_auto keyword arguments
SPECTRAL = {
    "auto": {"strategy": "auto"},
    "auto-optimal": {"strategy": "optimal"},
    "auto+bias": {"strategy": "auto", "bias": True},
}
# variants run by the pipeline itself
PIPELINE = {
    "kinematic": {"method": "kinematic"},
    "fixed": {"method": "complementary", "mode": "zero-phase"},
    "kalman": {"method": "kalman", "mode": "zero-phase"},
    "masuya": {"method": "masuya", "mode": "zero-phase"},
}
ORDER = ["kinematic", "fixed", "auto", "auto-optimal", "auto+bias", "kalman", "masuya"]


def spectral_variants(est, inputs: FusionInputs) -> tuple[dict, dict]:
    """CoM of every SPECTRAL variant, and what the auto fusion decided."""
    fs = est.point_rate_hz
    out, info = {}, {}
    for name, kwargs in SPECTRAL.items():
        result = fuse_auto(
            inputs.kin,
            inputs.acc,
            inputs.cp,
            fs,
            inputs.usable,
            inputs.up.unit,
            contact=est.contact,
            **kwargs,
        )
        out[name] = hand_over(result.com, inputs, causal=False)
        if name == "auto+bias":
            info["bias"] = result.bias
        if name == "auto":
            info["strategy"] = result.strategy
            info["crossovers"] = result.crossovers_hz
            info["axes"] = result.axes
    return out, info


def _quiet_estimate(path: Path, options: Options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return estimate(path, options)


def run_sim_case(scenario: str, seed: int, duration: float, folder: str) -> dict:
    """Errors (n, 3) m of every variant on one simulated trial, flight errors, decisions."""
    from comfusion.sim import (
        SimulationConfig,
        read_truth_csv,
        simulate,
        truth_vector,
        write_simulation,
    )

    path = Path(folder) / f"{scenario}_seed{seed}.c3d"
    write_simulation(
        simulate(SimulationConfig(scenario=scenario, seed=seed, duration_s=duration)), path
    )
    truth = truth_vector(read_truth_csv(path), "com")
    coms = {}
    base = None
    for name, settings in PIPELINE.items():
        est = _quiet_estimate(path, Options(**settings))
        coms[name] = est.com
        if name == "fixed":
            base = est
    assert base is not None
    inputs = FusionInputs.from_estimate(base)
    spectral, info = spectral_variants(base, inputs)
    coms.update(spectral)
    fs = base.point_rate_hz
    truth = truth[: base.n_frames]
    up = inputs.up.unit
    errors = {k: v - truth for k, v in coms.items()}
    flights = {
        k: mid_flight_acceleration_error(v @ up, fs, base.contact, GRAVITY, base.wrench_complete)
        for k, v in coms.items()
    }
    usable = inputs.usable
    true_bias = float(np.nanmean((coms["auto"] - truth)[usable] @ up)) if usable.any() else np.nan
    return {
        "scenario": scenario,
        "seed": seed,
        "fs": fs,
        "errors": errors,
        "flights": flights,
        "info": info,
        "true_bias": true_bias,
    }


def _triple(values, spec=".1f") -> str:
    return " ".join("-" if not np.isfinite(v) else format(v, spec) for v in values)


def sim_tables(cases: list[dict]) -> tuple[str, dict]:
    lines, summary = [], {}
    for scenario in dict.fromkeys(c["scenario"] for c in cases):
        mine = [c for c in cases if c["scenario"] == scenario]
        fs = mine[0]["fs"]
        lines += [
            f"### {scenario} ({len(mine)} seeds)",
            "",
            "| method | RMSE x y z (mm) | MAME x y z (mm) | < 0.4 Hz | 0.4-4 Hz | > 4 Hz "
            "| mid-flight % g |",
            "|---|---|---|---|---|---|---|",
        ]
        summary[scenario] = {}
        for name in ORDER:
            score = score_method(
                name,
                [c["errors"][name] for c in mine],
                fs,
                4.0,
                0.4,
                [c["flights"][name] for c in mine],
            )
            flight = score.flight_acc_error_pct_g
            bands = score.band_rms_mm
            lines.append(
                f"| {name} | {_triple(score.rmse_mm)} | {_triple(score.mame_mm)} | "
                f"{_triple(bands['below_f2'])} | {_triple(bands['f2_to_f1'])} | "
                f"{_triple(bands['above_f1'])} | {'-' if flight is None else f'{flight:.2f}'} |"
            )
            summary[scenario][name] = {
                "rmse_mm": score.rmse_mm.round(3).tolist(),
                "mame_mm": score.mame_mm.round(3).tolist(),
                "mid_flight_pct_g": flight,
            }
        fixed = np.array(summary[scenario]["fixed"]["rmse_mm"])
        auto = np.array(summary[scenario]["auto"]["rmse_mm"])
        change = 100 * (auto - fixed) / fixed
        lines += ["", f"auto vs fixed RMSE change x y z: {_triple(change, '+.0f')} %", ""]
        lines.append(
            "| seed | auto strategy | crossovers f1/f2 Hz per axis | bias est ± se (mm) "
            "| true bias (mm) | applied (mm) |"
        )
        lines.append("|---|---|---|---|---|---|")
        for c in mine:
            info = c["info"]
            xo = ", ".join(
                f"{a} {f1:.2g}/{'-' if not np.isfinite(f2) else format(f2, '.2g')}"
                for a, (f1, f2) in zip(info["axes"], info["crossovers"], strict=True)
            )
            b = info["bias"]
            lines.append(
                f"| {c['seed']} | {info['strategy']} | {xo} | "
                f"{1000 * b.value_m:+.1f} ± {1000 * b.standard_error_m:.1f} | "
                f"{1000 * c['true_bias']:+.1f} | {1000 * b.applied_m:+.1f} |"
            )
        lines.append("")
    return "\n".join(lines), summary


def real_rows() -> tuple[str, list]:
    lines = [
        "| trial | complete % | " + " | ".join(ORDER) + " | auto crossovers f1/f2 Hz |",
        "|---|---|" + "---|" * len(ORDER) + "---|",
    ]
    rows = []
    for path in sorted(DATA.glob("*.c3d")):
        markerset = EXAMPLE_SETS.get(path.name)
        extra = {"markerset": str(markerset)} if markerset and markerset.exists() else {}
        try:
            coms, base = {}, None
            for name, settings in PIPELINE.items():
                est = _quiet_estimate(path, Options(**settings, **extra))
                coms[name] = est.com
                if name == "fixed":
                    base = est
        except ComfusionError as error:
            lines.append(f"| {path.name} | fails: {error.cause} |" + " |" * (len(ORDER) + 1))
            continue
        assert base is not None
        inputs = FusionInputs.from_estimate(base)
        spectral, info = spectral_variants(base, inputs)
        coms.update(spectral)
        fs = base.point_rate_hz
        up = inputs.up.unit
        vertical = base.grf @ up
        row = {"trial": path.name, "complete_pct": 100 * float(base.wrench_complete.mean())}
        cells = []
        for name in ORDER:
            corr, rms = dynamic_consistency(
                coms[name] @ up, vertical, base.mass_kg, fs, base.wrench_complete
            )
            row[name] = {"corr": corr, "rms": rms}
            cells.append("-" if corr is None else f"{corr:.3f} / {rms:.2f}")
        xo = ", ".join(
            f"{a} {f1:.2g}/{'-' if not np.isfinite(f2) else format(f2, '.2g')}"
            for a, (f1, f2) in zip(info["axes"], info["crossovers"], strict=True)
        )
        row["auto_strategy"] = info["strategy"]
        lines.append(
            f"| {path.name} | {row['complete_pct']:.0f} | "
            + " | ".join(cells)
            + f" | {info['strategy']}: {xo} |"
        )
        rows.append(row)
    lines.append("")
    lines.append("cells: correlation / RMS (m/s²) of the vertical CoM acceleration vs F/m - g")
    return "\n".join(lines), rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=15.0)
    parser.add_argument("--scenario", action="append", choices=SCENARIOS)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--no-real", action="store_true")
    parser.add_argument("--no-sim", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    report: dict = {}
    if not args.no_sim:
        scenarios = args.scenario or list(SCENARIOS)
        cases_in = [(s, seed) for s in scenarios for seed in range(1, args.seeds + 1)]
        with (
            tempfile.TemporaryDirectory(prefix="comfusion-compare-") as folder,
            ProcessPoolExecutor(args.jobs) as pool,
        ):
            cases = list(
                pool.map(
                    run_sim_case,
                    [c[0] for c in cases_in],
                    [c[1] for c in cases_in],
                    [args.duration] * len(cases_in),
                    [folder] * len(cases_in),
                )
            )
        text, report["simulated"] = sim_tables(cases)
        print(f"## Simulated trials ({args.duration:g} s)\n")
        print(text)
    if not args.no_real:
        if DATA.is_dir():
            text, report["real"] = real_rows()
            print("## Real trials: dynamic consistency\n")
            print(text)
        else:
            print(f"(no real trials: {DATA} is absent)")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
