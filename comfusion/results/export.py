"""Writers at the right edge: CSV (the output contract), HDF5, and a C3D copy with CoM points.

Every output is written to a temporary file in the destination folder and renamed into place, so
an interrupted run never leaves a truncated file that looks valid. CSV and C3D outputs get a
provenance sidecar (``<output>.json``); HDF5 groups carry the same record as attributes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..pipeline import Estimate

__all__ = [
    "CSV_COLUMNS",
    "atomic_path",
    "csv_text",
    "estimate_table",
    "file_sha256",
    "provenance",
    "write_c3d_copy",
    "write_csv",
    "write_estimate",
    "write_hdf5",
]

CSV_COLUMNS = [
    "frame",
    "time",
    "com_x",
    "com_y",
    "com_z",
    "kin_x",
    "kin_y",
    "kin_z",
    "cp_x",
    "cp_y",
    "cp_z",
    "acc_x",
    "acc_y",
    "acc_z",
    "grf_x",
    "grf_y",
    "grf_z",
    "cop_x",
    "cop_y",
    "cop_z",
    "contact",
    "wrench_complete",
]
# Decimals per quantity: 1 µm for positions, 1e-5 m/s² for accelerations, 1 mN for forces.
_DECIMALS = {"com": 6, "kin": 6, "cp": 6, "cop": 6, "acc": 5, "grf": 3, "part": 6}


@contextlib.contextmanager
def atomic_path(destination: Path, suffix: str = ".part") -> Iterator[Path]:
    """Yield a temporary path beside ``destination``; on success it is fsynced and renamed onto
    ``destination`` (atomic on one file system), on failure it is removed."""
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(
        prefix=f".{destination.name}.", suffix=suffix, dir=destination.parent
    )
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, destination)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _columns(estimate: Estimate) -> list[tuple[str, np.ndarray, int | None]]:
    """(name, values, decimals) of every output column in contract order (decimals None for
    integers), then the filtered contributions when they were computed."""
    columns: list[tuple[str, np.ndarray, int | None]] = [
        ("frame", estimate.frame.astype(np.int64), None),
        ("time", np.asarray(estimate.time, dtype=float), 6),
    ]
    for name in ("com", "kin", "cp", "acc", "grf", "cop"):
        values = getattr(estimate, name)
        for axis, column in zip("xyz", values.T, strict=True):
            columns.append((f"{name}_{axis}", column, _DECIMALS[name]))
    columns.append(("contact", estimate.contact.astype(np.int8), None))
    columns.append(("wrench_complete", estimate.wrench_complete.astype(np.int8), None))
    for name, values in (estimate.components or {}).items():
        for axis, column in zip("xyz", values.T, strict=True):
            columns.append((f"{name}_{axis}", column, _DECIMALS["part"]))
    if estimate.segment_com is not None:
        for k, name in enumerate(estimate.segment_names):
            for axis in range(3):
                values = estimate.segment_com[:, k, axis]
                columns.append((f"seg_{name}_{'xyz'[axis]}", values, _DECIMALS["com"]))
    return columns


def estimate_table(estimate: Estimate):
    """The estimate as a pandas DataFrame with the contract's columns in order (then the
    filtered contributions when they were computed)."""
    import pandas as pd

    return pd.DataFrame(
        {
            name: values if decimals is None else np.round(values, decimals)
            for name, values, decimals in _columns(estimate)
        }
    )


def csv_text(estimate: Estimate) -> str:
    """The CSV as text: fixed decimals per quantity, NaN as ``NaN`` (one formatting pass over
    the rows; several times faster than pandas and without its import)."""
    columns = _columns(estimate)
    header = ",".join(name for name, _, _ in columns)
    row = ",".join("%d" if decimals is None else f"%.{decimals}f" for _, _, decimals in columns)
    data = np.column_stack([values.astype(float) for _, values, _ in columns])
    rows = [row % tuple(line) for line in data.tolist()]  # "%d" takes the integral floats
    # "%f" writes nan (and -nan); digits never contain those letters
    text = "\n".join(rows).replace("-nan", "NaN").replace("nan", "NaN")
    return header + "\n" + text + ("\n" if rows else "")


def write_csv(estimate: Estimate, destination: str | Path) -> None:
    """Write the CSV of the output contract to ``destination`` (atomically) or ``-`` (stdout).

    Positions in m with 6 decimals (1 µm), accelerations with 5, forces with 3; NaN is written as
    ``NaN`` (pandas, MATLAB's readtable and R read it as missing)."""
    text = csv_text(estimate)
    if str(destination) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    with atomic_path(Path(destination)) as temporary:
        temporary.write_text(text)


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex), to trace a result back to its source trial."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def provenance(estimate: Estimate, fingerprint: str | None = None) -> dict:
    """How a result was made: settings, mass and its source, the source file and its SHA-256."""
    from .. import __version__

    options = estimate.options
    return {
        "comfusion_version": __version__,
        "fingerprint": fingerprint,
        "source": str(estimate.path),
        "source_sha256": file_sha256(estimate.path) if Path(estimate.path).exists() else None,
        "frames": estimate.n_frames,
        "mass_kg": estimate.mass_kg,
        "mass_source": estimate.mass_source,
        "table": options.table,
        "sex": options.sex,
        "markerset": estimate.markerset,
        "method": options.method,
        "mode": options.mode,
        "crossover": options.crossover,
        "f1_hz": options.f1_hz,
        "f2_hz": options.f2_hz,
        "crossovers_hz": (
            None
            if estimate.crossovers_hz is None
            else {
                axis: [None if not np.isfinite(v) else round(float(v), 4) for v in row]
                for axis, row in zip("xyz", estimate.crossovers_hz, strict=True)
            }
        ),
        "flight_threshold_n": options.flight_threshold_n,
        "zero": options.zero,
        "point_rate_hz": estimate.point_rate_hz,
        "analog_rate_hz": estimate.analog_rate_hz,
        "vertical_axis": estimate.vertical_axis,
        "segment_mass_kg": (
            None
            if estimate.segment_mass_kg is None
            else {
                name: round(float(m), 4)
                for name, m in zip(estimate.segment_names, estimate.segment_mass_kg, strict=True)
            }
        ),
        "units": {"position": "m", "acceleration": "m/s^2", "force": "N", "time": "s"},
        "notes": list(estimate.notes),
    }


def _write_sidecar(output: Path, record: dict) -> None:
    sidecar = output.with_name(output.name + ".json")
    with atomic_path(sidecar) as temporary:
        temporary.write_text(json.dumps(record, indent=2, default=str, allow_nan=False) + "\n")


_HDF5_ARRAYS = ("time", "com", "kin", "cp", "acc", "grf", "cop")


def _hdf5_group(handle, estimate: Estimate, record: dict, name: str) -> None:
    group = handle.require_group(name)
    for key in list(group.keys()):
        del group[key]
    group.create_dataset("frame", data=estimate.frame.astype(np.int64))
    for key in _HDF5_ARRAYS:
        group.create_dataset(key, data=getattr(estimate, key), compression="gzip", shuffle=True)
    group.create_dataset("contact", data=estimate.contact.astype(np.int8))
    group.create_dataset("wrench_complete", data=estimate.wrench_complete.astype(np.int8))
    for key, values in (estimate.components or {}).items():
        group.create_dataset(key, data=values, compression="gzip", shuffle=True)
    if estimate.segment_com is not None:
        segments = group.create_dataset(
            "segment_com", data=estimate.segment_com, compression="gzip", shuffle=True
        )
        segments.attrs["units"] = "m"
        segments.attrs["segment_names"] = list(estimate.segment_names)
    units = {
        "frame": "1",
        "time": "s",
        "com": "m",
        "kin": "m",
        "cp": "m",
        "cop": "m",
        "acc": "m/s^2",
        "grf": "N",
    }
    for key, unit in units.items():
        group[key].attrs["units"] = unit
    for key, value in record.items():
        if key == "units":
            continue
        if value is None:
            value = ""
        elif isinstance(value, (list, tuple)):
            value = "\n".join(str(v) for v in value)
        elif isinstance(value, dict):
            value = json.dumps(value)
        group.attrs[key] = value
    group.attrs["units"] = "frame 1; time s; com kin cp cop m; acc m/s^2; grf N"


def _group_name(handle, estimate: Estimate) -> str:
    """The trial's stem; a different trial with the same stem gets a numbered suffix."""
    stem = Path(estimate.path).stem
    name, n = stem, 1
    while name in handle and handle[name].attrs.get("source", "") != str(estimate.path):
        n += 1
        name = f"{stem}_{n}"
    return name


def write_hdf5(
    estimates: list[tuple[Estimate, str | None]], destination: str | Path, *, fresh: bool = False
) -> list[str]:
    """Write (estimate, fingerprint) pairs as groups of one HDF5 file, atomically.

    An existing file is copied and extended (groups of the same trial are replaced) unless
    ``fresh``. Returns the group names."""
    import shutil

    import h5py

    destination = Path(destination)
    names = []
    with atomic_path(destination, suffix=".h5.part") as temporary:
        if destination.exists() and not fresh:
            shutil.copyfile(destination, temporary)
            mode = "a"
        else:
            mode = "w"
        with h5py.File(temporary, mode) as handle:
            for estimate, fingerprint in estimates:
                name = _group_name(handle, estimate)
                _hdf5_group(handle, estimate, provenance(estimate, fingerprint), name)
                names.append(name)
    return names


def write_c3d_copy(estimate: Estimate, destination: str | Path) -> None:
    """A copy of the source trial with the fused and kinematic CoM added as points
    ``COM_FUSED`` and ``COM_KIN`` (in the file's POINT:UNITS), for any C3D viewer."""
    import ezc3d

    c3d = ezc3d.c3d(str(estimate.path))
    params = c3d["parameters"]["POINT"]
    unit = str(params["UNITS"]["value"][0]).strip().lower() if "UNITS" in params else "mm"
    scale = {"mm": 1000.0, "cm": 100.0, "m": 1.0}.get(unit, 1000.0)
    points = c3d["data"]["points"]
    n_frames = points.shape[2]
    extra = np.ones((4, 2, n_frames))
    residuals = np.zeros((1, 2, n_frames))
    for k, values in enumerate((estimate.com, estimate.kin)):
        xyz = values[:n_frames].T * scale
        missing = ~np.all(np.isfinite(xyz), axis=0)
        extra[:3, k] = np.where(missing, 0.0, xyz)
        residuals[0, k] = np.where(missing, -1.0, 0.0)
    c3d["data"]["points"] = np.concatenate([points, extra], axis=1)
    meta = c3d["data"]["meta_points"]
    meta["residuals"] = np.concatenate([meta["residuals"], residuals], axis=1)
    if "camera_masks" in meta:
        masks = np.zeros((7, 2, n_frames), dtype=bool)
        meta["camera_masks"] = np.concatenate([meta["camera_masks"], masks], axis=1)
    key = "LABELS"
    suffix = 2
    while f"LABELS{suffix}" in params:
        key, suffix = f"LABELS{suffix}", suffix + 1
    params[key]["value"] = list(params[key]["value"]) + ["COM_FUSED", "COM_KIN"]
    descriptions = key.replace("LABELS", "DESCRIPTIONS")
    if descriptions in params:
        values = list(params[descriptions]["value"])
        values += ["comfusion: fused centre of mass", "comfusion: kinematic centre of mass"]
        params[descriptions]["value"] = values
    params["USED"]["value"] = [int(c3d["data"]["points"].shape[1])]
    with atomic_path(Path(destination), suffix=".tmp.c3d") as temporary:
        c3d.write(str(temporary))


def write_estimate(estimate: Estimate, output: Path | None, fmt: str, fingerprint: str) -> None:
    """Write one trial's result in ``fmt`` (csv, hdf5 or c3d) to ``output`` (None: stdout CSV),
    with its provenance record."""
    if output is None:
        write_csv(estimate, "-")
        return
    output = Path(output)
    if fmt == "csv":
        write_csv(estimate, output)
    elif fmt == "c3d":
        write_c3d_copy(estimate, output)
    elif fmt == "hdf5":
        write_hdf5([(estimate, fingerprint)], output, fresh=True)
        return
    else:
        raise ValueError(fmt)
    _write_sidecar(output, provenance(estimate, fingerprint))
