"""Error metrics of CoM estimates: against ground truth on simulated trials, and dynamic
consistency checks that need no truth (for real trials).

Owns the metrics of Masuya & Sugihara eq. (31)-(32) (:func:`mame`, :func:`rmse`: per axis, over
trials), the error RMS in the paper's bands (Carpentier et al. 2015, Fig. 6: below f2, between
f2 and f1, above f1; :func:`band_rms`), the flight-phase and contact-transition checks
(:func:`flight_phases`, :func:`mid_flight_acceleration_error`, :func:`transition_spike`), the
dynamic consistency of a CoM with the plates' force (:func:`dynamic_consistency`) and one
method's score over several trials (:func:`score_method`, :class:`MethodScore`). The harness that
runs the methods is :mod:`.validate`.

Units: errors and positions in m (scores in mm), rates and bands in Hz, accelerations in m/s²,
flight errors in % of g; lab frame, time on axis 0, (n, 3) per trial.

Imports: numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared`; scipy inside the functions
that filter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.arrays import interpolate_nan, runs
from .._shared.constants import GRAVITY
from .._shared.filtering import lowpass
from ..errors import ComfusionError

__all__ = [
    "BANDS",
    "MethodScore",
    "band_rms",
    "dynamic_consistency",
    "flight_phases",
    "mame",
    "mid_flight_acceleration_error",
    "rmse",
    "score_method",
    "transition_spike",
]

# The error bands of the paper's Fig. 6, keys of band_rms's result.
BANDS = ("below_f2", "f2_to_f1", "above_f1")


@dataclass
class MethodScore:
    """One method's errors over several trials (mm), per axis x, y, z."""

    method: str
    rmse_mm: np.ndarray  # (3,)
    mame_mm: np.ndarray  # (3,)
    band_rms_mm: dict[str, np.ndarray] = field(default_factory=dict)  # band -> (3,)
    flight_acc_error_pct_g: float | None = None
    n_trials: int = 0
    complete_rmse_mm: np.ndarray | None = None  # (3,) RMSE on wrench-complete frames only
    transition_spike_mm: float | None = None  # largest error jump at touch-down / take-off
    off_plate_rmse_mm: np.ndarray | None = None  # (3,) RMSE where the wrench is incomplete


# ----------------------------------------------------------------------------------------------
# Masuya & Sugihara (eq. 31-32)
# ----------------------------------------------------------------------------------------------


def mame(errors: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Mean of the absolute mean error over trials (Masuya & Sugihara eq. 31), per lab axis.

    Args:
        errors: one array per trial (noise pattern) of estimate - truth, shape (n_i, 3), m.
            NaN frames are left out of that trial's mean, axis by axis.

    Returns:
        (3,) array, m: ``mean_i |mean_k e_ik|``; NaN on an axis with no finite frame in some
        trial.
    """
    return np.mean(np.abs(np.stack([_nanmean0(e) for e in _check_errors(errors)])), axis=0)


def rmse(errors: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """Root-mean-square error pooled over trials (Masuya & Sugihara eq. 32), per lab axis.

    Args:
        errors: one array per trial of estimate - truth, shape (n_i, 3), m; NaN frames are left
            out of that trial's mean square, axis by axis.

    Returns:
        (3,) array, m: ``sqrt(mean_i mean_k e_ik²)`` (each trial weighs the same, as in eq. 32).
    """
    return np.sqrt(np.mean(np.stack([_nanmean0(e**2) for e in _check_errors(errors)]), axis=0))


def _check_errors(errors: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
    if isinstance(errors, np.ndarray) and errors.ndim == 2:
        raise ComfusionError("errors must be a list of per-trial (n, 3) arrays, not one array")
    checked = [np.asarray(e, dtype=float) for e in errors]
    if not checked:
        raise ComfusionError("errors is empty: give at least one trial's (n, 3) error array")
    for i, e in enumerate(checked):
        if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] == 0:
            raise ComfusionError(f"errors[{i}] must have shape (n, 3) with n >= 1, got {e.shape}")
    return checked


def _nanmean0(x: NDArray[np.float64]) -> NDArray[np.float64]:
    finite = np.isfinite(x)
    count = finite.sum(axis=0)
    total = np.where(finite, x, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


# ----------------------------------------------------------------------------------------------
# bands, flight phases, contact transitions, dynamic consistency, scores
# ----------------------------------------------------------------------------------------------


def band_rms(error: np.ndarray, fs: float, f1: float, f2: float) -> dict[str, np.ndarray]:
    """RMS of the error (n, 3) in each band, by Parseval on its FFT (mean removed only for the
    lowest band's bin 0 — a constant bias belongs below f2). Returns band -> (3,) in the error's
    units."""
    error = np.asarray(error, dtype=float)
    valid = np.all(np.isfinite(error), axis=1)
    e = error[valid]
    n = len(e)
    if n < 4:
        return {band: np.full(3, np.nan) for band in BANDS}
    spectrum = np.fft.rfft(e, axis=0)
    freqs = np.fft.rfftfreq(n, 1 / fs)
    power = np.abs(spectrum) ** 2 / n**2
    # one-sided spectrum: every bin but DC (and Nyquist for even n) stands for two
    power[1 : n // 2 + (n % 2)] *= 2
    masks = {
        "below_f2": freqs < f2,
        "f2_to_f1": (freqs >= f2) & (freqs < f1),
        "above_f1": freqs >= f1,
    }
    return {band: np.sqrt(power[mask].sum(axis=0)) for band, mask in masks.items()}


def flight_phases(
    contact: np.ndarray, complete: np.ndarray | None = None, min_frames: int = 5
) -> list[tuple[int, int]]:
    """(start, stop) of each flight phase: a run of frames with a complete wrench and no contact
    that lies between two contact frames (a run cut by the trial's ends or by frames where the
    wrench is incomplete — a foot off the plates — is not a verified flight)."""
    contact = np.asarray(contact, dtype=bool)
    complete = np.ones_like(contact) if complete is None else np.asarray(complete, dtype=bool)
    flight = ~contact & complete
    phases = []
    for start, stop in runs(flight, min_frames):
        if start > 0 and stop < len(flight) and contact[start - 1] and contact[stop]:
            phases.append((start, stop))
    return phases


def mid_flight_acceleration_error(
    height: np.ndarray,
    fs: float,
    contact: np.ndarray,
    gravity: float = GRAVITY,
    complete: np.ndarray | None = None,
) -> float | None:
    """Mean |a_up + g| / g in % over flight phases (:func:`flight_phases`), a the vertical
    acceleration of the central 60 % of each phase from a least-squares parabola through
    ``height`` (m, along up).

    In flight the CoM is ballistic, so any deviation is estimator error; no truth is needed.
    None when the trial has no flight phase of at least 5 frames."""
    errors = []
    for start, stop in flight_phases(contact, complete):
        length = stop - start
        a = start + round(0.2 * length)
        b = stop - round(0.2 * length)
        if b - a < 3:
            continue
        t = np.arange(a, b) / fs
        z = height[a:b]
        if not np.all(np.isfinite(z)):
            continue
        curvature = np.polyfit(t - t.mean(), z, 2)[0]
        errors.append(abs(2 * curvature + gravity) / gravity * 100)
    return float(np.mean(errors)) if errors else None


def transition_spike(error: np.ndarray, fs: float, contact: np.ndarray) -> float | None:
    """Largest jump of the error (n, 3) at touch-down and take-off, m: the deviation from its own
    0.1 s centred moving average, within 30 ms of a contact transition. None without
    transitions. A step or spike in the estimate at a transition shows here; a smooth bias not."""
    from scipy.ndimage import uniform_filter1d

    contact = np.asarray(contact, dtype=bool)
    transitions = np.flatnonzero(np.diff(contact.astype(np.int8)) != 0)
    if transitions.size == 0:
        return None
    filled = np.where(np.isfinite(error), error, 0.0)
    residual = np.linalg.norm(
        filled - uniform_filter1d(filled, max(3, round(0.1 * fs)), axis=0), axis=1
    )
    near = np.zeros(len(contact), dtype=bool)
    half = max(1, round(0.03 * fs))
    for t in transitions:
        near[max(0, t - half) : t + half + 2] = True
    near &= np.all(np.isfinite(error), axis=1)
    return float(residual[near].max()) if near.any() else None


def dynamic_consistency(
    height: np.ndarray,
    vertical_force: np.ndarray,
    mass_kg: float,
    fs: float,
    mask: np.ndarray,
    cutoff_hz: float = 6.0,
    gravity: float = GRAVITY,
) -> tuple[float | None, float | None]:
    """Correlation and RMS (m/s²) of the CoM's vertical acceleration against F/m - g.

    Both are low-passed at ``cutoff_hz`` (zero-phase 4th-order Butterworth) before comparing, the
    CoM differentiated twice by central differences; only frames in ``mask`` (wrench-complete)
    at least 0.1 s from its edges count, where the filters' edge effects have died out."""
    height = np.asarray(height, dtype=float)
    mask = np.asarray(mask, dtype=bool) & np.isfinite(height) & np.isfinite(vertical_force)
    if mask.sum() < max(10, 0.3 * fs):
        return None, None
    force = np.where(np.isfinite(vertical_force), vertical_force, 0.0)
    z = lowpass(interpolate_nan(height), fs, cutoff_hz)
    acc_kin = np.gradient(np.gradient(z, 1 / fs), 1 / fs)
    acc_force = lowpass(force / mass_kg - gravity, fs, cutoff_hz)
    edge = int(0.1 * fs)
    keep = mask.copy()
    for start, stop in runs(mask):
        keep[start : min(stop, start + edge)] = False
        keep[max(start, stop - edge) : stop] = False
    if keep.sum() < 10:
        return None, None
    a, b = acc_kin[keep], acc_force[keep]
    correlation = float(np.corrcoef(a, b)[0, 1])
    return correlation, float(np.sqrt(np.mean((a - b) ** 2)))


def score_method(
    method: str,
    errors: list[np.ndarray],
    fs: float,
    f1: float,
    f2: float,
    flight_errors: list[float] | None = None,
) -> MethodScore:
    """MAME, RMSE (eq. 31-32) and band RMS of a method's per-trial errors (m), in mm."""
    bands = [band_rms(e, fs, f1, f2) for e in errors]
    band_mean = {
        band: 1000 * np.sqrt(np.nanmean([b[band] ** 2 for b in bands], axis=0)) for band in BANDS
    }
    flights = [f for f in (flight_errors or []) if f is not None]
    return MethodScore(
        method=method,
        rmse_mm=1000 * rmse(errors),
        mame_mm=1000 * mame(errors),
        band_rms_mm=band_mean,
        flight_acc_error_pct_g=float(np.mean(flights)) if flights else None,
        n_trials=len(errors),
    )
