"""HDF5 study files: one group per trial (named after the trial's stem), the contract's datasets
with their units, the provenance record as group attributes.

The whole file is written through a temporary copy and renamed into place, so an interrupted run
leaves the previous study intact.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from .._shared.files import atomic_path
from ..pipeline import Estimate
from .contract import HDF5_VECTORS, UNITS
from .provenance import provenance

__all__ = ["write_hdf5"]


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
    for key, values in (estimate.components or {}).items():
        group.create_dataset(key, data=values, compression="gzip", shuffle=True)
    if estimate.segment_com is not None:
        segments = group.create_dataset(
            "segment_com", data=estimate.segment_com, compression="gzip", shuffle=True
        )
        segments.attrs["units"] = "m"
        segments.attrs["segment_names"] = list(estimate.segment_names)
    for key, unit in UNITS.items():
        group[key].attrs["units"] = unit
    for key, value in record.items():
        if key != "units":
            group.attrs[key] = _attribute(value)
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
                _write_group(handle, estimate, provenance(estimate, fingerprint), name)
                names.append(name)
    return names
