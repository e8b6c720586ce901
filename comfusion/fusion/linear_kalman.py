"""The linear Kalman filter and Rauch-Tung-Striebel smoother that both Kalman estimators of
:mod:`.kalman` run on.

Owns ``_linear_kalman`` for B independent linear systems with per-frame availability of each
measurement: the Riccati recursion (``_covariance_pass``, with the fixed-point gain held over
stretches of identical (H_k, R_k, Q_k)), the state recursion solved in modal form where the
closed-loop matrix is constant (``_linear_recursion``, ``_modal_recursion``) and the RTS
covariance (``_smoothed_covariance``). Model::

    x_{k+1} = F x_k + u_k + w_k,   cov(w_k) = Q_k
    y_k = H_k x_k + v_k,           cov(v_k) = diag(R)

with the measurement update in Joseph form (Masuya & Sugihara eq. 19-21) and the RTS gain
``G_k = P_f,k F^T P_p,k+1^-1``. Units are the caller's (the states of :mod:`.kalman` are in m,
m/s, m/s²).

Imports: numpy; scipy.signal only inside ``_modal_recursion``.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = []

# Relative change of the predicted covariance below which the Riccati recursion is at its fixed
# point and its gain is held for the rest of a stretch of identical measurement patterns.
_HOLD_RTOL = 1e-11
# Shortest stretch of a constant recursion worth solving in modal form with scipy.signal.lfilter.
_MODAL_MIN_LEN = 32
# Largest eigenvector condition number accepted for the modal form (else the exact loop runs).
_MODAL_MAX_COND = 1e4


def _linear_kalman(
    transition: NDArray[np.float64],
    process: NDArray[np.float64],
    rows: NDArray[np.float64],
    available: NDArray[np.bool_],
    measured: NDArray[np.float64],
    variances: NDArray[np.float64],
    inputs: NDArray[np.float64],
    x0: NDArray[np.float64],
    p0: NDArray[np.float64],
    smooth: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Kalman filter (and RTS smoother) for B independent systems with per-frame availability.

    ``x_{k+1} = F x_k + u_k + w_k`` (cov ``process[k]``), ``y_k = H_k x_k + v_k`` (diagonal cov
    ``variances``). Shapes: F (d, d); process (n, B, d, d); rows (n, B, m, d); available,
    measured (n, B, m); variances (B, m); inputs (n, B, d); prior x0 (B, d), p0 (B, d, d) for
    frame 0. Rows of ``H_k`` and entries of ``y_k`` that are not available are zeroed: a zero
    row with unit variance contributes nothing to the gain nor to the innovation.
    Returns the filtered (or smoothed) states (n, B, d) and covariances (n, B, d, d).
    """
    n, batch, d = inputs.shape
    h = rows * available[..., None]
    r = np.where(available, variances, 1.0)
    y = np.where(available, measured, 0.0)
    p_pred, p_filt, gain = _covariance_pass(transition, process, h, r, p0)

    # x_{k|k} = (I - K_k H_k)(F x_{k-1|k-1} + u_{k-1}) + K_k y_k, with x_{-1} such that the
    # prediction of frame 0 is x0 (F is invertible: F^-1 propagates backwards in time).
    closed = np.eye(d) - gain @ h
    shifted_inputs = np.concatenate([np.zeros((1, batch, d)), inputs[:-1]])
    drive = np.einsum("kbij,kbj->kbi", closed, shifted_inputs)
    drive += np.einsum("kbij,kbj->kbi", gain, y)
    start = np.linalg.solve(transition, x0.T).T
    x_filt = np.empty((n, batch, d))
    for b in range(batch):
        x_filt[:, b] = _linear_recursion(closed[:, b] @ transition, drive[:, b], start[b])
    if not smooth:
        return x_filt, p_filt

    # RTS: x_s,k = x_f,k + G_k (x_s,k+1 - x_p,k+1), G_k = P_f,k F^T P_p,k+1^-1 (G_{n-1} = 0).
    smoother = np.zeros((n, batch, d, d))
    smoother[:-1] = np.swapaxes(
        np.linalg.solve(
            np.swapaxes(p_pred[1:], -1, -2), transition @ np.swapaxes(p_filt[:-1], -1, -2)
        ),
        -1,
        -2,
    )
    x_pred_next = np.zeros((n, batch, d))
    x_pred_next[:-1] = x_filt[:-1] @ transition.T + inputs[:-1]
    drive = x_filt - np.einsum("kbij,kbj->kbi", smoother, x_pred_next)
    x_smooth = np.empty((n, batch, d))
    for b in range(batch):
        x_smooth[::-1, b] = _linear_recursion(smoother[::-1, b], drive[::-1, b], np.zeros(d))
    p_smooth = _smoothed_covariance(p_filt, p_pred, smoother)
    return x_smooth, p_smooth


def _covariance_pass(
    transition: NDArray[np.float64],
    process: NDArray[np.float64],
    h: NDArray[np.float64],
    r: NDArray[np.float64],
    p0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Riccati recursion: predicted and filtered covariances (n, B, d, d), gains (n, B, d, m).

    Within a stretch of frames whose (H_k, R_k, Q_k) are identical, once the predicted covariance
    stops changing (relative 1e-11) the fixed point and its gain are held for the rest of the
    stretch: that is the steady-state gain of the time-invariant filter.
    """
    n, batch, m, d = h.shape
    same = np.zeros(n, dtype=bool)
    same[1:] = (
        (h[1:] == h[:-1]).all(axis=(1, 2, 3))
        & (r[1:] == r[:-1]).all(axis=(1, 2))
        & (process[1:] == process[:-1]).all(axis=(1, 2, 3))
    )
    starts = np.flatnonzero(~same)
    stretch_end = np.repeat(np.append(starts[1:], n), np.diff(np.append(starts, n)))

    p_pred = np.empty((n, batch, d, d))
    p_filt = np.empty((n, batch, d, d))
    gain = np.empty((n, batch, d, m))
    eye = np.eye(d)
    diagonal = np.arange(m)
    h_t = np.swapaxes(h, -1, -2)
    f_t = transition.T
    p = np.array(p0, dtype=float)
    k = 0
    while k < n:
        hk, rk = h[k], r[k]
        pht = p @ h_t[k]
        innovation = hk @ pht
        innovation[:, diagonal, diagonal] += rk
        kk = pht @ np.linalg.inv(innovation)
        # Eq. 21 in Joseph form, which stays symmetric positive definite when a prior is vague
        # (metres) and a measurement precise (micrometres): the plain form loses that to
        # cancellation.
        ikh = eye - kk @ hk
        pf = ikh @ p @ np.swapaxes(ikh, -1, -2) + (kk * rk[:, None, :]) @ np.swapaxes(kk, -1, -2)
        pn = transition @ pf @ f_t + process[k]
        p_pred[k], p_filt[k], gain[k] = p, pf, kk
        end = stretch_end[k]
        if end > k + 1 and abs(pn - p).max() <= _HOLD_RTOL * abs(p).max():
            p_pred[k + 1 : end] = p
            p_filt[k + 1 : end] = pf
            gain[k + 1 : end] = kk
            k = end
        else:
            k += 1
        p = pn
    return p_pred, p_filt, gain


def _smoothed_covariance(
    p_filt: NDArray[np.float64], p_pred: NDArray[np.float64], smoother: NDArray[np.float64]
) -> NDArray[np.float64]:
    """RTS covariance ``P_s,k = P_f,k + G_k (P_s,k+1 - P_p,k+1) G_k^T``, held at fixed points."""
    n = p_filt.shape[0]
    p_smooth = np.empty_like(p_filt)
    p_smooth[-1] = p_filt[-1]
    if n == 1:
        return p_smooth
    # Map k uses (G_k, P_f,k, P_p,k+1); equal[k]: map k is identical to map k - 1.
    equal = np.zeros(n - 1, dtype=bool)
    equal[1:] = (
        (smoother[1:-1] == smoother[:-2]).all(axis=(1, 2, 3))
        & (p_filt[1:-1] == p_filt[:-2]).all(axis=(1, 2, 3))
        & (p_pred[2:] == p_pred[1:-1]).all(axis=(1, 2, 3))
    )
    index = np.arange(n - 1)
    stretch_start = np.maximum.accumulate(np.where(equal, 0, index))
    gain_t = np.swapaxes(smoother, -1, -2)
    k = n - 2
    while k >= 0:
        new = p_filt[k] + smoother[k] @ (p_smooth[k + 1] - p_pred[k + 1]) @ gain_t[k]
        p_smooth[k] = new
        start = stretch_start[k]
        if (
            start < k
            and k + 1 <= n - 2
            and equal[k + 1]
            and abs(new - p_smooth[k + 1]).max() <= _HOLD_RTOL * abs(new).max()
        ):
            p_smooth[start:k] = new
            k = start - 1
        else:
            k -= 1
    return p_smooth


def _linear_recursion(
    matrices: NDArray[np.float64], drive: NDArray[np.float64], z_init: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Solve ``z_k = M_k z_{k-1} + b_k`` (k = 0..n-1, ``z_{-1} = z_init``); returns (n, d).

    Stretches where M_k is constant and long are solved in modal form (one first-order
    ``lfilter`` per eigenvalue); the rest runs as an exact loop.
    """
    n, d = drive.shape
    out = np.empty((n, d))
    same = np.zeros(n, dtype=bool)
    same[1:] = (matrices[1:] == matrices[:-1]).all(axis=(1, 2))
    bounds = np.append(np.flatnonzero(~same), n)
    z = np.array(z_init, dtype=float)
    for start, end in itertools.pairwise(bounds):
        segment = None
        if end - start >= _MODAL_MIN_LEN:
            segment = _modal_recursion(matrices[start], drive[start:end], z)
        if segment is None:
            m = matrices[start:end]
            for j in range(end - start):
                z = m[j] @ z + drive[start + j]
                out[start + j] = z
        else:
            out[start:end] = segment
            z = segment[-1]
    return out


def _modal_recursion(
    matrix: NDArray[np.float64], drive: NDArray[np.float64], z_init: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """``z_k = M z_{k-1} + b_k`` for constant M via its eigenbasis; None when M is unsuitable."""
    from scipy import signal

    eigenvalues, vectors = np.linalg.eig(matrix)
    if np.any(np.abs(eigenvalues) >= 1.0) or np.linalg.cond(vectors) > _MODAL_MAX_COND:
        return None  # unstable or nearly defective: the exact loop is safer
    inverse = np.linalg.inv(vectors)
    modal_drive = drive @ inverse.T
    modal_init = inverse @ z_init
    modes = np.empty_like(modal_drive)
    for i, lam in enumerate(eigenvalues):
        modes[:, i], _ = signal.lfilter(
            [1.0], [1.0, -lam], modal_drive[:, i], zi=[lam * modal_init[i]]
        )
    return (modes @ vectors.T).real
