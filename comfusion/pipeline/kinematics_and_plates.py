"""Steps 1-4 of the chain: the kinematic CoM, the body mass (also from a static trial), the
contact and wrench-complete masks, and the plates' cues (acc = f/m - g, the central axis cp)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._shared.arrays import dilate, missing_rows, second_difference
from .._shared.constants import GRAVITY
from .._shared.filtering import lowpass
from ..errors import ComfusionError
from ..io import Trial, read_trial
from ..options import Options
from ..plates.central_axis import central_axis_at_height
from ..plates.masks import (
    contact_mask,
    feet_off_plates,
    feet_still_off_plates,
    foot_markers,
    force_deficit,
)
from ..plates.mass import (
    IMPULSE_SOURCE,
    STANDING_MIN_S,
    mass_from_impulse,
    mass_from_standing,
    resolve_mass,
)
from ..plates.signals import PlateSignals, plate_signals
from ..plates.vertical import VerticalAxis

# Frames next to an incomplete frame are also treated as incomplete (a foot lands or leaves).
INCOMPLETE_DILATION_S = 0.03
# The first and last frames, where the low-passed kinematic acceleration is unreliable, s.
UNRELIABLE_ENDS_S = 0.1
# The plates weigh the subject within a few % of the true mass (6 % at worst on the real trials);
# a quarter off, the mass or the plates are wrong.
MASS_CONFLICT = 0.25


def kinematic_com(trial: Trial, options: Options, up: VerticalAxis | None = None):
    """The body model's CoM with the run's settings (``comfusion.body.KinematicCoM``); the
    vertical detected from the plates (``up``) orients the upright HAT of lower-body sets."""
    from ..body import compute_kinematic_com

    return compute_kinematic_com(
        trial,
        markerset=options.markerset,
        table=options.table,
        sex=options.sex,
        mass_kg=options.mass_kg or trial.subject.body_mass_kg,
        hip=options.hip,
        max_gap_frames=options.max_gap_frames,
        segments=options.segments,
        vertical=up.unit if up is not None and up.detected else None,
    )


@functools.lru_cache(maxsize=16)
def _standing_mass(path: str, zero: str, threshold_n: float) -> float:
    static = read_trial(path)
    try:
        signals = plate_signals(static, zero)
    except ComfusionError as error:
        raise error.with_path(path) from None
    mass = mass_from_standing(signals, threshold_n, static.point_rate_hz)
    if mass is None:
        raise ComfusionError(
            f"the static trial has less than {STANDING_MIN_S} s of load on the plates", path
        )
    return mass


def static_mass(options: Options) -> tuple[str, float] | None:
    """(source name, kg) of the ``--static`` standing trial: its mean vertical reaction over the
    loaded frames (above the flight threshold), over g; None without ``--static``."""
    if not options.static:
        return None
    mass = _standing_mass(options.static, options.zero, options.flight_threshold_n)
    return f"static trial {Path(options.static).name}", mass


@dataclass(frozen=True)
class ContactState:
    """When the subject touches the ground, when the plates see every contact, and the mass."""

    contact: np.ndarray  # (n,) bool, |f| >= the flight threshold
    complete: np.ndarray  # (n,) bool, every contact on a plate and the analog data valid
    mass_kg: float
    mass_source: str
    notes: tuple[str, ...]
    conflict: str | None = None  # why the mass and the plates' weighing cannot both be right


def contact_and_mass(
    trial: Trial, options: Options, signals: PlateSignals, kin: np.ndarray
) -> ContactState:
    """Contact and wrench-complete masks and the body mass (kg) of a trial.

    A foot off the plates is seen by its markers (``feet_off_plates``) or, when the markers
    missed it, as missing vertical force (plates < m (z''_kin + g) by a quarter of the body
    weight); a foot still off the plates at any height (``feet_still_off_plates``: a box, a
    step) where the plates carry a quarter of the body weight less than m g, on every frame
    including the trial's ends. Those tests need the mass, and the mass — when no other source
    has it — needs complete frames: two rounds settle both. Raises ComfusionError without any
    mass.
    """
    fs = trial.point_rate_hz
    up = signals.up.unit
    if missing_rows(kin).all():
        raise ComfusionError("no frame has a usable value (the markers the CoM needs are missing)")
    contact = contact_mask(signals.force, options.flight_threshold_n)
    feet = foot_markers(trial)
    n = trial.n_frames
    corners = list(signals.plate_corners)
    off_plates = feet_off_plates(feet, corners, up, fs) if feet else np.zeros(n, bool)
    # a foot still off the plates (a box, a step) where the plates miss part of the weight:
    # incomplete, on the trial's ends too (no kinematic acceleration needed)
    still_off = feet_still_off_plates(feet, corners, up, fs) if feet else np.zeros(n, bool)
    complete = signals.valid & ~off_plates
    kin_up_acc = second_difference(lowpass(kin, fs), fs) @ up
    measured = lowpass(signals.force @ up, fs)
    ends = round(UNRELIABLE_ENDS_S * fs)
    unreliable = dilate(missing_rows(kin), ends)
    unreliable[:ends] = True
    unreliable[len(unreliable) - ends :] = True
    static = static_mass(options)
    candidate = complete & ~still_off  # the plates weigh the subject where no foot may be elsewhere
    weighed = None  # the plates' own weighing of the subject (impulse over complete frames)
    for _ in range(2):
        guess = mass_from_impulse(signals, kin, candidate, fs)
        weighed = guess if guess is not None else weighed
        mass, _, _ = resolve_mass(
            trial, given_kg=options.mass_kg, static=static, from_impulse=guess, quiet=True
        )
        if mass is None:
            break
        expected = lowpass(mass * (kin_up_acc + GRAVITY), fs)
        deficit = force_deficit(measured, expected, mass * GRAVITY) & ~unreliable
        deficit |= still_off & force_deficit(measured, mass * GRAVITY, mass * GRAVITY)
        candidate = complete & ~deficit
        candidate &= ~dilate(~candidate, round(INCOMPLETE_DILATION_S * fs))
    mass, source, notes = resolve_mass(
        trial, given_kg=options.mass_kg, static=static, from_impulse=guess
    )
    if mass is None:
        if weighed is not None:
            raise ComfusionError(
                f"body mass unknown: the file carries none and the plates weigh the subject at "
                f"{weighed:.3g} kg, not a person (check the analog scales); give --mass KG"
            )
        raise ComfusionError(
            "body mass unknown: the file carries none and the wrench is never complete for "
            "0.3 s; give --mass KG or --static FILE"
        )
    conflict = None
    weighed_other = source != IMPULSE_SOURCE and weighed is not None
    if weighed_other and abs(weighed - mass) > MASS_CONFLICT * mass:
        conflict = (
            f"the body mass ({mass:.3g} kg, {source}) and the plates' weighing of the subject "
            f"({weighed:.3g} kg, {IMPULSE_SOURCE}) differ by {100 * abs(weighed / mass - 1):.0f} "
            "%: the mass or the plates' calibration is wrong"
        )
    return ContactState(contact, candidate, mass, source, tuple(notes), conflict)


def plate_cues(
    signals: PlateSignals, kin: np.ndarray, contact: np.ndarray, mass_kg: float
) -> tuple[np.ndarray, np.ndarray]:
    """``acc`` = f/m - g (n, 3) m/s² and ``cp`` (n, 3) m: the central axis at the height of
    ``kin`` on contact frames, ``kin`` elsewhere (flight: the paper's fallback) and wherever the
    axis is undefined."""
    up = signals.up.unit
    acc = signals.force / mass_kg - GRAVITY * up
    with np.errstate(invalid="ignore"):
        cp = np.where(
            contact[:, None], central_axis_at_height(kin, signals.force, signals.moment, up), kin
        )
    return acc, np.where(np.isfinite(cp), cp, kin)
