"""The trial's contact wrench at the point rate: every plate zeroed, computed, summed at the lab
origin and resampled to the marker frames, with its vertical axis and validity.

Input: a read ``Trial`` (channels in SI at the analog rate). Output: :class:`PlateSignals`, SI,
lab frame, one row per point frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from ..io.trial import Trial
from .resample import resample_to_points
from .vertical import VerticalAxis, vertical_axis
from .wrench import PlateWrench, cop_on_loaded_plates, plate_wrench
from .zeroing import saturated_samples, zero_plate

__all__ = ["PlateSignals", "parse_zero_window", "plate_signals"]


@dataclass(frozen=True)
class PlateSignals:
    """The contact wrench at the point rate, lab frame."""

    force: np.ndarray  # (n, 3) N on the subject
    moment: np.ndarray  # (n, 3) N·m about the lab origin
    cop: np.ndarray  # (n, 3) m, NaN without load
    up: VerticalAxis
    zeroing: tuple[str, ...]  # how each plate was zeroed
    plate_corners: tuple[np.ndarray, ...]
    valid: np.ndarray  # (n,) bool: finite, unsaturated analog data

    @property
    def never_unloaded(self) -> bool:
        """Some plate could not be zeroed: it carries load on every sample (treadmill, standing)."""
        return any("never unloaded" in how for how in self.zeroing)


def parse_zero_window(zero: str) -> tuple[float, float] | None:
    """``--zero`` as a window (start, end) in s; None for ``auto`` and ``off``."""
    if zero in ("auto", "off"):
        return None
    try:
        start, end = (float(v) for v in zero.split(":"))
    except ValueError:
        raise ComfusionError(
            f"--zero {zero!r}: expected auto, off or START:END in seconds"
        ) from None
    if not end > start:
        raise ComfusionError(f"--zero {zero!r}: END must be after START")
    return start, end


def plate_signals(trial: Trial, zero: str = "auto") -> PlateSignals:
    """Zero the plates (``auto``: from detected unloaded periods; ``off``; or ``START:END`` s),
    compute each plate's wrench, sum at the lab origin and resample to the point rate."""
    if trial.plate_error:
        raise ComfusionError(f"the force plates cannot be used: {trial.plate_error}")
    if not trial.plates:
        raise ComfusionError("the trial has no force plates (use --method kinematic)")
    window = parse_zero_window(zero)
    wrenches: list[PlateWrench] = []
    how = []
    saturated = np.zeros(trial.n_analog_samples, dtype=bool)
    for plate in trial.plates:
        offsets = None
        if zero != "off":
            offsets, reason = zero_plate(plate, trial.analog_rate_hz, window)
            how.append(f"plate {plate.index}: {reason}")
        saturated |= saturated_samples(plate.signals, trial.analog_rate_hz)
        wrenches.append(plate_wrench(plate, offsets=offsets))
    force_a = sum(w.force for w in wrenches)
    moment_a = sum(w.moment_at_origin for w in wrenches)
    up = vertical_axis(force_a)
    loads_a = np.stack([w.force @ up.unit for w in wrenches], axis=1)
    stacked = np.concatenate([force_a, moment_a, loads_a], axis=1)
    stacked[saturated] = np.nan
    resampled = resample_to_points(
        stacked, trial.analog_rate_hz, trial.point_rate_hz, trial.n_frames
    )
    force, moment, loads = resampled[:, :3], resampled[:, 3:6], resampled[:, 6:]
    heights = np.array([w.centre @ up.unit for w in wrenches])
    cop = cop_on_loaded_plates(force, moment, loads, heights, up.unit)
    valid = np.all(np.isfinite(force), axis=1) & np.all(np.isfinite(moment), axis=1)
    return PlateSignals(
        force=force,
        moment=moment,
        cop=cop,
        up=up,
        zeroing=tuple(how),
        plate_corners=tuple(p.corners for p in trial.plates),
        valid=valid,
    )
