"""The summary numbers of one trial: CoM excursion per axis, mean progression speed, contact and
wrench-complete shares, the largest fused-minus-kin difference, and the recorded body mass.

Horizontal and vertical follow the trial's recorded vertical axis (+z when not recorded). Pure
numpy on a :class:`~comfusion.results.readers.TrialResult`; nothing here draws or writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...plates.vertical import VerticalAxis
from ...results.readers import TrialResult

__all__ = ["TrialSummary", "column_range", "horizontal_axes", "recorded_mass", "summarize_trial"]


@dataclass(frozen=True)
class TrialSummary:
    """The summary numbers of one trial.

    ``excursion_mm`` and ``max_fused_minus_kin_mm``: per lab axis (x, y, z), mm; ``speed_m_s``:
    norm of the fused CoM's mean horizontal velocity, m/s; ``duration_s``: time of the last frame
    minus the first; percentages of all frames. NaN where the data do not allow the number.
    ``vertical_axis``: the trial's vertical (recorded, or +z assumed). ``velocity_range_m_s``:
    max - min of the CoM velocity per axis, m/s (None when the result has no velocity);
    ``n_events``: the gait events of the result."""

    label: str
    frames: int
    duration_s: float
    excursion_mm: tuple[float, float, float]
    speed_m_s: float
    contact_pct: float
    wrench_complete_pct: float
    max_fused_minus_kin_mm: tuple[float, float, float]
    vertical_axis: VerticalAxis
    mass_kg: float | None
    velocity_range_m_s: tuple[float, float, float] | None = None
    n_events: int = 0


def recorded_mass(settings: dict) -> float | None:
    """The recorded body mass in kg, None when absent or not a positive number."""
    value = settings.get("mass_kg")
    try:
        mass = float(value) if value is not None else None
    except (TypeError, ValueError):
        return None
    return mass if mass is not None and math.isfinite(mass) and mass > 0 else None


def column_range(values: np.ndarray) -> np.ndarray:
    """max - min per column over finite values, NaN for an all-NaN column."""
    finite = np.isfinite(values)
    high = np.where(finite, values, -np.inf).max(axis=0)
    low = np.where(finite, values, np.inf).min(axis=0)
    return np.where(finite.any(axis=0), high - low, np.nan)


def _column_max(values: np.ndarray) -> np.ndarray:
    finite = np.isfinite(values)
    return np.where(finite.any(axis=0), np.where(finite, values, -np.inf).max(axis=0), np.nan)


def horizontal_axes(up: int) -> list[int]:
    """The two lab axes (indices) normal to the vertical axis ``up``, in order."""
    return [axis for axis in range(3) if axis != up]


def summarize_trial(trial: TrialResult) -> TrialSummary:
    """The summary numbers of one trial (see :class:`TrialSummary` for units and definitions).

    The mean horizontal velocity is the fused CoM's horizontal displacement between the first and
    the last frame where it is known, divided by the time between them (the mean of the velocity
    over that span); horizontal is the plane normal to the recorded vertical axis."""
    horizontal = trial.com[:, horizontal_axes(trial.vertical_axis.index)]
    velocity = trial.derived.get("velocity")
    known = np.flatnonzero(np.all(np.isfinite(horizontal), axis=1))
    speed = math.nan
    if len(known) >= 2 and trial.time[known[-1]] > trial.time[known[0]]:
        displacement = horizontal[known[-1]] - horizontal[known[0]]
        speed = float(np.linalg.norm(displacement) / (trial.time[known[-1]] - trial.time[known[0]]))
    return TrialSummary(
        label=trial.label,
        frames=len(trial.time),
        duration_s=float(trial.time[-1] - trial.time[0]),
        excursion_mm=tuple(float(v) for v in 1000.0 * column_range(trial.com)),
        speed_m_s=speed,
        contact_pct=100.0 * float(np.mean(trial.contact)),
        wrench_complete_pct=100.0 * float(np.mean(trial.wrench_complete)),
        max_fused_minus_kin_mm=tuple(
            float(v) for v in 1000.0 * _column_max(np.abs(trial.com - trial.kin))
        ),
        vertical_axis=trial.vertical_axis,
        mass_kg=recorded_mass(trial.settings or {}),
        velocity_range_m_s=None
        if velocity is None
        else tuple(float(v) for v in column_range(velocity)),
        n_events=len(trial.events),
    )
