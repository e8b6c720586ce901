"""Analog rate to point rate: anti-aliased polyphase resampling of plate signals.

Analog sample j is at t = j / analog_rate, point frame i at i / point_rate."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .._shared.dsp import resample_poly
from ..errors import ComfusionError

__all__ = ["resample_to_points"]


def resample_to_points(
    signal: np.ndarray, analog_rate_hz: float, point_rate_hz: float, n_frames: int
) -> np.ndarray:
    """Resample an analog-rate signal (n_samples, ...) to the point frames (n_frames, ...).

    Analog sample j is at t = j / analog_rate, point frame i at t = i / point_rate. A polyphase FIR
    (``resample_poly``, Kaiser window, as scipy.signal's) low-passes below the point Nyquist
    frequency before decimating, so plate noise above it cannot alias into the CoM band; the rate
    ratio may be any rational number. NaN samples are bridged by linear interpolation for the filter
    and the point frames whose filter window touched one are returned as NaN.
    """
    signal = np.asarray(signal, dtype=float)
    if analog_rate_hz == point_rate_hz:
        out = signal[:n_frames]
    else:
        ratio = Fraction(point_rate_hz / analog_rate_hz).limit_denominator(10_000)
        up, down = ratio.numerator, ratio.denominator
        flat = signal.reshape(len(signal), -1)
        bad = ~np.isfinite(flat)
        if bad.any():
            flat = flat.copy()
            samples = np.arange(len(flat))
            for k in np.flatnonzero(bad.any(axis=0)):
                good = ~bad[:, k]
                flat[:, k] = np.interp(samples, samples[good], flat[good, k]) if good.any() else 0
        out = resample_poly(flat, up, down, axis=0, padtype="line")
        if bad.any():
            # a point frame is invalid when a bad sample lies within the filter's half-length
            half = 10 * max(up, down)
            positions = (np.arange(len(out)) * down / up).round().astype(int)
            bad_any = bad.any(axis=1).astype(float)
            kernel = np.ones(2 * (half // up) + 1)
            spread = np.convolve(bad_any, kernel, mode="same") > 0
            out[spread[np.clip(positions, 0, len(spread) - 1)]] = np.nan
        out = out.reshape((len(out),) + signal.shape[1:])
    if len(out) < n_frames:
        raise ComfusionError(
            f"the analog data cover {len(out)} point frames, the trial has {n_frames}"
        )
    return out[:n_frames]
