"""Reading values out of ezc3d's parameter dictionary (``c3d["parameters"]``), defensively.

C3D parameters come in any type and shape, or not at all; these accessors return None, an empty
array or an empty list rather than raise, so that the reader decides what a missing value means.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["first_number", "number_array", "parameter_value", "point_labels", "strings"]


def parameter_value(params: dict, group: str, name: str):
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def number_array(params: dict, group: str, name: str) -> np.ndarray:
    """Parameter values as a float array (empty when absent or not numeric)."""
    value = parameter_value(params, group, name)
    try:
        return np.asarray(value if value is not None else [], dtype=float)
    except (TypeError, ValueError):
        return np.asarray([], dtype=float)


def first_number(params: dict, group: str, name: str) -> float | None:
    value = parameter_value(params, group, name)
    if value is None:
        return None
    array = np.asarray(value).ravel()
    if array.size == 0 or array.dtype.kind not in "fiu":
        return None
    number = float(array[0])
    return number if math.isfinite(number) else None


def strings(params: dict, group: str, name: str) -> list[str]:
    value = parameter_value(params, group, name)
    if value is None:
        return []
    if isinstance(value, str):
        return [value.strip()]
    return [str(v).strip() for v in value]


def point_labels(params: dict, n_points: int) -> list[str]:
    """POINT:LABELS, continued by LABELS2, LABELS3... as Vicon writes for > 255 points."""
    labels = strings(params, "POINT", "LABELS")
    suffix = 2
    while (
        len(labels) < n_points and parameter_value(params, "POINT", f"LABELS{suffix}") is not None
    ):
        labels += strings(params, "POINT", f"LABELS{suffix}")
        suffix += 1
    labels = labels[:n_points]
    labels += [f"point_{i + 1}" for i in range(len(labels), n_points)]
    return labels
