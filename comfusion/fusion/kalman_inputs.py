"""What the Kalman estimators take from the trial's signals: the checks of the (n, 3) signals
and (n,) masks, and kin's Savitzky-Golay velocity (the second measurement of Masuya &
Sugihara's filter, eq. 18, also used by :mod:`.noise` to measure its error).

The velocity is the slope at ``t_k + lead dt`` of a local quadratic least-squares fit of kin
(m) over an odd window of about one acceleration correlation time, trailing (causal) or centred
(zero phase); in m/s. Signals in SI, lab frame, time on axis 0.

Imports: numpy, :mod:`comfusion.errors`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from ..errors import ComfusionError

__all__: list[str] = []


def _velocity_window(motion_time: float, dt: float, n: int) -> int:
    """Odd Savitzky-Golay window spanning about one ``motion_time`` (>= 5, <= n samples)."""
    return 2 * max(2, min(round(motion_time / dt / 2), (n - 1) // 2)) + 1


def _slope_weights(window: int, causal: bool, lead: float, dt: float) -> NDArray[np.float64]:
    """FIR weights (window,) of the slope at ``t_k + lead * dt`` of a quadratic least-squares
    fit over ``window`` samples, trailing (causal: the last sample is k) or centred on k."""
    pos = window - 1 if causal else window // 2
    tau = (np.arange(window) - pos - lead) * dt
    return np.linalg.pinv(np.column_stack([np.ones(window), tau, tau**2]))[1]


def _kin_velocity(
    kin: NDArray[np.float64],
    dt: float,
    motion_time: Sequence[float],
    causal: bool,
    lead: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Savitzky-Golay (quadratic) velocity of kin, (n, 3) m/s, and its noise gain sum(h²), (3,).

    The slope at ``t_k + lead * dt`` of a quadratic least-squares fit over an odd window that
    spans about one ``motion_time`` of each axis (at most the trial, at least 5 samples), either
    trailing (causal: samples up to k) or centred on k. NaN wherever the window touches a gap or
    the array end.
    """
    n = kin.shape[0]
    velocity = np.full((n, 3), np.nan)
    gains = np.empty(3)
    for axis in range(3):
        window = _velocity_window(motion_time[axis], dt, n)
        weights = _slope_weights(window, causal, lead, dt)
        pos = window - 1 if causal else window // 2
        gains[axis] = float(weights @ weights)
        if n >= window:
            windows = sliding_window_view(kin[:, axis], window)
            velocity[pos : pos + windows.shape[0], axis] = windows @ weights
    return velocity, gains


def _check_common(
    kin: ArrayLike, acc: ArrayLike, fs: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    try:
        rate = float(fs)
    except (TypeError, ValueError):
        raise ComfusionError(f"fs must be a number in Hz, got {fs!r}") from None
    if not (math.isfinite(rate) and rate > 0):
        raise ComfusionError(f"fs must be finite and > 0 Hz, got {fs!r}")
    kin_a = _as_signal("kin", kin, None)
    if not np.isfinite(kin_a).any():
        raise ComfusionError("kin has no finite value: nothing to estimate the CoM from")
    acc_a = _as_signal("acc", acc, kin_a.shape[0])
    return kin_a, acc_a, 1.0 / rate


def _as_signal(name: str, x: ArrayLike, n: int | None) -> NDArray[np.float64]:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ComfusionError(f"{name} must be a numeric (n, 3) array") from None
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ComfusionError(f"{name} must have shape (n, 3) with n >= 1, got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ComfusionError(f"{name} has {a.shape[0]} frames but kin has {n}")
    if np.isinf(a).any():
        raise ComfusionError(f"{name} contains infinite values (missing data must be NaN)")
    return a


def _as_mask(name: str, m: ArrayLike, n: int) -> NDArray[np.bool_]:
    a = np.asarray(m)
    if a.shape != (n,):
        raise ComfusionError(f"{name} must be a boolean array of shape ({n},), got {a.shape}")
    if a.dtype != bool:
        if not np.isin(a, (0, 1)).all():
            raise ComfusionError(f"{name} must be boolean (or 0/1)")
        a = a.astype(bool)
    return a


def _moment_frames(
    contact: NDArray[np.bool_],
    complete: NDArray[np.bool_],
    force: NDArray[np.float64],
    moment: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """(n,) bool: the frames where the moment equation ``-[f x] p = tau`` can be used: contact,
    a complete wrench, finite force (N) and moment (N·m)."""
    return contact & complete & np.isfinite(force).all(axis=1) & np.isfinite(moment).all(axis=1)
