"""Velocity and margin of stability of `comfusion run --balance` against the simulator's truth.

For each scenario and seed: simulate a trial (comfusion.sim, written as C3D and read back as a
lab's file), estimate it with each method (velocity from the fusion), and compare with the true
CoM velocity: RMSE per axis (mm/s) against that of the central difference of kin. The margins
of stability (AP, ML) of the default estimate are compared with the truth-based ones: the true
CoM and velocity through the same balance function (same events, base of support and pendulum
length). Overground, only the wrench-complete frames are scored (elsewhere every method's CoM is
kin's, as in the README's Accuracy table), and again on the frames where the hand-over weight
is 1 (the velocity wholly the fusion's); frames within 0.5 s of the ends are left out.

    python scripts/validate_velocity.py --seeds 3 --duration 20 [--scenario S ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import warnings
from pathlib import Path

import numpy as np

from comfusion import Options, estimate, read_trial
from comfusion.errors import DataWarning
from comfusion.events.derived import derived_measures
from comfusion.pipeline import handover_weight
from comfusion.sim import (
    SimulationConfig,
    read_truth_csv,
    simulate,
    truth_vector,
    write_simulation,
)

SCENARIOS = ("treadmill-walk", "treadmill-run", "overground-walk", "standing")
METHODS = {
    "complementary (auto)": {},
    "complementary, causal": {"mode": "causal"},
    "complementary, causal, auto": {"mode": "causal", "crossover": "auto"},
    "Kalman, classical": {"method": "kalman"},
    "Kalman, Masuya": {"method": "masuya"},
}
TRIM_S = 0.5


def run_case(scenario: str, seed: int, duration_s: float, folder: Path) -> dict:
    path = folder / f"{scenario}_{seed}.c3d"
    write_simulation(
        simulate(SimulationConfig(scenario=scenario, seed=seed, duration_s=duration_s)), path
    )
    columns = read_truth_csv(path)
    truth = {"com": truth_vector(columns, "com"), "vel": truth_vector(columns, "vel")}
    out: dict = {"sq": {}, "n": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        trial = read_trial(path)
        results = {name: estimate(trial, Options(balance=True, **o)) for name, o in METHODS.items()}
    base = results["complementary (auto)"]
    n, fs = base.n_frames, base.point_rate_hz
    inner = np.zeros(n, bool)
    inner[round(TRIM_S * fs) : n - round(TRIM_S * fs)] = True
    masks = {scenario: inner}
    if scenario == "overground-walk":
        usable = base.wrench_complete & np.isfinite(base.kin).all(axis=1)
        fused = handover_weight(usable, fs, causal=False) >= 1.0
        masks = {
            f"{scenario}, complete frames": inner & base.wrench_complete,
            f"{scenario}, fully fused frames": inner & fused,
        }
    true_v = truth["vel"][:n]
    velocities = {"kin central difference": np.gradient(base.kin, axis=0) * fs}
    velocities.update({name: result.velocity for name, result in results.items()})
    reference = derived_measures(
        trial, base.events, truth["com"][:n], true_v, base.cop, base.vertical_axis.unit
    )
    error = base.mos - reference.mos
    out = {}
    for label, keep in masks.items():
        valid = keep[:, None] & np.isfinite(error)
        out[label] = {
            "sq": {k: np.nansum((v - true_v)[keep] ** 2, axis=0) for k, v in velocities.items()},
            "n": int(keep.sum()),
            "mos_error": [error[valid[:, k], k].tolist() for k in range(2)],
        }
    return out


def _report(label: str, cases: list[dict], args) -> dict:
    count = sum(c["n"] for c in cases)
    rmse = {
        name: 1000 * np.sqrt(sum(c["sq"][name] for c in cases) / count) for name in cases[0]["sq"]
    }
    mos = [np.concatenate([c["mos_error"][k] for c in cases]) for k in range(2)]
    entry = {"rmse_mm_s": {k: v.tolist() for k, v in rmse.items()}, "mos": {}}
    print(f"\n{label} ({args.seeds} x {args.duration:g} s, {count} frames scored)")
    reference = rmse["kin central difference"]
    for name, value in rmse.items():
        ratio = value / reference
        print(
            f"  {name:28s} RMSE x y z {value[0]:6.1f} {value[1]:6.1f} {value[2]:6.1f} mm/s"
            f"  ({ratio[0]:.2f} {ratio[1]:.2f} {ratio[2]:.2f} of kin's)"
        )
    for k, axis in enumerate(("AP", "ML")):
        e = 1000 * mos[k]
        if e.size:
            stats = (float(e.mean()), float(np.sqrt(np.mean(e**2))), float(np.mean(abs(e) <= 5)))
            entry["mos"][axis] = stats
            print(
                f"  MoS {axis}: error mean {stats[0]:+.1f} mm, RMS {stats[1]:.1f} mm, "
                f"{100 * stats[2]:.0f} % of {e.size} stance frames within 5 mm"
            )
    return entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--json")
    parser.add_argument("--scenario", action="append", choices=SCENARIOS, help="default: all")
    args = parser.parse_args()
    table = {}
    seeds = range(1, args.seeds + 1)
    with tempfile.TemporaryDirectory() as scratch:
        for scenario in args.scenario or SCENARIOS:
            runs = [run_case(scenario, s, args.duration, Path(scratch)) for s in seeds]
            for label in runs[0]:
                table[label] = _report(label, [r[label] for r in runs], args)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2))
    print("\n" + markdown(table))


def markdown(table: dict) -> str:
    """The README's tables: velocity RMSE x y z (mm/s) per variant and scenario, and the MoS."""
    labels = list(table)
    names = list(table[labels[0]]["rmse_mm_s"])
    lines = ["| velocity | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    for name in names:
        cells = []
        for label in labels:
            value = np.array(table[label]["rmse_mm_s"][name])
            ratio = value / np.array(table[label]["rmse_mm_s"]["kin central difference"])
            cells.append(" ".join(f"{v:.1f}" for v in value) + f" ({ratio.max():.2f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "| margin of stability | AP mean / RMS, within 5 mm | ML |", "|---|---|---|"]
    for label in labels:
        mos = table[label]["mos"]
        cells = [
            f"{mos[a][0]:+.1f} / {mos[a][1]:.1f} mm, {100 * mos[a][2]:.0f} %" if a in mos else "-"
            for a in ("AP", "ML")
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
