"""The lab's vertical axis: from gravity (the mean ground reaction under load) and from the
markers (a person's longest extent, feet at the bottom), and whether the two agree.

``VerticalAxis`` is carried as an object from the plates to the writers (its ``label``, e.g.
``+z``, is only for people and files).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["VerticalAxis", "markers_vertical", "vertical_axis", "verticals_disagree"]

# The markers tell the vertical when, in most frames, their spread along one direction (the body's
# long axis) is at least this many times the next largest (a person standing or walking: about
# 3-10 in variance), and that direction lies within this angle of a lab axis.
_ELONGATION = 2.0
_AXIS_COSINE = 0.8
# Frames the markers' direction is taken from (evenly spaced over the trial).
_SAMPLED_FRAMES = 200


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


def markers_vertical(
    points: np.ndarray, feet: list[np.ndarray] | None = None
) -> VerticalAxis | None:
    """The lab axis along the person's long axis, from the markers alone (None when they cannot
    tell: too few markers, or no dominant direction near a lab axis).

    ``points`` (n, k, 3) m, NaN gaps. In each sampled frame with at least four markers the
    direction of largest spread is the body's long axis; the lab axis it lies closest to in most
    frames is the vertical's axis (geometry, not labels). Up is the side away from the feet
    (``feet``: per foot (n, j, 3) m, e.g. ``masks.foot_markers``); without foot markers the sign
    is not known and ``+`` is assumed (``detected`` False). ``tilt_deg`` is the median angle
    between the body's long axis and that lab axis."""
    n = points.shape[0]
    frames = np.unique(np.linspace(0, n - 1, min(n, _SAMPLED_FRAMES)).round().astype(int))
    directions = []
    for frame in frames:
        cloud = points[frame][np.all(np.isfinite(points[frame]), axis=1)]
        if len(cloud) < 4:
            continue
        values, vectors = np.linalg.eigh(np.cov(cloud.T))
        if values[2] >= _ELONGATION * max(values[1], 1e-12):
            directions.append(np.abs(vectors[:, 2]))
    if len(directions) < max(1, len(frames) // 2):
        return None
    median = np.median(np.array(directions), axis=0)
    index = int(np.argmax(median))
    if median[index] < _AXIS_COSINE:
        return None
    tilt = math.degrees(math.acos(min(1.0, float(median[index]))))
    sign, known = 1, False
    foot = np.concatenate([f[..., index].ravel() for f in feet]) if feet else np.array([])
    if np.isfinite(foot).any():
        with np.errstate(invalid="ignore"):
            body = np.nanmedian(points[..., index])
        sign, known = (1 if body > np.nanmedian(foot) else -1), True
    return VerticalAxis(index, sign, known, tilt)


def verticals_disagree(plates: VerticalAxis, markers: VerticalAxis | None) -> bool:
    """The gravity the plates detected and the markers' long axis point along different lab axes
    (or opposite ways, when the markers know their sign)."""
    if markers is None or not plates.detected:
        return False
    if plates.index != markers.index:
        return True
    return markers.detected and plates.sign != markers.sign
