"""Simulated trials for tests, made once per test session (the simulator is deterministic)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np

from comfusion.sim import SimulationConfig, simulate, write_simulation

_FOLDER = Path(tempfile.mkdtemp(prefix="comfusion-test-sims-"))


@functools.cache
def simulated(scenario: str = "treadmill-walk", duration_s: float = 8.0, seed: int = 11, **extra):
    """Path of a simulated trial (C3D) and its true CoM (n, 3), made on first use."""
    name = f"{scenario}_{duration_s:g}_{seed}_" + "_".join(
        f"{k}{v}" for k, v in sorted(extra.items())
    )
    path = _FOLDER / f"{name}.c3d"
    if not path.exists():
        config = SimulationConfig(scenario=scenario, duration_s=duration_s, seed=seed, **extra)
        write_simulation(simulate(config), path)
    truth = np.genfromtxt(path.with_suffix(".truth.csv"), delimiter=",", skip_header=1)
    return path, truth


def rms(x: np.ndarray) -> np.ndarray:
    """Per-axis RMS over finite rows."""
    x = x[np.all(np.isfinite(x), axis=1)]
    return np.sqrt(np.mean(x**2, axis=0))
