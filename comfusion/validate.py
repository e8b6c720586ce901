"""Error metrics, spectra and method comparison on simulated trials with ground truth; dynamic
consistency checks that need no truth (for real trials).

Metrics follow Masuya & Sugihara eq. (31)-(32) (MAME, RMSE over trials, per axis) and the
paper's Fig. 6 (error spectrum in the bands below f2, between f2 and f1, above f1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kalman import mame, rmse

__all__ = [
    "BANDS",
    "MethodScore",
    "band_rms",
    "dynamic_consistency",
    "flight_phases",
    "mid_flight_acceleration_error",
    "score_method",
]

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
    power = np.abs(spectrum) ** 2
    power[1:-1] *= 2 if n % 2 == 0 else 1
    if n % 2 == 1:
        power[1:] *= 2
    power /= n**2
    masks = {
        "below_f2": freqs < f2,
        "f2_to_f1": (freqs >= f2) & (freqs < f1),
        "above_f1": freqs >= f1,
    }
    return {band: np.sqrt(power[mask].sum(axis=0)) for band, mask in masks.items()}


def flight_phases(contact: np.ndarray, min_frames: int = 5) -> list[tuple[int, int]]:
    """(start, stop) of each run of no-contact frames strictly inside the trial (a flight that
    touches the first or last frame is cut and left out)."""
    flight = ~np.asarray(contact, dtype=bool)
    padded = np.concatenate([[False], flight, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    runs = []
    for start, stop in zip(edges[0::2], edges[1::2], strict=True):
        if start > 0 and stop < len(flight) and stop - start >= min_frames:
            runs.append((int(start), int(stop)))
    return runs


def mid_flight_acceleration_error(
    height: np.ndarray, fs: float, contact: np.ndarray, gravity: float = 9.80665
) -> float | None:
    """Mean |a_up + g| / g in % over flight phases, a the vertical acceleration of the central
    60 % of each flight phase from a least-squares parabola through ``height`` (m, along up).

    In flight the CoM is ballistic, so any deviation is estimator error; no truth is needed.
    None when the trial has no flight phase of at least 5 frames."""
    errors = []
    for start, stop in flight_phases(contact):
        length = stop - start
        a = start + int(round(0.2 * length))
        b = stop - int(round(0.2 * length))
        if b - a < 3:
            continue
        t = np.arange(a, b) / fs
        z = height[a:b]
        if not np.all(np.isfinite(z)):
            continue
        curvature = np.polyfit(t - t.mean(), z, 2)[0]
        errors.append(abs(2 * curvature + gravity) / gravity * 100)
    return float(np.mean(errors)) if errors else None


def dynamic_consistency(
    height: np.ndarray,
    vertical_force: np.ndarray,
    mass_kg: float,
    fs: float,
    mask: np.ndarray,
    cutoff_hz: float = 6.0,
    gravity: float = 9.80665,
) -> tuple[float | None, float | None]:
    """Correlation and RMS (m/s²) of the CoM's vertical acceleration against F/m - g.

    Both are low-passed at ``cutoff_hz`` (zero-phase 4th-order Butterworth) before comparing, the
    CoM differentiated twice by central differences; only frames in ``mask`` (wrench-complete)
    at least 0.1 s from its edges count, where the filters' edge effects have died out."""
    from scipy.signal import butter, sosfiltfilt

    height = np.asarray(height, dtype=float)
    mask = np.asarray(mask, dtype=bool) & np.isfinite(height) & np.isfinite(vertical_force)
    if mask.sum() < max(10, 0.3 * fs):
        return None, None
    sos = butter(2, min(cutoff_hz, 0.45 * fs), fs=fs, output="sos")
    filled = np.where(
        np.isfinite(height),
        height,
        np.interp(
            np.arange(len(height)), np.flatnonzero(np.isfinite(height)), height[np.isfinite(height)]
        ),
    )
    force = np.where(np.isfinite(vertical_force), vertical_force, 0.0)
    z = sosfiltfilt(sos, filled)
    acc_kin = np.gradient(np.gradient(z, 1 / fs), 1 / fs)
    acc_force = sosfiltfilt(sos, force / mass_kg - gravity)
    edge = int(0.1 * fs)
    keep = mask.copy()
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for start, stop in zip(edges[0::2], edges[1::2], strict=True):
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
