"""Gait events from the force plates: each plate's load crossing a threshold, with hysteresis,
and the side from the foot the plate's centre of pressure lies under.

Per plate (its channels zeroed as the pipeline zeroes them, ``comfusion.plates.zero_plate``), the
load normal to its surface at the analog rate is in contact while it stays above half of
``threshold_n`` and reaches ``threshold_n`` (default 20 N, the CoP threshold of
``comfusion.plates``) somewhere: a two-level rule, so that noise must reach the full threshold to
make a contact while the contact's ends are timed at the lower level; contacts shorter than
``min_contact_s`` are noise. The crossing times are
interpolated between analog samples. A contact that starts with the trial (or ends with it)
gives no foot strike (foot off): the true event lies outside. The foot strike's side is the foot
whose landmarks' centroid lies nearest to the plate's CoP over the first 0.1 s of the contact,
the foot off's over the last 0.1 s (so a plate that a second foot steps on before the first
leaves still gives the right sides); the foot must be within ``max_cop_distance_m`` of the CoP
and clearly nearer than the other foot, else the event is not given (the markers then decide).

Lab frame, N, s; times on the file's clock (see :mod:`.gait_event`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._shared.arrays import runs
from ..io.trial import Trial
from ..plates import COP_THRESHOLD_N, PlateWrench, plate_wrench, zero_plate
from .gait_event import SIDES, GaitEvent, event_frame
from .landmarks import foot_landmarks, horizontal

__all__ = ["PLATE_THRESHOLD_N", "PlateContact", "plate_contacts", "plate_events", "plate_wrenches"]

PLATE_THRESHOLD_N = COP_THRESHOLD_N  # a foot is on a plate above this normal load, N
_MIN_CONTACT_S = 0.08  # shortest stance accepted (sprinting stance lasts ~0.1 s), s
_SIDE_WINDOW_S = 0.1  # CoP window after a strike / before an off that tells the side, s
_MAX_COP_DISTANCE_M = 0.2  # CoP to foot-landmark centroid, m (a foot is ~0.26 m long)
_SIDE_MARGIN_M = 0.05  # the other foot must be this much further from the CoP, m


@dataclass(frozen=True)
class PlateContact:
    """One contact on one plate: onset and end as float analog sample positions (NaN when the
    contact starts or ends with the trial), and the side of its strike and of its off (None when
    the CoP could not tell)."""

    plate: int
    start: float
    stop: float
    strike_side: str | None
    off_side: str | None


def plate_wrenches(trial: Trial) -> list[PlateWrench]:
    """Each plate's wrench at the analog rate, zeroed as the pipeline does (``zero="auto"``)."""
    out = []
    for plate in trial.plates:
        offsets, _ = zero_plate(plate, trial.analog_rate_hz)
        out.append(plate_wrench(plate, offsets=offsets))
    return out


def _crossing(load: np.ndarray, i: int, level: float) -> float:
    """Sub-sample position where ``load`` crosses ``level`` between samples i - 1 and i."""
    a, b = load[i - 1], load[i]
    if not (np.isfinite(a) and np.isfinite(b)) or a == b:
        return float(i)
    return float(i - 1 + np.clip((level - a) / (b - a), 0.0, 1.0))


def _contact_runs(
    load: np.ndarray, high: float, low: float, shortest: int
) -> list[tuple[int, int]]:
    """(start, stop) sample runs in which ``load`` stays at or above ``low`` and reaches
    ``high`` somewhere, at least ``shortest`` samples long: noise must reach the high level to
    start a contact, and the contact's ends are timed at the low level."""
    with np.errstate(invalid="ignore"):
        above_low, above_high = load >= low, load >= high  # NaN counts as below
    reached = np.concatenate([[0], np.cumsum(above_high)])
    return [(a, b) for a, b in runs(above_low, shortest) if reached[b] > reached[a]]


def _foot_centroids(trial: Trial, up: np.ndarray) -> dict[str, np.ndarray]:
    """Per side, the horizontal centroid (n_frames, 3) of the foot landmarks, NaN where unseen."""
    out = {}
    for side in SIDES:
        points = foot_landmarks(trial, side).all_points()
        if points.size == 0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out[side] = horizontal(np.nanmean(points, axis=1), up)
    return out


def _side_at(
    cop: np.ndarray, feet: dict[str, np.ndarray], samples: slice, ratio: float, up: np.ndarray
) -> str | None:
    """The side whose foot is under the CoP over the analog ``samples``, or None."""
    window = cop[samples]
    frames = (np.arange(samples.start, samples.stop) / ratio).astype(int)
    good = np.isfinite(window).all(axis=1)
    if not good.any() or not feet:
        return None
    distance = {}
    for side, centroid in feet.items():
        frame_ok = frames[good]
        frame_ok = frame_ok[frame_ok < len(centroid)]
        d = np.linalg.norm(
            horizontal(window[good][: len(frame_ok)], up) - centroid[frame_ok], axis=1
        )
        distance[side] = np.nanmedian(d) if np.isfinite(d).any() else np.inf
    best = min(distance, key=distance.get)
    others = [d for s, d in distance.items() if s != best]
    if distance[best] > _MAX_COP_DISTANCE_M:
        return None
    if others and others[0] < distance[best] + _SIDE_MARGIN_M:
        return None
    return best


def plate_contacts(
    trial: Trial,
    wrenches: Sequence[PlateWrench],
    up: np.ndarray,
    *,
    threshold_n: float = PLATE_THRESHOLD_N,
    min_contact_s: float = _MIN_CONTACT_S,
) -> list[PlateContact]:
    """Every foot contact on every plate (module docstring), in plate then time order."""
    rate = trial.analog_rate_hz
    ratio = rate / trial.point_rate_hz
    feet = _foot_centroids(trial, up)
    window = max(1, round(_SIDE_WINDOW_S * rate))
    contacts = []
    for wrench in wrenches:
        load = wrench.force @ wrench.normal
        low = 0.5 * threshold_n
        for a, b in _contact_runs(load, threshold_n, low, max(1, round(min_contact_s * rate))):
            start = _crossing(load, a, low) if a > 0 else np.nan
            stop = _crossing(load, b, low) if b < len(load) else np.nan
            strike = _side_at(wrench.cop, feet, slice(a, min(b, a + window)), ratio, up)
            off = _side_at(wrench.cop, feet, slice(max(a, b - window), b), ratio, up)
            contacts.append(PlateContact(wrench.index, start, stop, strike, off))
    return contacts


def plate_events(
    trial: Trial,
    wrenches: Sequence[PlateWrench],
    up: np.ndarray,
    *,
    threshold_n: float = PLATE_THRESHOLD_N,
    min_contact_s: float = _MIN_CONTACT_S,
) -> tuple[GaitEvent, ...]:
    """Foot strikes and foot offs on the plates (module docstring), source ``"plates"``, in time
    order."""
    clock0 = (trial.first_frame - 1) / trial.point_rate_hz
    rate, point_rate = trial.analog_rate_hz, trial.point_rate_hz
    events = []
    for c in plate_contacts(
        trial, wrenches, up, threshold_n=threshold_n, min_contact_s=min_contact_s
    ):
        for position, side, kind in (
            (c.start, c.strike_side, "foot_strike"),
            (c.stop, c.off_side, "foot_off"),
        ):
            if side is None or not np.isfinite(position):
                continue
            time = clock0 + position / rate
            events.append(GaitEvent(time, event_frame(time, point_rate), side, kind, "plates"))
    return tuple(sorted(events, key=lambda e: (e.time_s, e.side, e.kind)))
