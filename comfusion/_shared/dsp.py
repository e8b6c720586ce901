"""Numpy-only signal primitives: the few scipy.signal, scipy.fft and scipy.interpolate functions
the default processing path needs.

Why: ``comfusion run`` on one trial must start fast, and importing ``scipy.signal`` costs about
0.75 s (it pulls scipy.stats, interpolate, linalg and optimize), ``scipy.interpolate`` 0.66 s and
``scipy.fft`` 0.3 s, against 0.09 s for numpy. This module imports numpy (and math) only.

Each public function reproduces the semantics of the scipy function it is named after (same
arguments within the supported subset, same shapes, alignment, state and edge conventions) and is
tested against it in ``tests/test_dsp.py``: lfilter, lfilter_zi, filtfilt (method "pad"), butter,
bilinear_zpk, zpk2tf, freqz and freqz_zpk (frequencies in Hz), resample_poly (window ("kaiser",
5.0)), welch (density, one-sided, mean), hann (get_window("hann")), dct1 / idct1 (scipy.fft's
type 1, norm None) and pchip_interpolate (PchipInterpolator with extrapolate=False). Arithmetic
is float64 (complex128 for complex input), where scipy keeps float32 as float32.

lfilter runs short inputs (streaming) through scipy's own per-sample recursion, bit for bit, and
long ones 32 samples at a time with matrix products, in a state basis where the products do not
cancel (a chain of first-order sections on the poles): near DC it is closer to the exact result
than scipy's companion-form recursion (4th-order low-pass at 0.006 fs: 1e-13 against 1e-10).

``filtfilt(*butter(2, fc, fs), x)`` equals ``scipy.signal.sosfiltfilt(butter(2, fc, fs=fs,
output="sos"), x)``: for one second-order section both pad 9 samples (3 x 3 taps, odd extension)
and start both passes from the step steady state, so they are the same computation.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

_BLOCK = 32  # samples per block of the vectorised IIR filter
_GROUP = 32  # blocks per group when chaining the block-boundary states
_SHORT = 16  # up to this many samples the plain per-sample recursion is faster
_MATRICES: dict[tuple, tuple] = {}  # block matrices, by filter
_F8 = np.dtype(np.float64)


def _front(x: np.ndarray, axis: int) -> np.ndarray:
    return x if axis == 0 else np.moveaxis(x, axis, 0)  # spares moveaxis' cost when streaming


def _cut(x: np.ndarray, axis: int, start, stop, step=None) -> np.ndarray:
    index = [slice(None)] * x.ndim
    index[axis] = slice(start, stop, step)
    return x[tuple(index)]


def _coefficients(b: ArrayLike, a: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    b, a = np.asarray(b), np.asarray(a)
    b, a = b.reshape(1) if b.ndim == 0 else b, a.reshape(1) if a.ndim == 0 else a
    if b.ndim != 1 or a.ndim != 1 or b.size == 0 or a.size == 0:
        raise ValueError("b and a must be non-empty 1-D coefficient arrays")
    return b, a


def _monic(b: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """b, a divided by a[0] (as scipy: exact when a[0] == 1) and zero-padded to one length."""
    b, a = (b / a[0], a / a[0]) if a[0] != 1 else (b, a)
    if b.size != a.size:
        pad = np.zeros(abs(b.size - a.size), b.dtype)
        b, a = (np.concatenate((b, pad)), a) if b.size < a.size else (b, np.concatenate((a, pad)))
    return b, a


def lfilter(b: ArrayLike, a: ArrayLike, x: ArrayLike, axis: int = 0, zi: ArrayLike | None = None):
    """Filter x along ``axis`` by b(z)/a(z), like ``scipy.signal.lfilter``.

    b, a: 1-D, a[0] != 0. x: any shape, n samples along ``axis``. zi: the transposed direct form
    II state, shaped like x with n replaced by the order (max(len(a), len(b)) - 1, or len(b) - 1
    when len(a) == 1), dims other than ``axis`` may be 1. Returns y (x's shape), or (y, zf) when
    zi is given, zf in the same convention as scipy's (chunks chain, states are interchangeable).
    Non-finite samples propagate forward only, as in scipy.
    """
    b, a = _coefficients(b, a)
    x = np.asarray(x)
    if x.ndim == 0 or a[0] == 0 or not -x.ndim <= axis < x.ndim:
        raise ValueError("x must be at least 1-D, a[0] non-zero, axis one of x's dimensions")
    axis %= x.ndim
    order = b.size - 1 if a.size == 1 else max(a.size, b.size) - 1
    zi = None if zi is None else np.asarray(zi)
    arrays = (b, a, x) if zi is None else (b, a, x, zi)
    dtype = _F8 if all(v.dtype is _F8 for v in arrays) else np.result_type(*arrays, _F8)
    xf = _front(x, axis)
    x2 = xf if xf.ndim == 2 else xf.reshape(xf.shape[0], math.prod(xf.shape[1:]))
    x2 = x2.astype(dtype, copy=False)
    if zi is None:
        state = np.zeros((order, x2.shape[1]), dtype)
    else:
        state = _initial_state(zi, x.shape, axis, order).astype(dtype, copy=False)
    if a.size == 1:
        y2, state = _fir(b.astype(dtype) / a[0], x2, state)
    else:
        y2, state = _iir(b.astype(dtype, copy=False), a.astype(dtype, copy=False), x2, state)
    y = y2 if xf.ndim == 2 else y2.reshape(xf.shape)
    y = y if axis == 0 else np.moveaxis(y, 0, axis)
    if zi is None:
        return y
    zf = state if xf.ndim == 2 else state.reshape((order,) + xf.shape[1:])
    return y, (zf if axis == 0 else np.moveaxis(zf, 0, axis))


def _initial_state(zi: np.ndarray, shape: tuple, axis: int, order: int) -> np.ndarray:
    """zi checked as scipy does (same ndim; 1 broadcasts off ``axis``), as (order, channels)."""
    expected = shape[:axis] + (order,) + shape[axis + 1 :]
    if zi.shape != expected:
        ok = zi.ndim == len(shape) and zi.shape[axis] == order
        if not ok or any(got not in (w, 1) for got, w in zip(zi.shape, expected, strict=True)):
            raise ValueError(f"zi has shape {zi.shape}, expected {expected} (or 1 off axis)")
        zi = np.broadcast_to(zi, expected)
    zi = _front(zi, axis)  # never written to: every step makes a new state
    return zi if zi.ndim == 2 else zi.reshape(order, math.prod(zi.shape[1:]))


def _fir(b: np.ndarray, x: np.ndarray, state: np.ndarray):
    """scipy's FIR path: a full convolution plus zi on its head (NaN spreads over len(b))."""
    n, order = x.shape[0], b.size - 1
    full = np.zeros((n + order, x.shape[1]), x.dtype)
    for k, bk in enumerate(b):
        full[k : k + n] += bk * x
    full[:order] += state
    return full[:n], full[n:]


def _iir(b: np.ndarray, a: np.ndarray, x: np.ndarray, state: np.ndarray):
    b, a = _monic(b, a)
    n = x.shape[0]
    if n <= _SHORT:
        return _direct(b, a, x, state)
    if np.isfinite(x.sum()) and np.isfinite(state).all():  # cheap; an overflow is only slower
        return _blocks(b, a, x, state)[:2]
    # 0 * NaN in the block products would smear NaN backwards: filter zero-filled data, then redo
    # each corrupted channel by the recursion from the start of the block of its first bad value.
    finite = np.isfinite(x)
    first = np.where(finite.all(axis=0), n, np.argmin(finite, axis=0))
    first[~np.isfinite(state).all(axis=0)] = 0
    y, end, starts = _blocks(b, a, np.where(finite, x, 0), np.where(np.isfinite(state), state, 0))
    for c in np.flatnonzero(first < n):
        start = first[c] // _BLOCK * _BLOCK
        s0 = (starts(start // _BLOCK) if start else state)[:, c : c + 1]
        yc, end[:, c : c + 1] = _direct(b, a, x[start:, c : c + 1], s0, watch=True)
        y[start:, c] = yc[:, 0]
    return y, end


def _direct(b: np.ndarray, a: np.ndarray, x: np.ndarray, state: np.ndarray, watch: bool = False):
    """The per-sample recursion in scipy's order of operations (bit-identical results); x (n, C),
    state (order, C). watch: stop once the whole state is NaN (absorbing: all later y are NaN)."""
    bc, ac = b[:, None], a[1:, None]
    if x.shape[0] == 1 and not watch:  # streaming: one sample, no output buffer
        t = bc * x[0]
        t[:-1] += state
        return t[:1], t[1:] - ac * t[0]
    y = np.empty(x.shape, x.dtype)
    watch = watch and not np.iscomplexobj(x)
    for k in range(x.shape[0]):
        t = bc * x[k]
        t[:-1] += state  # [z + b x; b[-1] x]: y on top, the next state once a y is taken off
        y[k] = t[0]
        state = t[1:] - ac * t[0]
        if watch and np.isnan(state).all():
            y[k + 1 :] = np.nan
            break
    return y, state.copy() if x.shape[0] == 0 else state


def _blocks(b: np.ndarray, a: np.ndarray, x: np.ndarray, state: np.ndarray):
    """The filter as a state-space system (w' = A w + B x, y = C w + D x), M samples at a time.

    In block i, y = T x_i + O w_i (T: the impulse response's Toeplitz matrix, O[k] = C A^k), for
    all blocks at once; w_{i+1} = A^M w_i + G x_i is solved a group of blocks at a time. The basis
    (:func:`_realisation`) keeps every power of A small, so nothing cancels. Returns y, the final
    DF2T state and a function giving the DF2T state at a block start.
    """
    (n, c), m = x.shape, _BLOCK
    powers, pb, obs, gain, toep, steps, kernel, to_df2t, to_df2t_ld = _realisation(b, a)
    w = _forward(to_df2t_ld, state).astype(complex if x.dtype.kind == "f" else x.dtype)
    real, order, nb = x.dtype.kind == "f", w.shape[0], -(-n // m)
    # one product per block: [T  O] [x_i; w_i], with w_i split in real and imaginary parts
    stack = np.empty((nb, m + order * (1 + real), c), x.dtype if real else w.dtype)
    full, r = divmod(n, m)
    stack[:full, :m] = x[: full * m].reshape(full, m, c)
    if r:
        stack[full, :r], stack[full, r:m] = x[full * m :], 0
    xb = stack[:, :m]
    drive = gain.real @ xb + 1j * (gain.imag @ xb) if real else gain @ xb  # G x_i, every block
    states = _block_starts(steps, kernel, drive, w)
    if real:
        stack[:, m : m + order], stack[:, m + order :] = states.real, states.imag
        weights = np.concatenate((toep, obs.real, -obs.imag), axis=1)
    else:
        stack[:, m:], weights = states, np.concatenate((toep, obs), axis=1)
    y = (weights @ stack).reshape(nb * m, c)[:n]
    r = r or m  # the last block's end state comes from its own samples, not its padding
    end = to_df2t @ (powers[r] @ states[-1] + pb[r - 1 :: -1].T @ x[n - r :])
    starts = lambda i: (to_df2t @ states[i]).real if real else to_df2t @ states[i]  # noqa: E731
    return y, end.real if real else end, starts


def _block_starts(steps: np.ndarray, kernel: np.ndarray, drive: np.ndarray, state: np.ndarray):
    """w_0 .. w_{k-1} of w_{i+1} = P w_i + u_i, u = drive (k, order, C): in a group of L steps
    w_l = P^l w_0 + sum_{j<l} P^(l-1-j) u_j is one product; the loop runs over groups."""
    k, order, c = drive.shape
    groups = -(-k // _GROUP)
    u = np.zeros((groups * _GROUP * order, c), drive.dtype)
    u[: k * order] = drive.reshape(k * order, c)
    local = (kernel @ u.reshape(groups, _GROUP * order, c)).reshape(groups, _GROUP, order, c)
    starts = np.empty((groups, order, c), drive.dtype)
    for g in range(groups):
        starts[g] = state
        state = steps[_GROUP] @ state + local[g, -1]
    states = (steps[:_GROUP].reshape(-1, order) @ starts).reshape(groups, _GROUP, order, c)
    states[:, 1:] += local[:, :-1]
    return states.reshape(groups * _GROUP, order, c)[:k]


def _realisation(b: np.ndarray, a: np.ndarray) -> tuple:
    """Block matrices of the monic filter b/a in a well-conditioned state basis, cached.

    scipy's DF2T state s is a companion form, whose powers A^k grow huge and cancel for poles near
    1 (a 4th-order low-pass at 0.006 fs loses 4 of 16 digits). The basis w here, s = T w, makes
    the DF2T's own A (similar, so the filter is the same to long-double rounding) nearly the chain
    of first-order sections on the poles p: w_i' = p_i w_i + g_(i+1) w_(i+1), g = 1 - |p| (unit
    peak gain), whose powers stay below 1. T is that chain's free response mapped to a DF2T state
    (s_i = sum_j a_j y_(i-j) for a zero-input output y): lower-triangular, computed in long double.
    """
    key = (b.tobytes(), a.tobytes(), b.dtype.str)
    if key not in _MATRICES:
        order, ld = a.size - 1, np.result_type(b, np.clongdouble)
        p = np.roots(a).astype(ld)
        g = np.where(np.abs(p) < 1, 1 - np.abs(p), 1)
        chain = np.diag(p) + np.diag(g[1:], 1)
        free = _powers(chain.T, order)[:order, :, 0] * g[0]  # rows C A^k of the chain
        to_df2t = _toeplitz(a[:order].astype(ld)) @ free
        comp = np.eye(order, k=1, dtype=ld)
        comp[:, 0] = -a[1:]
        powers = _powers(_forward(to_df2t, comp @ to_df2t).astype(complex), _BLOCK)  # T^-1 A T
        inp = b[1:].astype(ld) - a[1:].astype(ld) * b[0]  # DF2T input; long double: it cancels
        pb = powers[:_BLOCK] @ _forward(to_df2t, inp).astype(complex)  # A^k B
        impulse = _direct(b, a, np.eye(_BLOCK, 1, dtype=b.dtype), np.zeros((order, 1), b.dtype))
        steps, obs = _powers(powers[_BLOCK], _GROUP), complex(to_df2t[0, 0]) * powers[:_BLOCK, 0]
        toep, gains, kernel = _toeplitz(impulse[0][:, 0]), pb[::-1].T.copy(), _toeplitz(steps[:-1])
        if len(_MATRICES) >= 64:
            _MATRICES.clear()
        out = (powers, pb, obs, gains, toep, steps, kernel, to_df2t.astype(complex), to_df2t)
        _MATRICES[key] = out
    return _MATRICES[key]


def _forward(lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """lower^-1 rhs by forward substitution, in the precision of lower (long double here)."""
    out = np.zeros(rhs.shape, np.result_type(lower, rhs))
    for i in range(lower.shape[0]):
        out[i] = (rhs[i] - lower[i, :i] @ out[:i]) / lower[i, i]
    return out


def _powers(matrix: np.ndarray, count: int) -> np.ndarray:
    out = np.empty((count + 1,) + matrix.shape, matrix.dtype)
    out[0] = np.eye(matrix.shape[0])
    for k in range(count):
        out[k + 1] = matrix @ out[k]
    return out


def _toeplitz(seq: np.ndarray) -> np.ndarray:
    """Lower-triangular (block) Toeplitz matrix [seq[i - j]] of scalars or square blocks."""
    lag = np.subtract.outer(np.arange(len(seq)), np.arange(len(seq)))
    blocks = np.where((lag >= 0).reshape(lag.shape + (1,) * (seq.ndim - 1)), seq[lag.clip(0)], 0)
    size = len(seq) * seq.shape[-1]
    return blocks if seq.ndim == 1 else blocks.transpose(0, 2, 1, 3).reshape(size, size)


def lfilter_zi(b: ArrayLike, a: ArrayLike) -> np.ndarray:
    """State (order,) in which lfilter's response to a unit step is constant from the start, like
    ``scipy.signal.lfilter_zi``; times the first sample, it starts a filter in steady state."""
    b, a = _coefficients(b, a)
    while a.size > 1 and a[0] == 0:
        a = a[1:]
    b, a = _monic(b, a)
    companion = np.eye(a.size - 1, k=1, dtype=a.dtype)  # DF2T state transition: -a[1:] in col 0
    companion[:, 0] = -a[1:]
    return np.linalg.solve(np.eye(a.size - 1) - companion, b[1:] - a[1:] * b[0])


def filtfilt(
    b: ArrayLike,
    a: ArrayLike,
    x: ArrayLike,
    axis: int = 0,
    padtype: str | None = "odd",
    padlen: int | None = None,
) -> np.ndarray:
    """Zero-phase filtering, like ``scipy.signal.filtfilt`` (method "pad"): x (any shape, along
    ``axis``) extended by padlen samples (default 3 max(len(a), len(b))) at each end, "odd",
    "even", "constant" or None (no extension), filtered forward then backward, each pass from
    the steady state of its first sample, and cut back to x's shape."""
    b, a = _coefficients(b, a)
    x = np.asarray(x)
    if padtype not in ("odd", "even", "constant", None):
        raise ValueError(f"padtype must be 'odd', 'even', 'constant' or None, not {padtype!r}")
    edge = 0 if padtype is None else 3 * max(a.size, b.size) if padlen is None else padlen
    n = x.shape[axis]
    if n <= edge:
        raise ValueError(f"The length of x must be greater than padlen, which is {edge}.")
    ext = x
    if padtype is not None and edge > 0:
        first, last = _cut(x, axis, 0, 1), _cut(x, axis, -1, None)
        if padtype == "constant":
            left, right = np.repeat(first, edge, axis), np.repeat(last, edge, axis)
        else:
            left, right = _cut(x, axis, edge, 0, -1), _cut(x, axis, -2, -(edge + 2), -1)
            if padtype == "odd":
                left, right = 2 * first - left, 2 * last - right
        ext = np.concatenate((left, x, right), axis=axis)
    zi = lfilter_zi(b, a)
    zi = zi.reshape([zi.size if k == axis % x.ndim else 1 for k in range(x.ndim)])
    y, _ = lfilter(b, a, ext, axis, zi * _cut(ext, axis, 0, 1))
    y, _ = lfilter(b, a, np.flip(y, axis), axis, zi * _cut(y, axis, -1, None))
    return _cut(np.flip(y, axis), axis, edge, edge + n)


def butter(
    order: int, cutoff_hz: float, fs: float, btype: str = "lowpass"
) -> tuple[np.ndarray, np.ndarray]:
    """Digital Butterworth (b, a) of cutoff_hz (Hz) at fs (Hz), like ``scipy.signal.butter(order,
    cutoff_hz, btype, fs=fs)``: analog prototype, prewarped cutoff, low/highpass, bilinear map."""
    if btype not in ("lowpass", "highpass") or int(order) != order or order < 1:
        raise ValueError(f"need a positive integer order and btype lowpass or highpass: {btype}")
    wn = np.float64(cutoff_hz) / (fs / 2)
    if not 0 < wn < 1:
        raise ValueError(f"cutoff must be in (0, fs/2) = (0, {fs / 2}), not {cutoff_hz}")
    warped = float(2 * 2.0 * np.tan(np.pi * wn / 2.0))  # scipy designs at fs = 2
    z, k = np.zeros(0), 1.0
    p = -np.exp(1j * np.pi * np.arange(-order + 1, order, 2, dtype=np.float64) / (2 * order))
    if btype == "lowpass":
        z, p, k = warped * z, warped * p, k * warped**p.size
    else:
        k = k * np.real(np.prod(-z) / np.prod(-p))
        z, p = np.concatenate((warped / z, np.zeros(p.size - z.size))), warped / p
    return zpk2tf(*bilinear_zpk(z, p, k, 2.0))


def bilinear_zpk(z: ArrayLike, p: ArrayLike, k: float, fs: float):
    """Analog (z, p, k) to digital by s = 2 fs (z - 1) / (z + 1), like ``scipy.signal.bilinear_zpk``
    (fs in Hz); zeros at infinity go to -1."""
    z, p = np.atleast_1d(np.asarray(z)), np.atleast_1d(np.asarray(p))
    if p.size < z.size:
        raise ValueError("Improper transfer function: more zeros than poles")
    fs2 = 2.0 * fs
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(p.size - z.size)))
    return z_z, (fs2 + p) / (fs2 - p), k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))


def _poly(roots: np.ndarray) -> np.ndarray:
    """Monic polynomial of these roots, made real when their imaginary parts pair up (scipy's)."""
    if roots.size == 0:
        return np.asarray(1.0, dtype=np.real(roots).dtype)
    out, one = np.ones(1, roots.dtype), np.ones_like(roots[0])
    for root in roots:
        out = np.convolve(out, np.stack((one, -root)))
    imag = np.imag(roots.astype(np.complex128))
    return np.real(out).copy() if np.all(np.sort(imag) == np.sort(-imag)) else out


def zpk2tf(z: ArrayLike, p: ArrayLike, k: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a), highest power first, of zeros z, poles p (1-D) and gain k, like
    ``scipy.signal.zpk2tf``."""
    z, p = np.atleast_1d(np.asarray(z)), np.atleast_1d(np.asarray(p))
    k = np.asarray(k, dtype=np.result_type(np.real(z), np.real(p), k))
    k = np.atleast_1d(k.astype(np.float64) if k.dtype.kind in "biu" else k)
    return np.multiply(k, _poly(z)), np.atleast_1d(_poly(p))


def freqz(b: ArrayLike, a: ArrayLike, worN: ArrayLike, fs: float):
    """(w, h): the complex response of b(z)/a(z) at frequencies worN (Hz, an array), like
    ``scipy.signal.freqz(b, a, worN, fs=fs)`` (w in Hz, as scipy rounds it)."""
    b, a = np.atleast_1d(np.asarray(b)), np.atleast_1d(np.asarray(a))
    a = a.astype(np.float64) if a.dtype.kind in "biu" else a
    w = 2 * np.pi * np.atleast_1d(np.asarray(worN, dtype=np.result_type(b, a))) / fs
    zm1 = np.exp(-1j * w)
    h = [np.broadcast_to(c[-1], w.shape).astype(np.result_type(c, zm1)) for c in (b, a)]
    for i, c in enumerate((b, a)):
        for coefficient in c[-2::-1]:  # Horner in z^-1, as numpy.polynomial's polyval
            h[i] = coefficient + h[i] * zm1
    return w * (fs / (2 * np.pi)), h[0] / h[1]


def freqz_zpk(z: ArrayLike, p: ArrayLike, k: float, worN: ArrayLike, fs: float):
    """(w, h): the complex response of the digital (z, p, k) at worN (Hz, an array), like
    ``scipy.signal.freqz_zpk(z, p, k, worN, fs=fs)``."""
    z, p = np.atleast_1d(np.asarray(z)), np.atleast_1d(np.asarray(p))
    dtype = np.float64 if np.result_type(z, p) in (np.float64, np.complex128) else np.float32
    w = np.atleast_1d(np.asarray(worN))
    w = 2 * np.pi * (w.astype(np.float64) if w.dtype.kind in "biu" else w) / fs
    zm = np.exp(1j * w)
    zeros, poles = (np.prod(zm - r.reshape(r.shape + (1,) * zm.ndim), axis=0) for r in (z, p))
    return w * (fs / (2 * np.pi)), np.asarray(k, dtype=dtype) * zeros / poles


def resample_poly(
    x: ArrayLike, up: int, down: int, axis: int = 0, padtype: str = "line"
) -> np.ndarray:
    """x (any shape, n samples along ``axis``) resampled by up/down, like
    ``scipy.signal.resample_poly(x, up, down, axis, padtype=padtype)``: ceil(n up / down) samples,
    the first at x's first. The filter (ratio reduced by its gcd) is firwin(2 h + 1, 1 / max(up,
    down), window=("kaiser", 5.0)) * up, h = 10 max(up, down). padtype "line" extends x by the
    line through its end samples (a line, and a constant when up == 1, pass exactly), "constant"
    by zeros."""
    x = np.asarray(x)
    if up != int(up) or down != int(down) or up < 1 or down < 1:
        raise ValueError("up and down must be integers >= 1")
    if padtype not in ("line", "constant"):
        raise ValueError(f"padtype must be 'line' or 'constant', not {padtype!r}")
    g = math.gcd(int(up), int(down))
    up, down = int(up) // g, int(down) // g
    if up == down == 1:
        return x.copy()
    axis %= x.ndim
    n_in, half = x.shape[axis], 10 * max(up, down)
    n_out = -(-n_in * up // down)
    cutoff, m = 1.0 / max(up, down), np.arange(2 * half + 1, dtype=np.float64) - half
    h = cutoff * np.sinc(cutoff * m) * np.kaiser(2 * half + 1, 5.0)
    h = h / np.sum(h) * up
    # scipy's alignment: zeros before h put output 0 on input 0, zeros after give enough outputs
    pre, post = down - half % down, 0
    remove = (half + pre) // down
    while ((n_in - 1) * up + h.size + pre + post - 1) // down + 1 < n_out + remove:
        post += 1
    taps = -(-(pre + h.size + post) // up)  # per phase
    phases = np.concatenate((np.zeros(pre), h, np.zeros(taps * up - pre - h.size)))
    phases = phases.reshape(taps, up)  # phases[q, t]: the weight of x[j - q] in phase t
    xf = _front(x, axis)
    x2 = xf.reshape(n_in, -1).astype(np.result_type(xf, np.float64), copy=False)
    lo = hi = np.zeros_like(x2[0])
    lag = np.zeros((taps - 1, x2.shape[1]), x2.dtype)
    if padtype == "line":  # upfirdn's: on the line through the first and last samples
        with np.errstate(divide="ignore", invalid="ignore"):  # 1 sample: NaN, as in scipy
            lag = np.arange(1, taps)[:, None] * ((x2[-1] - x2[0]) / (n_in - 1))
        lo, hi = x2[0], x2[-1]
    ext = np.concatenate((lo - lag[::-1], x2, hi + lag))
    # output m: phase t and first input (in ext) j of its window; outputs m, m + up, ... share
    # the phase and step by ``down`` inputs: one product of strided windows per phase
    t = np.arange(remove, remove + min(up, n_out)) * down
    t, j = t % up, t // up
    windows = np.lib.stride_tricks.sliding_window_view(ext, taps, axis=0)  # (start, C, tap)
    y = np.empty((n_out, x2.shape[1]), x2.dtype)
    for r in range(t.size):
        y[r::up] = windows[j[r] :: down][: -(-(n_out - r) // up)] @ phases[::-1, t[r]]
    y = y.reshape((n_out,) + xf.shape[1:])
    return y if axis == 0 else np.moveaxis(y, 0, axis)


def hann(n: int, sym: bool = False) -> np.ndarray:
    """Hann window of n samples, periodic like ``scipy.signal.get_window("hann", n)`` or, with
    sym=True, symmetric like ``scipy.signal.windows.hann(n)``."""
    if int(n) != n or n < 0:
        raise ValueError("window length must be a non-negative integer")
    if n <= 1:
        return np.ones(int(n))
    w = 0.5 + 0.5 * np.cos(np.linspace(-np.pi, np.pi, int(n) + (not sym)))
    return w if sym else w[:-1]


def welch(
    x: ArrayLike,
    fs: float,
    window: ArrayLike | str,
    nperseg: int | None,
    noverlap: int | None = None,
    detrend: object = "constant",
    axis: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density, like ``scipy.signal.welch`` with scaling="density",
    return_onesided=True and average="mean".

    x: real, n samples along ``axis`` (unit u), fs in Hz. window: nperseg samples, or "hann"
    (periodic; nperseg > n is cut to n with a warning, as scipy). noverlap: nperseg // 2 by
    default. detrend: "constant", False / None, or a callable applied to each segment (shaped
    like x with ``axis`` last, of nperseg samples). Returns (freqs (Hz), Pxx (u²/Hz) shaped like
    x with the rfft bins along ``axis``).
    """
    x = np.asarray(x)
    if np.iscomplexobj(x):
        raise ValueError("welch here is one-sided: x must be real")
    if x.size == 0:
        return np.empty(x.shape), np.empty(x.shape)
    n = x.shape[axis]
    if isinstance(window, str):
        if window != "hann":
            raise ValueError(f"only the 'hann' window is known by name, not {window!r}")
        nperseg = 256 if nperseg is None else int(nperseg)
        if 0 < n < nperseg:
            import warnings  # on this path only: at import time the module needs numpy alone

            warnings.warn(f"nperseg={nperseg} > signal length {n}, using {n}", stacklevel=2)
            nperseg = n
        window = hann(nperseg)
    win = np.asarray(window)
    nperseg = win.size if nperseg is None else int(nperseg)
    noverlap = nperseg // 2 if noverlap is None else int(noverlap)
    if win.ndim != 1 or win.size != nperseg or not np.isfinite(win).all() or nperseg > n:
        raise ValueError(f"window must be a finite 1-D array of nperseg={nperseg} <= n samples")
    if not 0 <= noverlap < nperseg:
        raise ValueError(f"noverlap={noverlap} must be in [0, nperseg={nperseg})")
    hop = nperseg - noverlap
    period = 1 / fs
    win = win * (1 / np.sqrt(sum((win.real**2 + win.imag**2).tolist()) / period))  # scipy's order
    segments = np.lib.stride_tricks.sliding_window_view(np.moveaxis(x, axis, -1), nperseg, -1)
    segments = segments[..., : (n - noverlap) // hop * hop : hop, :]  # (..., segment, sample)
    if callable(detrend):
        parts = [detrend(np.array(segments[..., p, :])) for p in range(segments.shape[-2])]
        segments = np.stack(parts, axis=-2)
    elif isinstance(detrend, str) and detrend == "constant":
        segments = segments - np.mean(segments, axis=-1, keepdims=True)
    elif detrend is not False and detrend is not None:
        raise ValueError(f"detrend must be 'constant', False or a callable, not {detrend!r}")
    spectrum = np.fft.rfft(segments * win, n=nperseg, axis=-1)
    power = spectrum.real**2 + spectrum.imag**2
    power[..., 1 : -1 if nperseg % 2 == 0 else None] *= 2  # one-sided: fold negative frequencies
    return np.fft.rfftfreq(nperseg, period), np.moveaxis(power.mean(axis=-2), -1, axis)


def dct1(x: ArrayLike, axis: int = 0) -> np.ndarray:
    """Type-I DCT along ``axis`` (n >= 2), like ``scipy.fft.dct(x, type=1, axis=axis)``: y[k] =
    x[0] + (-1)^k x[n-1] + 2 sum_{m=1}^{n-2} x[m] cos(pi k m / (n-1)), the rfft of x's even
    extension of length 2 (n - 1)."""
    x = np.asarray(x)
    if np.iscomplexobj(x):
        return dct1(x.real, axis) + 1j * dct1(x.imag, axis)
    if x.shape[axis] < 2:
        raise ValueError("the type-I DCT needs at least 2 samples")
    even = np.concatenate((x, _cut(x, axis, -2, 0, -1)), axis=axis)
    return np.fft.rfft(even.astype(np.float64, copy=False), axis=axis).real


def idct1(x: ArrayLike, axis: int = 0) -> np.ndarray:
    """Inverse of :func:`dct1`, like ``scipy.fft.idct(x, type=1, axis=axis)``: dct1 / (2 (n-1))."""
    x = np.asarray(x)
    return dct1(x, axis) / (2 * (x.shape[axis] - 1))


def pchip_interpolate(x: ArrayLike, y: ArrayLike, x_new: ArrayLike, axis: int = 0) -> np.ndarray:
    """Shape-preserving piecewise-cubic interpolation, like
    ``scipy.interpolate.PchipInterpolator(x, y, axis=axis, extrapolate=False)(x_new)``.

    x: (n,) strictly increasing, n >= 2; y: finite, n samples along ``axis``; x_new: any shape.
    Returns shape ``y.shape[:axis] + x_new.shape + y.shape[axis + 1:]``, NaN outside [x[0],
    x[-1]]. Knot slopes: weighted harmonic mean of the adjacent secants (0 at an extremum),
    scipy's shape-preserving one-sided three-point rule at the ends, the secant when n == 2.
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y)
    if np.iscomplexobj(y):
        raise ValueError("pchip interpolates real values only")
    y, axis = y.astype(np.float64), axis % y.ndim
    if x.ndim != 1 or x.size < 2 or y.shape[axis] != x.size:
        raise ValueError("x must be 1-D with at least 2 points, as long as y along axis")
    h = np.diff(x)[:, None]
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.all(h > 0)):
        raise ValueError("x and y must be finite, x strictly increasing")
    ym = np.moveaxis(y, axis, 0)
    y2 = ym.reshape(x.size, -1)
    d = _pchip_slopes(h, y2)
    secant = np.diff(y2, axis=0) / h
    t = (d[:-1] + d[1:] - 2 * secant) / h
    c0, c1 = t / h, (secant - d[:-1]) / h - t
    x_new = np.asarray(x_new, dtype=np.float64)
    flat = x_new.ravel()
    i = np.clip(np.searchsorted(x, flat, side="right") - 1, 0, x.size - 2)
    s = (flat - x[i])[:, None]
    out = y2[:-1][i] + d[:-1][i] * s + c1[i] * (s * s) + c0[i] * (s * s * s)  # scipy's power sum
    out[~((x[0] <= flat) & (flat <= x[-1]))] = np.nan
    out = out.reshape(x_new.shape + ym.shape[1:])
    dims, k = list(range(out.ndim)), x_new.ndim
    return out.transpose(dims[k : k + axis] + dims[:k] + dims[k + axis :])


def _pchip_slopes(h: np.ndarray, y: np.ndarray) -> np.ndarray:
    """scipy's PCHIP derivatives at the knots; h (n-1, 1) steps, y (n, C) values."""
    m = (y[1:] - y[:-1]) / h
    if y.shape[0] == 2:
        return np.concatenate((m, m))
    sign = np.sign(m)
    flat = (sign[1:] != sign[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):  # the flat cases are discarded
        inner = 1.0 / ((w1 / m[:-1] + w2 / m[1:]) / (w1 + w2))
    d = np.zeros_like(y)
    d[1:-1] = np.where(flat, 0.0, inner)
    for end, near in ((0, 1), (-1, -2)):  # one-sided three-point rule, kept shape-preserving
        h0, h1, m0, m1 = h[end], h[near], m[end], m[near]
        slope = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        wrong_sign = np.sign(slope) != np.sign(m0)
        clip = ~wrong_sign & (np.sign(m0) != np.sign(m1)) & (np.abs(slope) > 3.0 * np.abs(m0))
        d[end] = np.where(wrong_sign, 0.0, np.where(clip, 3.0 * m0, slope))
    return d
