"""Writing a simulated trial: ``OUT.c3d`` (with ezc3d), ``OUT.truth.csv`` and ``OUT.truth.json``.

Physics lives in the other simulator modules; this one only converts to what the files hold, as a
Vicon Nexus export holds it: POINT in mm (float storage, residual -1 and zeros in gaps), plate
channels in N and N·mm (type 2) or volts (type 4 with FORCE_PLATFORM:CAL_MATRIX), PROCESSING
subject measurements in mm and kg, EVENT foot strikes and foot offs. Every file is written
atomically (``comfusion._shared.files.atomic_path``: a temporary file renamed into place, with
the umask's permissions) and carries nothing that varies between runs (no dates, no absolute
paths), so the same simulation gives the same bytes.

Units: SI in, the files' units out (mm, N·mm, V). Imports: ``simulation`` of the simulator (the
type it writes), ``comfusion._shared``; nothing imports this module but ``comfusion.sim``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.constants import GRAVITY
from .._shared.files import atomic_path
from ..errors import ComfusionError
from .simulation import Simulation

__all__ = [
    "TRUTH_CSV_COLUMNS",
    "output_paths",
    "read_truth_csv",
    "truth_vector",
    "write_c3d",
    "write_simulation",
    "write_truth_csv",
    "write_truth_json",
]

# Truth CSV columns, in order, with their meaning (also written into the JSON).
TRUTH_CSV_COLUMNS: dict[str, str] = {
    "time": "s since the first frame",
    "com_x": "true CoM, m, lab frame",
    "com_y": "true CoM, m",
    "com_z": "true CoM, m",
    "acc_x": "true CoM acceleration c_dd, m/s^2",
    "acc_y": "m/s^2",
    "acc_z": "m/s^2",
    "dL_x": "rate of the angular momentum about the CoM, N·m",
    "dL_y": "N·m",
    "dL_z": "N·m",
    "contact": "1 while some foot carries load",
    "wrench_complete": "1 while every loaded foot stands on a force plate",
    "frame": "C3D frame number (1-based)",
    "vel_x": "true CoM velocity, m/s",
    "vel_y": "m/s",
    "vel_z": "m/s",
    "L_x": "angular momentum about the CoM, kg·m^2/s",
    "L_y": "kg·m^2/s",
    "L_z": "kg·m^2/s",
    "grf_x": "total contact force on the subject (no noise), N",
    "grf_y": "N",
    "grf_z": "N",
    "tau_x": "total contact moment about the lab origin (no noise), N·m",
    "tau_y": "N·m",
    "tau_z": "N·m",
    "cop_x": "centre of pressure of the total, m (empty without contact)",
    "cop_y": "m",
    "cop_z": "m",
    "contact_left": "1 while the left foot carries load",
    "contact_right": "1 while the right foot carries load",
}

_INT, _FLOAT, _CHAR = 2, 4, -1  # ezc3d parameter type codes


_MAX_C3D_EVENTS = 255


def output_paths(out_path: str | Path) -> tuple[Path, Path, Path]:
    """``OUT.c3d``, ``OUT.truth.csv``, ``OUT.truth.json`` for ``out_path`` (``.c3d`` optional)."""
    out = Path(out_path)
    stem = out.with_suffix("") if out.suffix.lower() == ".c3d" else out
    return (
        stem.with_name(stem.name + ".c3d"),
        stem.with_name(stem.name + ".truth.csv"),
        stem.with_name(stem.name + ".truth.json"),
    )


def write_simulation(sim: Simulation, out_path: str | Path) -> list[Path]:
    """Write ``OUT.c3d``, ``OUT.truth.csv`` and ``OUT.truth.json`` for ``out_path`` (``OUT`` or
    ``OUT.c3d``); returns the three paths. Files are replaced atomically; the same simulation
    always gives the same bytes. Raises ComfusionError when a file cannot be written."""
    c3d_path, csv_path, json_path = output_paths(out_path)
    try:
        write_c3d(sim, c3d_path)
        write_truth_csv(sim, csv_path)
        write_truth_json(sim, json_path, c3d_path.name, csv_path.name)
    except OSError as error:
        raise ComfusionError(f"cannot write {out_path}: {error}") from None
    return [c3d_path, csv_path, json_path]


def _write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically."""
    with atomic_path(path, suffix=path.suffix) as temporary:
        temporary.write_text(text, encoding="utf-8", newline="")
    return path


def _parameter(c3d, group: str, name: str, value: Any, kind: int, description: str = "") -> None:
    """Set (or create) a parameter with an explicit C3D type."""
    parameters = c3d["parameters"]
    parameters.create_group_if_needed(group)
    if kind == _CHAR:
        stored: Any = [str(v) for v in (value if isinstance(value, list | tuple) else [value])]
    else:
        dtype = int if kind == _INT else float
        stored = np.atleast_1d(np.asarray(value, dtype=dtype))
    parameters[group][name] = {
        "type": kind,
        "description": description,
        "is_locked": False,
        "value": stored,
    }


def write_c3d(sim: Simulation, path: str | Path) -> Path:
    """Write the simulated trial as a C3D file (Vicon conventions, see the module docstring)."""
    import ezc3d  # deferred, as in the reader

    path = Path(path)
    c3d = ezc3d.c3d()
    _set_points(c3d, sim)
    _set_analogs(c3d, sim)
    _set_force_platforms(c3d, sim)
    _set_subject_and_events(c3d, sim)
    try:
        with atomic_path(path, suffix=path.suffix) as temporary:
            c3d.write(str(temporary))
        return path
    except (RuntimeError, OSError, ValueError, TypeError) as error:
        raise ComfusionError(f"cannot write {path}: {error}") from None


def _set_points(c3d, sim: Simulation) -> None:
    """Points: mm, float storage; gaps as zeros with residual -1 (what Vicon writes)."""
    cfg = sim.config
    n_frames = sim.n_frames
    labels = list(sim.marker_labels)
    points = np.ones((4, len(labels), n_frames))
    xyz = np.transpose(sim.markers, (2, 1, 0)) * 1000.0
    gap = np.isnan(xyz).any(axis=0)
    points[:3] = np.where(gap[None], 0.0, xyz)
    residual = np.full((1, len(labels), n_frames), max(cfg.marker_noise_m * 1000.0, 0.1))
    residual[0][gap] = -1.0
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([float(cfg.point_rate_hz)])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [""] * len(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = points
    c3d["data"]["meta_points"] = {
        "residuals": residual,
        "camera_masks": np.zeros((7, len(labels), n_frames), dtype=bool),
    }


def _set_analogs(c3d, sim: Simulation) -> None:
    """Analog channels: six per plate."""
    analog_labels, units, scales, descriptions, signals = [], [], [], [], []
    for plate in sim.plates:
        analog_labels += list(plate.channel_labels)
        units += list(plate.channel_units)
        scales += [float(v) for v in plate.channel_scale]
        descriptions += [f"Force Plate [{plate.index}]"] * 6
        signals.append(plate.signals.T)
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = np.array([float(sim.config.analog_rate_hz)])
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = analog_labels
    _parameter(c3d, "ANALOG", "DESCRIPTIONS", descriptions, _CHAR)
    _parameter(c3d, "ANALOG", "UNITS", units, _CHAR)
    _parameter(c3d, "ANALOG", "SCALE", scales, _FLOAT)
    _parameter(c3d, "ANALOG", "OFFSET", [0] * len(analog_labels), _INT)
    _parameter(c3d, "ANALOG", "GEN_SCALE", [1.0], _FLOAT)
    c3d["data"]["analogs"] = (
        np.concatenate(signals, axis=0)[None]
        if signals
        else np.zeros((1, 0, sim.n_frames * sim.ratio))
    )


def _set_force_platforms(c3d, sim: Simulation) -> None:
    """FORCE_PLATFORM: corners and origins in mm, channels, CAL_MATRIX for type 4."""
    count = len(sim.plates)
    corners = np.stack([p.corners.T * 1000.0 for p in sim.plates], axis=2)  # (3, 4, P) mm
    origins = np.stack([p.origin * 1000.0 for p in sim.plates], axis=1)  # (3, P) mm
    channels = np.arange(1, 6 * count + 1).reshape(count, 6).T  # (6, P), 1-based
    _parameter(c3d, "FORCE_PLATFORM", "USED", [count], _INT)
    _parameter(c3d, "FORCE_PLATFORM", "TYPE", [p.type for p in sim.plates], _INT)
    _parameter(c3d, "FORCE_PLATFORM", "ZERO", [1, 0], _INT)
    _parameter(c3d, "FORCE_PLATFORM", "CORNERS", corners, _FLOAT)
    _parameter(c3d, "FORCE_PLATFORM", "ORIGIN", origins, _FLOAT)
    _parameter(c3d, "FORCE_PLATFORM", "CHANNEL", channels, _INT)
    if any(p.calibration is not None for p in sim.plates):
        matrices = np.stack(
            [p.calibration if p.calibration is not None else np.eye(6) for p in sim.plates], axis=2
        )
        _parameter(c3d, "FORCE_PLATFORM", "CAL_MATRIX", matrices, _FLOAT)


def _set_subject_and_events(c3d, sim: Simulation) -> None:
    """Subject, measurements (Vicon units: mm, kg; rotations in rad), provenance, events."""
    from .. import __version__

    cfg = sim.config
    _parameter(c3d, "SUBJECTS", "USED", [1], _INT)
    _parameter(c3d, "SUBJECTS", "NAMES", [cfg.subject_name], _CHAR)
    _parameter(c3d, "SUBJECTS", "MARKER_SETS", ["PlugInGait"], _CHAR)
    _parameter(c3d, "SUBJECTS", "IS_STATIC", [0], _INT)
    _parameter(c3d, "SUBJECTS", "USES_PREFIXES", [0], _INT)
    for name, value in sim.processing.items():
        vicon = value if name == "Bodymass" or name.endswith("Rotation") else value * 1000.0
        _parameter(c3d, "PROCESSING", name, [vicon], _FLOAT)
    _parameter(c3d, "MANUFACTURER", "COMPANY", ["comfusion"], _CHAR)
    _parameter(c3d, "MANUFACTURER", "SOFTWARE", ["comfusion simulate"], _CHAR)
    _parameter(c3d, "MANUFACTURER", "VERSION_LABEL", [__version__], _CHAR)
    _parameter(c3d, "TRIAL", "CAMERA_RATE", [float(cfg.point_rate_hz)], _FLOAT)
    # A C3D parameter dimension is one byte: ezc3d cannot read back more than 255 events, so a
    # long trial keeps its first 255 in the C3D file (all of them stay in the truth JSON).
    for label, context, time in sim.events[:_MAX_C3D_EVENTS]:
        c3d.add_event([0.0, float(time)], context=context, label=label, subject=cfg.subject_name)


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else format(value, ".10g")


def write_truth_csv(sim: Simulation, path: str | Path) -> Path:
    """One row per point frame: time, true CoM, its acceleration, L_dot, the contact flags, then
    the further columns of TRUTH_CSV_COLUMNS (all at the frame instants, SI, lab frame)."""
    path = Path(path)
    at = sim.at_frames
    n = sim.n_frames
    contact = at(sim.contact)
    columns = [
        sim.point_time_s,
        *at(sim.com).T,
        *at(sim.com_acceleration).T,
        *at(sim.angular_momentum_rate).T,
        contact.any(axis=1).astype(int),
        at(sim.wrench_complete).astype(int),
        np.arange(1, n + 1),
        *at(sim.com_velocity).T,
        *at(sim.angular_momentum).T,
        *at(sim.force).T,
        *at(sim.moment).T,
        *at(sim.cop).T,
        contact[:, 0].astype(int),
        contact[:, 1].astype(int),
    ]
    integer = {"contact", "wrench_complete", "frame", "contact_left", "contact_right"}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    names = list(TRUTH_CSV_COLUMNS)
    writer.writerow(names)
    for i in range(n):
        writer.writerow(
            str(int(col[i])) if name in integer else _number(float(col[i]))
            for name, col in zip(names, columns, strict=True)
        )
    return _write_text(path, buffer.getvalue())


def _plain(value: Any) -> Any:
    """JSON-ready: arrays to nested lists of floats, NaN to None."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


_CONVENTIONS = {
    "lab_frame": "x forward (progression), y left, z up; floor and plate surfaces at z = 0",
    "units": "SI: m, s, kg, N, N·m (the C3D file holds mm, N·mm and volts as labs do)",
    "gravity_m_s2": GRAVITY,
    "segment_frames": (
        "Dumas 2007 SCS: X anterior, Y from the distal to the proximal joint centre, Z "
        "right (also for the left side); origin at the proximal joint centre (pelvis: LJC)"
    ),
    "inertia": "kg·m^2 about the segment CoM, in its SCS",
    "wrench": "f = m (c_dd + g), tau = m c x (c_dd + g) + L_dot about the lab origin",
}


def read_truth_csv(path: str | Path) -> dict[str, np.ndarray]:
    """The columns (n,) of a truth CSV by their :data:`TRUTH_CSV_COLUMNS` name, SI, lab frame;
    ``path`` is the CSV or the simulated trial's ``OUT.c3d`` beside it."""
    path = Path(path)
    if not path.name.endswith(".truth.csv"):
        path = path.with_suffix(".truth.csv")
    table = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(table[name], dtype=float) for name in table.dtype.names}


def truth_vector(columns: dict[str, np.ndarray], name: str) -> np.ndarray:
    """The (n, 3) vector ``name`` (``com``, ``vel``, ``acc``...) of :func:`read_truth_csv`'s
    columns, from its ``_x``, ``_y``, ``_z`` columns."""
    return np.column_stack([columns[f"{name}_{axis}"] for axis in "xyz"])


def write_truth_json(sim: Simulation, path: str | Path, c3d_name: str, csv_name: str) -> Path:
    """The settings (seed included), the true body, plates, events and checks, as JSON."""
    from .. import __version__

    path = Path(path)
    document = {
        "format": "comfusion simulation truth",
        "format_version": 1,
        "comfusion_version": __version__,
        "files": {"c3d": c3d_name, "truth_csv": csv_name},
        "config": asdict(sim.config),
        "conventions": _CONVENTIONS,
        "body": _body_document(sim),
        "processing_written": bool(sim.processing),
        "plates": [_plate_document(p) for p in sim.plates],
        "events": [{"label": a, "context": b, "time_s": c} for a, b, c in sim.events],
        "truth_csv_columns": TRUTH_CSV_COLUMNS,
        "diagnostics": sim.diagnostics,
    }
    text = json.dumps(_plain(document), indent=1, ensure_ascii=False, allow_nan=False) + "\n"
    return _write_text(path, text)


def _body_document(sim: Simulation) -> dict[str, Any]:
    """The true body: segments (true and table parameters), sites, measurements, sole."""
    body = sim.body
    return {
        "sex": body.sex,
        "mass_kg": body.mass_kg,
        "height_m": body.height_m,
        "segments": [
            {
                "name": s.name,
                "parent": s.parent,
                "proximal": s.proximal,
                "distal": s.distal,
                "length_m": s.length_m,
                "mass_kg": s.mass_kg,
                "com_scs_m": s.com_scs_m,
                "inertia_scs_kg_m2": s.inertia_scs_kg_m2,
                "table": {
                    "name": "dumas",
                    "mass_kg": s.table_mass_kg,
                    "com_scs_m": s.table_com_scs_m,
                    "inertia_scs_kg_m2": s.table_inertia_scs_kg_m2,
                },
            }
            for s in body.segments
        ],
        "sites_scs_m": {name: [seg, pos] for name, (seg, pos) in body.sites.items()},
        "measurements_si": body.measurements,
        "foot_sole_m": body.foot,
    }


def _plate_document(p) -> dict[str, Any]:
    """One plate's geometry and channels as written to the C3D file."""
    return {
        "index": p.index,
        "type": p.type,
        "corners_m": p.corners,
        "origin_m": p.origin,
        "calibration": p.calibration,
        "channel_labels": list(p.channel_labels),
        "channel_units": list(p.channel_units),
        "channel_scale": p.channel_scale,
    }
