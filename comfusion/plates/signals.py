"""The trial's contact wrench at the point rate: every usable plate zeroed, computed, summed at
the lab origin and resampled to the marker frames, with its vertical axis and validity.

A plate whose description or reading is impossible (:mod:`.plausibility`) is left out, and named;
samples no person can produce are invalid, like saturated ones.

Input: a read ``Trial`` (channels in SI at the analog rate). Output: :class:`PlateSignals`, SI,
lab frame, one row per point frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from ..io.trial import Trial
from .masks import foot_markers
from .plausibility import implausible_samples, markers_box, plate_geometry_problem
from .resample import resample_to_points
from .vertical import VerticalAxis, markers_vertical, vertical_axis, verticals_disagree
from .wrench import PlateWrench, cop_on_loaded_plates, plate_wrench
from .zeroing import saturated_samples, zero_plate

__all__ = ["PlateSignals", "parse_zero_window", "plate_signals", "usable_plate_signals"]


@dataclass(frozen=True)
class PlateSignals:
    """The contact wrench at the point rate, lab frame."""

    force: np.ndarray  # (n, 3) N on the subject
    moment: np.ndarray  # (n, 3) N·m about the lab origin
    cop: np.ndarray  # (n, 3) m, NaN without load
    up: VerticalAxis
    zeroing: tuple[str, ...]  # how each plate was zeroed
    plate_corners: tuple[np.ndarray, ...]  # of the plates used
    valid: np.ndarray  # (n,) bool: finite, unsaturated, possible analog data
    left_out: tuple[str, ...] = ()  # "plate i: why", plates whose readings are not used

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
    compute each plate's wrench, sum at the lab origin and resample to the point rate.

    Plates whose corners or ORIGIN cannot be a plate under the subject, or whose reading is
    mostly impossible, are left out (``left_out`` says why); ComfusionError when no plate is
    left."""
    if trial.plate_error:
        raise ComfusionError(f"the force plates cannot be used: {trial.plate_error}")
    if not trial.plates:
        raise ComfusionError("the trial has no force plates (use --method kinematic)")
    window = parse_zero_window(zero)
    box = markers_box(trial.points)
    wrenches: list[PlateWrench] = []
    used, how, left_out = [], [], []
    invalid = np.zeros(trial.n_analog_samples, dtype=bool)
    for plate in trial.plates:
        problem = plate_geometry_problem(plate, box)
        if problem is not None:
            left_out.append(f"plate {plate.index}: {problem}")
            continue
        offsets, reason = None, None
        if zero != "off":
            offsets, reason = zero_plate(plate, trial.analog_rate_hz, window)
        wrench = plate_wrench(plate, offsets=offsets)
        impossible, problem = implausible_samples(wrench, plate.corners)
        if problem is not None:
            left_out.append(f"plate {plate.index}: {problem}")
            continue
        if reason is not None:
            how.append(f"plate {plate.index}: {reason}")
        invalid |= saturated_samples(plate.signals, trial.analog_rate_hz) | impossible
        wrenches.append(wrench)
        used.append(plate)
    if not wrenches:
        raise ComfusionError("no force plate can be used: " + "; ".join(left_out))
    force_a = sum(w.force for w in wrenches)
    moment_a = sum(w.moment_at_origin for w in wrenches)
    up = vertical_axis(force_a)
    loads_a = np.stack([w.force @ up.unit for w in wrenches], axis=1)
    stacked = np.concatenate([force_a, moment_a, loads_a], axis=1)
    stacked[invalid] = np.nan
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
        plate_corners=tuple(p.corners for p in used),
        valid=valid,
        left_out=tuple(left_out),
    )


def usable_plate_signals(
    trial: Trial, zero: str = "auto"
) -> tuple[PlateSignals | None, VerticalAxis | None, str | None]:
    """The plates' signals when they can describe the subject, the markers' vertical, and why
    not (one line) when they cannot: no plates, an unusable FORCE_PLATFORM description, no usable
    plate, no load on any plate (the plates of another trial), or a vertical (gravity) that is not
    the markers' (the plates are not in the markers' frame). A bad ``zero`` setting still raises.
    """
    parse_zero_window(zero)  # a usage error, not a property of the plates
    up = markers_vertical(trial.points, foot_markers(trial))
    if trial.plate_error:
        return None, up, f"the force plates cannot be used: {trial.plate_error}"
    if not trial.plates:
        return None, up, "the trial has no force plates"
    try:
        signals = plate_signals(trial, zero)
    except ComfusionError as error:
        if "zero window" in error.cause:
            raise
        return None, up, error.cause
    also = f" (left out: {'; '.join(signals.left_out)})" if signals.left_out else ""
    if not signals.up.detected:
        return None, up, f"the force plates carry no load (100 N) in this trial{also}"
    if verticals_disagree(signals.up, up):
        why = (
            f"the plates' vertical (gravity, {signals.up.label}) is not the markers' "
            f"({up.label}, the body's long axis): the plates are not in the markers' frame{also}"
        )
        return None, up, why
    return signals, up, None
