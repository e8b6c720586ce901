"""Write small synthetic C3D files with ezc3d for tests (points in file units, analogs scaled)."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np


def write_c3d(
    path: Path,
    *,
    point_rate: float = 100.0,
    labels: list[str] | None = None,
    points: np.ndarray | None = None,
    point_units: str = "mm",
    analog_rate: float = 1000.0,
    analog_labels: list[str] | None = None,
    analogs: np.ndarray | None = None,
    analog_units: list[str] | None = None,
    force_platform: dict | None = None,
    processing: dict | None = None,
    n_frames: int = 20,
    residuals: np.ndarray | None = None,
    extra: dict | None = None,
) -> Path:
    """Write a C3D file. ``points`` is (n_frames, n_points, 3) in ``point_units`` (NaN = gap);
    ``analogs`` is (n_channels, n_samples); ``force_platform`` maps FORCE_PLATFORM parameter names
    to values (numpy arrays in C3D dimension order); ``residuals`` (1, n_points, n_frames) defaults
    to -1 where a point is NaN; ``extra`` maps (group, name) to any other parameter."""
    c3d = ezc3d.c3d()
    labels = labels if labels is not None else ["M1"]
    if points is None:
        points = np.tile(np.arange(1.0, 4.0), (n_frames, len(labels), 1)) * 100
    n_frames = points.shape[0]
    c3d["parameters"]["POINT"]["RATE"]["value"] = [point_rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [point_units]
    data = np.ones((4, len(labels), n_frames))
    data[:3] = np.transpose(np.nan_to_num(points, nan=0.0), (2, 1, 0))
    c3d["data"]["points"] = data
    if residuals is None:
        residuals = np.where(np.isnan(points).any(axis=2), -1.0, 0.5).T[np.newaxis]
    c3d["data"]["meta_points"]["residuals"] = residuals
    if analogs is not None:
        c3d["parameters"]["ANALOG"]["RATE"]["value"] = [analog_rate]
        names = analog_labels or [f"ch{i + 1}" for i in range(analogs.shape[0])]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(names)
        if analog_units is not None:
            c3d["parameters"]["ANALOG"]["UNITS"]["value"] = list(analog_units)
        c3d["data"]["analogs"] = analogs[np.newaxis].astype(float)
    if force_platform:
        group = c3d["parameters"]["FORCE_PLATFORM"]
        for name, value in force_platform.items():
            if name in group:
                group[name]["value"] = value
            else:
                c3d.add_parameter("FORCE_PLATFORM", name, value)
    for name, value in (processing or {}).items():
        c3d.add_parameter("PROCESSING", name, [float(value)])
    for (group, name), value in (extra or {}).items():
        c3d.add_parameter(group, name, value)
    c3d.write(str(path))
    return Path(path)


def patch_parameter(path: Path, group: str, name: str, values: list[float]) -> None:
    """Overwrite the values of an existing numeric parameter in place (same type and count)."""
    import struct

    from comfusion.io.layout import parameter_records

    data = bytearray(Path(path).read_bytes())
    start = (data[0] - 1) * 512
    section = bytes(data[start : start + data[start + 2] * 512])
    records = list(parameter_records(section, "<", start))
    group_ids = {-r.group_id: r.name.upper() for r in records if r.group_id < 0}
    for record in records:
        in_group = record.group_id > 0 and group_ids.get(record.group_id) == group.upper()
        if in_group and record.name.upper() == name.upper():
            fmt = {4: "f", 2: "h", 1: "b"}[record.data_type]
            struct.pack_into("<" + fmt * len(values), data, record.data_offset, *values)
            Path(path).write_bytes(bytes(data))
            return
    raise KeyError(f"{group}:{name}")
