"""Regenerate sample_data/: small simulated trials with their truth files.

Usage: python scripts/make_sample_data.py [OUTPUT_FOLDER]   (default: sample_data/ of the repo)

Every trial is seeded, so running this again reproduces the files byte for byte (with the same
comfusion version). Prints one line per trial: name, size of the C3D file, what it shows.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from comfusion.sim import SimulationConfig, simulate, write_simulation

TRIALS = {
    "treadmill_walk": SimulationConfig(scenario="treadmill-walk", duration_s=10.0, seed=1, gaps=4),
    "treadmill_run": SimulationConfig(scenario="treadmill-run", duration_s=10.0, seed=2),
    "standing": SimulationConfig(
        scenario="standing", duration_s=5.0, seed=3, n_plates=1, plate_type=4
    ),
    "overground_walk": SimulationConfig(scenario="overground-walk", duration_s=5.0, seed=4),
    "treadmill_run_split": SimulationConfig(
        scenario="treadmill-run", duration_s=5.0, seed=5, n_plates=2
    ),
}


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else Path(__file__).resolve().parents[1] / "sample_data"
    for name, config in TRIALS.items():
        start = time.perf_counter()
        sim = simulate(config)
        paths = write_simulation(sim, folder / f"{name}.c3d")
        seconds = time.perf_counter() - start
        complete = 100 * sim.wrench_complete.mean()
        kib = paths[0].stat().st_size / 1024
        print(
            f"{paths[0].name}: {kib:.0f} KiB, {config.scenario}, {config.duration_s:g} s, "
            f"{len(sim.plates)} plate(s) of type {config.plate_type}, wrench complete "
            f"{complete:.0f} % of samples ({seconds:.1f} s to make)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
