"""Velocity and margin of stability of `comfusion run --balance` against the simulator's truth.

For each scenario and seed: simulate a trial (comfusion.sim, written as C3D and read back as a
lab's file), estimate it with each method (velocity from the fusion), and compare with the true
CoM velocity: RMSE per axis (mm/s) against that of the central difference of kin. The margins
of stability (AP, ML) of the default estimate are compared with the truth-based ones: the true
CoM and velocity through the same balance function (same events, base of support and pendulum
length). Overground, only the wrench-complete frames are scored (elsewhere every method's CoM is
kin's, as in the README's Accuracy table); frames within 0.5 s of the ends are left out.

    python scripts/validate_velocity.py --seeds 3 --duration 20 [--json out.json]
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
from comfusion.sim import SimulationConfig, simulate, write_simulation

SCENARIOS = ("treadmill-walk", "treadmill-run", "overground-walk", "standing")
METHODS = {
    "complementary (auto)": {},
    "complementary, causal": {"mode": "causal"},
    "complementary, causal, auto": {"mode": "causal", "crossover": "auto"},
    "Kalman, classical": {"method": "kalman"},
    "Kalman, Masuya": {"method": "masuya"},
}
TRIM_S = 0.5


def _truth(path: Path) -> dict[str, np.ndarray]:
    names = path.with_suffix(".truth.csv").read_text().splitlines()[0].split(",")
    data = np.genfromtxt(path.with_suffix(".truth.csv"), delimiter=",", skip_header=1)
    column = {name: data[:, i] for i, name in enumerate(names)}
    return {
        "com": np.column_stack([column[f"com_{a}"] for a in "xyz"]),
        "vel": np.column_stack([column[f"vel_{a}"] for a in "xyz"]),
    }


def run_case(scenario: str, seed: int, duration_s: float, folder: Path) -> dict:
    path = folder / f"{scenario}_{seed}.c3d"
    write_simulation(
        simulate(SimulationConfig(scenario=scenario, seed=seed, duration_s=duration_s)), path
    )
    truth = _truth(path)
    out: dict = {"sq": {}, "n": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        trial = read_trial(path)
        results = {name: estimate(trial, Options(balance=True, **o)) for name, o in METHODS.items()}
    base = results["complementary (auto)"]
    n, fs = base.n_frames, base.point_rate_hz
    keep = np.zeros(n, bool)
    keep[round(TRIM_S * fs) : n - round(TRIM_S * fs)] = True
    if scenario == "overground-walk":
        keep &= base.wrench_complete
    true_v = truth["vel"][:n]
    kin_cd = np.gradient(base.kin, axis=0) * fs
    out["sq"]["kin central difference"] = np.nansum((kin_cd - true_v)[keep] ** 2, axis=0)
    for name, result in results.items():
        out["sq"][name] = np.nansum((result.velocity - true_v)[keep] ** 2, axis=0)
    out["n"] = int(keep.sum())
    reference = derived_measures(
        trial, base.events, truth["com"][:n], true_v, base.cop, base.vertical_axis.unit
    )
    error = base.mos - reference.mos
    valid = keep[:, None] & np.isfinite(error)
    out["mos_error"] = [error[valid[:, k], k].tolist() for k in range(2)]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--json")
    args = parser.parse_args()
    table = {}
    with tempfile.TemporaryDirectory() as scratch:
        for scenario in SCENARIOS:
            cases = [
                run_case(scenario, s, args.duration, Path(scratch))
                for s in range(1, args.seeds + 1)
            ]
            count = sum(c["n"] for c in cases)
            rmse = {
                name: 1000 * np.sqrt(sum(c["sq"][name] for c in cases) / count)
                for name in cases[0]["sq"]
            }
            mos = [np.concatenate([c["mos_error"][k] for c in cases]) for k in range(2)]
            table[scenario] = {"rmse_mm_s": {k: v.tolist() for k, v in rmse.items()}, "mos": {}}
            print(f"\n{scenario} ({args.seeds} x {args.duration:g} s, {count} frames scored)")
            reference = np.linalg.norm(rmse["kin central difference"])
            for name, value in rmse.items():
                ratio = np.linalg.norm(value) / reference
                worst = max(value / rmse["kin central difference"])
                print(
                    f"  {name:24s} RMSE x y z {value[0]:6.1f} {value[1]:6.1f} {value[2]:6.1f} mm/s"
                    f"  (x{ratio:.2f} of kin's; worst axis x{worst:.2f})"
                )
            for k, axis in enumerate(("AP", "ML")):
                e = 1000 * mos[k]
                if e.size:
                    within = 100 * np.mean(np.abs(e) <= 5.0)
                    stats = (float(e.mean()), float(np.sqrt(np.mean(e**2))), float(within))
                    table[scenario]["mos"][axis] = stats
                    print(
                        f"  MoS {axis}: error mean {stats[0]:+.1f} mm, RMS {stats[1]:.1f} mm, "
                        f"{stats[2]:.0f} % of {e.size} stance frames within 5 mm"
                    )
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
