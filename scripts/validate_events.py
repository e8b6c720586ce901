"""Gait events and margins of stability against the simulator's truth, and detected events
against the real files' own (the numbers of the README's "Events, gait cycles and balance
measures" section).

    python scripts/validate_events.py [--seeds 3] [--duration 10] [--real]

Per scenario (treadmill walk, overground walk, treadmill run) and seed: the detected events
(plates; markers calibrated against the plates; markers alone) against the true events, in
frames; the margin of stability from the estimated CoM (``comfusion.estimate`` on the simulated
file) with the true velocity, and with the central difference of the fused CoM, against the one
from the true CoM and velocity with the same base of support; velocity RMSE of the central
differences of the fused and of the kinematic CoM. ``--real``: detected vs the file's events on
the real trials of ../shared/data that carry both.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np

import comfusion
from comfusion.events import (
    balance_measures,
    detect_events,
    frame_errors,
    gait_event_from_file,
    match_events,
    read_events,
)
from comfusion.io.events import FileEvent
from comfusion.sim import SimulationConfig, simulate, write_simulation

SCENARIOS = ("treadmill-walk", "overground-walk", "treadmill-run")
EDGE_S = 0.5  # frames this close to the trial's ends are left out of the MoS comparison


def true_events(sim, rate_hz: float):
    """The simulator's events as GaitEvents (source "file": they are what it writes)."""
    found = [gait_event_from_file(FileEvent(a, b, t), rate_hz) for a, b, t in sim.events]
    return [e for e in found if e is not None]


def _within(errors: np.ndarray, frames: int) -> str:
    if len(errors) == 0:
        return "-"
    return f"{100 * np.mean(np.abs(errors) <= frames):.0f} % of {len(errors)}"


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def run_trial(scenario: str, seed: int, duration: float, folder: Path) -> dict:
    config = SimulationConfig(scenario=scenario, seed=seed, duration_s=duration)
    sim = simulate(config)
    path = write_simulation(sim, folder / f"{scenario}-{seed}.c3d")[0]
    trial = comfusion.read_trial(path)
    rate = trial.point_rate_hz
    truth = true_events(sim, rate)
    detected = detect_events(trial)
    markers_only = detect_events(trial, use_plates=False)
    out: dict = {"matches": match_events(detected, truth), "raw": match_events(markers_only, truth)}
    estimate = comfusion.estimate(trial)
    up = estimate.vertical_axis.unit
    com, velocity = sim.at_frames(sim.com), sim.at_frames(sim.com_velocity)
    keep = np.zeros(len(com), dtype=bool)
    keep[round(EDGE_S * rate) : len(com) - round(EDGE_S * rate)] = True
    reference = balance_measures(trial, detected, com, velocity, up=up)
    fused_velocity = np.gradient(estimate.com, axis=0) * rate
    cases = {
        "fused CoM, true v": balance_measures(trial, detected, estimate.com, velocity, up=up),
        "fused CoM, true v, true l": balance_measures(
            trial, detected, estimate.com, velocity, up=up, length_m=reference.length_m
        ),
        "fused CoM, diff. v": balance_measures(
            trial, detected, estimate.com, fused_velocity, up=up
        ),
    }
    for name, measures in cases.items():
        for axis in ("ap", "ml"):
            a, b = getattr(measures.margin, axis), getattr(reference.margin, axis)
            ok = keep & np.isfinite(a) & np.isfinite(b)
            out[(name, axis)] = (a - b)[ok]
    kin_velocity = np.gradient(estimate.kin, axis=0) * rate
    out["v_fused"] = (fused_velocity - velocity)[keep]
    out["v_kin"] = (kin_velocity - velocity)[keep]
    out["length"] = (reference.length_m, cases["fused CoM, true v"].length_m)
    return out


def simulated(seeds: int, duration: float) -> None:
    print(f"simulated trials: {seeds} seeds x {duration:g} s per scenario, 100 Hz points")
    with tempfile.TemporaryDirectory() as folder:
        for scenario in SCENARIOS:
            results = [run_trial(scenario, s, duration, Path(folder)) for s in range(1, seeds + 1)]
            matches = [m for r in results for m in r["matches"]]
            raw = [m for r in results for m in r["raw"]]
            print(f"\n{scenario}: {len(matches)} true events")
            for kind in ("foot_strike", "foot_off"):
                chosen = [m for m in matches if m.reference.kind == kind]
                missed = sum(m.detected is None for m in chosen)
                plates = frame_errors(chosen, "plates")
                markers = frame_errors(chosen, "markers")
                alone = frame_errors([m for m in raw if m.reference.kind == kind])
                plate_mean = np.mean(plates) if len(plates) else np.nan
                print(
                    f"  {kind:11s} plates within 2: {_within(plates, 2)} (mean {plate_mean:+.1f})"
                    f" | markers, calibrated, within 3: {_within(markers, 3)}"
                    f" | markers alone within 3: {_within(alone, 3)} (mean {np.mean(alone):+.1f})"
                    f" | not found: {missed}"
                )
            for name in ("fused CoM, true v", "fused CoM, true v, true l", "fused CoM, diff. v"):
                parts = []
                for axis in ("ap", "ml"):
                    d = np.concatenate([r[(name, axis)] for r in results]) * 1000
                    parts.append(
                        f"{axis.upper()} mean {d.mean():+.1f} RMS {_rms(d):.1f} "
                        f"max {np.abs(d).max():.1f} mm, "
                        f"within 5 mm {100 * np.mean(np.abs(d) <= 5):.0f} %"
                    )
                print(f"  MoS error, {name:26s}: " + "; ".join(parts))
            fused = np.concatenate([r["v_fused"] for r in results])
            kin = np.concatenate([r["v_kin"] for r in results])
            rms = lambda v: " ".join(f"{_rms(v[:, k]) * 1000:.0f}" for k in range(3))  # noqa: E731
            print(
                f"  velocity RMSE x y z (mm/s): central diff. of fused {rms(fused)}, "
                f"of kin {rms(kin)}"
            )
            lengths = np.array([r["length"] for r in results])
            true_l, fused_l = lengths[:, 0].mean(), lengths[:, 1].mean()
            print(f"  pendulum length l: true CoM {true_l:.3f} m, fused {fused_l:.3f} m")


def real() -> None:
    data = Path(__file__).resolve().parent.parent / ".." / "shared" / "data"
    print("\nreal trials: detected vs the file's own events (frames, detected - file)")
    for path in sorted(data.glob("*.c3d")):
        try:
            trial = comfusion.read_trial(path)
        except comfusion.ComfusionError:
            continue
        own = read_events(trial)
        if not own:
            continue
        detected = detect_events(trial)
        rows = [
            f"{m.reference.side[0].upper()}{'FS' if m.reference.kind == 'foot_strike' else 'FO'}"
            f" {m.reference.frame}: "
            + ("-" if m.detected is None else f"{m.frame_error:+d} ({m.detected.source})")
            for m in match_events(detected, own)
        ]
        print(f"  {path.name}: " + ", ".join(rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--real", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    simulated(args.seeds, args.duration)
    if args.real:
        real()


if __name__ == "__main__":
    main()
