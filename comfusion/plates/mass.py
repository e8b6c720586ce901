"""Body mass from the plates, and the force offset of plates that are never unloaded.

- :func:`mass_from_standing`: mean vertical reaction of a standing trial over g.
- :func:`mass_from_impulse`: the trial's own complete-wrench window, by the impulse-momentum
  balance m = integral(F_up dt) / (g T + Δv_up), exact over any window.
- :func:`resolve_mass`: the choice between sources (``--mass``, a static trial, the file, the
  impulse), with a warning when they disagree.
- :func:`remove_force_offset`: the total force offset of never-unloaded plates (treadmills,
  standing), from the same balance over the longest complete window.

Inputs are :class:`~.signals.PlateSignals` (N, N·m, lab frame, point rate) and the kinematic CoM
(m); masses in kg. Nothing reads files: a static trial is read by the pipeline.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .._shared.arrays import runs
from .._shared.constants import GRAVITY
from .._shared.filtering import lowpass
from ..errors import DataWarning
from ..io.trial import Trial
from .signals import PlateSignals

__all__ = [
    "BODY_MASS_RANGE_KG",
    "IMPULSE_SOURCE",
    "MASS_TOLERANCE",
    "STANDING_MIN_S",
    "mass_from_impulse",
    "mass_from_standing",
    "remove_force_offset",
    "resolve_mass",
]

# A person's body mass, kg (exclusive bounds, as --mass checks them): a file's value outside is a
# corrupted or mis-entered parameter and is not used.
BODY_MASS_RANGE_KG = (1.0, 500.0)
# Agreement expected between mass sources before a warning, fraction.
MASS_TOLERANCE = 0.02
# How the mass found from the trial's own vertical impulse is named.
IMPULSE_SOURCE = "trial vertical impulse"
# What a standing trial must carry to weigh the subject on, s.
STANDING_MIN_S = 0.5
# The edges of a complete window are where a missed foot contact hides: left out, s.
_WINDOW_MARGIN_S = 0.05


def _longest_usable_window(signals: PlateSignals, kin: np.ndarray, complete: np.ndarray):
    """(start, stop) of the longest run of complete frames with a valid wrench and a kinematic
    CoM, or None."""
    usable = complete & signals.valid & np.all(np.isfinite(kin), axis=1)
    found = runs(usable)
    return max(found, key=lambda r: r[1] - r[0]) if found else None


def mass_from_impulse(
    signals: PlateSignals, kin: np.ndarray, complete: np.ndarray, fs: float, min_s: float = 0.3
) -> float | None:
    """Body mass (kg) from the trial's own complete-wrench window:
    m = integral(F_up dt) / (g T + v_up(end) - v_up(start)), exact over any window (impulse-
    momentum), so whole gait cycles are not needed; v_up from the low-passed kinematic CoM ``kin``
    (n, 3) m. None when no complete window of at least ``min_s`` exists: g T must dwarf the
    kinematic velocity error (a few cm/s) for a 1 % estimate."""
    up = signals.up.unit
    best = _longest_usable_window(signals, kin, complete)
    if best is None or (best[1] - best[0]) / fs < min_s:
        return None
    start, stop = best
    margin = round(_WINDOW_MARGIN_S * fs)
    if (stop - start - 2 * margin) / fs >= min_s:
        start, stop = start + margin, stop - margin
    height = lowpass(kin @ up, fs)  # filtered over the whole trial: no edge effects inside
    velocity = np.gradient(height, 1 / fs)[start:stop]
    force = signals.force[start:stop] @ up
    impulse = np.trapezoid(force, dx=1 / fs)
    duration = (stop - start - 1) / fs
    return float(impulse / (GRAVITY * duration + velocity[-1] - velocity[0]))


def mass_from_standing(
    signals: PlateSignals, threshold_n: float, fs: float, min_loaded_s: float = STANDING_MIN_S
) -> float | None:
    """Mean vertical reaction (N) over the loaded frames of a standing trial, over g: kg. None
    when fewer than ``min_loaded_s`` seconds carry at least ``threshold_n``."""
    vertical = signals.force @ signals.up.unit
    with np.errstate(invalid="ignore"):
        loaded = vertical > threshold_n
    if loaded.sum() < min_loaded_s * fs:
        return None
    return float(np.nanmean(vertical[loaded]) / GRAVITY)


def _force_offset_from_impulse(
    signals: PlateSignals,
    kin: np.ndarray,
    complete: np.ndarray,
    mass: float,
    fs: float,
    min_s: float = 3.0,
) -> tuple[np.ndarray, float] | None:
    """Constant offset (3,) N of the total force, from the impulse-momentum balance over the
    longest complete window: mean(F) = m (g up + (v_end - v_start) / T) + offset.

    For plates that are never unloaded (treadmills, standing) zeroing cannot see the offset; this
    balance can, using only the kinematic CoM's velocity at the window's two ends (its bias and
    its noise average out). With a kinematic velocity error of a few cm/s, T >= 3 s bounds the
    estimate's error to about 1 N. Returns (offset, T) or None without such a window.
    """
    up = signals.up.unit
    best = _longest_usable_window(signals, kin, complete)
    if best is None:
        return None
    margin = round(_WINDOW_MARGIN_S * fs)
    start, stop = best[0] + margin, best[1] - margin
    duration = (stop - start - 1) / fs
    if duration < min_s:
        return None
    velocity = np.gradient(lowpass(kin, fs), 1 / fs, axis=0)
    mean_force = np.trapezoid(signals.force[start:stop], dx=1 / fs, axis=0) / duration
    expected = mass * (GRAVITY * up + (velocity[stop - 1] - velocity[start]) / duration)
    return mean_force - expected, duration


def remove_force_offset(
    signals: PlateSignals,
    kin: np.ndarray,
    complete: np.ndarray,
    mass: float,
    fs: float,
    mass_source: str | None,
) -> tuple[PlateSignals, str | None]:
    """Subtract the impulse-momentum force offset (applied at the CoP, so the moment changes
    consistently); returns the corrected signals and a note (None when nothing was removed).

    The vertical part is kept when the mass itself came from that balance (it is then zero by
    construction) — and a vertical offset above 5 % of the body weight is more likely a wrong
    mass than a plate offset: it is reported, not removed."""
    found = _force_offset_from_impulse(signals, kin, complete, mass, fs)
    if found is None:
        return signals, None
    offset, duration = found
    up = signals.up.unit
    vertical = offset @ up
    note = ""
    if mass_source == IMPULSE_SOURCE or abs(vertical) > 0.05 * mass * GRAVITY:
        if abs(vertical) > 0.05 * mass * GRAVITY:
            note = (
                f"; the vertical balance is off by {vertical:.0f} N "
                f"({100 * vertical / (mass * GRAVITY):.0f} % of body weight): check the body mass"
            )
        offset = offset - vertical * up
    cop = signals.cop.copy()
    missing = ~np.all(np.isfinite(cop), axis=1)
    if missing.all():
        return signals, None
    cop[missing] = np.nanmean(cop[~missing], axis=0)
    corrected = replace(
        signals, force=signals.force - offset, moment=signals.moment - np.cross(cop, offset)
    )
    text = ", ".join(f"{v:+.1f}" for v in offset)
    return corrected, (
        f"plates never unloaded: total force offset ({text}) N estimated from the "
        f"impulse-momentum balance over {duration:.1f} s and removed{note}"
    )


def resolve_mass(
    trial: Trial,
    *,
    given_kg: float | None = None,
    static: tuple[str, float] | None = None,
    from_impulse: float | None = None,
    quiet: bool = False,
) -> tuple[float | None, str | None, list[str]]:
    """Choose the body mass (kg) and name its source: ``given_kg`` (``--mass``), then ``static``
    (name, kg) (a standing trial), then the file's metadata, then the trial's own impulse
    (:func:`mass_from_impulse`). Returns (mass, source, notes); a DataWarning (unless ``quiet``)
    and a note when any two available sources disagree by more than ``MASS_TOLERANCE``."""
    sources: list[tuple[str, float]] = []
    if given_kg is not None:
        sources.append(("--mass", given_kg))
    if static is not None:
        sources.append(static)
    notes: list[str] = []
    in_file = trial.subject.body_mass_kg
    if in_file is not None:
        name = f"file {trial.subject.body_mass_source}"
        if BODY_MASS_RANGE_KG[0] < in_file < BODY_MASS_RANGE_KG[1]:
            sources.append((name, in_file))
        else:
            message = f"the body mass in the {name} ({in_file:g} kg) is not a person's: not used"
            notes.append(message)
            if not quiet:
                warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    if from_impulse is not None and 10 < from_impulse < 500:
        sources.append((IMPULSE_SOURCE, from_impulse))
    if not sources:
        return None, None, notes
    chosen_name, chosen = sources[0]
    for name, value in sources[1:]:
        if abs(value - chosen) > MASS_TOLERANCE * chosen:
            message = (
                f"body mass sources disagree: {chosen:.1f} kg ({chosen_name}) vs {value:.1f} kg "
                f"({name}); using {chosen_name}"
            )
            notes.append(message)
            if not quiet:
                warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return float(chosen), chosen_name, notes
