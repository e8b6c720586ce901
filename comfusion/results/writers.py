"""One trial's result in the format asked for, with its provenance: the writers' front door."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..errors import ComfusionError
from ..pipeline import Estimate
from .c3d_writer import write_c3d_copy
from .contract import FORMATS
from .csv_writer import write_csv
from .hdf5_writer import write_hdf5
from .provenance import provenance, write_sidecar
from .sidecars import write_sidecar_tables

__all__ = ["write_estimate"]


def write_estimate(
    estimate: Estimate, output: str | Path | None, fmt: str, fingerprint: str, events=None
):
    """Write one trial's result in ``fmt`` (csv, hdf5 or c3d) to ``output`` (None: the CSV to
    stdout), with its provenance record (a sidecar for csv and c3d, attributes for hdf5). The
    CSV gets its events and strides sidecars (``write_sidecar_tables``), the HDF5 group its
    events and strides groups, the C3D copy its events: ``events`` (GaitEvents) when given,
    else the estimate's own — in the C3D copy only when the file has no EVENT section of its
    own, which is kept as it is (with its non-gait events: Start, Take-Off, General...)."""
    if output is None:
        write_csv(estimate, "-")
        return
    output = Path(output)
    copy_events = estimate.events if not estimate.file_events else ()
    if events is not None:
        estimate = replace(estimate, events=tuple(events))
        copy_events = estimate.events
    if fmt == "csv":
        write_csv(estimate, output)
        write_sidecar_tables(estimate, output)
    elif fmt == "c3d":
        write_c3d_copy(estimate, output, events=copy_events)
    elif fmt == "hdf5":
        write_hdf5([(estimate, fingerprint)], output, fresh=True)
        return
    else:
        raise ComfusionError(f"unknown output format {fmt!r} (choose from {', '.join(FORMATS)})")
    write_sidecar(output, provenance(estimate, fingerprint))
