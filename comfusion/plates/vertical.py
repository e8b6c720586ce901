"""The lab's vertical axis, detected from gravity: the mean ground reaction under load.

``VerticalAxis`` is carried as an object from the plates to the writers (its ``label``, e.g.
``+z``, is only for people and files).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["VerticalAxis", "vertical_axis"]


@dataclass(frozen=True)
class VerticalAxis:
    """The lab's vertical, detected from gravity (the mean ground reaction under load)."""

    index: int  # 0, 1, 2 for x, y, z
    sign: int  # +1 or -1
    detected: bool  # False when there was no load to detect it from (then +z is assumed)
    tilt_deg: float  # angle between the mean reaction and the chosen axis

    @property
    def unit(self) -> np.ndarray:
        """(3,) unit vector pointing up."""
        axis = np.zeros(3)
        axis[self.index] = self.sign
        return axis

    @property
    def label(self) -> str:
        """``+z``, ``-y``, ..."""
        return ("+" if self.sign > 0 else "-") + "xyz"[self.index]

    @classmethod
    def from_label(cls, label: str) -> VerticalAxis | None:
        """The axis a recorded label (``+z``, ``-y``, ``z``; any case, blanks ignored) names, as
        read back from a result file (``detected`` True: it was recorded); None when the label is
        not such a name."""
        text = str(label).strip().lower()
        sign = -1 if text.startswith("-") else 1
        name = text.lstrip("+-")
        if len(text) - len(name) > 1 or name not in ("x", "y", "z"):
            return None
        return cls("xyz".index(name), sign, True, float("nan"))


def vertical_axis(force: np.ndarray | None, min_load_n: float = 100.0) -> VerticalAxis:
    """Detect the lab's vertical from the mean ground reaction over loaded samples.

    ``force`` (n, 3) N, total reaction on the subject. The up axis is the lab axis closest to the
    mean reaction (gravity is balanced by it on average). With no load, +z is assumed.
    """
    if force is None or len(force) == 0:
        return VerticalAxis(2, 1, False, float("nan"))
    with np.errstate(invalid="ignore"):
        loaded = np.linalg.norm(force, axis=1) >= min_load_n
    if not np.any(loaded):
        return VerticalAxis(2, 1, False, float("nan"))
    mean = np.nanmean(force[loaded], axis=0)
    index = int(np.argmax(np.abs(mean)))
    sign = 1 if mean[index] > 0 else -1
    tilt = math.degrees(math.acos(min(1.0, abs(mean[index]) / np.linalg.norm(mean))))
    return VerticalAxis(index, sign, True, tilt)
