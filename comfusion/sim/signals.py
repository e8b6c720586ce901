"""Signals of time the simulator is made of: C2 blends and bumps, quintic joins, periodic series
with their derivatives, 8th-order central differences, and band-limited noise.

Every motion the simulator designs is built from these pieces, so that positions are C2 and the
accelerations (hence the wrench) are continuous. Functions of a normalised time x in [0, 1] are
dimensionless; series and differences keep the unit of their samples (per s, per s² for the
derivatives); rates in Hz.

Imports: numpy and scipy only.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = [
    "PAD",
    "FourierSeries",
    "PeriodicSeries",
    "band_noise",
    "bump",
    "differentiate",
    "early_bump",
    "late_bump",
    "periodic_first_difference",
    "quintic",
    "quintic_c2",
    "skewed_bump",
    "smoothstep",
]

# 8th-order central differences (first and second derivative), half-width 4.
_D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
PAD = 4  # samples the differences need on each side


def smoothstep(x: np.ndarray) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1] with zero first and second derivatives at both ends (C2)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def bump(x: np.ndarray) -> np.ndarray:
    """64 x^3 (1 - x)^3 on [0, 1], 0 outside: peak 1 at 0.5, C2 at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return 64.0 * (x * (1.0 - x)) ** 3


def late_bump(x: np.ndarray) -> np.ndarray:
    """x^10 (1 - x)^3 scaled to a peak of 1 (at x = 10/13): the foot hovers in late swing and
    comes down onto the heel only at the end (C2 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    peak = (10 / 13) ** 10 * (3 / 13) ** 3
    return x**10 * (1.0 - x) ** 3 / peak


def early_bump(x: np.ndarray) -> np.ndarray:
    """x^3 (1 - x)^6 scaled to a peak of 1 (at x = 1/3): the heel rises early in swing while the
    knee flexes (C2 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    peak = (1 / 3) ** 3 * (2 / 3) ** 6
    return x**3 * (1.0 - x) ** 6 / peak


def skewed_bump(x: np.ndarray, a: int, b: int) -> np.ndarray:
    """x^a (1 - x)^b scaled to a peak of 1 (at x = a / (a + b)); C2 at both ends for a, b >= 3."""
    x = np.clip(x, 0.0, 1.0)
    top = a / (a + b)
    return x**a * (1.0 - x) ** b / (top**a * (1.0 - top) ** b)


def quintic(x: np.ndarray, p0, v0, p1, v1) -> np.ndarray:
    """Quintic on [0, 1] from p0 (slope v0) to p1 (slope v1), zero second derivative at both
    ends; p and v broadcast as (..., k) against x (n,) -> (n, k)."""
    x = np.clip(x, 0.0, 1.0)[:, None]
    x3, x4, x5 = x**3, x**4, x**5
    return (
        (1 - 10 * x3 + 15 * x4 - 6 * x5) * p0
        + (x - 6 * x3 + 8 * x4 - 3 * x5) * v0
        + (10 * x3 - 15 * x4 + 6 * x5) * p1
        + (-4 * x3 + 7 * x4 - 3 * x5) * v1
    )


def quintic_c2(x: np.ndarray, p0, v0, a0, p1, v1, a1, length: float) -> np.ndarray:
    """Quintic on [0, length] matching value, slope and curvature at both ends; (n,) x in [0, 1],
    end values (k,) -> (n, k)."""
    x = x[:, None]
    x2, x3, x4, x5 = x**2, x**3, x**4, x**5
    return (
        (1 - 10 * x3 + 15 * x4 - 6 * x5) * p0
        + (x - 6 * x3 + 8 * x4 - 3 * x5) * length * v0
        + (0.5 * x2 - 1.5 * x3 + 1.5 * x4 - 0.5 * x5) * length**2 * a0
        + (10 * x3 - 15 * x4 + 6 * x5) * p1
        + (-4 * x3 + 7 * x4 - 3 * x5) * length * v1
        + (0.5 * x3 - x4 + 0.5 * x5) * length**2 * a1
    )


def differentiate(values: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second time derivative of samples padded by ``PAD`` on both ends.

    ``values`` (n + 2 PAD, ...) at spacing ``h``; returns three (n, ...) arrays (8th order).
    """
    n = values.shape[0] - 2 * PAD
    d1 = np.zeros((n, *values.shape[1:]))
    d2 = np.zeros_like(d1)
    for k in range(2 * PAD + 1):
        window = values[k : k + n]
        if _D1[k]:
            d1 += _D1[k] * window
        d2 += _D2[k] * window
    return values[PAD : PAD + n], d1 / h, d2 / (h * h)


def periodic_first_difference(m: int, h: float):
    """(m, m) sparse 8th-order central first difference on a periodic grid of spacing h."""
    from scipy import sparse

    offsets = np.arange(-PAD, PAD + 1)
    rows = np.repeat(np.arange(m), len(offsets))
    cols = (rows + np.tile(offsets, m)) % m
    return sparse.csr_matrix((np.tile(_D1, m) / h, (rows, cols)), shape=(m, m))


class PeriodicSeries:
    """A real periodic function from samples on one period, evaluated (with derivatives) by its
    Fourier series at any time."""

    def __init__(self, t0: float, period: float, samples: np.ndarray) -> None:
        m = len(samples)
        coefficients = np.fft.rfft(samples, axis=0) / m
        coefficients[1:] *= 2.0
        if m % 2 == 0:
            coefficients[-1] = 0.0  # drop the Nyquist term: the samples are smooth
        # Keep the harmonics that matter to 1e-9 m (or 1e-9 m/s^2 for the acceleration).
        omega = 2 * np.pi * np.arange(len(coefficients)) / period
        size = np.abs(coefficients).reshape(len(coefficients), -1).max(axis=1)
        needed = np.flatnonzero(size * np.maximum(1.0, omega**2) > 1e-9)
        coefficients = coefficients[: (needed[-1] + 1 if len(needed) else 1)]
        self.t0, self.period, self.coefficients = t0, period, coefficients
        self.omega = 2 * np.pi * np.arange(len(coefficients)) / period

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = [np.zeros((len(t), *self.coefficients.shape[1:])) for _ in range(3)]
        for start in range(0, len(t), 4096):
            tau = t[start : start + 4096] - self.t0
            phase = np.exp(1j * np.outer(tau, self.omega))  # (chunk, K)
            for order in range(3):
                weights = self.coefficients * ((1j * self.omega) ** order).reshape(
                    -1, *([1] * (self.coefficients.ndim - 1))
                )
                out[order][start : start + 4096] = np.real(
                    np.tensordot(phase, weights, axes=(1, 0))
                )
        return out[0], out[1], out[2]


class FourierSeries:
    """Real periodic functions (columns) as a truncated Fourier series: value at times t."""

    def __init__(self, t0: float, period: float, harmonics: int, coefficients: np.ndarray):
        self.t0, self.period, self.harmonics = t0, period, harmonics
        self.coefficients = coefficients  # (2 harmonics + 1, columns): a0, a1, b1, a2, b2, ...

    def basis(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """(n, 2 K + 1) basis functions (or their ``order``-th time derivative) at t."""
        omega = 2 * np.pi / self.period * np.arange(1, self.harmonics + 1)
        phase = np.outer(t - self.t0, omega)
        out = np.zeros((len(t), 2 * self.harmonics + 1))
        out[:, 0] = 1.0 if order == 0 else 0.0
        scale = omega**order
        shift = order * np.pi / 2
        out[:, 1::2] = scale * np.cos(phase + shift)
        out[:, 2::2] = scale * np.sin(phase + shift)
        return out

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.basis(np.asarray(t, dtype=float)) @ self.coefficients


def band_noise(rng, n: int, columns: int, low: float, high: float, rate: float) -> np.ndarray:
    """(n, columns) Gaussian noise band-limited to [low, high] Hz, unit SD per column."""
    white = rng.standard_normal((n + 2 * int(rate), columns))  # margin against edge effects
    sos = signal.butter(4, [low, high], btype="bandpass", fs=rate, output="sos")
    band = signal.sosfiltfilt(sos, white, axis=0)[int(rate) : int(rate) + n]
    return band / band.std(axis=0)
