"""The validation harness (``comfusion validate``): simulate trials with ground truth, run every
method through the normal reader and pipeline, score and tabulate them.

Owns the scenarios and method variants compared, :func:`run_case` (one simulated trial, every
variant), :func:`run_validation` (scores per scenario and variant over several seeds) and the
Markdown and JSON forms of the scores. The metrics themselves (Masuya & Sugihara eq. 31-32, the
paper's Fig. 6 bands, flight and contact-transition checks) are :mod:`.metrics`'. Errors in m,
scores in mm.

Imports: numpy, :mod:`.metrics`; :mod:`comfusion.pipeline`, :mod:`comfusion.sim` and
:mod:`comfusion.errors` inside :func:`run_case`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim import SCENARIOS
from .metrics import (
    BANDS,
    MethodScore,
    mid_flight_acceleration_error,
    rmse,
    score_method,
    transition_spike,
)

__all__ = [
    "SCENARIOS",
    "VARIANTS",
    "CaseResult",
    "format_validation",
    "run_case",
    "run_validation",
    "scores_as_dict",
]

VARIANTS = {
    "kinematic": {"method": "kinematic"},
    "complementary": {"method": "complementary", "mode": "zero-phase", "crossover": "fixed"},
    "complementary-auto": {"method": "complementary", "mode": "zero-phase", "crossover": "auto"},
    "complementary-causal": {"method": "complementary", "mode": "causal", "crossover": "fixed"},
    "kalman": {"method": "kalman", "mode": "zero-phase"},
    "masuya": {"method": "masuya", "mode": "zero-phase"},
}


@dataclass(frozen=True)
class CaseResult:
    """Errors of every method on one simulated trial (m), and its flight-phase numbers."""

    scenario: str
    seed: int
    fs: float
    errors: dict[str, np.ndarray]  # variant -> (n, 3) estimate - truth, m
    flight_errors: dict[str, float | None]  # variant -> mid-flight |a + g| / g, %
    complete_errors: dict[str, np.ndarray]  # variant -> errors on wrench-complete frames only
    spikes: dict[str, float | None]  # variant -> transition_spike, m


def run_case(
    scenario: str, seed: int, duration_s: float, workdir: str, variants: dict
) -> CaseResult:
    """Simulate one trial, write it as C3D, run every variant through the normal reader and
    pipeline, and compare with the truth."""
    import warnings
    from pathlib import Path

    from .._shared.constants import GRAVITY
    from ..errors import DataWarning
    from ..pipeline import Options, estimate
    from ..sim import scenario_config, simulate, write_simulation

    path = Path(workdir) / f"{scenario}_seed{seed}.c3d"
    config = scenario_config(scenario, seed=seed, duration_s=duration_s)  # "+gaps": realistic
    write_simulation(simulate(config), path)
    truth = np.loadtxt(path.with_suffix(".truth.csv"), delimiter=",", skiprows=1, usecols=(1, 2, 3))
    errors, flights, complete_errors, spikes = {}, {}, {}, {}
    fs = 0.0
    for name, settings in variants.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            result = estimate(path, Options(**settings))
        fs = result.point_rate_hz
        error = result.com - truth[: result.n_frames]
        errors[name] = error
        complete_errors[name] = np.where(result.wrench_complete[:, None], error, np.nan)
        up, sign = result.vertical_axis.index, result.vertical_axis.sign
        flights[name] = mid_flight_acceleration_error(
            sign * result.com[:, up], fs, result.contact, GRAVITY, result.wrench_complete
        )
        spikes[name] = transition_spike(error, fs, result.contact & result.wrench_complete)
    return CaseResult(scenario, seed, fs, errors, flights, complete_errors, spikes)


def run_validation(
    scenarios=SCENARIOS,
    seeds: int = 3,
    duration_s: float = 20.0,
    variants: dict | None = None,
    workdir: str | None = None,
    jobs: int = 1,
    f1: float = 4.0,
    f2: float = 0.4,
) -> dict[str, dict[str, MethodScore]]:
    """Scores per scenario and variant over ``seeds`` simulated trials each (seeds 1..N)."""
    import concurrent.futures as futures
    import tempfile

    variants = variants or VARIANTS
    with tempfile.TemporaryDirectory(prefix="comfusion-validate-") as scratch:
        folder = workdir or scratch
        cases = [(s, seed) for s in scenarios for seed in range(1, seeds + 1)]
        if jobs > 1:
            with futures.ProcessPoolExecutor(jobs) as pool:
                runs = list(
                    pool.map(
                        run_case,
                        [c[0] for c in cases],
                        [c[1] for c in cases],
                        [duration_s] * len(cases),
                        [folder] * len(cases),
                        [variants] * len(cases),
                    )
                )
        else:
            runs = [run_case(s, seed, duration_s, folder, variants) for s, seed in cases]
    scores: dict[str, dict[str, MethodScore]] = {}
    for scenario in scenarios:
        mine = [r for r in runs if r.scenario == scenario]
        scores[scenario] = {}
        for name in variants:
            score = score_method(
                name,
                [r.errors[name] for r in mine],
                mine[0].fs,
                f1,
                f2,
                [r.flight_errors[name] for r in mine],
            )
            score.complete_rmse_mm = 1000 * rmse([r.complete_errors[name] for r in mine])
            found = [r.spikes[name] for r in mine if r.spikes[name] is not None]
            score.transition_spike_mm = 1000 * max(found) if found else None
            scores[scenario][name] = score
    return scores


def format_validation(scores: dict[str, dict[str, MethodScore]]) -> str:
    """Markdown tables: RMSE and MAME per axis (mm), band RMS (mm), mid-flight error (% g)."""
    lines = []
    for scenario, by_method in scores.items():
        any_score = next(iter(by_method.values()))
        lines.append(f"### {scenario} ({any_score.n_trials} seeds)")
        lines.append("")
        lines.append(
            "| method | RMSE x y z (mm) | MAME x y z (mm) | RMSE complete frames x y z | "
            "< f2 | f2-f1 | > f1 (band RMS x y z, mm) | mid-flight % g | contact-transition "
            "jump mm |"
        )
        lines.append("|---|---|---|---|---|---|---|---|---|")
        for name, s in by_method.items():

            def triple(v):
                return " ".join("-" if not np.isfinite(x) else f"{x:.1f}" for x in v)

            flight = "-" if s.flight_acc_error_pct_g is None else f"{s.flight_acc_error_pct_g:.1f}"
            spike = "-" if s.transition_spike_mm is None else f"{s.transition_spike_mm:.1f}"
            lines.append(
                f"| {name} | {triple(s.rmse_mm)} | {triple(s.mame_mm)} | "
                f"{triple(s.complete_rmse_mm)} | "
                + " | ".join(triple(s.band_rms_mm[b]) for b in BANDS)
                + f" | {flight} | {spike} |"
            )
        lines.append("")
    return "\n".join(lines)


def scores_as_dict(scores: dict[str, dict[str, MethodScore]]) -> dict:
    """JSON-ready form of :func:`run_validation`'s result."""
    out: dict = {}
    for scenario, by_method in scores.items():
        out[scenario] = {}
        for name, s in by_method.items():
            out[scenario][name] = {
                "n_trials": s.n_trials,
                "rmse_mm": s.rmse_mm.round(3).tolist(),
                "mame_mm": s.mame_mm.round(3).tolist(),
                "complete_rmse_mm": np.round(s.complete_rmse_mm, 3).tolist(),
                "band_rms_mm": {b: v.round(3).tolist() for b, v in s.band_rms_mm.items()},
                "mid_flight_error_pct_g": s.flight_acc_error_pct_g,
                "transition_jump_mm": s.transition_spike_mm,
            }
    return out
