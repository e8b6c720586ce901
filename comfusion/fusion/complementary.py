"""The complementary filter of Carpentier et al. (2015) applied to signals: initial conditions,
second-order sections, the streaming (causal) filter and zero-phase fusion.

Three estimates of the centre of mass (CoM) are fused, each where it is trusted:

- ``kin`` (m), the geometric CoM, in the middle band (weight H1, a band-pass around [f2, f1]);
- ``acc`` (m/s²), the CoM acceleration f/m - g, at high frequency (weight H2, double-integrating);
- ``cp`` (m), the projection of ``kin`` on the central axis of the contact wrench, at low frequency
  (weight H3).

The filters themselves (paper eq. 22-25, discretised with Tustin so that H1 + D²H2 + H3 = 1
exactly) are designed by :class:`.design.ComplementaryDesign`. Here the fusion is computed as
``com = (kin - H3 kin - D²H2 kin) + H2 acc + H3 cp`` (causal, :class:`ComplementaryFilter`,
:func:`fuse_causal`) or with the zero-phase weights ``|H3|²``, ``-|D H2|²`` and
``1 - |D²H2|² - |H3|²`` applied forward-backward (:func:`fuse_zero_phase`).

Ends. Every filter starts in the steady state of a polynomial history fitted to the data
(:class:`InitialCondition`, :func:`estimate_initial_condition`), not from zeros: the CoM of a
walking subject has a position, a 1.3 m/s velocity and an acceleration at the first sample.
Zero-phase fusion treats the last sample the same way, in reversed time.

Everything here is SI, time on axis 0, channels (typically the three lab axes) on axis 1.

Imports: numpy, :mod:`comfusion.errors`, :mod:`.design`; scipy.signal only inside the functions
that filter.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from .._shared import dsp
from ..errors import ComfusionError, DataWarning
from .design import ComplementaryDesign

__all__ = [
    "ComplementaryFilter",
    "FusionResult",
    "InitialCondition",
    "estimate_initial_condition",
    "fuse_causal",
    "fuse_zero_phase",
]


# ----------------------------------------------------------------------------------------------
# results, initial conditions, input checks
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FusionResult:
    """Fused CoM and the three filtered contributions, all in m and of the inputs' shape.

    ``com`` is computed as ``kin_part + acc_part + cp_part`` (in that order), so the parts sum to
    it exactly.
    """

    com: np.ndarray
    kin_part: np.ndarray
    acc_part: np.ndarray
    cp_part: np.ndarray
    velocity: np.ndarray | None = None  # m/s, the derivative filters' output (when asked for)


@dataclass(frozen=True)
class InitialCondition:
    """The polynomial history that defines the filter states before the first sample.

    Every filter starts in its steady state for an input that has followed, for ever before
    the first sample (t <= 0, s):

    - the fast filters (time constant t1: H2 on acc, D²H2 on kin): ``kin = position +
      velocity t + acceleration t²/2`` and ``acc = acceleration``, the CoM's local state;
    - the slow filters (time constant t2: H3 on kin and on cp): ``kin = trend_position +
      trend_velocity t`` and ``cp = kin + cp_offset``. An acceleration extrapolated over their
      seconds-long memory would be unphysical; the trend defaults to the local position and
      velocity.

    The fused CoM depends only on each pair being consistent, which this guarantees; the trend
    matters for the individual contributions (``kin_part``, ``cp_part``). Fields in m, m/s,
    m/s², m, m, m/s; each a scalar or one value per channel (shape ``(k,)``).
    """

    position: np.ndarray | float
    velocity: np.ndarray | float
    acceleration: np.ndarray | float
    cp_offset: np.ndarray | float = 0.0
    trend_position: np.ndarray | float | None = None
    trend_velocity: np.ndarray | float | None = None

    def _arrays(self) -> tuple[tuple[int, ...], tuple[np.ndarray, ...]]:
        """Channel shape and the six fields as float (k,) arrays (trend filled in)."""
        values = [
            self.position,
            self.velocity,
            self.acceleration,
            self.cp_offset,
            self.position if self.trend_position is None else self.trend_position,
            self.velocity if self.trend_velocity is None else self.trend_velocity,
        ]
        arrays = [np.asarray(v, dtype=float) for v in values]
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays))
        except ValueError:
            raise ComfusionError("initial condition fields have inconsistent shapes") from None
        if len(shape) > 1:
            raise ComfusionError(f"initial condition must be one value per channel, got {shape}")
        if not all(np.isfinite(a).all() for a in arrays):
            raise ComfusionError("initial condition has NaN/inf values")
        return shape, tuple(np.broadcast_to(a, shape).reshape(-1) for a in arrays)


# The local quadratic (position, velocity, acceleration bias) is fitted to the first 0.5 s;
# the trend and the cp offset are fits weighted by the H3 impulse response over up to 8 t2
# (3.2 s at f2 = 0.4 Hz).
_FIT_S = 0.5
_LEVEL_TAU2 = 8.0
# Zero-phase mode extends each end by 12 time constants of the filter: the forward pass's
# memory of the data has decayed there to (1 + 12) exp(-12) = 8e-5 when the backward pass starts.
_PAD_TAU = 12.0


# The shortest trial accepted: the start fit uses whatever is available up to _FIT_S (a single
# running stance recorded alone lasts about 0.3 s).
_MIN_S = 0.1


def _min_samples(fs_hz: float) -> int:
    return max(5, round(_MIN_S * fs_hz))


def _fit_samples(fs_hz: float) -> int:
    return max(3, round(_FIT_S * fs_hz))


def _check_signals(
    kin: np.ndarray, acc: np.ndarray, cp: np.ndarray, min_samples: int, fs_hz: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Validate three (n,) or (n, k) signals; return float (n, k) copies and the channel shape."""
    arrays = []
    for name, x in (("kin", kin), ("acc", acc), ("cp", cp)):
        a = np.asarray(x, dtype=float)
        if a.ndim not in (1, 2):
            raise ComfusionError(f"{name} must have shape (n,) or (n, k), got {a.shape}")
        if not np.isfinite(a).all():
            bad = int(np.count_nonzero(~np.isfinite(a)))
            raise ComfusionError(f"{name} has {bad} NaN/inf value(s): fill gaps before filtering")
        arrays.append(a)
    if not arrays[0].shape == arrays[1].shape == arrays[2].shape:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ComfusionError(f"kin, acc and cp must have the same shape, got {shapes}")
    n = arrays[0].shape[0]
    if n < min_samples:
        raise ComfusionError(
            f"too short to filter: {n} sample(s), need at least {min_samples} "
            f"({min_samples / fs_hz:.3g} s at {fs_hz:g} Hz)"
        )
    kin2, acc2, cp2 = (a.reshape(n, -1) for a in arrays)
    return kin2, acc2, cp2, arrays[0].shape[1:]


def _weighted_polyfit(t: np.ndarray, y: np.ndarray, degree: int, weights=None) -> np.ndarray:
    """Coefficients (degree + 1, k), lowest first, of the least-squares fit of (m, k) ``y``."""
    vander = np.vander(t, degree + 1, increasing=True)
    if weights is not None:
        root = np.sqrt(weights)[:, None]
        vander, y = vander * root, y * root
    return np.linalg.lstsq(vander, y, rcond=None)[0]


def _fit_start(
    kin: np.ndarray, acc: np.ndarray, cp: np.ndarray, design: ComplementaryDesign
) -> tuple[np.ndarray, ...]:
    """The six :class:`InitialCondition` fields, each (k,), at the start of (n, k) signals.

    Position and velocity: quadratic fit of kin minus the double integral of acc (trapezoidal,
    the exact inverse of the Tustin differentiator): acc carries the CoM's oscillation, so the
    fit only follows the slow rest, and its quadratic term is the bias of acc. Acceleration:
    the first acc sample less that bias (a smoothed acc would miss the oscillation, and its
    error shows in the fused CoM at high rates). Trend and cp offset: line fit of kin and mean
    of cp - kin weighted by the H3 impulse response, the mirror image of the memory that the
    slow filters have in steady operation.
    """
    fs = design.fs_hz
    m = min(kin.shape[0], _fit_samples(fs))
    t = np.arange(m) / fs
    zero = np.zeros((1, kin.shape[1]))
    vel = np.concatenate([zero, np.cumsum(acc[1:m] + acc[: m - 1], axis=0) / (2.0 * fs)])
    pos = np.concatenate([zero, np.cumsum(vel[1:] + vel[:-1], axis=0) / (2.0 * fs)])
    local = _weighted_polyfit(t, kin[:m] - pos, 2)
    # the measured acceleration at the first sample, less the bias that the fit found
    acceleration = acc[0] + 2.0 * local[2]
    m_slow = min(kin.shape[0], math.ceil(_LEVEL_TAU2 * design.tau2_s * fs))
    weights = dsp.lfilter(*design.h3("ba"), np.eye(1, m_slow)[0])
    t_slow = np.arange(m_slow) / fs
    trend = _weighted_polyfit(t_slow, kin[:m_slow], 1, weights)
    offset = _weighted_polyfit(t_slow, cp[:m_slow] - kin[:m_slow], 0, weights)[0]
    return local[0], local[1], acceleration, offset, trend[0], trend[1]


def estimate_initial_condition(
    kin: np.ndarray, acc: np.ndarray, cp: np.ndarray, design: ComplementaryDesign
) -> InitialCondition:
    """Estimate the polynomial history before the first sample of (n,) or (n, k) signals.

    ``kin``, ``cp`` (m) and ``acc`` (m/s²) are sampled at ``design.fs_hz``, time on axis 0,
    starting at the first sample to be filtered. Position and velocity: quadratic fit of kin
    minus the double integral of acc over the first 0.5 s; acceleration: the first acc sample
    less the bias (quadratic term) of that fit; trend (line) and cp offset: fits of kin and
    cp - kin weighted by the H3 impulse response over up to 8 t2. Needs at least 3 samples;
    8 t2 (3.2 s at f2 = 0.4 Hz) gives the full fit.
    """
    kin2, acc2, cp2, shape = _check_signals(kin, acc, cp, 3, design.fs_hz)
    return InitialCondition(*(f.reshape(shape) for f in _fit_start(kin2, acc2, cp2, design)))


def _history(
    fields: tuple[np.ndarray, ...], fs_hz: float, shift_s: float = 0.0
) -> dict[str, np.ndarray]:
    """Sample-index polynomial coefficients (3, k) of the histories of each filter's input.

    ``fields`` are the six (k,) :class:`InitialCondition` fields at t = 0; the coefficients are
    in the index n counted from t = ``shift_s`` (n = 0 there). Keys: ``kin_fast`` and ``acc``
    (for the t1 filters), ``kin_slow`` and ``cp`` (for H3).
    """
    position, velocity, acceleration, cp_offset, trend_position, trend_velocity = fields
    zero = np.zeros_like(position)
    p = position + velocity * shift_s + 0.5 * acceleration * shift_s**2
    v = velocity + acceleration * shift_s
    slow = np.stack([trend_position + trend_velocity * shift_s, trend_velocity / fs_hz, zero])
    return {
        "kin_fast": np.stack([p, v / fs_hz, acceleration / (2.0 * fs_hz**2)]),
        "acc": np.stack([acceleration, zero, zero]),
        "kin_slow": slow,
        "cp": slow + np.stack([cp_offset, zero, zero]),
    }


class _Section:
    """One second-order filter applied with lfilter, and its polynomial steady states."""

    __slots__ = ("_gain", "_inv", "_state", "a", "b")

    def __init__(self, b: np.ndarray, a: np.ndarray) -> None:
        self.b = np.asarray(b, dtype=float) / a[0]
        self.a = np.asarray(a, dtype=float) / a[0]
        order = len(self.a) - 1
        b_full = np.concatenate([self.b, np.zeros(order + 1 - len(self.b))])
        # transposed direct form II, as lfilter: z[n] = A z[n-1] + B u[n], y[n] = z0[n-1] + b0 u[n]
        self._state = np.zeros((order, order))
        self._state[:, 0] = -self.a[1:]
        self._state[:-1, 1:] = np.eye(order - 1)
        self._gain = b_full[1:] - self.a[1:] * b_full[0]
        self._inv = np.linalg.inv(np.eye(order) - self._state)

    def steady_state(self, coef: np.ndarray) -> np.ndarray:
        """lfilter ``zi`` (order, k) after the input u[n] = c0 + c1 n + c2 n² for all n < 0.

        ``coef`` is (3, k). With the ansatz z[n] = Z0 + Z1 n + Z2 n², matching powers of n in
        z[n] = A z[n-1] + B u[n] gives three linear systems; zi is z[-1].
        """
        c0, c1, c2 = coef
        z2 = self._inv @ np.outer(self._gain, c2)
        z1 = self._inv @ (np.outer(self._gain, c1) - 2.0 * self._state @ z2)
        z0 = self._inv @ (np.outer(self._gain, c0) - self._state @ z1 + self._state @ z2)
        return z0 - z1 + z2

    def steady_output(self, coef: np.ndarray) -> np.ndarray:
        """Coefficients (3, k) of the steady-state output polynomial for the input ``coef``."""
        n = np.arange(3.0)[:, None]
        u = coef[0] + n * coef[1] + n**2 * coef[2]
        y = dsp.lfilter(self.b, self.a, u, axis=0, zi=self.steady_state(coef))[0]
        return np.stack(
            [y[0], (-3.0 * y[0] + 4.0 * y[1] - y[2]) / 2.0, (y[0] - 2 * y[1] + y[2]) / 2]
        )

    def apply(self, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return dsp.lfilter(self.b, self.a, x, axis=0, zi=zi)

    def apply_zero_phase(
        self,
        x: np.ndarray,
        start: np.ndarray,
        end: np.ndarray,
        backward: _Section | None = None,
    ) -> np.ndarray:
        """Forward-backward filter (n, k) ``x`` whose history before x[0] and future after
        x[-1] are the polynomials ``start`` and ``end`` (3, k), in index counted forward from
        x[0] and from x[-1] respectively (|H|² response, no phase). With ``backward``, that
        section makes the backward pass: H(z) B(1/z) (the velocity filters)."""
        backward = backward or self
        forward = self.apply(x, self.steady_state(start))[0]
        # the backward pass sees the forward output's steady response to the future polynomial,
        # written in reversed time (n -> -n)
        future = self.steady_output(end) * np.array([1.0, -1.0, 1.0])[:, None]
        return backward.apply(forward[::-1], backward.steady_state(future))[0][::-1]


# ----------------------------------------------------------------------------------------------
# causal (streaming) filter
# ----------------------------------------------------------------------------------------------


class ComplementaryFilter:
    """Streaming causal complementary filter (the paper's online estimator, issue #7).

    Build it from a :class:`ComplementaryDesign` and an :class:`InitialCondition` (or call
    :meth:`initialize` with the first samples of the data, or :meth:`set_initial_condition`),
    then feed samples to :meth:`update`: one sample (shape ``()`` or ``(k,)``, as the channels
    given at initialisation) or a chunk (``(m,)`` or ``(m, k)``). The state is carried between
    calls, so any chunking of the same data gives :func:`fuse_causal`'s result.

    The fusion is computed as ``com = (kin - H3 kin - D²H2 kin) + H2 acc + H3 cp``: three
    second-order filters (H3 on cp and kin together, H2, D²H2), designed once at construction.
    """

    def __init__(
        self, design: ComplementaryDesign, initial: InitialCondition | None = None
    ) -> None:
        self.design = design
        self._h3 = _Section(*design.h3("ba"))
        self._h2 = _Section(*design.h2("ba"))
        self._g = _Section(*design.d2h2("ba"))
        self._channels: tuple[int, ...] | None = None
        self._k = 0
        self._zi: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if initial is not None:
            self.set_initial_condition(initial)

    @property
    def channels(self) -> tuple[int, ...] | None:
        """Shape of one sample, ``()`` or ``(k,)``; None before initialisation."""
        return self._channels

    def initialize(
        self, kin_window: np.ndarray, acc_window: np.ndarray, cp_window: np.ndarray
    ) -> InitialCondition:
        """Set the state from the first samples, by :func:`estimate_initial_condition`.

        The windows (``(m,)`` or ``(m, k)``; kin, cp in m, acc in m/s²) start at the first
        sample that :meth:`update` will receive; they are only used for the fit (feed them to
        :meth:`update` afterwards). Give 0.5 s at least, and up to 8 t2 (3.2 s at
        f2 = 0.4 Hz) for the best cp offset. Returns the fitted condition.
        """
        initial = estimate_initial_condition(kin_window, acc_window, cp_window, self.design)
        self.set_initial_condition(initial)
        return initial

    def set_initial_condition(self, initial: InitialCondition) -> None:
        """Put every filter in the steady state of ``initial``'s polynomial history."""
        shape, fields = initial._arrays()
        history = _history(fields, self.design.fs_hz)
        self._channels = shape
        self._k = fields[0].size
        self._zi = (
            self._h3.steady_state(np.concatenate([history["cp"], history["kin_slow"]], axis=1)),
            self._h2.steady_state(history["acc"]),
            self._g.steady_state(history["kin_fast"]),
        )

    def update(self, kin: np.ndarray, acc: np.ndarray, cp: np.ndarray) -> FusionResult:
        """Causal estimate for one sample or a chunk (kin, cp in m, acc in m/s², finite).

        Returns a :class:`FusionResult` of the input's shape and advances the state.
        """
        if self._zi is None:
            raise ComfusionError("initialise the filter before update()")
        kin = np.asarray(kin, dtype=float)
        shape = kin.shape
        if shape != self._channels and shape[1:] != self._channels:
            raise ComfusionError(
                f"expected one sample of shape {self._channels} or a chunk (m, *{self._channels}),"
                f" got {shape}"
            )
        acc = np.asarray(acc, dtype=float)
        cp = np.asarray(cp, dtype=float)
        if acc.shape != shape or cp.shape != shape:
            raise ComfusionError(
                f"kin, acc and cp must have the same shape, got {shape}, {acc.shape}, {cp.shape}"
            )
        k = self._k
        kin2, acc2, cp2 = kin.reshape(-1, k), acc.reshape(-1, k), cp.reshape(-1, k)
        if not (np.isfinite(kin2).all() and np.isfinite(acc2).all() and np.isfinite(cp2).all()):
            raise ComfusionError("kin, acc or cp has NaN/inf values: fill gaps before filtering")
        zi3, zi2, zig = self._zi
        low, zi3 = self._h3.apply(np.concatenate([cp2, kin2], axis=1), zi3)
        acc_part, zi2 = self._h2.apply(acc2, zi2)
        high, zig = self._g.apply(kin2, zig)
        self._zi = (zi3, zi2, zig)
        return _result(kin2 - low[:, k:] - high, acc_part, low[:, :k], shape)


def _result(
    kin_part: np.ndarray,
    acc_part: np.ndarray,
    cp_part: np.ndarray,
    shape: tuple[int, ...],
    velocity: np.ndarray | None = None,
) -> FusionResult:
    com = kin_part + acc_part + cp_part
    return FusionResult(
        com=com.reshape(shape),
        kin_part=kin_part.reshape(shape),
        acc_part=acc_part.reshape(shape),
        cp_part=cp_part.reshape(shape),
        velocity=None if velocity is None else velocity.reshape(shape),
    )


def _causal_velocity(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    design: ComplementaryDesign,
    initial: InitialCondition,
) -> np.ndarray:
    """The causal filter's CoM velocity (n, k) m/s: ``D com = D(1 - D²H2) kin + D H3 (cp - kin)
    + D H2 acc`` — acc integrated once, each filter started in the steady state of the same
    polynomial history as the position filters."""
    _, fields = initial._arrays()
    history = _history(fields, design.fs_hz)
    k = kin.shape[1]
    slow = _Section(*design.dh3("ba"))
    low = slow.apply(
        np.concatenate([cp, kin], axis=1),
        slow.steady_state(np.concatenate([history["cp"], history["kin_slow"]], axis=1)),
    )[0]
    fast = _Section(*design.dk("ba"))
    high = fast.apply(kin, fast.steady_state(history["kin_fast"]))[0]
    integral = _Section(*design.dh2("ba"))
    from_acc = integral.apply(acc, integral.steady_state(history["acc"]))[0]
    return high + low[:, :k] - low[:, k:] + from_acc


def fuse_causal(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    f1: float = 4.0,
    f2: float = 0.4,
    initial: InitialCondition | None = None,
    velocity: bool = False,
) -> FusionResult:
    """Causal (online) complementary fusion of (n,) or (n, k) signals sampled at ``fs`` (Hz).

    ``kin`` and ``cp`` in m, ``acc`` in m/s², lab frame, time on axis 0, all finite; ``f1`` and
    ``f2`` (Hz) are the crossovers. The state before the first sample is the steady state of
    ``initial`` or, by default, of the history estimated from the start of the data
    (:func:`estimate_initial_condition`; needs 0.5 s of samples). This is
    :class:`ComplementaryFilter` run over the whole signal as one chunk. ``velocity``: also
    the CoM velocity (m/s) from the derivative filters (:func:`_causal_velocity`).
    """
    design = ComplementaryDesign(f1, f2, fs)
    kin2, acc2, cp2, _ = _check_signals(
        kin, acc, cp, _min_samples(fs) if initial is None else 1, fs
    )
    stream = ComplementaryFilter(design)
    if initial is None:
        initial = stream.initialize(kin, acc, cp)
    else:
        stream.set_initial_condition(initial)
    result = stream.update(kin, acc, cp)
    if not velocity:
        return result
    rate = _causal_velocity(kin2, acc2, cp2, design, initial)
    return dataclasses.replace(result, velocity=rate.reshape(result.com.shape))


# ----------------------------------------------------------------------------------------------
# zero-phase fusion
# ----------------------------------------------------------------------------------------------


def fuse_zero_phase(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    f1: float = 4.0,
    f2: float = 0.4,
    velocity: bool = False,
) -> FusionResult:
    """Zero-phase complementary fusion of (n,) or (n, k) signals at ``fs`` (Hz): file mode.

    ``kin`` and ``cp`` in m, ``acc`` in m/s², time on axis 0, finite, at least 0.5 s. The real
    weights (:meth:`ComplementaryDesign.zero_phase_weights`) are ``|H3|²`` on cp, ``-|D H2|²``
    on acc and ``1 - |D²H2|² - |H3|²`` on kin, each applied as a forward-backward pass of a
    second-order filter, so neither the CoM nor the noise is shifted; they sum to one (with D²
    on the acc weight), so the true CoM passes with unit gain.

    Ends: the history before the first sample and the future after the last are the
    polynomials of :func:`estimate_initial_condition` fitted to each end (in reversed time for
    the last). The forward pass starts in the steady state of the history; the signal is
    extended by 12 time constants of each filter with the future polynomial, and the backward
    pass starts in the steady state of the forward filter's response to it, where the forward
    pass no longer remembers the data.
    """
    design = ComplementaryDesign(f1, f2, fs)
    kin2, acc2, cp2, shape = _check_signals(kin, acc, cp, _min_samples(fs), fs)
    _warn_if_negative(design)
    n, k = kin2.shape
    start = _history(_fit_start(kin2, acc2, cp2, design), fs)
    reversed_fit = _fit_start(kin2[::-1], acc2[::-1], cp2[::-1], design)
    # fitted in reversed time: the velocities change sign
    end_fields = tuple(-f if i in (1, 5) else f for i, f in enumerate(reversed_fit))
    end = _history(end_fields, fs)

    def zero_phase(section: _Section, names, data, tau, backward: _Section | None = None):
        """Forward-backward ``section`` (backward pass: ``backward``, default the same) over
        ``data`` (stacked on axis 1), extended after the end by 12 ``tau`` of the future
        polynomial ``end[name]``."""
        pad = math.ceil(_PAD_TAU * tau * fs)
        steps = np.arange(1.0, pad + 1.0)[:, None]
        x = np.concatenate(
            [
                np.concatenate([d, end[name][0] + steps * end[name][1] + steps**2 * end[name][2]])
                for name, d in zip(names, data, strict=True)
            ],
            axis=1,
        )
        future = _history(end_fields, fs, shift_s=pad / fs)
        coef_start = np.concatenate([start[name] for name in names], axis=1)
        coef_end = np.concatenate([future[name] for name in names], axis=1)
        return section.apply_zero_phase(x, coef_start, coef_end, backward)[:n]

    t1, t2 = design.tau1_s, design.tau2_s
    h3, dh2, d2h2 = (_Section(*f("ba")) for f in (design.h3, design.dh2, design.d2h2))
    low = zero_phase(h3, ("cp", "kin_slow"), (cp2, kin2), t2)
    acc_part = -zero_phase(dh2, ("acc",), (acc2,), t1)
    high = zero_phase(d2h2, ("kin_fast",), (kin2,), t1)
    rate = None
    if velocity:
        # D|X|² = (D X)(z) X(1/z), and D(z) = -D(1/z) on the unit circle, so
        # D(1 - |G|²) = D K + G D K* = (D K)(z) - G(z) (D K)(1/z) with K = 1 - G, G = D²H2;
        # D|H3|² = (D H3)(z) H3(1/z); D|D H2|² = G(z) (D H2)(1/z): acc is integrated once
        dh3, dk = _Section(*design.dh3("ba")), _Section(*design.dk("ba"))
        slow = zero_phase(dh3, ("cp", "kin_slow"), (cp2, kin2), t2, backward=h3)
        from_acc = -zero_phase(d2h2, ("acc",), (acc2,), t1, backward=dh2)
        fast = dk.apply(kin2, dk.steady_state(start["kin_fast"]))[0]
        fast = fast - zero_phase(d2h2, ("kin_fast",), (kin2,), t1, backward=dk)
        rate = fast + slow[:, :k] - slow[:, k:] + from_acc
    return _result(kin2 - low[:, k:] - high, acc_part, low[:, :k], (n, *shape), rate)


def _warn_if_negative(design: ComplementaryDesign) -> None:
    """Warn when the zero-phase kin weight is negative somewhere (kin would enter inverted).

    With f2 < f1 it cannot be, 1 - x⁴/(1+x²)² >= 1/(1+x²)² >= 1/(1+y²)² (x = Ω t1 <= y = Ω t2),
    so this guards the design against future changes of the weights.
    """
    freqs = np.linspace(0.0, design.fs_hz / 2.0, 4097)[:-1]
    weights = design.zero_phase_weights(freqs).kin
    if np.min(weights) < -1e-9:
        worst = freqs[np.argmin(weights)]
        warnings.warn(
            f"the zero-phase kin weight is negative (min {np.min(weights):.3g} at {worst:.3g} Hz)"
            f" with f1 = {design.f1_hz} Hz, f2 = {design.f2_hz} Hz: kin enters inverted there",
            DataWarning,
            stacklevel=3,
        )
