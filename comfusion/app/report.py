"""The lab report: one self-contained HTML file made from the result files of ``comfusion run``.

The report reads only what the output contract promises (the CSV with its ``<csv>.json``
provenance sidecar, HDF5 files with one group per trial and the provenance as attributes), never the
pipeline, so it can be made anywhere from the files alone. Figures are drawn with matplotlib (an
optional extra, ``comfusion[report]``) on the Agg canvas and embedded as base64 PNG; the CSS is
inline; the file is written atomically.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from .._shared.constants import GRAVITY
from .._shared.files import atomic_path
from ..errors import ComfusionError, DataWarning
from ..results.contract import CSV_COLUMNS, PROVENANCE_KEYS, sidecar_path

__all__ = [
    "ReportSummary",
    "TrialResult",
    "TrialSummary",
    "build_report",
    "load_results",
    "summarize_trial",
]

_VECTORS = ("com", "kin", "cp", "acc", "grf", "cop")
_HDF5_DATASETS = ("frame", "time", *_VECTORS, "contact", "wrench_complete")
_HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_AXIS_LABEL = re.compile(r"^\s*([+-]?)([xyz])\s*$", re.IGNORECASE)
_AXIS_COLOURS = ("#1f77b4", "#2ca02c", "#d62728")  # x blue, y green, z red, as in the paper
_INCOMPLETE_COLOUR = "#ff7f0e"
_FLIGHT_COLOUR = "#7f7f7f"
_DPI = 100
_NO_MATPLOTLIB = "the report needs matplotlib: pip install 'comfusion[report]'"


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
    missing."""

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

    @property
    def vertical_axis(self) -> str:
        """The recorded vertical axis (``+z``, ``-y``, ...), ``+z`` when not recorded."""
        index, sign, _ = _vertical(self.settings)
        return ("+" if sign > 0 else "-") + "xyz"[index]


@dataclass(frozen=True)
class TrialSummary:
    """The summary numbers of one trial.

    ``excursion_mm`` and ``max_fused_minus_kin_mm``: per lab axis (x, y, z), mm; ``speed_m_s``:
    norm of the fused CoM's mean horizontal velocity, m/s; ``duration_s``: time of the last frame
    minus the first; percentages of all frames. NaN where the data do not allow the number."""

    label: str
    frames: int
    duration_s: float
    excursion_mm: tuple[float, float, float]
    speed_m_s: float
    contact_pct: float
    wrench_complete_pct: float
    max_fused_minus_kin_mm: tuple[float, float, float]
    vertical_axis: str
    mass_kg: float | None


@dataclass(frozen=True)
class ReportSummary:
    """What :func:`build_report` wrote: the number of trials and embedded figures, the output
    file and each trial's summary numbers."""

    n_trials: int
    figures: int
    output: Path
    trials: tuple[TrialSummary, ...] = ()


# --------------------------------------------------------------------------------------- reading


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
    for name in _VECTORS:
        arrays[name] = np.column_stack([columns[f"{name}_{axis}"] for axis in "xyz"])
    arrays["contact"] = columns["contact"]
    arrays["wrench_complete"] = columns["wrench_complete"]
    settings, origin = _read_sidecar(path)
    label = path.name[: -len(".com.csv")] if path.name.endswith(".com.csv") else path.stem
    return _make_trial(label, str(path), arrays, settings, origin, path)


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
        trials = []
        for name in sorted(names):
            group = handle[name]
            missing = [key for key in _HDF5_DATASETS if key not in group]
            if missing:
                raise ComfusionError(f"group {name}: missing datasets {', '.join(missing)}", path)
            try:
                arrays = {key: np.asarray(group[key][()], dtype=float) for key in _HDF5_DATASETS}
            except (TypeError, ValueError, OSError) as error:
                raise ComfusionError(f"group {name}: unreadable dataset ({error})", path) from None
            settings = _hdf5_settings(group.attrs)
            origin = (
                "HDF5 group attributes"
                if settings is not None
                else f"settings unknown: group {name} has no provenance attributes"
            )
            trials.append(
                _make_trial(
                    name.rsplit("/", 1)[-1], f"{path}:/{name}", arrays, settings, origin, path
                )
            )
    return trials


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
    for key in _VECTORS:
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


def _vertical(settings: dict | None) -> tuple[int, int, bool]:
    """(axis index, sign, recorded) of the vertical; +z when not recorded or not understood."""
    label = (settings or {}).get("vertical_axis")
    match = _AXIS_LABEL.match(str(label)) if label else None
    if match is None:
        return 2, 1, False
    return "xyz".index(match[2].lower()), -1 if match[1] == "-" else 1, True


def _mass(settings: dict) -> float | None:
    """The recorded body mass in kg, None when absent or not a positive number."""
    value = settings.get("mass_kg")
    try:
        mass = float(value) if value is not None else None
    except (TypeError, ValueError):
        return None
    return mass if mass is not None and math.isfinite(mass) and mass > 0 else None


def _check_vertical(trials: Sequence[TrialResult]) -> None:
    """Warn when +z is assumed but the mean ground reaction says the vertical is another axis."""
    for trial in trials:
        label = (trial.settings or {}).get("vertical_axis")
        if _vertical(trial.settings)[2]:
            continue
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
    from dataclasses import replace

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


# ------------------------------------------------------------------------------------- numbers


def _column_range(values: np.ndarray) -> np.ndarray:
    """max - min per column over finite values, NaN for an all-NaN column."""
    finite = np.isfinite(values)
    high = np.where(finite, values, -np.inf).max(axis=0)
    low = np.where(finite, values, np.inf).min(axis=0)
    return np.where(finite.any(axis=0), high - low, np.nan)


def _column_max(values: np.ndarray) -> np.ndarray:
    finite = np.isfinite(values)
    return np.where(finite.any(axis=0), np.where(finite, values, -np.inf).max(axis=0), np.nan)


def _horizontal(index: int) -> list[int]:
    return [axis for axis in range(3) if axis != index]


def summarize_trial(trial: TrialResult) -> TrialSummary:
    """The summary numbers of one trial (see :class:`TrialSummary` for units and definitions).

    The mean horizontal velocity is the fused CoM's horizontal displacement between the first and
    the last frame where it is known, divided by the time between them (the mean of the velocity
    over that span); horizontal is the plane normal to the recorded vertical axis."""
    up, _, _ = _vertical(trial.settings)
    horizontal = trial.com[:, _horizontal(up)]
    known = np.flatnonzero(np.all(np.isfinite(horizontal), axis=1))
    speed = math.nan
    if len(known) >= 2 and trial.time[known[-1]] > trial.time[known[0]]:
        displacement = horizontal[known[-1]] - horizontal[known[0]]
        speed = float(np.linalg.norm(displacement) / (trial.time[known[-1]] - trial.time[known[0]]))
    mass = _mass(trial.settings or {})
    return TrialSummary(
        label=trial.label,
        frames=len(trial.time),
        duration_s=float(trial.time[-1] - trial.time[0]),
        excursion_mm=tuple(float(v) for v in 1000.0 * _column_range(trial.com)),
        speed_m_s=speed,
        contact_pct=100.0 * float(np.mean(trial.contact)),
        wrench_complete_pct=100.0 * float(np.mean(trial.wrench_complete)),
        max_fused_minus_kin_mm=tuple(
            float(v) for v in 1000.0 * _column_max(np.abs(trial.com - trial.kin))
        ),
        vertical_axis=trial.vertical_axis,
        mass_kg=mass,
    )


# ------------------------------------------------------------------------------------- figures


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ComfusionError(_NO_MATPLOTLIB) from None


def _new_figure(width: float, height: float, rows: int = 1, **grid):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, squeeze=False, **grid)[:, 0]
    return figure, axes


def _png(figure) -> bytes:
    """The figure as PNG bytes, reduced to a 128-colour palette (line art loses nothing visible
    and the file shrinks two to three times); plain RGBA PNG when Pillow is unavailable."""
    figure.canvas.draw()
    pixels = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    buffer = io.BytesIO()
    try:
        from PIL import Image

        palette = Image.fromarray(np.ascontiguousarray(pixels)).quantize(
            colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
        )
    except (ImportError, AttributeError):  # no Pillow, or one older than 9.1: plain RGBA PNG
        figure.savefig(buffer, format="png", dpi=_DPI, metadata={"Software": None})
        return buffer.getvalue()
    palette.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def _runs(mask: np.ndarray, time: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) in s of each run of True frames; a frame covers half a period either side."""
    if not mask.any():
        return []
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    half = 0.5 * float(np.median(np.diff(time))) if len(time) > 1 else 0.005
    left = time[starts] - half
    right = time[ends] + half
    return list(zip(left.tolist(), (right - left).tolist(), strict=True))


def _shade(axis, mask: np.ndarray, time: np.ndarray, colour: str, alpha: float, **style) -> bool:
    spans = _runs(mask, time)
    if spans:
        axis.broken_barh(
            spans,
            (0, 1),
            transform=axis.get_xaxis_transform(),
            facecolor=colour,
            alpha=alpha,
            linewidth=0,
            zorder=0,
            **style,
        )
    return bool(spans)


def _shade_handles(incomplete: bool, flight: bool) -> list:
    from matplotlib.patches import Patch

    handles = []
    if flight:
        handles.append(Patch(facecolor=_FLIGHT_COLOUR, alpha=0.25, label="no contact (flight)"))
    if incomplete:
        handles.append(Patch(facecolor=_INCOMPLETE_COLOUR, alpha=0.22, label="wrench incomplete"))
    return handles


def _axis_name(index: int, up: int) -> str:
    return "xyz"[index] + (" (vertical)" if index == up else "")


def _figure_com(trial: TrialResult) -> bytes:
    """Fused (solid) and geometric (dotted) CoM per axis against time, as Fig. 8-9 of Carpentier
    et al. 2015, with the wrench-incomplete frames shaded."""
    up, _, _ = _vertical(trial.settings)
    figure, axes = _new_figure(8.0, 6.4, rows=3, sharex=True)
    incomplete = ~trial.wrench_complete
    for k, axis in enumerate(axes):
        colour = _AXIS_COLOURS[k]
        _shade(axis, incomplete, trial.time, _INCOMPLETE_COLOUR, 0.22)
        axis.plot(trial.time, trial.com[:, k], "-", color=colour, linewidth=1.5, label="fused")
        axis.plot(trial.time, trial.kin[:, k], ":", color=colour, linewidth=1.6, label="kin")
        axis.set_ylabel(f"{_axis_name(k, up)} (m)")
        axis.ticklabel_format(axis="y", useOffset=False)
        axis.grid(True, linewidth=0.4, alpha=0.5)
        if k == 0:
            handles, _ = axis.get_legend_handles_labels()
            axis.legend(
                handles=handles + _shade_handles(incomplete.any(), False),
                labels=["fused CoM", "kin (geometric) CoM"]
                + (["wrench incomplete"] if incomplete.any() else []),
                loc="best",
                fontsize=8,
                framealpha=0.8,
            )
    axes[-1].set_xlabel("time (s)")
    figure.suptitle(f"{trial.label}: centre of mass, fused (solid) vs kin (dotted)", fontsize=11)
    return _png(figure)


def _figure_com_cop(trial: TrialResult) -> bytes:
    """Horizontal plane (CoM and CoP paths) and the horizontal CoM-CoP distance against time."""
    up, _, _ = _vertical(trial.settings)
    first, second = _horizontal(up)
    # Put the axis along which the CoM moves most on the abscissa (the progression for walking).
    spread = np.nan_to_num(_column_range(trial.com[:, [first, second]]), nan=0.0)
    if spread[1] > spread[0]:
        first, second = second, first
    figure, (plane, distance_axis) = _new_figure(8.0, 6.4, rows=2, height_ratios=[1.2, 1.0])
    plane.plot(
        trial.cop[:, first], trial.cop[:, second], "-", color="#9467bd", linewidth=0.8, label="CoP"
    )
    plane.plot(
        trial.kin[:, first],
        trial.kin[:, second],
        ":",
        color="#555555",
        linewidth=1.2,
        label="kin CoM",
    )
    plane.plot(
        trial.com[:, first],
        trial.com[:, second],
        "-",
        color="black",
        linewidth=1.5,
        label="fused CoM",
    )
    known = np.flatnonzero(np.all(np.isfinite(trial.com[:, [first, second]]), axis=1))
    if len(known):
        plane.plot(
            trial.com[known[0], first],
            trial.com[known[0], second],
            "o",
            color="black",
            markersize=5,
            label="CoM start",
        )
    plane.set_xlabel(f"{'xyz'[first]} (m)")
    plane.set_ylabel(f"{'xyz'[second]} (m)")
    plane.set_title("horizontal plane (top view)", fontsize=10)
    plane.grid(True, linewidth=0.4, alpha=0.5)
    plane.legend(loc="best", fontsize=8, framealpha=0.8)

    gap = trial.com[:, [first, second]] - trial.cop[:, [first, second]]
    flight = _shade(
        distance_axis, ~trial.contact & trial.wrench_complete, trial.time, _FLIGHT_COLOUR, 0.25
    )
    incomplete = _shade(
        distance_axis, ~trial.wrench_complete & trial.contact, trial.time, _INCOMPLETE_COLOUR, 0.22
    )
    distance_axis.plot(
        trial.time,
        np.linalg.norm(gap, axis=1),
        "-",
        color="black",
        linewidth=1.2,
        label="|CoM − CoP| horizontal",
    )
    distance_axis.set_xlabel("time (s)")
    distance_axis.set_ylabel("horizontal CoM–CoP distance (m)")
    distance_axis.grid(True, linewidth=0.4, alpha=0.5)
    handles, _ = distance_axis.get_legend_handles_labels()
    distance_axis.legend(
        handles=handles + _shade_handles(incomplete, flight), loc="best", fontsize=8, framealpha=0.8
    )
    figure.suptitle(f"{trial.label}: centre of mass and centre of pressure", fontsize=11)
    return _png(figure)


def _figure_force(trial: TrialResult) -> bytes:
    """Vertical GRF and |GRF| against time, contact/flight and wrench-incomplete shading."""
    up, sign, _ = _vertical(trial.settings)
    figure, (axis,) = _new_figure(8.0, 3.8)
    flight = _shade(axis, ~trial.contact & trial.wrench_complete, trial.time, _FLIGHT_COLOUR, 0.25)
    incomplete = _shade(
        axis, ~trial.wrench_complete & trial.contact, trial.time, _INCOMPLETE_COLOUR, 0.22
    )
    axis.plot(
        trial.time,
        np.linalg.norm(trial.grf, axis=1),
        "--",
        color="black",
        linewidth=1.0,
        label="|GRF|",
        zorder=3,  # over the vertical component, which it equals when the push is vertical
    )
    axis.plot(
        trial.time,
        sign * trial.grf[:, up],
        "-",
        color=_AXIS_COLOURS[up],
        linewidth=1.4,
        label=f"vertical GRF ({trial.vertical_axis})",
    )
    settings = trial.settings or {}
    mass = _mass(settings)
    if mass is not None:
        axis.axhline(
            mass * GRAVITY,
            color="#555555",
            linestyle=":",
            linewidth=1.0,
            label=f"body weight ({mass:g} kg × g)",
        )
    threshold = settings.get("flight_threshold_n")
    if isinstance(threshold, int | float) and math.isfinite(threshold):
        axis.axhline(
            threshold,
            color="#8c564b",
            linestyle="-.",
            linewidth=0.9,
            label=f"flight threshold ({threshold:g} N)",
        )
    axis.set_xlabel("time (s)")
    axis.set_ylabel("force on the subject (N)")
    axis.grid(True, linewidth=0.4, alpha=0.5)
    handles, _ = axis.get_legend_handles_labels()
    axis.legend(
        handles=handles + _shade_handles(incomplete, flight),
        loc="best",
        fontsize=8,
        framealpha=0.8,
    )
    axis.set_title(f"{trial.label}: ground reaction force", fontsize=11)
    return _png(figure)


_FIGURES = (
    (
        _figure_com,
        "CoM per axis against time: fused (solid) and kin, the geometric CoM of the markers "
        "(dotted); shaded: frames where the wrench is incomplete (a contact off the plates).",
    ),
    (
        _figure_com_cop,
        "Top: the fused CoM, kin CoM and CoP paths in the horizontal plane. Bottom: the "
        "horizontal distance between the fused CoM and the CoP (undefined without contact).",
    ),
    (
        _figure_force,
        "Vertical ground reaction and its norm; grey: flight (no contact, the wrench complete), "
        "orange: the wrench incomplete (a foot on the floor off the plates).",
    ),
)


# ---------------------------------------------------------------------------------------- HTML

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
margin:2em auto;max-width:60em;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.3em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:2em}h3{font-size:1.05em;margin-bottom:.3em}
.meta,.source{color:#555;font-size:.9em}.unknown{color:#a33;font-weight:600}
table{border-collapse:collapse;font-size:.9em;margin:.4em 0}
th,td{border:1px solid #ddd;padding:.2em .5em;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}th{background:#f4f4f4}
.wide{overflow-x:auto}figure{margin:1em 0}figure img{max-width:100%;height:auto}
figcaption{font-size:.85em;color:#444}code{font-size:.9em}
"""


def _number(value: float | None, digits: int) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.{digits}f}"


def _cell(key: str, value: float | None, digits: int) -> str:
    return f'<td class="n" data-key="{key}">{_number(value, digits)}</td>'


def _summary_cells(summary: TrialSummary) -> dict[str, str]:
    cells = {
        "frames": f'<td class="n" data-key="frames">{summary.frames}</td>',
        "duration_s": _cell("duration_s", summary.duration_s, 3),
        "speed_m_s": _cell("speed_m_s", summary.speed_m_s, 3),
        "contact_pct": _cell("contact_pct", summary.contact_pct, 1),
        "wrench_complete_pct": _cell("wrench_complete_pct", summary.wrench_complete_pct, 1),
    }
    for axis, value in zip("xyz", summary.excursion_mm, strict=True):
        cells[f"excursion_{axis}_mm"] = _cell(f"excursion_{axis}_mm", value, 1)
    for axis, value in zip("xyz", summary.max_fused_minus_kin_mm, strict=True):
        cells[f"max_fused_kin_{axis}_mm"] = _cell(f"max_fused_kin_{axis}_mm", value, 1)
    return cells


def _trial_summary_table(summary: TrialSummary) -> str:
    cells = _summary_cells(summary)
    up = "xyz".index(summary.vertical_axis[-1])
    head = "".join(f"<th>{html.escape(_axis_name(k, up))}</th>" for k in range(3))

    def single(label: str, key: str) -> str:
        return f"<tr><th>{label}</th>{cells[key].replace('<td', '<td colspan=3', 1)}</tr>"

    def triple(label: str, prefix: str) -> str:
        row = "".join(cells[f"{prefix}_{axis}_mm"] for axis in "xyz")
        return f"<tr><th>{label}</th>{row}</tr>"

    return (
        f"<table><tr><th></th>{head}</tr>"
        + triple("CoM excursion range, fused (mm)", "excursion")
        + triple("max |fused − kin| (mm)", "max_fused_kin")
        + single("mean progression speed, fused CoM (m/s)", "speed_m_s")
        + single("duration (s)", "duration_s")
        + single("frames", "frames")
        + single("contact (% of frames)", "contact_pct")
        + single("wrench complete (% of frames)", "wrench_complete_pct")
        + "</table>"
    )


def _study_table(summaries: Sequence[TrialSummary], trials: Sequence[TrialResult]) -> str:
    header = (
        "<tr><th rowspan=2>trial</th><th rowspan=2>frames</th><th rowspan=2>duration (s)</th>"
        "<th colspan=3>CoM excursion, fused (mm)</th><th rowspan=2>speed (m/s)</th>"
        "<th rowspan=2>contact (%)</th><th rowspan=2>wrench complete (%)</th>"
        "<th colspan=3>max |fused − kin| (mm)</th><th rowspan=2>mass (kg)</th>"
        "<th rowspan=2>method</th></tr><tr>" + "<th>x</th><th>y</th><th>z</th>" * 2 + "</tr>"
    )
    rows = []
    order = (
        "frames",
        "duration_s",
        "excursion_x_mm",
        "excursion_y_mm",
        "excursion_z_mm",
        "speed_m_s",
        "contact_pct",
        "wrench_complete_pct",
        "max_fused_kin_x_mm",
        "max_fused_kin_y_mm",
        "max_fused_kin_z_mm",
    )
    for index, (summary, trial) in enumerate(zip(summaries, trials, strict=True)):
        cells = _summary_cells(summary)
        method = (trial.settings or {}).get("method") or "unknown"
        rows.append(
            f'<tr data-trial="{html.escape(summary.label)}"><td><a href="#trial-{index + 1}">'
            f"{html.escape(summary.label)}</a></td>"
            + "".join(cells[key] for key in order)
            + _cell("mass_kg", summary.mass_kg, 1)
            + f"<td>{html.escape(str(method))}</td></tr>"
        )
    return f'<div class="wide"><table>{header}{"".join(rows)}</table></div>'


def _display(value) -> str:
    if value is None or value == "":
        return "—"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {v}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return "; ".join(str(v) for v in value) or "—"
    return str(value)


def _settings_block(trial: TrialResult) -> str:
    if trial.settings is None:
        return (
            f'<p class="unknown" data-key="settings">{html.escape(trial.settings_origin)}</p>'
            f"<p>vertical axis: +z (assumed)</p>"
        )
    settings = dict(trial.settings)
    mass = _mass(settings)
    mass_text = "unknown" if mass is None else f"{mass:g} kg"
    source = settings.get("mass_source")
    if source:
        mass_text += f" (from {source})"
    first = [
        "method",
        "mode",
        "f1_hz",
        "f2_hz",
        "crossover",
        "table",
        "sex",
        "markerset",
        "flight_threshold_n",
        "zero",
        "vertical_axis",
        "point_rate_hz",
        "analog_rate_hz",
        "comfusion_version",
        "fingerprint",
        "source",
        "source_sha256",
        "frames",
    ]
    skip = {"mass_kg", "mass_source", "notes", "units"}
    keys = [k for k in first if k in settings] + sorted(
        k for k in settings if k not in first and k not in skip
    )
    rows = [f'<tr><th>mass used</th><td data-key="mass">{html.escape(mass_text)}</td></tr>']
    rows += [
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_display(settings[k]))}</td></tr>"
        for k in keys
    ]
    notes = settings.get("notes") or []
    if isinstance(notes, str):
        notes = [notes]
    notes_html = (
        "<p>Notes of the run:</p><ul>"
        + "".join(f"<li>{html.escape(str(note))}</li>" for note in notes)
        + "</ul>"
        if notes
        else ""
    )
    return (
        f'<p class="source">from the {html.escape(trial.settings_origin)}</p>'
        f'<div class="wide"><table>{"".join(rows)}</table></div>{notes_html}'
    )


def _trial_section(index: int, trial: TrialResult, summary: TrialSummary) -> tuple[str, int]:
    figures = []
    for draw, caption in _FIGURES:
        encoded = base64.b64encode(draw(trial)).decode("ascii")
        figures.append(
            f'<figure><img src="data:image/png;base64,{encoded}" '
            f'alt="{html.escape(trial.label)}: {html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    body = (
        f'<section id="trial-{index}"><h2>{html.escape(trial.label)}</h2>'
        f'<p class="source">result file: <code>{html.escape(trial.source)}</code></p>'
        f"<h3>Summary</h3>{_trial_summary_table(summary)}"
        f"<h3>Settings and mass</h3>{_settings_block(trial)}"
        f"<h3>Figures</h3>{''.join(figures)}</section>"
    )
    return body, len(figures)


def build_report(
    inputs: list[str | Path], output: str | Path, *, title: str | None = None
) -> ReportSummary:
    """Write ONE self-contained HTML report (inline CSS, figures as base64 PNG) of the result
    files ``inputs`` (contract CSV with optional sidecar, HDF5 study files, folders of those) to
    ``output``, atomically.

    Per trial: the fused vs kin CoM per axis against time, the CoM-CoP relation in the horizontal
    plane, the force profile, the settings and mass used, and the summary numbers of
    :func:`summarize_trial`; with several trials, a study table with one row per trial first.
    Horizontal and vertical follow each trial's recorded ``vertical_axis`` (+z by default).
    Raises :class:`ComfusionError` when matplotlib is missing or an input cannot be read."""
    _require_matplotlib()
    output = Path(output)
    if output.is_dir():
        raise ComfusionError(
            "the report destination is a folder; name a file (report.html)", output
        )
    trials = load_results(inputs)
    summaries = [summarize_trial(trial) for trial in trials]
    sections, n_figures = [], 0
    for index, (trial, summary) in enumerate(zip(trials, summaries, strict=True), start=1):
        section, count = _trial_section(index, trial, summary)
        sections.append(section)
        n_figures += count
    from .. import __version__

    heading = title or (
        f"comfusion report: {trials[0].label}"
        if len(trials) == 1
        else f"comfusion report: {len(trials)} trials"
    )
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    study = (
        f"<h2>Study summary</h2>{_study_table(summaries, trials)}"
        "<p class=meta>Excursion: range of the fused CoM per lab axis. Speed: norm of the fused "
        "CoM's mean horizontal velocity. Percentages of all frames.</p>"
        if len(trials) > 1
        else ""
    )
    document = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(heading)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{html.escape(heading)}</h1>"
        f'<p class="meta">Made by comfusion {html.escape(__version__)} on {stamp} from '
        f"{len(trials)} trial{'s' if len(trials) != 1 else ''}. Positions in metres in the lab "
        "frame; fused = complementary/Kalman estimate, kin = geometric CoM from the markers.</p>"
        f"{study}{''.join(sections)}</body></html>\n"
    )
    with atomic_path(output, suffix=".html.part") as temporary:
        temporary.write_text(document, encoding="utf-8")
    return ReportSummary(
        n_trials=len(trials), figures=n_figures, output=output, trials=tuple(summaries)
    )
