"""The output contract in one place: CSV columns and decimals, HDF5 datasets and units, the
provenance record's keys, output and sidecar naming.

Lab scripts and the project's own readers depend on these; the writers (:mod:`.csv_writer`,
:mod:`.hdf5_writer`, :mod:`.c3d_writer`, :mod:`.provenance`) and the readers (:mod:`.readers`)
take them from here and nowhere else. Values are SI: m, s, m/s², N.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..options import Options, setting_info

__all__ = [
    "CALIBRATED_VECTORS",
    "CSV_COLUMNS",
    "DECIMALS",
    "DERIVED",
    "EVENTS_SUFFIX",
    "EVENT_COLUMNS",
    "FORMATS",
    "HDF5_DATASETS",
    "HDF5_FRESHNESS",
    "HDF5_VECTORS",
    "OUTPUT_SUFFIXES",
    "PROVENANCE_KEYS",
    "RECONSTRUCTED_COLUMN",
    "STRIDES_SUFFIX",
    "STRIDE_QUANTITIES",
    "UNITS",
    "VECTORS",
    "derived_columns",
    "events_path",
    "output_name",
    "result_label",
    "sidecar_path",
    "strides_path",
]

# The per-frame vectors of the contract, each written as _x, _y, _z columns.
VECTORS = ("com", "kin", "cp", "acc", "grf", "cop")
CSV_COLUMNS = [
    "frame",
    "time",
    *(f"{name}_{axis}" for name in VECTORS for axis in "xyz"),
    "contact",
    "wrench_complete",
]
# Columns after the contract's header: the plate-calibrated kinematic CoM (kin where no
# correction is applied; comfusion.fusion.calibration).
CALIBRATED_VECTORS = ("kin_cal",)
# The first column after the contract header: 1 on frames whose kinematic CoM holds a marker
# not measured there (interpolated, reconstructed from its cluster, or a segment standing in).
RECONSTRUCTED_COLUMN = "reconstructed"
# Units of every dataset and column family.
UNITS = {
    "frame": "1",
    "time": "s",
    "com": "m",
    "kin": "m",
    "cp": "m",
    "cop": "m",
    "acc": "m/s^2",
    "grf": "N",
    "kin_cal": "m",
    # the derived outputs (--velocity, --balance)
    "velocity": "m/s",
    "xcom": "m",
    "mos": "m",
    "inclination": "rad",
}
# The derived outputs: Estimate field -> its CSV column names, after the contract's columns
# (velocity with --velocity or --balance; the rest with --balance). HDF5: one dataset each,
# named after the field. mos is NaN where no foot is in stance, inclination where the CoP is.
DERIVED = {
    "velocity": ("vel_x", "vel_y", "vel_z"),
    "xcom": ("xcom_x", "xcom_y", "xcom_z"),
    "mos": ("mos_ap", "mos_ml"),
    "inclination": ("incl_ap", "incl_ml"),
}
# The events sidecar <output stem>.events.csv (and the HDF5 group "events/": one dataset each);
# one row per event, by time: time_s on the file's clock (s), the C3D frame, side left/right,
# kind foot_strike/foot_off, source file/plates/markers.
EVENT_COLUMNS = ("time_s", "frame", "side", "kind", "source")
EVENTS_SUFFIX, STRIDES_SUFFIX = ".events.csv", ".strides.csv"  # sidecars, not results
# Per-stride summaries (<output stem>.strides.csv, HDF5 "strides/<side>/"): these curves
# normalised to 0-100 % of the gait cycle, mean and SD over the complete strides of a side.
STRIDE_QUANTITIES = ("com", "velocity")
# Decimals per quantity in the CSV: 1 µm for positions, 1e-5 m/s² for accelerations, 1 mN for
# forces ("part": the filtered contributions of --components).
DECIMALS = {
    "time": 6, "com": 6, "kin": 6, "cp": 6, "cop": 6, "acc": 5, "grf": 3, "part": 6, "kin_cal": 6,
}  # fmt: skip
DECIMALS.update({"velocity": 6, "xcom": 6, "mos": 6, "inclination": 6, "event_time": 9})
# HDF5: one group per trial holding these datasets (vectors N x 3, masks int8).
HDF5_VECTORS = ("time", *VECTORS)
HDF5_DATASETS = ("frame", *HDF5_VECTORS, "contact", "wrench_complete")
# ... and, when computed (not in studies written before them), the CALIBRATED_VECTORS and
# RECONSTRUCTED_COLUMN: files without them still read.
# Group attributes that tell whether a group is current: a rerun with the same settings skips a
# trial whose group has its fingerprint and its source's mtime (or, if touched, SHA-256).
HDF5_FRESHNESS = ("fingerprint", "source_sha256", "source_mtime_ns")
# `comfusion run` writes <trial stem><suffix> per trial.
OUTPUT_SUFFIXES = {"csv": ".com.csv", "hdf5": ".com.h5", "c3d": ".com.c3d"}
FORMATS = tuple(OUTPUT_SUFFIXES)

# The provenance record (a CSV's or C3D's sidecar, an HDF5 group's attributes), in this order:
# what the result is and where it came from, the settings of the run (Options fields with a
# provenance key), what the run decided, units and notes.
_IDENTITY_KEYS = ("comfusion_version", "fingerprint", "source", "source_sha256", "frames")
_DECIDED_KEYS = (
    "mass_kg",
    "mass_source",
    "markerset",
    "crossovers_hz",
    "point_rate_hz",
    "analog_rate_hz",
    "vertical_axis",
    "segment_mass_kg",
    "kin_correction",
    "reconstruction",
    "events",
    "events_source",
    "velocity_source",
    "balance_leg_length_m",
    "balance_leg_length_source",
    "subject",
    "session_date",
    "session_date_source",
)
_SETTING_KEYS = tuple(
    info.record
    for spec in dataclasses.fields(Options)
    if (info := setting_info(spec.name)).record is not None
)
PROVENANCE_KEYS = (*_IDENTITY_KEYS, *_SETTING_KEYS, *_DECIDED_KEYS, "units", "notes")


def sidecar_path(output: str | Path) -> Path:
    """The provenance sidecar of a CSV or C3D output: ``<output>.json``."""
    output = Path(output)
    return output.with_name(output.name + ".json")


def events_path(output: str | Path) -> Path:
    """The events sidecar of a CSV output: ``<output stem>.events.csv`` (``walk.com.csv`` ->
    ``walk.com.events.csv``)."""
    output = Path(output)
    return output.with_name(output.stem + EVENTS_SUFFIX)


def strides_path(output: str | Path) -> Path:
    """The per-stride summary sidecar of a CSV output: ``<output stem>.strides.csv``."""
    output = Path(output)
    return output.with_name(output.stem + STRIDES_SUFFIX)


def derived_columns(estimate) -> list[tuple[str, str, tuple[str, ...]]]:
    """(field, unit, column names) of the derived outputs an Estimate carries, in order."""
    return [
        (name, UNITS[name], columns)
        for name, columns in DERIVED.items()
        if getattr(estimate, name, None) is not None
    ]


def output_name(trial_name: str | Path, fmt: str) -> Path:
    """The output file name for a trial file name (or relative path) in format ``fmt``."""
    trial_name = Path(trial_name)
    return trial_name.with_name(trial_name.stem + OUTPUT_SUFFIXES[fmt])


def result_label(output: str | Path) -> str:
    """The trial name a result file stands for (``walk.com.csv`` -> ``walk``)."""
    name = Path(output).name
    for suffix in OUTPUT_SUFFIXES.values():
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return Path(name).stem
