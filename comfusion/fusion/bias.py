"""The constant vertical error of a CoM estimate, from the tilt of the contact force (issue #8).

Owns :class:`VerticalBias` and :func:`estimate_vertical_bias`, which :func:`.auto.fuse_auto`
calls with ``bias=True``.

Moved to the height of the estimate, the central axis's horizontal part is ``c_h + b t + e_L``
(``b`` the estimate's vertical error in m, ``t = f_h / f_up`` the force's horizontal tilt,
``e_L`` the angular-momentum error): the "interference" of the vertical and horizontal parts of
the central axis (Masuya & Sugihara). The bias is observable only as far as the force tilts
(Carpentier et al. 2015, section III). Inputs in the lab frame, SI (m, m/s²); internally the
frame (h1, h2, up) of :mod:`.spectra`.

Imports: numpy, :mod:`comfusion._shared`, :mod:`.spectra` (the fusion frame and input checks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._shared.arrays import runs
from .._shared.constants import GRAVITY
from .spectra import _as_mask, _as_signal, _fusion_frame

__all__ = ["VerticalBias", "estimate_vertical_bias"]


@dataclass(frozen=True)
class VerticalBias:
    """Estimate of a CoM estimate's constant error along up (m), from the tilt of the force.

    ``value_m`` the estimate (NaN when there is too little tilt data), ``standard_error_m`` its
    block-jackknife standard error (it sees the random part of the angular-momentum error, not
    a part locked to the gait cycle), ``applied_m`` what was removed (0 unless requested,
    significant and plausible), ``tilt_rms`` the RMS horizontal tilt |f_h| / f_up over the
    ``frames`` used.
    """

    value_m: float
    standard_error_m: float
    applied_m: float
    tilt_rms: float
    frames: int


# The bias estimate is applied only when it is this many standard errors from zero and below
# _MAX_BIAS_M (anthropometric tables are off by a few cm at most).
_SIGNIFICANCE = 3.0
_MAX_BIAS_M = 0.05
_BLOCK_S = 1.0


def estimate_vertical_bias(
    com: np.ndarray,
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    fs: float,
    usable: np.ndarray | None = None,
    up: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 1.0),
    contact: np.ndarray | None = None,
) -> VerticalBias:
    """Constant error along ``up`` of a CoM estimate ``com`` (n, 3) m, from the force's tilt.

    ``cp`` (n, 3) is the central axis at the height of ``kin``; moved to the height of ``com``
    its horizontal part is ``c_h + b t + e_L``, where ``b`` is com's vertical error, ``t =
    f_h / f_up`` the horizontal tilt of the contact force (from ``acc + g up``, m/s²) and
    ``e_L`` the angular-momentum error. Least squares of ``cp_h(com height) - com_h`` on ``t``
    over frames in ``usable`` and ``contact`` whose vertical force exceeds 0.2 g m (each run of
    them centred, both horizontal axes pooled) gives ``b``; the standard error is a jackknife
    over 1 s blocks. This is the "interference" of the vertical and horizontal parts of the
    central axis (Masuya & Sugihara): the bias is observable only as far as the force tilts
    (Carpentier et al., section III), and in steady gait a periodic angular momentum can mimic
    it, which the standard error does not see. ``applied_m`` is the value when it is at least
    three standard errors and at most 5 cm, else 0.
    """
    kin, acc, cp, com = (
        _as_signal(x, name) for x, name in ((kin, "kin"), (acc, "acc"), (cp, "cp"), (com, "com"))
    )
    n = kin.shape[0]
    frame, _ = _fusion_frame(np.asarray(up, dtype=float))
    k_f, a_f, c_f, m_f = kin @ frame.T, acc @ frame.T, cp @ frame.T, com @ frame.T
    specific = a_f.copy()
    specific[:, 2] += GRAVITY
    mask = _as_mask(usable, n) & (specific[:, 2] > 0.2 * GRAVITY)
    mask &= np.all(np.isfinite(np.concatenate([k_f, a_f, c_f, m_f], axis=1)), axis=1)
    if contact is not None:
        mask &= _as_mask(contact, n)
    tilt = specific[:, :2] / np.where(mask, specific[:, 2], 1.0)[:, None]
    residual = c_f[:, :2] + (m_f[:, 2] - k_f[:, 2])[:, None] * tilt - m_f[:, :2]
    blocks_t, blocks_r = [], []
    block = max(2, round(_BLOCK_S * fs))
    for start, stop in runs(mask, 5):
        t_run = tilt[start:stop] - tilt[start:stop].mean(axis=0)
        r_run = residual[start:stop] - residual[start:stop].mean(axis=0)
        for first in range(0, stop - start, block):
            blocks_t.append(t_run[first : first + block].reshape(-1))
            blocks_r.append(r_run[first : first + block].reshape(-1))
    frames = int(sum(len(b) for b in blocks_t) // 2)
    nothing = VerticalBias(np.nan, np.nan, 0.0, np.nan, frames)
    if frames < 0.5 * fs or len(blocks_t) < 3:
        return nothing
    sxx = np.array([b @ b for b in blocks_t])
    sxy = np.array([t @ r for t, r in zip(blocks_t, blocks_r, strict=True)])
    if sxx.sum() <= 0:
        return nothing
    value = float(sxy.sum() / sxx.sum())
    # delete-one-block jackknife
    keep = sxx.sum() - sxx
    with np.errstate(invalid="ignore", divide="ignore"):
        leave_out = (sxy.sum() - sxy) / keep
    leave_out = leave_out[np.isfinite(leave_out)]
    k = len(leave_out)
    standard_error = float(np.sqrt((k - 1) / k * np.sum((leave_out - leave_out.mean()) ** 2)))
    tilt_rms = float(np.sqrt(sxx.sum() / frames))
    significant = abs(value) >= _SIGNIFICANCE * standard_error and abs(value) <= _MAX_BIAS_M
    return VerticalBias(value, standard_error, value if significant else 0.0, tilt_rms, frames)
