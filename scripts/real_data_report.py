"""Run every real trial of ../shared/data through comfusion and print the README's real-data table.

For each trial with usable plates and a marker set: the mass used and its source, the dynamic
consistency (correlation and RMS of the vertical CoM acceleration against F/m - g, both 6 Hz
low-passed, on wrench-complete frames) of the fused CoM and of kin, the largest |fused - kin|,
and for trials with flight the mid-flight vertical acceleration error (% of g).

    python scripts/real_data_report.py
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np

from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError
from comfusion.pipeline import Options, estimate
from comfusion.study import dynamic_consistency, mid_flight_acceleration_error

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
MARKERSETS = Path(__file__).resolve().parents[1] / "anthropometry" / "markersets"
# Trials whose labels no built-in set serves, with the shipped example file that maps them.
EXAMPLE_SETS = {
    "pyorerun_running_0002.c3d": MARKERSETS / "example-qualisys-running.toml",
    "opensim_walking2.c3d": MARKERSETS / "example-opensim-walking.toml",
}


def evaluate(path: Path, options: Options) -> dict:
    """The real-data numbers of one trial (raises ComfusionError when it cannot run)."""
    markerset = EXAMPLE_SETS.get(path.name)
    if markerset is not None and markerset.exists():
        options = dataclasses.replace(options, markerset=str(markerset))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = estimate(path, options)
    up, sign = est.vertical_axis.index, float(est.vertical_axis.sign)
    vertical = sign * est.grf[:, up]
    fs = est.point_rate_hz
    row = {"trial": path.name, "mass": est.mass_kg, "source": est.mass_source}
    row["method"] = est.options.method  # "kinematic" when the plates could not be used
    for name in ("com", "kin"):
        height = sign * getattr(est, name)[:, up]
        row[f"{name}_corr"], row[f"{name}_rms"] = dynamic_consistency(
            height, vertical, est.mass_kg, fs, est.wrench_complete
        )
        row[f"{name}_flight"] = mid_flight_acceleration_error(
            height, fs, est.contact, GRAVITY, est.wrench_complete
        )
    diff = np.abs(est.com - est.kin)
    row["max_diff_mm"] = float(np.nanmax(diff)) * 1000 if np.isfinite(diff).any() else None
    row["complete_pct"] = 100 * float(np.mean(est.wrench_complete))
    return row


def _fmt(value, spec=".2f") -> str:
    return "-" if value is None else format(value, spec)


VARIANTS = {
    "kin": {"method": "kinematic"},
    "fixed": {"method": "complementary", "crossover": "fixed"},
    "auto": {"method": "complementary", "crossover": "auto"},
    "kalman": {"method": "kalman"},
    "masuya": {"method": "masuya"},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trials", nargs="*", help="file names in ../shared/data (default: all)")
    args = parser.parse_args()
    print("Dynamic consistency: correlation (RMS, m/s²) of the vertical CoM acceleration with")
    print("F/m - g, both 6 Hz low-passed, on wrench-complete frames; mid-flight |a + g| / g in %.")
    print()
    names = list(VARIANTS)
    print(
        "| trial | mass kg (source) | complete % | "
        + " | ".join(names)
        + " | mid-flight % g "
        + " / ".join(names)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(names) + "---|")
    paths = [DATA / name for name in args.trials] or sorted(DATA.glob("*.c3d"))
    for path in paths:
        rows = {}
        try:
            for name, settings in VARIANTS.items():
                rows[name] = evaluate(path, Options(**settings))
        except ComfusionError as error:
            print(f"| {path.name} | fails: {error.cause} |" + " |" * (len(names) + 2))
            continue
        first = rows["auto"]
        if first["method"] == "kinematic":
            print(f"| {path.name} | kinematic only: the plates cannot be used |" + " |" * 7)
            continue
        cells = [f"{_fmt(r['com_corr'], '.3f')} ({_fmt(r['com_rms'])})" for r in rows.values()]
        flights = [_fmt(r["com_flight"], ".1f") for r in rows.values()]
        print(
            f"| {path.name} | {_fmt(first['mass'], '.1f')} ({first['source']}) | "
            f"{first['complete_pct']:.0f} | "
            + " | ".join(cells)
            + " | "
            + " / ".join(flights)
            + " |"
        )


if __name__ == "__main__":
    main()
