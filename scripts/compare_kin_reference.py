"""Compare comfusion's kinematic CoM with the references in the real trials of /work/shared/data.

Prints, for every trial that carries Vicon's own ``CentreOfMass`` point (the Plug-in Gait CoM, a
Dempster-type table), the per-axis mean and RMS of kin - CentreOfMass in mm for both tables and
both hip rules; then two physical references that do not depend on any segment table:

* static trial: the mean centre of pressure, which is the CoM's ground projection in quiet stance;
* walking trial: the point of the contact wrench's central axis at the CoM height, averaged over
  the frames with at least 0.3 body weight on the plates (the angular-momentum term averages out
  over a stance), i.e. the low-frequency part of the paper's ``cp`` signal;

and finally which marker set serves each remaining trial (with the example file for the Qualisys
running trial) and the lower-body HAT model against the full body on the same markers.

Run:  /work/venv/bin/python scripts/compare_kin_reference.py [DATA_DIR]
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

from comfusion.body.model import compute_kinematic_com
from comfusion.errors import ComfusionError, DataWarning
from comfusion.io import read_trial
from comfusion.plates import plate_wrench, resample_to_points, total_wrench

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
AXES = "xyz"


def stats(difference: np.ndarray) -> str:
    """Per-axis mean and RMS (mm) of an (n, 3) difference in m, ignoring NaN frames."""
    mm = 1000.0 * difference[np.isfinite(difference).all(axis=1)]
    mean, rms = mm.mean(axis=0), np.sqrt((mm**2).mean(axis=0))
    cells = [f"{a} {m:+6.1f} / {r:5.1f}" for a, m, r in zip(AXES, mean, rms, strict=True)]
    return "   ".join(cells)


def read(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return read_trial(path)


def kin(trial, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return compute_kinematic_com(trial, **options)


def central_axis_offset(trial, com: np.ndarray, mass_kg: float) -> np.ndarray:
    """kin minus the central-axis point at the kin height, on frames with >= 0.3 BW loaded."""
    up = np.array([0.0, 0.0, 1.0])  # every file here has +z up (MANIFEST)
    wrench = total_wrench([plate_wrench(p) for p in trial.plates], trial.analog_rate_hz, up)
    args = (trial.analog_rate_hz, trial.point_rate_hz, trial.n_frames)
    force = resample_to_points(wrench.force, *args)
    moment = resample_to_points(wrench.moment, *args)
    with np.errstate(invalid="ignore", divide="ignore"):
        foot = np.cross(force, moment) / np.sum(force * force, axis=1, keepdims=True)
        along = (com[:, 2] - foot[:, 2]) / force[:, 2]
    point = foot + along[:, None] * force
    loaded = force[:, 2] > 0.3 * mass_kg * 9.81
    offset = com - point
    offset[~loaded] = np.nan
    return offset


def main(data: Path) -> int:
    if not data.is_dir():
        print(f"no data folder at {data}")
        return 1
    print(f"kin - Vicon CentreOfMass, mean / RMS per axis (mm); data: {data}\n")
    for path in sorted(data.glob("*.c3d")):
        trial = read(path)
        if trial.find("CentreOfMass") is None:
            continue
        reference = trial.point("CentreOfMass")
        print(f"{path.name} ({trial.n_frames} frames, {trial.subject.body_mass_kg:.1f} kg)")
        for table in ("dumas", "deleva"):
            for hip in ("harrington", "davis"):
                start = time.perf_counter()
                result = kin(trial, table=table, hip=hip)
                elapsed = 1000 * (time.perf_counter() - start)
                label = f"  {table:6s} {hip:10s} [{result.markerset}]"
                print(f"{label:48s} {stats(result.com - reference)}   ({elapsed:.0f} ms)")
        lower = kin(trial, markerset="plugin-gait-lowerbody")
        full = kin(trial)
        print(f"  {'dumas lower body + HAT vs full body':46s} {stats(lower.com - full.com)}")
        mass = trial.subject.body_mass_kg
        if "static" in path.name:
            plate = plate_wrench(trial.plates[0])
            cop = np.nanmean(plate.cop, axis=0)
            for name, com in (
                ("dumas", full.com),
                ("deleva", kin(trial, table="deleva").com),
                ("Vicon CentreOfMass", reference),
            ):
                horizontal = 1000 * (np.nanmean(com, axis=0) - cop)[:2]
                print(
                    f"  {name + ' - mean CoP (quiet stance)':46s} "
                    f"x {horizontal[0]:+6.1f}   y {horizontal[1]:+6.1f}"
                )
        elif trial.plates:
            for name, com in (
                ("dumas", full.com),
                ("deleva", kin(trial, table="deleva").com),
                ("Vicon CentreOfMass", reference),
            ):
                offset = 1000 * np.nanmean(central_axis_offset(trial, com, mass), axis=0)
                print(
                    f"  {name + ' - wrench central axis (stance)':46s} "
                    f"x {offset[0]:+6.1f}   y {offset[1]:+6.1f}"
                )
        print()

    print("other trials")
    extra = {"pyorerun_running_0002.c3d": "example-qualisys-running"}
    for path in sorted(data.glob("*.c3d")):
        trial = read(path)
        if trial.find("CentreOfMass") is not None:
            continue
        markerset = extra.get(path.name)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", DataWarning)
                result = compute_kinematic_com(trial, markerset=markerset)
            valid = int(result.valid.sum())
            mean = 1000 * np.nanmean(result.com, axis=0)
            fallbacks = sum("not in the file" in note for note in result.notes)
            print(
                f"  {path.name:30s} {result.markerset:25s} valid {valid}/{trial.n_frames}, "
                f"mean kin {np.round(mean).astype(int)} mm, {fallbacks} fallbacks, "
                f"{len(caught)} warnings"
            )
        except ComfusionError as error:
            print(f"  {path.name:30s} error: {error.cause}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else DATA))
