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

from dataclasses import dataclass, field

import numpy as np

from ..sim import GAP_SCENARIOS
from ..sim import SCENARIOS as SIMULATED
from .metrics import (
    BANDS,
    MethodScore,
    mid_flight_acceleration_error,
    rmse,
    score_method,
    transition_spike,
)

__all__ = [
    "CASES",
    "DEFAULT_SCENARIOS",
    "SCENARIOS",
    "VARIANTS",
    "Case",
    "CaseResult",
    "default_verdict",
    "format_validation",
    "run_case",
    "run_validation",
    "scores_as_dict",
]


@dataclass(frozen=True)
class Case:
    """A validation scenario: the simulator's ``scenario`` with ``simulated`` settings
    (SimulationConfig fields), what every estimate is told besides its variant (``told``:
    Options fields, e.g. a mismatched table), and ``calibrate_on``: the simulator scenario of
    another trial of the same subject (same seed, same body) whose kept calibration
    (``run --save-calibration``) every estimate gets (``--calibration``)."""

    scenario: str
    simulated: dict = field(default_factory=dict)
    told: dict = field(default_factory=dict)
    calibrate_on: str | None = None


# The simulated body is built from the Dumas table's proportions (perturbed): estimated with de
# Leva's it is a body-model mismatch. A walkway: the plates see two steps of the pass.
CASES = {
    **{name: Case(name) for name in SIMULATED},
    "table-mismatch-walk": Case("treadmill-walk", told={"table": "deleva"}),
    "table-mismatch-run": Case("treadmill-run", told={"table": "deleva"}),
    "walkway": Case("overground-walk", simulated={"n_plates": 2}),
    "walkway-calibrated": Case(
        "overground-walk", simulated={"n_plates": 2}, calibrate_on="treadmill-walk"
    ),
    # realistic marker gaps (0.2-2 s on head, hand, trunk, thigh and foot markers)
    **{name: Case(name.partition("+")[0], {"gap_kind": "realistic"}) for name in GAP_SCENARIOS},
}
SCENARIOS = tuple(CASES)
DEFAULT_SCENARIOS = tuple(name for name in CASES if name not in GAP_SCENARIOS)

VARIANTS = {
    "kinematic": {"method": "kinematic"},
    "complementary": {"method": "complementary", "mode": "zero-phase", "crossover": "fixed"},
    "complementary-auto": {"method": "complementary", "mode": "zero-phase", "crossover": "auto"},
    "complementary-auto-raw-kin": {
        "method": "complementary",
        "mode": "zero-phase",
        "crossover": "auto",
        "kin_calibration": "off",
    },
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
    off_plate_errors: dict[str, np.ndarray] = field(default_factory=dict)  # incomplete frames


def run_case(
    scenario: str, seed: int, duration_s: float, workdir: str, variants: dict
) -> CaseResult:
    """Simulate one trial of the validation scenario ``scenario`` (a key of ``CASES``), write
    it as C3D, run every variant through the normal reader and pipeline, and compare with the
    truth."""
    import warnings

    from .._shared.constants import GRAVITY
    from ..errors import DataWarning
    from ..pipeline import Options, estimate

    case = CASES[scenario]
    path, truth = _simulated(case.scenario, seed, duration_s, workdir, case.simulated, scenario)
    told = dict(case.told)
    if case.calibrate_on is not None:
        told["calibration"] = _kept_calibration(case, seed, duration_s, workdir)
    errors, flights, complete_errors, spikes, off_plate = {}, {}, {}, {}, {}
    fs = 0.0
    for name, settings in variants.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            result = estimate(path, Options(**{**told, **settings}))
        fs = result.point_rate_hz
        error = result.com - truth[: result.n_frames]
        errors[name] = error
        complete_errors[name] = np.where(result.wrench_complete[:, None], error, np.nan)
        off_plate[name] = np.where(result.wrench_complete[:, None], np.nan, error)
        up, sign = result.vertical_axis.index, result.vertical_axis.sign
        flights[name] = mid_flight_acceleration_error(
            sign * result.com[:, up], fs, result.contact, GRAVITY, result.wrench_complete
        )
        spikes[name] = transition_spike(error, fs, result.contact & result.wrench_complete)
    return CaseResult(scenario, seed, fs, errors, flights, complete_errors, spikes, off_plate)


def _simulated(simulated: str, seed: int, duration_s: float, workdir: str, settings, name: str):
    """(path, truth (n, 3) m) of a simulated trial written to ``workdir`` as ``name``_seedN."""
    from pathlib import Path

    from ..sim import SimulationConfig, read_truth_csv, simulate, truth_vector, write_simulation

    path = Path(workdir) / f"{name}_seed{seed}.c3d"
    config = SimulationConfig(scenario=simulated, seed=seed, duration_s=duration_s, **settings)
    write_simulation(simulate(config), path)
    return path, truth_vector(read_truth_csv(path), "com")


def _kept_calibration(case: Case, seed: int, duration_s: float, workdir: str) -> str:
    """The calibration file ``run --save-calibration`` keeps of the subject's trial in the
    scenario ``case.calibrate_on`` (the default estimate, same seed: same body)."""
    import json
    import warnings

    from ..errors import DataWarning
    from ..pipeline import Options, estimate, kept_calibration

    name = f"{case.calibrate_on}-for-calibration"
    path, _ = _simulated(case.calibrate_on, seed, duration_s, workdir, {}, name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        learnt = estimate(path, Options(**case.told))
    kept = path.with_suffix(".calibration.json")
    kept.write_text(json.dumps(kept_calibration(learnt, {"source": str(path)}), indent=2))
    return str(kept)


def run_validation(
    scenarios=DEFAULT_SCENARIOS,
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
            off_plate = [r.off_plate_errors[name] for r in mine]
            score.off_plate_rmse_mm = 1000 * rmse(off_plate)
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
            "RMSE off the plates x y z | < f2 | f2-f1 | > f1 (band RMS x y z, mm) | "
            "mid-flight % g | contact-transition jump mm |"
        )
        lines.append("|---|---|---|---|---|---|---|---|---|---|")
        for name, s in by_method.items():

            def triple(v):
                return " ".join("-" if not np.isfinite(x) else f"{x:.1f}" for x in v)

            flight = "-" if s.flight_acc_error_pct_g is None else f"{s.flight_acc_error_pct_g:.1f}"
            spike = "-" if s.transition_spike_mm is None else f"{s.transition_spike_mm:.1f}"
            lines.append(
                f"| {name} | {triple(s.rmse_mm)} | {triple(s.mame_mm)} | "
                f"{triple(s.complete_rmse_mm)} | {triple(s.off_plate_rmse_mm)} | "
                + " | ".join(triple(s.band_rms_mm[b]) for b in BANDS)
                + f" | {flight} | {spike} |"
            )
        lines.append("")
        if (verdict := default_verdict(by_method)) is not None:
            lines += [verdict, ""]
    return "\n".join(lines)


# The default estimate (comfusion run with no settings) and the methods it is held against.
DEFAULT_VARIANT = "complementary-auto"
METHODS_COMPARED = ("complementary-auto", "complementary", "kalman", "masuya")


def horizontal_rmse_mm(score: MethodScore) -> float:
    """The horizontal RMSE (x and y together) of a score, mm."""
    return float(np.hypot(score.rmse_mm[0], score.rmse_mm[1]))


def default_verdict(by_method: dict[str, MethodScore]) -> str | None:
    """One line: the default's horizontal RMSE against the best of the four methods (default,
    fixed complementary, classical Kalman, Masuya), None when they were not all run."""
    if not all(name in by_method for name in METHODS_COMPARED):
        return None
    errors = {name: horizontal_rmse_mm(by_method[name]) for name in METHODS_COMPARED}
    best = min(errors, key=errors.get)
    ratio = errors[DEFAULT_VARIANT] / errors[best]
    return (
        f"Default ({DEFAULT_VARIANT}) horizontal RMSE {errors[DEFAULT_VARIANT]:.1f} mm; best of "
        f"the four methods {best} {errors[best]:.1f} mm; ratio {ratio:.2f}"
    )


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
                "off_plate_rmse_mm": np.round(s.off_plate_rmse_mm, 3).tolist(),
                "band_rms_mm": {b: v.round(3).tolist() for b, v in s.band_rms_mm.items()},
                "mid_flight_error_pct_g": s.flight_acc_error_pct_g,
                "transition_jump_mm": s.transition_spike_mm,
            }
    return out
