"""Gait-cycle curves of one trial for the report: the CoM (and its velocity when the result has
it) normalised to 0-100 % of each side's strides, mean ± SD.

With the trial's events the curves are computed here (``comfusion.events.stride_summaries``),
so that each stride's CoM can be shown about its own position: its mean is removed and its
drift from the stride's start to its end (the progression overground) taken out as a ramp,
which leaves the excursion within the cycle — an absolute lab position overground would put
the spread of where the strides happened into the SD. The velocity is shown as it is. Without
events, the stride summaries the file holds are shown as written (absolute positions).

Times: the result's rows are at ``time`` s since the first frame; the events on the file's
clock (frame ``f`` at ``(f - 1) / rate``), :func:`file_clock` puts the rows on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...events import CYCLE_PERCENT, stride_summaries
from ...results.readers import TrialResult

__all__ = ["SideCycle", "about_own_position", "file_clock", "plot_time", "trial_cycles"]


@dataclass(frozen=True)
class SideCycle:
    """One side's gait-cycle curves: ``mean``/``sd`` map ``com`` (m, about each stride's own
    position when ``relative``) and ``velocity`` (m/s) to (101, 3) arrays over ``percent``;
    ``n_strides`` the strides averaged (None: not known), ``foot_off_pct`` the mean foot off
    (% of the cycle, NaN when unknown)."""

    side: str
    percent: np.ndarray
    mean: dict[str, np.ndarray]
    sd: dict[str, np.ndarray]
    n_strides: int | None
    foot_off_pct: float
    relative: bool
    source: str


def _rate_hz(trial: TrialResult) -> float:
    rate = (trial.settings or {}).get("point_rate_hz")
    if isinstance(rate, int | float) and rate > 0:
        return float(rate)
    steps = np.diff(trial.time)
    return 1.0 / float(np.median(steps)) if len(steps) else 100.0


def file_clock(trial: TrialResult) -> np.ndarray:
    """The rows' times on the file's clock (s), the clock of the events: the first row's frame
    ``f0`` is at ``(f0 - 1) / rate``; rows keep their recorded spacing."""
    first = int(trial.frame[0]) if len(trial.frame) and trial.frame[0] >= 1 else 1
    return trial.time - trial.time[0] + (first - 1) / _rate_hz(trial)


def plot_time(trial: TrialResult, file_time_s: np.ndarray) -> np.ndarray:
    """Times on the file's clock (events) as times of the ``time`` column (the plots' abscissa)."""
    return np.asarray(file_time_s, dtype=float) - (file_clock(trial)[0] - trial.time[0])


def about_own_position(curves: np.ndarray) -> np.ndarray:
    """(strides, 101, 3) curves with each stride's start-to-end drift (a ramp) and its mean
    removed."""
    ramp = np.linspace(-0.5, 0.5, curves.shape[1])[None, :, None]
    drift = curves[:, -1:, :] - curves[:, :1, :]
    flat = curves - drift * ramp
    return flat - flat.mean(axis=1, keepdims=True)


def _mean_sd(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    good = np.isfinite(curves.reshape(len(curves), -1)).all(axis=1)
    shape = curves.shape[1:]
    if not good.any():
        return np.full(shape, np.nan), np.full(shape, np.nan), 0
    chosen = curves[good]
    sd = chosen.std(axis=0, ddof=1) if len(chosen) > 1 else np.full(shape, np.nan)
    return chosen.mean(axis=0), sd, int(good.sum())


def trial_cycles(trial: TrialResult) -> dict[str, SideCycle]:
    """Per side with at least one complete stride, the gait-cycle curves (see module doc);
    empty when the result has neither events nor stride summaries."""
    velocity = trial.derived.get("velocity")
    if trial.events:
        curves = {"com": trial.com} | ({"velocity": velocity} if velocity is not None else {})
        out = {}
        for side, summary in stride_summaries(trial.events, file_clock(trial), curves).items():
            mean, sd, counts = {}, {}, []
            for name, per_stride in summary.curves.items():
                values = about_own_position(per_stride) if name == "com" else per_stride
                mean[name], sd[name], count = _mean_sd(values)
                counts.append(count)
            if not counts[0]:
                continue
            stance = [s.stance_percent for s in summary.strides if s.foot_off_s is not None]
            out[side] = SideCycle(
                side=side,
                percent=summary.percent,
                mean=mean,
                sd=sd,
                n_strides=counts[0],
                foot_off_pct=float(np.mean(stance)) if stance else float("nan"),
                relative=True,
                source="computed from the CoM and the gait events of the result",
            )
        return out
    return {
        side: SideCycle(
            side=side,
            percent=table.percent if len(table.percent) else CYCLE_PERCENT,
            mean={k: v for k, v in table.mean.items() if k in ("com", "velocity")},
            sd={k: v for k, v in table.sd.items() if k in ("com", "velocity")},
            n_strides=table.n_strides,
            foot_off_pct=float("nan"),
            relative=False,
            source="the stride summaries of the result file",
        )
        for side, table in trial.strides.items()
        if "com" in table.mean
    }
