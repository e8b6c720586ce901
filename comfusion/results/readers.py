"""Result files read back into arrays: the contract CSV with its ``<csv>.json`` provenance
sidecar, HDF5 files with one group per trial and the provenance as group attributes, and
folders of those.

The readers rely only on what :mod:`.contract` promises (column names, datasets, provenance keys,
sidecar naming, the trial name a file stands for), never on the pipeline, so results can be read
anywhere from the files alone. The recorded vertical axis is parsed once, into the
:class:`~comfusion.plates.vertical.VerticalAxis` of each :class:`TrialResult`. h5py is imported
only when an HDF5 file is read.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ComfusionError, DataWarning
from ..plates.vertical import VerticalAxis
from .contract import (
    CSV_COLUMNS,
    HDF5_DATASETS,
    PROVENANCE_KEYS,
    VECTORS,
    result_label,
    sidecar_path,
)

__all__ = ["TrialResult", "load_results"]

# Which files are read as HDF5 (by name or by their first bytes); everything else is read as CSV.
_HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# The vertical when a result does not record one it names: +z, assumed (not detected).
_ASSUMED_VERTICAL = VerticalAxis(2, 1, False, math.nan)


class _NotAResult(ComfusionError):
    """The file is not a comfusion result at all (skipped with a warning inside a folder)."""


@dataclass(frozen=True)
class TrialResult:
    """One trial's result as read back from a result file (arrays at the point rate, SI units,
    lab frame).

    ``time`` (n,) s; ``frame`` (n,) C3D frame numbers; ``com`` (fused), ``kin``, ``cp``, ``cop``
    (n, 3) m; ``acc`` (n, 3) m/s²; ``grf`` (n, 3) N on the subject; ``contact`` and
    ``wrench_complete`` (n,) bool. ``settings`` is the provenance record (sidecar or HDF5
    attributes), None when unknown; ``settings_origin`` says where it came from or why it is
    missing. ``vertical_axis`` is the record's ``vertical_axis`` parsed (``detected`` True), or
    +z assumed (``detected`` False) when the record has none or one that names no axis."""

    label: str
    source: str
    time: np.ndarray
    frame: np.ndarray
    com: np.ndarray
    kin: np.ndarray
    cp: np.ndarray
    acc: np.ndarray
    grf: np.ndarray
    cop: np.ndarray
    contact: np.ndarray
    wrench_complete: np.ndarray
    settings: dict | None = None
    settings_origin: str = "settings unknown"
    vertical_axis: VerticalAxis = field(init=False)

    def __post_init__(self) -> None:
        label = (self.settings or {}).get("vertical_axis")
        axis = VerticalAxis.from_label(label) if label else None
        object.__setattr__(self, "vertical_axis", axis or _ASSUMED_VERTICAL)


def load_results(inputs: Iterable[str | Path]) -> list[TrialResult]:
    """Read result files of ``comfusion run``: contract CSV files (each with its optional
    ``<csv>.json`` sidecar), HDF5 files (every group holding a ``com`` dataset is a trial) and
    folders of those, searched recursively (files that are not results are skipped with a
    :class:`DataWarning`; hidden files are ignored). A file given by name that cannot be read
    raises :class:`ComfusionError` naming it. Trials keep the order of the inputs; a folder's
    files come in path order, an HDF5 file's groups in name order."""
    trials: list[TrialResult] = []
    seen: set[Path] = set()
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            files = _folder_results(path)
            if not files:
                raise ComfusionError("no result files (.csv, .h5, .hdf5) in this folder", path)
            candidates = [c for c in files if c.resolve() not in seen]
            seen.update(c.resolve() for c in candidates)
            found = 0
            for candidate in candidates:
                try:
                    read = _read_file(candidate)
                except _NotAResult as error:
                    warnings.warn(f"skipped: {error}", DataWarning, stacklevel=2)
                    continue
                trials.extend(read)
                found += len(read)
            if not found and candidates:
                raise ComfusionError("no comfusion result files in this folder", path)
        elif path.is_file():
            if path.resolve() in seen:
                continue
            seen.add(path.resolve())
            trials.extend(_read_file(path))
        else:
            raise ComfusionError("no such file or folder", path)
    if not trials:
        raise ComfusionError("no trials to report: give result files or folders of them")
    _check_vertical(trials)
    return _unique_labels(trials)


def _folder_results(folder: Path) -> list[Path]:
    suffixes = (".csv", *_HDF5_SUFFIXES)
    return sorted(
        path
        for path in folder.rglob("*")
        if path.is_file()
        and path.suffix.lower() in suffixes
        and not any(part.startswith(".") for part in path.relative_to(folder).parts)
    )


def _read_file(path: Path) -> list[TrialResult]:
    if path.suffix.lower() == ".c3d":
        raise ComfusionError("a C3D trial, not a result: run `comfusion run` on it first", path)
    try:
        with open(path, "rb") as stream:
            signature = stream.read(len(_HDF5_SIGNATURE))
    except OSError as error:
        raise ComfusionError(f"cannot read: {error.strerror}", path) from None
    if signature == _HDF5_SIGNATURE or path.suffix.lower() in _HDF5_SUFFIXES:
        return _read_hdf5(path)
    return [_read_csv(path)]


def _read_csv(path: Path) -> TrialResult:
    try:
        with open(path, encoding="utf-8", errors="replace", newline="") as stream:
            header = stream.readline().strip().lstrip("\ufeff").split(",")
            if [name.strip() for name in header[: len(CSV_COLUMNS)]] != CSV_COLUMNS:
                raise _NotAResult(
                    "not a comfusion result CSV (the header must begin "
                    f"{','.join(CSV_COLUMNS[:5])},... as in the output contract)",
                    path,
                )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
                data = np.loadtxt(
                    stream, delimiter=",", usecols=range(len(CSV_COLUMNS)), ndmin=2, dtype=float
                )
    except OSError as error:
        raise ComfusionError(f"cannot read: {error.strerror}", path) from None
    except ValueError as error:
        # numpy counts data rows from 0; a user counts file lines from 1, header included.
        message = re.sub(
            r"at row (\d+)", lambda m: f"on line {int(m[1]) + 2}", str(error).rstrip(".")
        )
        raise ComfusionError(f"malformed result CSV: {message}", path) from None
    columns = {name: data[:, k] for k, name in enumerate(CSV_COLUMNS)}
    arrays = {"frame": columns["frame"], "time": columns["time"]}
    for name in VECTORS:
        arrays[name] = np.column_stack([columns[f"{name}_{axis}"] for axis in "xyz"])
    arrays["contact"] = columns["contact"]
    arrays["wrench_complete"] = columns["wrench_complete"]
    settings, origin = _read_sidecar(path)
    return _make_trial(result_label(path), str(path), arrays, settings, origin, path)


def _read_sidecar(path: Path) -> tuple[dict | None, str]:
    sidecar = sidecar_path(path)
    if not sidecar.is_file():
        return None, f"settings unknown: no sidecar {sidecar.name}"
    try:
        record = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        warnings.warn(
            f"{sidecar}: unreadable sidecar ({type(error).__name__}); settings unknown",
            DataWarning,
            stacklevel=4,
        )
        return None, f"settings unknown: unreadable sidecar {sidecar.name}"
    if not isinstance(record, dict):
        warnings.warn(f"{sidecar}: not a provenance record", DataWarning, stacklevel=4)
        return None, f"settings unknown: {sidecar.name} is not a provenance record"
    return record, f"sidecar {sidecar.name}"


def _read_hdf5(path: Path) -> list[TrialResult]:
    import h5py

    try:
        handle = h5py.File(path, "r")
    except OSError:
        raise _NotAResult("not a readable HDF5 file", path) from None
    with handle:
        names: list[str] = []

        def collect(name: str, item) -> None:
            if isinstance(item, h5py.Group) and "com" in item:
                names.append(name)

        handle.visititems(collect)
        if not names:
            raise _NotAResult("no trial groups (a group per trial with a 'com' dataset)", path)
        return [_read_group(handle[name], name, path) for name in sorted(names)]


def _read_group(group, name: str, path: Path) -> TrialResult:
    """One trial of an HDF5 file: the group ``name`` (an h5py group) with the contract's
    datasets, the provenance in its attributes."""
    missing = [key for key in HDF5_DATASETS if key not in group]
    if missing:
        raise ComfusionError(f"group {name}: missing datasets {', '.join(missing)}", path)
    try:
        arrays = {key: np.asarray(group[key][()], dtype=float) for key in HDF5_DATASETS}
    except (TypeError, ValueError, OSError) as error:
        raise ComfusionError(f"group {name}: unreadable dataset ({error})", path) from None
    settings = _hdf5_settings(group.attrs)
    origin = (
        "HDF5 group attributes"
        if settings is not None
        else f"settings unknown: group {name} has no provenance attributes"
    )
    return _make_trial(name.rsplit("/", 1)[-1], f"{path}:/{name}", arrays, settings, origin, path)


def _hdf5_settings(attributes) -> dict | None:
    record = {}
    for key, value in attributes.items():
        if isinstance(value, bytes):
            value = value.decode("utf-8", "replace")
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, np.generic):
            value = value.item()
        if value == "":
            value = None  # the writer stores None as an empty string
        record[key] = value
    if isinstance(record.get("notes"), str):
        record["notes"] = [line for line in record["notes"].split("\n") if line]
    if not any(key in record for key in PROVENANCE_KEYS if key != "units"):
        return None
    return record


def _make_trial(
    label: str,
    source: str,
    arrays: dict[str, np.ndarray],
    settings: dict | None,
    origin: str,
    path: Path,
) -> TrialResult:
    time = np.asarray(arrays["time"], dtype=float).reshape(-1)
    n = len(time)
    where = "" if source == str(path) else f"group {label}: "
    if n == 0:
        raise ComfusionError(f"{where}no frames", path)
    if not np.all(np.isfinite(time)):
        raise ComfusionError(f"{where}time has missing values", path)
    if n > 1 and np.any(np.diff(time) <= 0):
        raise ComfusionError(f"{where}time is not increasing", path)
    values: dict[str, np.ndarray] = {"time": time}
    for key in ("frame", "contact", "wrench_complete"):
        vector = np.asarray(arrays[key], dtype=float).reshape(-1)
        if len(vector) != n:
            raise ComfusionError(f"{where}{key} has {len(vector)} values for {n} frames", path)
        values[key] = vector
    for key in VECTORS:
        matrix = np.asarray(arrays[key], dtype=float)
        if matrix.shape != (n, 3):
            raise ComfusionError(f"{where}{key} has shape {matrix.shape}, not ({n}, 3)", path)
        values[key] = matrix
    frame = values.pop("frame")
    return TrialResult(
        label=label,
        source=source,
        frame=np.where(np.isfinite(frame), frame, -1).astype(np.int64),
        contact=values.pop("contact") > 0.5,  # NaN counts as "no"
        wrench_complete=values.pop("wrench_complete") > 0.5,
        settings=settings,
        settings_origin=origin,
        **values,
    )


def _check_vertical(trials: Sequence[TrialResult]) -> None:
    """Warn when +z is assumed but the mean ground reaction says the vertical is another axis."""
    for trial in trials:
        if trial.vertical_axis.detected:
            continue
        label = (trial.settings or {}).get("vertical_axis")
        if label:
            warnings.warn(
                f"{trial.source}: vertical_axis {label!r} is not like +z or -y; +z assumed",
                DataWarning,
                stacklevel=3,
            )
            continue
        loaded = trial.contact & np.all(np.isfinite(trial.grf), axis=1)
        if not loaded.any():
            continue
        mean = trial.grf[loaded].mean(axis=0)
        index = int(np.argmax(np.abs(mean)))
        if index != 2 or mean[index] < 0:
            axis = ("+" if mean[index] > 0 else "-") + "xyz"[index]
            warnings.warn(
                f"{trial.source}: vertical axis not recorded, +z assumed, but the mean ground "
                f"reaction points along {axis}",
                DataWarning,
                stacklevel=3,
            )


def _unique_labels(trials: list[TrialResult]) -> list[TrialResult]:
    counts: dict[str, int] = {}
    for trial in trials:
        counts[trial.label] = counts.get(trial.label, 0) + 1
    out, used = [], set()
    for trial in trials:
        label = trial.label
        if counts[label] > 1:
            label = f"{label} ({Path(trial.source.split(':/')[0]).name})"
        base, n = label, 1
        while label in used:
            n += 1
            label = f"{base} #{n}"
        used.add(label)
        out.append(trial if label == trial.label else replace(trial, label=label))
    return out
