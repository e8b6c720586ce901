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
from ..events.gait_event import KINDS, SIDES, SOURCES, GaitEvent
from ..plates.vertical import VerticalAxis
from .contract import (
    CSV_COLUMNS,
    DERIVED,
    EVENT_COLUMNS,
    EVENTS_SUFFIX,
    HDF5_DATASETS,
    PROVENANCE_KEYS,
    STRIDES_SUFFIX,
    VECTORS,
    result_label,
    sidecar_path,
)

__all__ = ["StrideTable", "TrialResult", "load_results", "read_events_csv"]

# Which files are read as HDF5 (by name or by their first bytes); everything else is read as CSV.
_HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# The vertical when a result does not record one it names: +z, assumed (not detected).
_ASSUMED_VERTICAL = VerticalAxis(2, 1, False, math.nan)


class _NotAResult(ComfusionError):
    """The file is not a comfusion result at all (skipped with a warning inside a folder)."""


@dataclass(frozen=True)
class StrideTable:
    """The per-stride summary of one side as a result file holds it: ``mean`` and ``sd`` map a
    quantity (``com``, ``velocity``, ...) to its (101, k) curve over 0-100 % of the gait cycle
    (``percent``), in the quantity's unit; ``n_strides`` None when the file does not say."""

    side: str
    percent: np.ndarray
    mean: dict[str, np.ndarray]
    sd: dict[str, np.ndarray]
    n_strides: int | None = None


@dataclass(frozen=True)
class TrialResult:
    """One trial's result as read back from a result file (arrays at the point rate, SI units,
    lab frame).

    ``time`` (n,) s; ``frame`` (n,) C3D frame numbers; ``com`` (fused), ``kin``, ``cp``, ``cop``
    (n, 3) m; ``acc`` (n, 3) m/s²; ``grf`` (n, 3) N on the subject; ``contact`` and
    ``wrench_complete`` (n,) bool. ``settings`` is the provenance record (sidecar or HDF5
    attributes), None when unknown; ``settings_origin`` says where it came from or why it is
    missing. ``vertical_axis`` is the record's ``vertical_axis`` parsed (``detected`` True), or
    +z assumed (``detected`` False) when the record has none or one that names no axis.

    The contract's optional items, absent (empty / None) when the file has none: ``events``
    (gait events, time on the file's clock), ``derived`` (dataset name of :data:`DERIVED` ->
    (n, 3) or (n, 2) array: velocity m/s, xcom m, mos m, inclination rad) and ``strides``
    (side -> :class:`StrideTable`)."""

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
    events: tuple[GaitEvent, ...] = ()
    derived: dict[str, np.ndarray] = field(default_factory=dict)
    strides: dict[str, StrideTable] = field(default_factory=dict)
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
        and not path.name.lower().endswith((EVENTS_SUFFIX, STRIDES_SUFFIX))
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
            header = [
                name.strip() for name in stream.readline().strip().lstrip("\ufeff").split(",")
            ]
            if header[: len(CSV_COLUMNS)] != CSV_COLUMNS:
                raise _NotAResult(
                    "not a comfusion result CSV (the header must begin "
                    f"{','.join(CSV_COLUMNS[:5])},... as in the output contract)",
                    path,
                )
            # The derived columns are found by name: other optional columns may come before them.
            derived = {
                name: [header.index(column) for column in columns]
                for name, columns in DERIVED.items()
                if all(column in header for column in columns)
            }
            used = list(range(len(CSV_COLUMNS))) + sorted(
                {k for indices in derived.values() for k in indices}
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
                data = np.loadtxt(stream, delimiter=",", usecols=used, ndmin=2, dtype=float)
    except OSError as error:
        raise ComfusionError(f"cannot read: {error.strerror}", path) from None
    except ValueError as error:
        # numpy counts data rows from 0; a user counts file lines from 1, header included.
        message = re.sub(
            r"at row (\d+)", lambda m: f"on line {int(m[1]) + 2}", str(error).rstrip(".")
        )
        raise ComfusionError(f"malformed result CSV: {message}", path) from None
    position = {k: j for j, k in enumerate(used)}
    columns = {name: data[:, k] for k, name in enumerate(CSV_COLUMNS)}
    arrays = {"frame": columns["frame"], "time": columns["time"]}
    for name in VECTORS:
        arrays[name] = np.column_stack([columns[f"{name}_{axis}"] for axis in "xyz"])
    arrays["contact"] = columns["contact"]
    arrays["wrench_complete"] = columns["wrench_complete"]
    for name, indices in derived.items():
        arrays[name] = data[:, [position[k] for k in indices]]
    settings, origin = _read_sidecar(path)
    extras = {"events": _read_events_csv(path), "strides": _read_strides_csv(path)}
    return _make_trial(result_label(path), str(path), arrays, settings, origin, path, extras)


def _companion(path: Path, suffix: str) -> Path | None:
    """The sidecar ``<stem><suffix>`` of a result CSV (``walk.com.csv`` ->
    ``walk.com.events.csv``), else ``<trial name><suffix>`` (``walk.events.csv``); None when
    neither exists."""
    for name in (path.stem + suffix, result_label(path) + suffix):
        candidate = path.with_name(name)
        if candidate.is_file():
            return candidate
    return None


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    import csv

    with open(path, encoding="utf-8", errors="replace", newline="") as stream:
        rows = [[cell.strip() for cell in row] for row in csv.reader(stream) if row]
    if not rows:
        return [], []
    rows[0][0] = rows[0][0].lstrip("\ufeff")
    return rows[0], rows[1:]


def _read_events_csv(path: Path) -> tuple[GaitEvent, ...]:
    sidecar = _companion(path, EVENTS_SUFFIX)
    return () if sidecar is None else read_events_csv(sidecar)


def read_events_csv(sidecar: str | Path) -> tuple[GaitEvent, ...]:
    """The gait events of an events sidecar (``<output stem>.events.csv``), sorted by time;
    unreadable files, another header and invalid rows are left out with a DataWarning."""
    sidecar = Path(sidecar)
    try:
        header, rows = _csv_rows(sidecar)
    except OSError as error:
        warnings.warn(f"{sidecar}: unreadable ({error.strerror}); no events", DataWarning, 4)
        return ()
    if tuple(header[: len(EVENT_COLUMNS)]) != EVENT_COLUMNS:
        warnings.warn(
            f"{sidecar}: the header is not {','.join(EVENT_COLUMNS)}; no events", DataWarning, 4
        )
        return ()
    return _events(sidecar, [row[: len(EVENT_COLUMNS)] for row in rows])


def _events(where: Path | str, rows: Sequence[Sequence]) -> tuple[GaitEvent, ...]:
    """GaitEvents from (time_s, frame, side, kind, source) rows, sorted by time; a row that is
    not a valid event is left out with one DataWarning naming how many."""
    events, bad = [], 0
    for row in rows:
        try:
            time_s, frame = float(row[0]), int(float(row[1]))
            side, kind, source = (str(value).strip() for value in row[2:5])
            if not math.isfinite(time_s) or (side, kind, source) == ("", "", ""):
                raise ValueError
            events.append(GaitEvent(time_s, frame, side, kind, source))
        except (ValueError, TypeError, IndexError):
            bad += 1
    if bad:
        warnings.warn(
            f"{where}: {bad} event row(s) left out (time, frame, side {'/'.join(SIDES)}, kind "
            f"{'/'.join(KINDS)}, source {'/'.join(SOURCES)} expected)",
            DataWarning,
            stacklevel=5,
        )
    return tuple(sorted(events, key=lambda event: event.time_s))


def _read_strides_csv(path: Path) -> dict[str, StrideTable]:
    sidecar = _companion(path, STRIDES_SUFFIX)
    if sidecar is None:
        return {}
    try:
        header, rows = _csv_rows(sidecar)
        if header[:2] != ["side", "percent"]:
            raise ValueError("its header must begin side,percent")
        values = np.array([[float(v) for v in row[1:]] for row in rows]).reshape(len(rows), -1)
    except OSError as error:
        warnings.warn(f"{sidecar}: unreadable ({error.strerror}); no strides", DataWarning, 4)
        return {}
    except ValueError as error:
        warnings.warn(f"{sidecar}: not a strides table ({error}); left out", DataWarning, 4)
        return {}
    sides = np.array([row[0] for row in rows])
    # <quantity>_<mean|sd>_<axis> columns, grouped into (101, k) arrays per quantity.
    names = header[2:]
    out = {}
    for side in SIDES:
        chosen = values[sides == side]
        if not len(chosen):
            continue
        mean: dict[str, list[np.ndarray]] = {}
        sd: dict[str, list[np.ndarray]] = {}
        for k, name in enumerate(names, start=1):
            match = re.fullmatch(r"(.+)_(mean|sd)_([a-z]+)", name)
            if match:
                target = mean if match[2] == "mean" else sd
                target.setdefault(match[1], []).append(chosen[:, k])
        out[side] = StrideTable(
            side=side,
            percent=chosen[:, 0],
            mean={q: np.column_stack(c) for q, c in mean.items()},
            sd={q: np.column_stack(c) for q, c in sd.items()},
        )
    return out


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
    for key in DERIVED:
        if key in group:
            try:
                arrays[key] = np.asarray(group[key][()], dtype=float)
            except (TypeError, ValueError, OSError):
                warnings.warn(f"{path}: group {name}: unreadable {key}; left out", DataWarning, 5)
    settings = _hdf5_settings(group.attrs)
    origin = (
        "HDF5 group attributes"
        if settings is not None
        else f"settings unknown: group {name} has no provenance attributes"
    )
    where = f"{path}:/{name}"
    extras = {"events": _hdf5_events(group, where), "strides": _hdf5_strides(group, where)}
    return _make_trial(name.rsplit("/", 1)[-1], where, arrays, settings, origin, path, extras)


def _hdf5_strings(dataset) -> list[str]:
    values = np.atleast_1d(dataset[()])
    return [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v) for v in values]


def _hdf5_events(group, where: str) -> tuple[GaitEvent, ...]:
    """The group's ``events/`` (time_s, frame, side, kind, source), empty when absent."""
    events = group.get("events")
    if events is None or not all(key in events for key in EVENT_COLUMNS):
        return ()
    try:
        columns = [np.atleast_1d(events[key][()]).tolist() for key in EVENT_COLUMNS[:2]]
        columns += [_hdf5_strings(events[key]) for key in EVENT_COLUMNS[2:]]
    except (TypeError, ValueError, OSError):
        warnings.warn(f"{where}: unreadable events; left out", DataWarning, stacklevel=5)
        return ()
    if len({len(column) for column in columns}) != 1:
        warnings.warn(f"{where}: events datasets of unequal lengths; left out", DataWarning, 5)
        return ()
    return _events(where, list(zip(*columns, strict=True)))


def _hdf5_strides(group, where: str) -> dict[str, StrideTable]:
    """The group's ``strides/<side>/<quantity>_mean|_sd`` curves, empty when absent."""
    strides = group.get("strides")
    out: dict[str, StrideTable] = {}
    for side in SIDES if strides is not None else ():
        if side not in strides:
            continue
        mean, sd, count = {}, {}, None
        try:
            for key, item in strides[side].items():
                if key == "n_strides":
                    count = int(np.asarray(item[()]).reshape(-1)[0])
                elif key.endswith(("_mean", "_sd")):
                    quantity, statistic = key.rsplit("_", 1)
                    curve = np.asarray(item[()], dtype=float)
                    (mean if statistic == "mean" else sd)[quantity] = curve.reshape(len(curve), -1)
        except (TypeError, ValueError, OSError, IndexError):
            warnings.warn(f"{where}: unreadable strides/{side}; left out", DataWarning, 5)
            continue
        if mean:
            points = len(next(iter(mean.values())))
            percent = np.linspace(0.0, 100.0, points)
            out[side] = StrideTable(side, percent, mean, sd, count)
    return out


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
    extras: dict | None = None,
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
    derived = {}
    for key, columns in DERIVED.items():
        if key not in arrays:
            continue
        matrix = np.asarray(arrays[key], dtype=float)
        if matrix.shape == (n, len(columns)):
            derived[key] = matrix
        else:
            warnings.warn(
                f"{source}: {key} has shape {matrix.shape}, not ({n}, {len(columns)}); left out",
                DataWarning,
                stacklevel=4,
            )
    frame = values.pop("frame")
    return TrialResult(
        **(extras or {}),
        derived=derived,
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
