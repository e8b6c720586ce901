"""The zero-phase low-pass every stage uses to look at the gait band (mass, masks, metrics).

One definition: a 2nd-order Butterworth section applied forward and backward (a 4th-order,
zero-phase response), cutoff capped at 0.45 x the sampling rate, NaN samples bridged for the
filter and restored afterwards.
"""

from __future__ import annotations

import numpy as np

from .arrays import interpolate_nan, missing_rows
from .dsp import butter, filtfilt

__all__ = ["GAIT_BAND_HZ", "lowpass"]

GAIT_BAND_HZ = 6.0  # the CoM's motion in walking and running lies below this (Hz)


def lowpass(x: np.ndarray, fs: float, cutoff_hz: float = GAIT_BAND_HZ) -> np.ndarray:
    """Zero-phase low-pass of ``x`` (n, ...) along axis 0, sampled at ``fs`` Hz; same units.

    Rows with a non-finite value are bridged linearly for the filter and are NaN in the result.
    A signal too short for the filter's padding (9 samples or fewer) is returned bridged and
    unfiltered.
    """
    missing = missing_rows(x)
    filled = interpolate_nan(x)
    b, a = butter(2, min(cutoff_hz, 0.45 * fs), fs)
    if len(filled) <= 3 * max(len(a), len(b)):  # filtfilt's default padding
        return filled
    out = filtfilt(b, a, filled, axis=0)
    out[missing] = np.nan
    return out
