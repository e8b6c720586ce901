"""A copy of the source C3D trial with the fused and kinematic CoM added as points, for any C3D
viewer (Vicon Nexus, Mokka...) and any reader (ezc3d, the ``c3d`` package, MATLAB's btk...).

What the copy keeps and changes, and why:

- **Points are written as floats.** ezc3d always writes float data with a header scale of -1;
  the copy's ``POINT:SCALE`` is made ``-|file's scale|`` and the header's scale word is set to
  the same value, so that readers that check the two agree (the ``c3d`` package refuses a file
  where they differ) and residuals keep the file's resolution.
- **The new points** are named as Plug-in Gait users look for them (``CentreOfMass`` for the
  fused CoM, ``CentreOfMassKin`` for the kinematic one; ``Options.c3d_com_labels``), with the
  file's subject prefix where its labels use one (``Subject:CentreOfMass``), in the file's
  POINT:UNITS (converted with ``comfusion.io.units.LENGTH_UNITS``). A label the file already has
  (Vicon's own ``CentreOfMass``) is kept, and ours gets the suffix ``_comfusion`` (a warning).
- **Always in POINT:LABELS**: some readers list only LABELS (not LABELS2...). When LABELS is
  full (255) the new points take its last slots and the labels they displace move to the front
  of LABELS2, in order; every other point keeps its place.
- **Events**: ``events`` (objects with ``time_s``, ``frame``, ``side``, ``kind``; e.g.
  ``comfusion.events.GaitEvent``) replace the file's EVENT group (Vicon's convention: LABELS
  "Foot Strike"/"Foot Off", CONTEXTS "Left"/"Right", TIMES (minutes, seconds) since the
  capture's first frame) and fill the header's event block when they fit (18 or fewer); without
  events the file's own EVENT group is kept.
"""

from __future__ import annotations

import struct
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._shared.files import atomic_path
from ..errors import ComfusionError, DataWarning
from ..io.units import LENGTH_UNITS
from ..pipeline import Estimate

__all__ = ["C3D_EVENT_CONTEXTS", "C3D_EVENT_LABELS", "com_point_labels", "write_c3d_copy"]

# How Vicon Nexus names gait events in the EVENT group.
C3D_EVENT_LABELS = {"foot_strike": "Foot Strike", "foot_off": "Foot Off"}
C3D_EVENT_CONTEXTS = {"left": "Left", "right": "Right"}
_EVENT_DESCRIPTIONS = {
    "foot_strike": "The instant the heel strikes the ground",
    "foot_off": "The instant the toe leaves the ground",
}
_HEADER_EVENT_CODES = {"foot_strike": "FS", "foot_off": "FO"}
_MAX_LABELS_PER_PARAMETER = 255
_MAX_HEADER_EVENTS = 18
_COLLISION_SUFFIX = "_comfusion"
# Byte offsets in the 512-byte header (C3D user guide: words 7-8, 150-234).
_HEADER_SCALE = 12
_HEADER_EVENT_KEY = 298


def _subject_prefix(params: dict, labels: Sequence[str]) -> str:
    """The subject prefix of the file's labels (``"Subject:"``), or ``""``.

    From SUBJECTS:USES_PREFIXES and LABEL_PREFIXES when the file says so, else the prefix shared
    by most labels (Vicon writes ``Name:LASI`` with or without the SUBJECTS group)."""
    subjects = params.get("SUBJECTS", {})
    uses = subjects.get("USES_PREFIXES", {}).get("value", [0])
    prefixes = [str(p).strip() for p in subjects.get("LABEL_PREFIXES", {}).get("value", [])]
    prefixes = [p for p in prefixes if p]
    if len(uses) and int(uses[0]) == 1 and len(prefixes) == 1:
        return prefixes[0] if prefixes[0].endswith(":") else prefixes[0] + ":"
    heads = [label.split(":", 1)[0] + ":" for label in labels if ":" in label]
    if heads:
        common = max(set(heads), key=heads.count)
        if heads.count(common) * 2 > len(labels):
            return common
    return ""


def com_point_labels(options, existing: Sequence[str], prefix: str = "") -> tuple[str, str]:
    """The labels of the fused and kinematic CoM points: ``Options.c3d_com_labels`` with the
    subject prefix; a label the file already has gets the suffix ``_comfusion`` (warned)."""
    fused, kin = (prefix + name for name in options.c3d_com_label_pair())
    taken = {label.strip() for label in existing}
    chosen = []
    for label in (fused, kin):
        if label in taken:
            renamed = label + _COLLISION_SUFFIX
            warnings.warn(
                f"the trial already has a point {label!r} (the capture software's); the copy "
                f"keeps it and writes comfusion's as {renamed!r}",
                DataWarning,
                stacklevel=3,
            )
            label = renamed
        chosen.append(label)
    return chosen[0], chosen[1]


def _parameter_chunks(params: dict, stem: str) -> list[str]:
    """All values of POINT:STEM, STEM2, STEM3... in order."""
    values = list(params[stem]["value"]) if stem in params else []
    index = 2
    while f"{stem}{index}" in params:
        values += list(params[f"{stem}{index}"]["value"])
        index += 1
    return values


def _set_chunks(params: dict, stem: str, values: list[str]) -> None:
    """Write ``values`` as POINT:STEM, STEM2... of at most 255 entries each (as C3D requires)."""
    chunks = [
        values[i : i + _MAX_LABELS_PER_PARAMETER]
        for i in range(0, max(len(values), 1), _MAX_LABELS_PER_PARAMETER)
    ]
    index = 2
    while f"{stem}{index}" in params:  # drop the old continuation parameters
        if index > len(chunks):
            del params[f"{stem}{index}"]
        index += 1
    for k, chunk in enumerate(chunks):
        key = stem if k == 0 else f"{stem}{k + 1}"
        entry = params.get(key) or {"type": -1, "description": "", "is_locked": False}
        entry["value"] = list(chunk)
        params[key] = entry


def _insert_points(c3d, position: int, xyz: np.ndarray, residuals: np.ndarray) -> None:
    """Insert points (4, k, n) with residuals (1, k, n) at ``position`` of the data."""
    data = c3d["data"]
    data["points"] = np.insert(data["points"], [position] * xyz.shape[1], xyz, axis=1)
    meta = data["meta_points"]
    meta["residuals"] = np.insert(meta["residuals"], [position] * xyz.shape[1], residuals, axis=1)
    if "camera_masks" in meta and meta["camera_masks"].size:
        masks = np.zeros((meta["camera_masks"].shape[0], *xyz.shape[1:]), dtype=bool)
        meta["camera_masks"] = np.insert(
            meta["camera_masks"], [position] * xyz.shape[1], masks, axis=1
        )


def _length_unit(params: dict) -> tuple[str, float]:
    """POINT:UNITS and the file's units per metre (mm as the reader assumes when unknown)."""
    values = params.get("UNITS", {}).get("value", [])
    unit = str(values[0]).strip().lower() if len(values) else ""
    unit = unit if unit in LENGTH_UNITS else "mm"
    return unit, 1.0 / LENGTH_UNITS[unit]


def _event_times(events: Sequence) -> list[tuple[object, float]]:
    """(event, seconds since the capture's frame 1) in time order: ``time_s`` is already on that
    clock (``comfusion.events.GaitEvent``: frame f at (f - 1) / rate), Vicon's and the C3D
    header's."""
    timed = [(event, float(event.time_s)) for event in events]
    for event, _ in timed:
        if event.kind not in C3D_EVENT_LABELS or event.side not in C3D_EVENT_CONTEXTS:
            raise ComfusionError(
                f"cannot write the event {event.kind!r} on side {event.side!r} to a C3D file "
                f"(kinds: {', '.join(C3D_EVENT_LABELS)}; sides: {', '.join(C3D_EVENT_CONTEXTS)})"
            )
    return sorted(timed, key=lambda pair: pair[1])


def _set_event_group(c3d, timed: list[tuple[object, float]], subject: str) -> None:
    """Replace the EVENT group with ``timed`` events (Vicon's layout)."""

    def entry(value, kind):
        return {"type": kind, "description": "", "is_locked": False, "value": value}

    times = np.array([[s // 60 for _, s in timed], [s % 60 for _, s in timed]], dtype=float)
    kinds = [event.kind for event, _ in timed]
    c3d["parameters"]["EVENT"] = {
        "__METADATA__": {"DESCRIPTION": "", "IS_LOCKED": False},
        "USED": entry(np.array([len(timed)]), 2),
        "CONTEXTS": entry([C3D_EVENT_CONTEXTS[event.side] for event, _ in timed], -1),
        "LABELS": entry([C3D_EVENT_LABELS[k] for k in kinds], -1),
        "DESCRIPTIONS": entry([_EVENT_DESCRIPTIONS[k] for k in kinds], -1),
        "SUBJECTS": entry([subject] * len(timed), -1),
        "ICON_IDS": entry(np.array([1 if k == "foot_strike" else 2 for k in kinds]), 2),
        "GENERIC_FLAGS": entry(np.zeros(len(timed), dtype=int), 2),
        "TIMES": entry(times.reshape(2, len(timed)), 4),
    }


def _patch_header(path: Path, scale: float, timed: list[tuple[object, float]] | None) -> None:
    """Set the header's scale word (to POINT:SCALE) and, when given and they fit, its events."""
    with open(path, "r+b") as stream:
        stream.seek(_HEADER_SCALE)
        stream.write(struct.pack("<f", scale))
        if timed is None or len(timed) > _MAX_HEADER_EVENTS:
            return
        times = np.zeros(_MAX_HEADER_EVENTS, dtype="<f4")
        shown = np.zeros(_MAX_HEADER_EVENTS, dtype=np.uint8)
        labels = [b"    "] * _MAX_HEADER_EVENTS
        for k, (event, seconds) in enumerate(timed):
            times[k], shown[k] = seconds, 1
            code = event.side[0].upper() + _HEADER_EVENT_CODES[event.kind]
            labels[k] = code.ljust(4).encode("ascii")
        stream.seek(_HEADER_EVENT_KEY)
        stream.write(struct.pack("<HHH", 0x3039, len(timed), 0))
        stream.write(times.tobytes() + shown.tobytes() + b"\x00\x00" + b"".join(labels))


def _check_written(path: Path, c3d) -> None:
    """ezc3d reports no write error (a full disk leaves a short file): the data block must be
    all there, else OSError(ENOSPC-like) so that nothing is renamed into place."""
    import errno

    with open(path, "rb") as stream:
        header = stream.read(512)
    size = path.stat().st_size
    if len(header) < 20:
        raise OSError(errno.EIO, f"the C3D copy was cut short ({size} bytes written)", str(path))
    data_block = struct.unpack("<H", header[16:18])[0]
    points = c3d["data"]["points"]
    analogs = c3d["data"]["analogs"]
    expected = (data_block - 1) * 512 + 4 * (4 * points.shape[1] * points.shape[2] + analogs.size)
    if size < expected:
        raise OSError(
            errno.ENOSPC,
            f"the C3D copy was cut short, {size} of {expected} bytes written (is the disk full?)",
        )


def write_c3d_copy(estimate: Estimate, destination: str | Path, events: Sequence = ()) -> None:
    """A copy of the source trial with the fused and kinematic CoM added as points (labels from
    ``estimate.options.c3d_com_labels``, in the file's POINT:UNITS; missing frames as invalid
    points), and ``events`` (gait events: ``time_s`` s on the file's clock, frame f at
    (f - 1) / rate, ``side``
    "left"/"right", ``kind`` "foot_strike"/"foot_off") replacing the file's own when given.
    Written atomically; readable by ezc3d and the ``c3d`` package."""
    import ezc3d

    c3d = ezc3d.c3d(str(estimate.path))
    params = c3d["parameters"]["POINT"]
    labels = [str(label) for label in _parameter_chunks(params, "LABELS")]
    descriptions = [str(d) for d in _parameter_chunks(params, "DESCRIPTIONS")]
    descriptions += [""] * (len(labels) - len(descriptions))
    unit, per_metre = _length_unit(params)
    prefix = _subject_prefix(c3d["parameters"], labels)
    new_labels = com_point_labels(estimate.options, labels, prefix)
    n_frames = c3d["data"]["points"].shape[2]
    xyz = np.ones((4, 2, n_frames))
    residuals = np.zeros((1, 2, n_frames))
    for k, values in enumerate((estimate.com, estimate.kin)):
        position = values[:n_frames].T * per_metre
        missing = ~np.all(np.isfinite(position), axis=0)
        xyz[:3, k] = np.where(missing, 0.0, position)
        residuals[0, k] = np.where(missing, -1.0, 0.0)
    # in POINT:LABELS even when it is full: the displaced labels open LABELS2
    at = min(len(params["LABELS"]["value"]), _MAX_LABELS_PER_PARAMETER - len(new_labels))
    _insert_points(c3d, at, xyz, residuals)
    new_descriptions = [
        f"comfusion: fused centre of mass ({unit}, lab frame)",
        f"comfusion: kinematic centre of mass ({unit}, lab frame)",
    ]
    _set_chunks(params, "LABELS", labels[:at] + list(new_labels) + labels[at:])
    _set_chunks(params, "DESCRIPTIONS", descriptions[:at] + new_descriptions + descriptions[at:])
    params["USED"]["value"] = np.array([c3d["data"]["points"].shape[1]])
    file_scale = float(params["SCALE"]["value"][0]) if "SCALE" in params else -1.0
    scale = -abs(file_scale) if file_scale else -1.0
    params["SCALE"]["value"] = np.array([scale])
    timed = None
    if events:
        timed = _event_times(events)
        names = c3d["parameters"].get("SUBJECTS", {}).get("NAMES", {}).get("value", [])
        _set_event_group(c3d, timed, str(names[0]).strip() if len(names) else prefix.rstrip(":"))
    with atomic_path(Path(destination), suffix=".tmp.c3d") as temporary:
        try:
            c3d.write(str(temporary))
        except (ValueError, TypeError, RuntimeError) as error:  # ezc3d refuses the layout
            raise ComfusionError(f"cannot write a C3D copy of this file: {error}") from None
        _check_written(temporary, c3d)
        _patch_header(temporary, scale, timed)
