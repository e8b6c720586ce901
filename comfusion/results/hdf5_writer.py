"""HDF5 study files: one group per trial (named after the trial's stem), the contract's datasets
with their units, the provenance record as group attributes, and what tells whether a group is
current (settings fingerprint, the source's mtime and SHA-256).

The file is built in memory (HDF5 on a Python buffer) and written through a temporary file that
is renamed into place: a full disk is then an ordinary OSError from a Python write (HDF5's own
I/O on a full disk crashed the process), an interrupted run leaves the previous study intact,
and writers of one study take turns under a lock file beside it (no batch loses the groups
of another).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path

import numpy as np

from .._shared.files import atomic_path, file_lock
from ..errors import ComfusionError
from ..pipeline import Estimate
from .contract import (
    CALIBRATED_VECTORS,
    EVENT_COLUMNS,
    HDF5_FRESHNESS,
    HDF5_VECTORS,
    RECONSTRUCTED_COLUMN,
    UNITS,
    derived_columns,
)
from .csv_writer import reconstructed_flags
from .provenance import provenance
from .sidecars import stride_curves_of

__all__ = ["current_groups", "write_hdf5"]


def _attribute(value):
    """A provenance value as HDF5 can store it (None as "", lists as lines, dicts as JSON)."""
    if value is None:
        return ""
    if isinstance(value, (list, tuple)):
        return "\n".join(str(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value)
    return value


def _write_group(handle, estimate: Estimate, record: dict, name: str) -> None:
    group = handle.require_group(name)
    for key in list(group.keys()):
        del group[key]
    group.create_dataset("frame", data=estimate.frame.astype(np.int64))
    for key in HDF5_VECTORS:
        group.create_dataset(key, data=getattr(estimate, key), compression="gzip", shuffle=True)
    group.create_dataset("contact", data=estimate.contact.astype(np.int8))
    group.create_dataset("wrench_complete", data=estimate.wrench_complete.astype(np.int8))
    group.create_dataset(RECONSTRUCTED_COLUMN, data=reconstructed_flags(estimate))
    for key in CALIBRATED_VECTORS:
        if getattr(estimate, key) is not None:
            values = getattr(estimate, key)
            group.create_dataset(key, data=values, compression="gzip", shuffle=True)
    for key, values in (estimate.components or {}).items():
        group.create_dataset(key, data=values, compression="gzip", shuffle=True)
    if estimate.segment_com is not None:
        segments = group.create_dataset(
            "segment_com", data=estimate.segment_com, compression="gzip", shuffle=True
        )
        segments.attrs["units"] = "m"
        segments.attrs["segment_names"] = list(estimate.segment_names)
    for key, _, _ in derived_columns(estimate):
        group.create_dataset(key, data=getattr(estimate, key), compression="gzip", shuffle=True)
    for key, unit in UNITS.items():
        if key in group:
            group[key].attrs["units"] = unit
    _write_events(group, estimate.events)
    _write_strides(group, stride_curves_of(estimate))
    for key, value in record.items():
        if key != "units":
            group.attrs[key] = _attribute(value)
    group.attrs["units"] = "frame 1; time s; com kin cp cop kin_cal m; acc m/s^2; grf N"
    group.attrs["source_mtime_ns"] = _mtime_ns(estimate.path)


def _write_events(group, events) -> None:
    """The ``events/`` group: ``time_s`` (s, file clock), ``frame``, and the strings ``side``,
    ``kind``, ``source`` (variable-length UTF-8), one entry per event in time order."""
    import h5py

    events = sorted(events, key=lambda e: (e.time_s, e.side, e.kind))
    target = group.create_group("events")
    target.create_dataset("time_s", data=np.array([e.time_s for e in events], dtype=float))
    target["time_s"].attrs["units"] = "s"
    target.create_dataset("frame", data=np.array([e.frame for e in events], dtype=np.int64))
    text = h5py.string_dtype("utf-8")
    for name in EVENT_COLUMNS[2:]:
        target.create_dataset(name, data=[getattr(e, name) for e in events], dtype=text)


def _write_strides(group, summaries: dict) -> None:
    """``strides/<side>/``: ``<quantity>_mean`` and ``<quantity>_sd`` (101, 3) over the gait
    cycle, ``percent`` (101,) and ``n_strides`` (the complete strides averaged)."""
    if not summaries:
        return
    target = group.create_group("strides")
    for side, summary in summaries.items():
        sub = target.create_group(side)
        sub.create_dataset("percent", data=summary.percent)
        sub.create_dataset("n_strides", data=summary.complete("com"))
        for name in summary.mean:
            for stat, values in (("mean", summary.mean[name]), ("sd", summary.sd[name])):
                sub.create_dataset(f"{name}_{stat}", data=values)
                sub[f"{name}_{stat}"].attrs["units"] = UNITS[name]


def _mtime_ns(path) -> int:
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return -1


def current_groups(study: str | Path) -> dict[str, dict]:
    """The freshness attributes (``HDF5_FRESHNESS``: fingerprint, source_sha256,
    source_mtime_ns) of every group of ``study``, by source path; empty when there is no
    readable study."""
    study = Path(study)
    if not study.is_file():
        return {}
    import h5py

    try:
        with h5py.File(study, "r") as handle:
            return {
                str(group.attrs.get("source", "")): {
                    key: group.attrs.get(key) for key in HDF5_FRESHNESS
                }
                for group in handle.values()
                if isinstance(group, h5py.Group)
            }
    except OSError:  # not an HDF5 file (yet): it will be replaced
        return {}


def _group_name(handle, estimate: Estimate) -> str:
    """The trial's stem; a different trial with the same stem gets a numbered suffix."""
    stem = Path(estimate.path).stem
    name, n = stem, 1
    while name in handle and handle[name].attrs.get("source", "") != str(estimate.path):
        n += 1
        name = f"{stem}_{n}"
    return name


def write_hdf5(
    estimates: list[tuple[Estimate, str | None]],
    destination: str | Path,
    *,
    fresh: bool = False,
    on_wait=None,
) -> list[str]:
    """Write (estimate, fingerprint) pairs as groups of one HDF5 file, atomically.

    An existing file is read and extended (groups of the same trial are replaced) unless
    ``fresh``; the read-modify-write holds the study's lock (``.<name>.lock`` beside it;
    ``on_wait()`` is called when another writer holds it). Returns the group names. A full
    disk raises OSError and leaves the previous file as it was."""
    import h5py

    destination = Path(destination)
    names = []
    # a study is read, extended and replaced: writers take turns (a fresh file just replaces)
    lock = contextlib.nullcontext() if fresh else file_lock(destination, on_wait=on_wait)
    with lock:
        image = io.BytesIO()
        if destination.exists() and not fresh:
            image.write(destination.read_bytes())
        mode = "r+" if image.tell() else "w"
        image.seek(0)
        try:
            handle = h5py.File(image, mode)
        except OSError as error:
            raise ComfusionError(f"{destination}: not an HDF5 file ({error})") from None
        with handle:
            for estimate, fingerprint in estimates:
                name = _group_name(handle, estimate)
                _write_group(handle, estimate, provenance(estimate, fingerprint), name)
                names.append(name)
        with atomic_path(destination, suffix=".h5.part") as temporary, open(temporary, "wb") as out:
            out.write(image.getbuffer())
    return names
