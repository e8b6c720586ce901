"""Gait-cycle figures: one trial's CoM (and velocity) over 0-100 % of the cycle per side with
mean ± SD bands, and the cross-trial overlay of the mean curves of every trial of a report.

Sides keep their colours of the time figures (left purple, right teal); the mean foot off of a
side is a dashed vertical line. The CoM is shown in mm about each stride's own position (see
:mod:`.cycles`), the velocity in m/s as it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...results.readers import TrialResult
from .canvas import encode_png, new_figure, without_labels
from .cycles import SideCycle, about_own_position
from .figures import AXIS_COLOURS, SIDE_COLOURS, axis_name

__all__ = ["cycle_figure", "overlay_figure"]

_QUANTITIES = {"com": ("CoM", 1000.0, "mm"), "velocity": ("CoM velocity", 1.0, "m/s")}


def _ylabel(name: str, k: int, up: int, relative: bool) -> str:
    label, _, unit = _QUANTITIES[name]
    about = " rel." if name == "com" and relative else ""
    return f"{label}{about} {axis_name(k, up)} ({unit})"


def cycle_figure(trial: TrialResult, cycles: dict[str, SideCycle]) -> tuple[bytes, str]:
    """(PNG, caption): per lab axis (rows) the CoM and, when present, the velocity (columns),
    each side's mean ± SD over its strides."""
    names = [n for n in _QUANTITIES if any(n in c.mean for c in cycles.values())]
    up = trial.vertical_axis.index
    figure, axes = new_figure(
        8.0, 6.6, rows=3, columns=len(names), kind="cycle", sharex=True, layout=None
    )
    figure.subplots_adjust(left=0.1, right=0.98, top=0.93, bottom=0.08, wspace=0.28, hspace=0.1)
    relative = all(c.relative for c in cycles.values())
    for column, name in enumerate(names):
        _, scale, _ = _QUANTITIES[name]
        for k in range(3):
            axis = axes[k, column]
            for side, cycle in cycles.items():
                if name not in cycle.mean:
                    continue
                mean = scale * cycle.mean[name][:, k]
                sd = scale * cycle.sd[name][:, k]
                colour = SIDE_COLOURS[side]
                count = "?" if cycle.n_strides is None else cycle.n_strides
                axis.plot(
                    cycle.percent, mean, color=colour, linewidth=1.4, label=f"{side} (n={count})"
                )
                if np.isfinite(sd).any():
                    axis.fill_between(
                        cycle.percent, mean - sd, mean + sd, color=colour, alpha=0.18, linewidth=0
                    )
                if np.isfinite(cycle.foot_off_pct):
                    axis.axvline(cycle.foot_off_pct, color=colour, linestyle="--", linewidth=0.8)
            axis.set_ylabel(_ylabel(name, k, up, relative), fontsize=8.5, color=AXIS_COLOURS[k])
            axis.grid(True, linewidth=0.4, alpha=0.5)
            axis.set_xlim(0, 100)
        without_labels(axes[:-1, column])
        without_labels(axes[-1:, column], xlabel=False)
        axes[-1, column].set_xlabel("gait cycle (% of the stride, from foot strike)")
    axes[0, 0].legend(loc="best", fontsize=8, framealpha=0.8)
    figure.suptitle(f"{trial.label}: gait cycle, mean ± SD per side", fontsize=11)
    source = next(iter(cycles.values())).source
    caption = (
        "Gait-cycle-normalised curves (0–100 % from foot strike to the next foot strike of the "
        "same side), mean (line) ± SD (band) over the side's strides (n in the key); dashed: "
        "the side's mean foot off. "
        + (
            "CoM about each stride's own position (its mean and its start-to-end drift removed), "
            "in mm"
            if relative
            else "CoM as the file's stride summaries give it (lab positions), in mm"
        )
        + ("; velocity as it is, in m/s" if "velocity" in names else "")
        + f". Source: {source}."
    )
    return encode_png(figure), caption


def overlay_figure(
    trials: Sequence[TrialResult], cycles: Sequence[dict[str, SideCycle]]
) -> tuple[bytes, str] | None:
    """(PNG, caption) of every trial's mean cycle curves on one set of axes — the vertical and
    the two horizontal CoM components, and the velocity when any trial has it — one colour per
    trial, left solid and right dashed; None when no trial has gait cycles."""
    shown = [(t, c) for t, c in zip(trials, cycles, strict=True) if c]
    if not shown:
        return None
    names = [n for n in _QUANTITIES if any(n in s.mean for _, c in shown for s in c.values())]
    from matplotlib import colormaps

    palette = colormaps["tab20" if len(shown) > 10 else "tab10"]
    key_in = 0.55 + 0.16 * math.ceil(len(shown) / 3)  # the key of trials under the panels
    height = 6.2 + key_in
    figure, axes = new_figure(
        8.0, height, rows=3, columns=len(names), kind="overlay", sharex=True, layout=None
    )
    figure.subplots_adjust(
        left=0.1, right=0.98, top=1 - 0.4 / height, bottom=key_in / height, wspace=0.28, hspace=0.1
    )
    handles = []
    for index, (trial, by_side) in enumerate(shown):
        colour = palette(index % palette.N)
        up = trial.vertical_axis.index
        # Rows in the order vertical, then the two horizontal axes: comparable across labs
        # whose vertical is y or z.
        order = [up] + [k for k in range(3) if k != up]
        for column, name in enumerate(names):
            scale = _QUANTITIES[name][1]
            for row, k in enumerate(order):
                for side, cycle in by_side.items():
                    if name in cycle.mean:
                        curve = cycle.mean[name][:, k]
                        if name == "com" and not cycle.relative:  # as the relative ones
                            curve = about_own_position(curve[None, :, None])[0, :, 0]
                        style = "-" if side == "left" else "--"
                        line = axes[row, column].plot(
                            cycle.percent, scale * curve, style, color=colour, lw=1.1
                        )
                        if row == 0 and column == 0 and side == next(iter(by_side)):
                            line[0].set_label(trial.label)
                            handles.append(line[0])
    words = ("vertical", "horizontal 1", "horizontal 2")
    for column, name in enumerate(names):
        label, _, unit = _QUANTITIES[name]
        for row in range(3):
            axes[row, column].set_ylabel(f"{label} {words[row]} ({unit})", fontsize=8.5)
            axes[row, column].grid(True, linewidth=0.4, alpha=0.5)
            axes[row, column].set_xlim(0, 100)
        without_labels(axes[:-1, column])
        without_labels(axes[-1:, column], xlabel=False)
        axes[-1, column].set_xlabel("gait cycle (%)")
    figure.legend(handles=handles, loc="lower center", ncol=3, fontsize=7.5, frameon=False)
    figure.suptitle("All trials: mean gait cycle (left solid, right dashed)", fontsize=11)
    left_out = [t.label for t, c in zip(trials, cycles, strict=True) if not c]
    caption = (
        "Mean gait-cycle curves of every trial with gait events; rows: the vertical, then the two "
        "horizontal lab axes of each trial (its recorded vertical), CoM about each stride's own "
        "position in mm"
        + (", velocity in m/s" if "velocity" in names else "")
        + "."
        + (f" Not shown (no gait cycles): {', '.join(left_out)}." if left_out else "")
    )
    return encode_png(figure), caption
