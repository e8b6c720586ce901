"""The CSV of the output contract: one row per point frame, the contract's columns in order, then
the optional columns (filtered contributions, segment CoMs).

Written in one formatting pass (several times faster than pandas, and without its import);
``estimate_table`` gives the same columns as a pandas DataFrame.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .._shared.files import atomic_path
from ..pipeline import Estimate
from .contract import CALIBRATED_VECTORS, DECIMALS, RECONSTRUCTED_COLUMN, VECTORS, derived_columns

__all__ = ["csv_text", "estimate_columns", "estimate_table", "reconstructed_flags", "write_csv"]


def estimate_columns(estimate: Estimate) -> list[tuple[str, np.ndarray, int | None]]:
    """(name, values, decimals) of every output column in contract order (decimals None for
    integers), then the derived outputs (velocity, XCoM, margins, inclination), the filtered
    contributions and segment CoMs when they were computed."""
    columns: list[tuple[str, np.ndarray, int | None]] = [
        ("frame", estimate.frame.astype(np.int64), None),
        ("time", np.asarray(estimate.time, dtype=float), DECIMALS["time"]),
    ]
    for name in VECTORS:
        values = getattr(estimate, name)
        for axis, column in zip("xyz", values.T, strict=True):
            columns.append((f"{name}_{axis}", column, DECIMALS[name]))
    columns.append(("contact", estimate.contact.astype(np.int8), None))
    columns.append(("wrench_complete", estimate.wrench_complete.astype(np.int8), None))
    columns.append((RECONSTRUCTED_COLUMN, reconstructed_flags(estimate), None))
    for name in CALIBRATED_VECTORS:
        values = getattr(estimate, name)
        if values is not None:
            for axis, column in zip("xyz", values.T, strict=True):
                columns.append((f"{name}_{axis}", column, DECIMALS[name]))
    for name, _, names in derived_columns(estimate):
        values = getattr(estimate, name)
        for k, column in enumerate(names):
            columns.append((column, values[:, k], DECIMALS[name]))
    for name, values in (estimate.components or {}).items():
        for axis, column in zip("xyz", values.T, strict=True):
            columns.append((f"{name}_{axis}", column, DECIMALS["part"]))
    if estimate.segment_com is not None:
        for k, name in enumerate(estimate.segment_names):
            for axis in range(3):
                values = estimate.segment_com[:, k, axis]
                columns.append((f"seg_{name}_{'xyz'[axis]}", values, DECIMALS["com"]))
    return columns


def reconstructed_flags(estimate: Estimate) -> np.ndarray:
    """(n,) int8: 1 on frames whose kin holds a marker not measured there (0 when unknown)."""
    flags = estimate.reconstructed
    return np.zeros(estimate.n_frames, np.int8) if flags is None else flags.astype(np.int8)


def estimate_table(estimate: Estimate):
    """The estimate as a pandas DataFrame with the CSV's columns in order, values rounded as
    the CSV writes them."""
    import pandas as pd

    return pd.DataFrame(
        {
            name: values if decimals is None else np.round(values, decimals)
            for name, values, decimals in estimate_columns(estimate)
        }
    )


def csv_text(estimate: Estimate) -> str:
    """The CSV as text: fixed decimals per quantity, NaN as ``NaN``."""
    columns = estimate_columns(estimate)
    header = ",".join(name for name, _, _ in columns)
    row = ",".join("%d" if decimals is None else f"%.{decimals}f" for _, _, decimals in columns)
    data = np.column_stack([values.astype(float) for _, values, _ in columns])
    rows = [row % tuple(line) for line in data.tolist()]  # "%d" takes the integral floats
    # "%f" writes nan (and -nan); digits never contain those letters
    text = "\n".join(rows).replace("-nan", "NaN").replace("nan", "NaN")
    return header + "\n" + text + ("\n" if rows else "")


def write_csv(estimate: Estimate, destination: str | Path) -> None:
    """Write the CSV of the output contract to ``destination`` (atomically) or ``-`` (stdout).

    Positions in m with 6 decimals (1 µm), accelerations with 5, forces with 3; NaN is written as
    ``NaN`` (pandas, MATLAB's readtable and R read it as missing)."""
    text = csv_text(estimate)
    if str(destination) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    with atomic_path(Path(destination)) as temporary:
        temporary.write_text(text)
