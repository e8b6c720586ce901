"""Design of the complementary filter of Carpentier et al. (2015): continuous prototypes, their
Tustin discretisation, frequency responses and zero-phase weights.

Owns :class:`ComplementaryDesign` (the three filters for given crossovers and rate),
:class:`DesignResponse` (their complex responses) and :class:`ZeroPhaseWeights` (the real weights
of zero-phase fusion). Applying the filters to signals is :mod:`.complementary`'s.

The three estimates fused (``kin`` and ``cp`` in m, ``acc`` in m/s²) are weighted by H1 (a
band-pass around [f2, f1]), H2 (double-integrating, at high frequency) and H3 (at low frequency).

Continuous design (paper eq. 22-25), with t1 = 1/(2 pi f1), t2 = 1/(2 pi f2)::

    s²H2 = (s t1)² / (1 + s t1)²,   H3 = 1 / (1 + s t2)²,   H1 = 1 - s²H2 - H3

so that H1 + s²H2 + H3 = 1 and the true CoM passes with unit gain and zero phase.

Discretisation: one discrete differentiator, the Tustin (bilinear) map ``D(z) = 2 fs (z-1)/(z+1)``,
is substituted for s in every filter, and H1(z) is the bilinear image of the exact rational H1(s).
Because the bilinear map is an algebra homomorphism on rational functions, the discrete set is
exactly complementary: ``H1(z) + D(z)² H2(z) + H3(z) = 1`` on the whole unit circle (to rounding).
On the unit circle ``D = j Ω`` with the warped angular frequency ``Ω = 2 fs tan(pi f / fs)``: the
discrete responses are the continuous ones evaluated at Ω instead of ω = 2 pi f.

Units: frequencies in Hz, time constants in s, H2 in s² (m per m/s²), D in 1/s.

Imports: numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared.dsp` (numpy versions of the
scipy.signal design functions, without its import cost); scipy only for ``output="sos"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from .._shared import dsp
from ..errors import ComfusionError

__all__ = ["ComplementaryDesign", "DesignResponse", "ZeroPhaseWeights"]

Output = Literal["zpk", "ba", "sos"]


@dataclass(frozen=True)
class DesignResponse:
    """Complex frequency responses of the discrete filters, one value per frequency.

    ``h1`` (kin -> com, dimensionless), ``h2`` (acc -> com, in s² = m per m/s²), ``h3`` (cp -> com,
    dimensionless) and ``d`` (the discrete differentiator D, in 1/s). The complementarity identity
    reads ``h1 + d**2 * h2 + h3 == 1``.
    """

    freqs_hz: np.ndarray
    h1: np.ndarray
    h2: np.ndarray
    h3: np.ndarray
    d: np.ndarray


@dataclass(frozen=True)
class ZeroPhaseWeights:
    """Real (zero-phase) weights of the zero-phase fusion, one value per frequency.

    ``kin`` and ``cp`` are dimensionless; ``acc`` is in s² (m of CoM per m/s² of acceleration) and
    is negative, since a sinusoid's acceleration is -Ω² times its position. ``acc_position`` is
    the weight the acceleration path gives to the position, ``D² * acc = Ω⁴ |H2|²`` (>= 0), so
    that ``kin + acc_position + cp == 1``.
    """

    freqs_hz: np.ndarray
    kin: np.ndarray
    acc: np.ndarray
    cp: np.ndarray
    acc_position: np.ndarray


@dataclass(frozen=True)
class ComplementaryDesign:
    """The three-signal complementary filter, designed in s and discretised with Tustin.

    Parameters are the crossover frequencies ``f1_hz`` (acc/kin, default use 4 Hz) and ``f2_hz``
    (kin/cp, default use 0.4 Hz) and the sampling rate ``fs_hz`` of the signals (the point rate).
    Requires 0 < f2 < f1 < fs/2.

    Discretisation bound. For a smooth CoM ``c`` fused with its ANALYTIC second derivative
    (``kin = cp = c``, ``acc = c''``) the causal output error is ``H2(z) (c'' - D(z)² c)``; for a
    sinusoid of frequency f (Hz) in steady state its amplitude relative to the sinusoid's is
    exactly::

        eps_causal(f) = t1² (Ω² - ω²) / (1 + t1² Ω²),   ω = 2 pi f,  Ω = 2 fs tan(pi f / fs)

    ~ (2/3) (pi f/fs)² (f/f1)² / (1 + (f/f1)²) when f << fs; zero-phase fusion has
    ``eps_zero_phase(f) = eps_causal(f) t1² Ω² / (1 + t1² Ω²)`` (smaller). For a sum of sinusoids
    the error is bounded by the amplitude-weighted sum of these; constants, ramps and parabolas
    pass exactly (the Tustin second derivative is exact on quadratics). See
    :meth:`discretisation_error`.
    """

    f1_hz: float
    f2_hz: float
    fs_hz: float

    def __post_init__(self) -> None:
        values = {"f1": self.f1_hz, "f2": self.f2_hz, "fs": self.fs_hz}
        for name, value in values.items():
            if not isinstance(value, int | float | np.floating | np.integer) or not math.isfinite(
                float(value)
            ):
                raise ComfusionError(f"{name} must be a finite number, got {value!r}")
            if value <= 0:
                raise ComfusionError(f"{name} must be > 0 Hz, got {value}")
        nyquist = self.fs_hz / 2.0
        if self.f1_hz >= nyquist:
            raise ComfusionError(
                f"f1 = {self.f1_hz} Hz must be below the Nyquist frequency {nyquist} Hz"
            )
        if self.f2_hz >= self.f1_hz:
            raise ComfusionError(f"f2 = {self.f2_hz} Hz must be below f1 = {self.f1_hz} Hz")

    @property
    def tau1_s(self) -> float:
        """Inverse pulsation t1 = 1/(2 pi f1) of the acc/kin crossover (s)."""
        return 1.0 / (2.0 * math.pi * self.f1_hz)

    @property
    def tau2_s(self) -> float:
        """Inverse pulsation t2 = 1/(2 pi f2) of the kin/cp crossover (s)."""
        return 1.0 / (2.0 * math.pi * self.f2_hz)

    # -- continuous prototypes (zeros, poles, gain in s) ---------------------------------------

    @cached_property
    def _analog(self) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
        t1, t2 = self.tau1_s, self.tau2_s
        w1, w2 = 1.0 / t1, 1.0 / t2
        # H1(s) = s (2 t1 t2² s² + (t2² + 4 t1 t2 - t1²) s + 2 t2) / (t1² t2² (s+w1)² (s+w2)²)
        quad = np.array([2.0 * t1 * t2**2, t2**2 + 4.0 * t1 * t2 - t1**2, 2.0 * t2])
        h1_zeros = np.concatenate([[0.0], np.roots(quad)])
        p1, p2 = np.full(2, -w1), np.full(2, -w2)
        return {
            "h1": (h1_zeros, np.concatenate([p1, p2]), 2.0 / t1),
            "h2": (np.empty(0), p1, 1.0),  # t1²/(1+s t1)² = 1/(s+w1)²
            "h3": (np.empty(0), p2, w2**2),
            "d2h2": (np.zeros(2), p1, 1.0),  # (s t1)²/(1+s t1)²
            "dh2": (np.zeros(1), p1, 1.0),  # s H2, the zero-phase acceleration factor
            # the velocity filters: s H3 on cp, s (1 - s²H2) = s (1 + 2 s t1) / (1 + s t1)² on kin
            "dh3": (np.zeros(1), p2, w2**2),
            "dk": (np.array([0.0, -0.5 * w1]), p1, 2.0 / t1),
        }

    @cached_property
    def _digital(self) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
        out = {}
        for name, (z, p, k) in self._analog.items():
            zd, pd, kd = dsp.bilinear_zpk(z, p, k, self.fs_hz)
            out[name] = (zd, pd, float(np.real(kd)))
        return out

    @cached_property
    def _ba(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        for name, (z, p, k) in self._digital.items():
            b, a = dsp.zpk2tf(z, p, k)
            out[name] = (np.real(b), np.real(a))
        return out

    def _filter(self, name: str, output: Output):
        if output == "zpk":
            z, p, k = self._digital[name]
            return z.copy(), p.copy(), k
        if output == "ba":
            b, a = self._ba[name]
            return b.copy(), a.copy()
        if output == "sos":
            from scipy import signal  # second-order sections only on request, never on a run

            return signal.zpk2sos(*self._digital[name])
        raise ComfusionError(f"unknown filter output {output!r}: use 'zpk', 'ba' or 'sos'")

    def h1(self, output: Output = "ba"):
        """Discrete H1(z), the kin band-pass, as ``(b, a)``, ``sos`` or ``(z, p, k)``."""
        return self._filter("h1", output)

    def h2(self, output: Output = "ba"):
        """Discrete H2(z) (s² = m per m/s²), the double-integrating acc low-pass."""
        return self._filter("h2", output)

    def h3(self, output: Output = "ba"):
        """Discrete H3(z), the cp low-pass."""
        return self._filter("h3", output)

    def d2h2(self, output: Output = "ba"):
        """Discrete D(z)² H2(z), the high-pass weight acc gives to the position (dimensionless)."""
        return self._filter("d2h2", output)

    def dh2(self, output: Output = "ba"):
        """Discrete F(z) = D(z) H2(z) (s): applied forward-backward, ``-|F|²`` is the zero-phase
        acc weight, since F(z) F(1/z) = -D(z)² H2(z) H2(1/z) on the unit circle."""
        return self._filter("dh2", output)

    def dh3(self, output: Output = "ba"):
        """Discrete D(z) H3(z) (1/s): cp's path to the CoM velocity."""
        return self._filter("dh3", output)

    def dk(self, output: Output = "ba"):
        """Discrete D(z) (1 - D(z)² H2(z)) (1/s): kin's path to the CoM velocity in the causal
        filter, ``D (H1 + H3)``; ``D H1 = dk - dh3``."""
        return self._filter("dk", output)

    def differentiator(self) -> tuple[np.ndarray, np.ndarray]:
        """The implied discrete differentiator D(z) = 2 fs (1 - z⁻¹)/(1 + z⁻¹) (1/s) as (b, a).

        It has a pole at z = -1 (Nyquist): it is never applied on its own, only inside H2 and
        D²H2, whose zeros at z = -1 cancel it.
        """
        return np.array([2.0 * self.fs_hz, -2.0 * self.fs_hz]), np.array([1.0, 1.0])

    # -- responses ------------------------------------------------------------------------------

    def _response(self, name: str, freqs_hz: np.ndarray) -> np.ndarray:
        z, p, k = self._digital[name]
        return dsp.freqz_zpk(z, p, k, worN=freqs_hz, fs=self.fs_hz)[1]

    def frequency_response(self, freqs_hz: np.ndarray) -> DesignResponse:
        """Responses of the discrete H1, H2, H3 and D at ``freqs_hz`` (Hz, 1-D, in [0, fs/2)).

        Each filter is evaluated from its own zeros, poles and gain (not from the identity), so
        that ``h1 + d**2 * h2 + h3 - 1`` measures how complementary the discrete set is.
        """
        freqs = _frequencies(freqs_hz, self.fs_hz)
        b, a = self.differentiator()
        d = dsp.freqz(b, a, worN=freqs, fs=self.fs_hz)[1]
        return DesignResponse(
            freqs_hz=freqs,
            h1=self._response("h1", freqs),
            h2=self._response("h2", freqs),
            h3=self._response("h3", freqs),
            d=d,
        )

    def zero_phase_weights(self, freqs_hz: np.ndarray) -> ZeroPhaseWeights:
        """Real weights applied by :func:`fuse_zero_phase` at ``freqs_hz`` (Hz, in [0, fs/2)).

        ``cp = |H3|²`` and ``acc = -|D H2|²`` are what the forward-backward filters apply;
        ``kin = 1 - |D² H2|² - |H3|²`` is what ``kin`` minus its two forward-backward filtered
        copies applies. Each is computed from the discrete filters' own responses.
        """
        freqs = _frequencies(freqs_hz, self.fs_hz)
        h3 = np.abs(self._response("h3", freqs)) ** 2
        g = np.abs(self._response("d2h2", freqs)) ** 2
        f = np.abs(self._response("dh2", freqs)) ** 2
        return ZeroPhaseWeights(freqs_hz=freqs, kin=1.0 - g - h3, acc=-f, cp=h3, acc_position=g)

    def discretisation_error(
        self, freqs_hz: np.ndarray, mode: Literal["causal", "zero-phase"] = "causal"
    ) -> np.ndarray:
        """Relative steady-state error of fusing a sinusoid with its analytic second derivative.

        ``freqs_hz`` (Hz, in [0, fs/2)); returns the error amplitude divided by the sinusoid's
        amplitude, ``|H2(z)| |Ω² - ω²|`` (causal) or ``|D H2|² |Ω² - ω²|`` (zero-phase); see the
        class docstring for the closed forms.
        """
        freqs = _frequencies(freqs_hz, self.fs_hz)
        t1 = self.tau1_s
        omega = 2.0 * math.pi * freqs
        warped = 2.0 * self.fs_hz * np.tan(math.pi * freqs / self.fs_hz)
        causal = t1**2 * (warped**2 - omega**2) / (1.0 + (t1 * warped) ** 2)
        if mode == "causal":
            return causal
        if mode == "zero-phase":
            return causal * (t1 * warped) ** 2 / (1.0 + (t1 * warped) ** 2)
        raise ComfusionError(f"unknown mode {mode!r}: use 'causal' or 'zero-phase'")


def _frequencies(freqs_hz: np.ndarray, fs_hz: float) -> np.ndarray:
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    if freqs.ndim != 1 or not np.all(np.isfinite(freqs)):
        raise ComfusionError("frequencies must be a finite 1-D array in Hz")
    if np.any(freqs < 0) or np.any(freqs >= fs_hz / 2.0):
        raise ComfusionError(f"frequencies must lie in [0, {fs_hz / 2.0}) Hz (below Nyquist)")
    return freqs
