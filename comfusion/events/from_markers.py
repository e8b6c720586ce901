"""Gait events from the markers: the rule of Zeni, Richards & Higginson (2008, Gait & Posture
27: 710-714), relative to the pelvis along the direction of progression.

Foot strike is a maximum of the heel's position relative to the pelvis along the direction of
progression (the heel is furthest forward at the end of swing); foot off a minimum of the toe's
(the toe is furthest back at push-off). Relative to the pelvis the rule is the same on a treadmill
and overground; the direction of progression is the pelvis's own (:mod:`.landmarks`), so a
subject who turns keeps it. Markers are low-passed at 6 Hz (zero phase) first; an extremum
counts when it stands out of the signal by ``min_prominence`` of the signal's range (5th-95th
percentile), and by at least ``MIN_EXCURSION_M`` (a standing subject's sway moves the heel a few
cm against the pelvis, the shortest shuffling steps move it 0.2 m), and the same kind of event of
the same side is at least ``min_stride_s`` away (the larger extremum wins); extrema at the
trial's ends or next to a gap are not events (the true extremum may lie outside), nor are the
two sides' extrema of one kind within 0.1 s of each other (feet moving together: a squat, a
jump's crouch or landing; gait alternates). Times are
refined between frames by a parabola through the extremum and its neighbours.

Lab frame, m, s; times on the file's clock (see :mod:`.gait_event`).
"""

from __future__ import annotations

import numpy as np

from .._shared.filtering import lowpass
from ..io.trial import Trial
from .gait_event import SIDES, GaitEvent, event_frame
from .landmarks import foot_landmarks, pelvis_frame, progression_direction

__all__ = ["MIN_EXCURSION_M", "MIN_STRIDE_S", "local_extrema", "marker_events", "zeni_signals"]

MIN_STRIDE_S = 0.5  # shortest stride accepted, s (running strides are ~0.7 s, walking ~1.1 s)
_MIN_PROMINENCE = 0.3  # fraction of the signal's 5-95 % range an extremum must stand out by
MIN_EXCURSION_M = 0.05  # and by at least this, m: sway and weight shifts are not steps
# Gait alternates: one foot's strike (or push-off) is a step time (0.2 s sprinting, 0.5 s
# walking) from the other's. Both within this of each other (s) is a squat or a jump's crouch
# or landing, which the rule would take for steps.
_BILATERAL_S = 0.1
_FILTER_HZ = 6.0  # marker low-pass before looking for extrema


def _prominences(signal: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Height of each peak above the higher of the lowest points between it and the nearest
    higher sample on either side (or the signal's end): the usual topographic prominence."""
    out = np.empty(len(peaks))
    for k, i in enumerate(peaks):
        higher_left = np.flatnonzero(signal[:i] > signal[i])
        higher_right = np.flatnonzero(signal[i + 1 :] > signal[i])
        left = higher_left[-1] if len(higher_left) else 0
        right = i + 1 + higher_right[0] if len(higher_right) else len(signal)
        out[k] = signal[i] - max(np.nanmin(signal[left : i + 1]), np.nanmin(signal[i:right]))
    return out


def local_extrema(
    signal: np.ndarray, min_distance: int, min_prominence: float, *, maxima: bool = True
) -> np.ndarray:
    """Sub-sample positions (float sample indices) of the maxima (or minima) of the 1-D
    ``signal`` that stand out by ``min_prominence`` and are ``min_distance`` samples apart (the
    larger wins). Samples next to NaN or the ends cannot be extrema."""
    s = np.asarray(signal, dtype=float) * (1.0 if maxima else -1.0)
    if len(s) < 3:
        return np.empty(0)
    middle = s[1:-1]
    with np.errstate(invalid="ignore"):
        candidate = (middle > s[:-2]) & (middle >= s[2:])
    candidate &= np.isfinite(middle) & np.isfinite(s[:-2]) & np.isfinite(s[2:])
    peaks = np.flatnonzero(candidate) + 1
    if len(peaks) == 0:
        return np.empty(0)
    filled = np.where(np.isfinite(s), s, -np.inf)
    peaks = peaks[_prominences(filled, peaks) >= min_prominence]
    kept: list[int] = []
    for i in peaks[np.argsort(-s[peaks], kind="stable")]:
        if all(abs(i - j) >= min_distance for j in kept):
            kept.append(int(i))
    kept.sort()
    index = np.asarray(kept, dtype=int)
    if len(index) == 0:
        return np.empty(0)
    left, centre, right = s[index - 1], s[index], s[index + 1]
    curvature = left - 2.0 * centre + right
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    return index + np.clip(shift, -0.5, 0.5)


def zeni_signals(
    trial: Trial, side: str, up: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(heel, toe): the heel's and the toe's positions relative to the pelvis centre along the
    direction of progression (n,) m, low-passed; None where the markers are missing."""
    centre, anterior = pelvis_frame(trial)
    if centre is None or anterior is None:
        return None, None
    direction = progression_direction(anterior, up, trial.point_rate_hz)
    if direction is None:
        return None, None
    foot = foot_landmarks(trial, side)
    out = []
    for point in (foot.heel, foot.toe):
        if point is None:
            out.append(None)
            continue
        relative = np.einsum("ij,ij->i", point - centre, direction)
        out.append(lowpass(relative, trial.point_rate_hz, _FILTER_HZ))
    return out[0], out[1]


def _range(signal: np.ndarray) -> float:
    finite = signal[np.isfinite(signal)]
    if len(finite) < 3:
        return 0.0
    low, high = np.percentile(finite, [5, 95])
    return float(high - low)


def marker_events(
    trial: Trial,
    up: np.ndarray,
    *,
    min_stride_s: float = MIN_STRIDE_S,
    min_prominence: float = _MIN_PROMINENCE,
) -> tuple[GaitEvent, ...]:
    """Foot strikes and foot offs of both sides by the Zeni et al. (2008) rule (module
    docstring), source ``"markers"``, in time order; ``up`` (3,) is the lab's vertical. A side
    without heel (toe) markers or a trial without pelvis markers gives no strikes (offs)."""
    rate = trial.point_rate_hz
    distance = max(1, round(min_stride_s * rate))
    clock0 = (trial.first_frame - 1) / rate
    events = []
    for side in SIDES:
        heel, toe = zeni_signals(trial, side, up)
        for signal, kind, maxima in ((heel, "foot_strike", True), (toe, "foot_off", False)):
            if signal is None:
                continue
            prominence = max(min_prominence * _range(signal), MIN_EXCURSION_M)
            positions = local_extrema(signal, distance, prominence, maxima=maxima)
            for position in positions:
                time = clock0 + position / rate
                events.append(GaitEvent(time, event_frame(time, rate), side, kind, "markers"))
    stepping = _without_simultaneous(events, _BILATERAL_S)
    return tuple(sorted(stepping, key=lambda e: (e.time_s, e.side, e.kind)))


def _without_simultaneous(events: list[GaitEvent], window_s: float) -> list[GaitEvent]:
    """``events`` less those with an event of the same kind on the other side within
    ``window_s`` s (both feet moving together)."""
    grouped: dict[tuple[str, str], list[float]] = {}
    for e in events:
        grouped.setdefault((e.side, e.kind), []).append(e.time_s)
    times = {key: np.sort(value) for key, value in grouped.items()}
    kept = []
    for e in events:
        other = times.get((SIDES[1 - SIDES.index(e.side)], e.kind), np.empty(0))
        i = np.searchsorted(other, e.time_s)
        if not np.any(np.abs(other[max(i - 1, 0) : i + 1] - e.time_s) < window_s):
            kept.append(e)
    return kept
