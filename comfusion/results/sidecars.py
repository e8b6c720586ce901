"""The CSV sidecars of an output: its gait events (``<stem>.events.csv``) and its per-stride
summaries (``<stem>.strides.csv``), and reading the events back.

Names and columns are :mod:`.contract`'s (``EVENT_COLUMNS``, ``events_path``, ``strides_path``,
``STRIDE_QUANTITIES``); the strides come from ``comfusion.events.stride_summaries`` over the
estimate's own events, on the events' clock (the file's: frame ``f`` at ``(f - 1) / rate``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._shared.files import atomic_path
from ..events import capture_time, stride_summaries
from ..events.cycles import CYCLE_PERCENT
from ..pipeline import Estimate
from .contract import DECIMALS, EVENT_COLUMNS, STRIDE_QUANTITIES, events_path, strides_path

__all__ = [
    "events_csv_text",
    "events_source",
    "stride_curves_of",
    "strides_csv_text",
    "write_sidecar_tables",
]


def events_source(events) -> str | None:
    """The sources of ``events`` joined in their fixed order (``"plates+markers"``), None
    without events."""
    from ..events import SOURCES

    found = {e.source for e in events}
    return "+".join(s for s in SOURCES if s in found) or None


def events_csv_text(events) -> str:
    """The events table: ``EVENT_COLUMNS``, one row per event in time order."""
    rows = [",".join(EVENT_COLUMNS)]
    digits = DECIMALS["event_time"]
    for e in sorted(events, key=lambda e: (e.time_s, e.side, e.kind)):
        rows.append(f"{e.time_s:.{digits}f},{e.frame},{e.side},{e.kind},{e.source}")
    return "\n".join(rows) + "\n"


def stride_curves_of(estimate: Estimate) -> dict:
    """Per side with at least one complete stride: the ``StrideSummary`` of the estimate's
    curves (``STRIDE_QUANTITIES`` it carries), over its events."""
    if not estimate.events:
        return {}
    curves = {
        name: getattr(estimate, name)
        for name in STRIDE_QUANTITIES
        if getattr(estimate, name, None) is not None
    }
    time = capture_time(estimate.frame, estimate.point_rate_hz)
    summaries = stride_summaries(estimate.events, time, curves=curves)
    return {side: s for side, s in summaries.items() if s.complete("com") > 0}


def strides_csv_text(summaries: dict) -> str:
    """The strides table: ``side,percent`` then ``<quantity>_mean_<axis>`` and
    ``<quantity>_sd_<axis>`` per quantity, 101 rows per side (0-100 % of the cycle)."""
    if not summaries:
        return ""
    first = next(iter(summaries.values()))
    names = [n for n in STRIDE_QUANTITIES if n in first.mean]
    header = ["side", "percent"]
    for name in names:
        header += [f"{name}_{stat}_{axis}" for stat in ("mean", "sd") for axis in "xyz"]
    rows = [",".join(header)]
    for side, summary in summaries.items():
        blocks = [np.column_stack([summary.mean[n], summary.sd[n]]) for n in names]
        values = np.column_stack([CYCLE_PERCENT, *blocks])
        for line in values:
            cells = [f"{line[0]:g}"] + [f"{v:.6f}" for v in line[1:]]
            rows.append(",".join([side, *cells]).replace("nan", "NaN"))
    return "\n".join(rows) + "\n"


def write_sidecar_tables(estimate: Estimate, output: str | Path) -> list[Path]:
    """Write the events sidecar (when the estimate has events) and the strides sidecar (when
    a side has a complete stride) beside ``output``, atomically; returns the paths written."""
    written = []
    if estimate.events:
        path = events_path(output)
        with atomic_path(path) as temporary:
            temporary.write_text(events_csv_text(estimate.events))
        written.append(path)
    summaries = stride_curves_of(estimate)
    if summaries:
        path = strides_path(output)
        with atomic_path(path) as temporary:
            temporary.write_text(strides_csv_text(summaries))
        written.append(path)
    return written
