"""The report's time figures of one trial — the CoM per axis with the vertical ground reaction,
and the balance quantities over time (CoM-CoP distance, CoM velocity, margins of stability) —
and its top view; drawn with matplotlib on the Agg canvas and encoded as PNG bytes.

One rule on every time panel, so that a reader sees the same thing everywhere:
- shading: grey where there is no contact (flight: the wrench complete and |F| below the flight
  threshold), orange where the wrench is incomplete (a foot off the plates, contact or not);
- gait events as vertical lines: left purple, right teal; foot strike solid, foot off dashed;
- the time axis: every time panel spans the trial's first to last row with the same margins, so
  panels of different figures line up when the figures are shown at the same width;
- the CoP only where it is defined: contact, the wrench complete, |F| at or above the flight
  threshold (elsewhere the plates' CoP is noise, metres from the CoM).

The figures are made and encoded by :mod:`.canvas` (``new_figure``, ``encode_png`` and
``require_matplotlib`` are re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from ..._shared.arrays import runs
from ..._shared.constants import GRAVITY
from ...options import FLIGHT_THRESHOLD_N
from ...results.readers import TrialResult
from .canvas import encode_png, new_figure, require_matplotlib, without_labels
from .cycles import plot_time
from .summary import column_range, horizontal_axes, recorded_mass

__all__ = [
    "EVENT_STYLE",
    "TIME_FIGURES",
    "axis_name",
    "cop_defined",
    "encode_png",
    "new_figure",
    "require_matplotlib",
    "time_figure",
    "trial_time_figures",
]

AXIS_COLOURS = ("#1f77b4", "#2ca02c", "#d62728")  # x blue, y green, z red, as in the paper
SIDE_COLOURS = {"left": "#7b3294", "right": "#008080"}  # purple, teal: apart from the axes'
_MOS_COLOUR, _MOS_STYLES = "#333333", (("AP", "-"), ("ML", "--"))
EVENT_STYLE = {"foot_strike": "-", "foot_off": "--"}
_INCOMPLETE_COLOUR = "#ff7f0e"
_FLIGHT_COLOUR = "#7f7f7f"
_WIDTH_IN = 8.0
# Fixed horizontal margins (inches) of every time figure: their time axes line up.
_LEFT_IN, _RIGHT_IN = 0.85, 0.2


def axis_name(index: int, up: int) -> str:
    """``x``, ``y`` or ``z``, with `` (vertical)`` for the vertical axis ``up``."""
    return "xyz"[index] + (" (vertical)" if index == up else "")


def _threshold_n(trial: TrialResult) -> float:
    value = (trial.settings or {}).get("flight_threshold_n")
    return float(value) if isinstance(value, int | float) and value > 0 else FLIGHT_THRESHOLD_N


def cop_defined(trial: TrialResult) -> np.ndarray:
    """(n,) bool: frames where the CoP means something — contact, the wrench complete, |F| at
    or above the flight threshold, and a finite CoP."""
    force = np.linalg.norm(trial.grf, axis=1)
    with np.errstate(invalid="ignore"):
        loaded = force >= _threshold_n(trial)
    return trial.contact & trial.wrench_complete & loaded & np.isfinite(trial.cop).all(axis=1)


def _spans(mask: np.ndarray, time: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) in s of each run of True frames; a frame covers half a period either side."""
    found = runs(mask)
    if not found:
        return []
    starts = np.array([start for start, _ in found])
    ends = np.array([stop - 1 for _, stop in found])
    half = 0.5 * float(np.median(np.diff(time))) if len(time) > 1 else 0.005
    left, right = time[starts] - half, time[ends] + half
    return list(zip(left.tolist(), (right - left).tolist(), strict=True))


def shading_masks(trial: TrialResult) -> tuple[np.ndarray, np.ndarray]:
    """(flight, incomplete): no contact with the wrench complete; the wrench incomplete."""
    return ~trial.contact & trial.wrench_complete, ~trial.wrench_complete


def _time_panel(axis, trial: TrialResult) -> None:
    """The shared dressing of a time panel: shading, event lines, grid, the trial's time span."""
    for mask, colour, alpha in zip(
        shading_masks(trial), (_FLIGHT_COLOUR, _INCOMPLETE_COLOUR), (0.25, 0.22), strict=True
    ):
        spans = _spans(mask, trial.time)
        if spans:
            axis.broken_barh(
                spans,
                (0, 1),
                transform=axis.get_xaxis_transform(),
                facecolor=colour,
                alpha=alpha,
                linewidth=0,
                zorder=0,
            )
    events = _event_times(trial)
    if events:
        # One collection for all the events of a panel: an artist per event, or per side and
        # kind, costs more to make and draw than the lines themselves.
        colours = [SIDE_COLOURS[side] for (side, _), t in events.items() for _ in t]
        styles = [EVENT_STYLE[kind] for (_, kind), t in events.items() for _ in t]
        axis.vlines(
            np.concatenate(list(events.values())),
            0,
            1,
            transform=axis.get_xaxis_transform(),
            colors=colours,
            linestyles=styles,
            linewidth=0.8,
            alpha=0.75,
            zorder=1,
        )
    axis.grid(True, linewidth=0.4, alpha=0.5)
    axis.set_xlim(trial.time[0], trial.time[-1] if len(trial.time) > 1 else trial.time[0] + 1)


def _event_times(trial: TrialResult) -> dict[tuple[str, str], np.ndarray]:
    """Event times on the plots' abscissa (the ``time`` column), by (side, kind)."""
    grouped: dict[tuple[str, str], list[float]] = {}
    for event in trial.events:
        grouped.setdefault((event.side, event.kind), []).append(event.time_s)
    return {key: plot_time(trial, np.array(times)) for key, times in grouped.items()}


def _key_handles(trial: TrialResult) -> list:
    """Legend handles of the shading and event lines this trial's time panels show."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    flight, incomplete = shading_masks(trial)
    handles = []
    if flight.any():
        handles.append(Patch(facecolor=_FLIGHT_COLOUR, alpha=0.25, label="no contact (flight)"))
    if incomplete.any():
        handles.append(Patch(facecolor=_INCOMPLETE_COLOUR, alpha=0.22, label="wrench incomplete"))
    present = {(e.side, e.kind) for e in trial.events}
    for side in SIDE_COLOURS:
        for kind, style in EVENT_STYLE.items():
            if (side, kind) in present:
                words = f"{side} foot {'strike' if kind == 'foot_strike' else 'off'}"
                handles.append(
                    Line2D([], [], color=SIDE_COLOURS[side], linestyle=style, label=words)
                )
    return handles


def _time_figure(trial: TrialResult, rows: int, title: str, key: list):
    """A figure of ``rows`` stacked time panels with the fixed margins, its title and ``key``
    (legend handles, followed by those of the shading and events) on top, above the panels."""
    handles = key + _key_handles(trial)
    columns = 4
    key_in = 0.17 * math.ceil(len(handles) / columns)
    height = 0.95 + key_in + 1.55 * rows
    figure, axes = new_figure(_WIDTH_IN, height, rows=rows, kind="time", sharex=True, layout=None)
    figure.subplots_adjust(
        left=_LEFT_IN / _WIDTH_IN,
        right=1 - _RIGHT_IN / _WIDTH_IN,
        top=1 - (0.45 + key_in) / height,
        bottom=0.5 / height,
        hspace=0.12,
    )
    axes = axes[:, 0]
    for axis in axes:
        _time_panel(axis, trial)
    without_labels(axes[:-1])
    without_labels(axes[-1:], xlabel=False)
    axes[-1].set_xlabel("time since the first frame (s)")
    figure.suptitle(f"{trial.label}: {title}", fontsize=11, y=1 - 0.08 / height, va="top")
    if handles:
        figure.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, 1 - 0.33 / height),
            ncol=columns,
            fontsize=7.5,
            frameon=False,
            borderaxespad=0,
        )
    return figure, axes


def _figure_com_force(trial: TrialResult) -> bytes:
    """Fused (solid) and kin (dotted) CoM per axis (as Fig. 8-9 of Carpentier et al. 2015) and
    the vertical ground reaction, on one time axis."""
    from matplotlib.lines import Line2D

    up, sign = trial.vertical_axis.index, trial.vertical_axis.sign
    mass = recorded_mass(trial.settings or {})
    key = [
        Line2D([], [], color="black", linestyle="-", label="fused CoM (colour: axis)"),
        Line2D([], [], color="black", linestyle=":", label="kin (geometric) CoM"),
        Line2D([], [], color="#8c564b", linestyle="-.", label="flight threshold"),
    ]
    if mass is not None:
        key.append(
            Line2D([], [], color="#555555", linestyle=":", label=f"body weight {mass:.1f} kg")
        )
    figure, axes = _time_figure(trial, 4, "centre of mass and ground reaction force", key)
    for k in range(3):
        axis, colour = axes[k], AXIS_COLOURS[k]
        axis.plot(trial.time, trial.com[:, k], "-", color=colour, linewidth=1.4)
        axis.plot(trial.time, trial.kin[:, k], ":", color=colour, linewidth=1.5)
        axis.set_ylabel(f"CoM {axis_name(k, up)} (m)", fontsize=8.5)
        # absolute metres, unless the CoM moves less than a millimetre (a few frames): then
        # eight-digit labels would not fit the margin, and an offset says the same
        moved = column_range(trial.com[:, k : k + 1])[0]
        axis.ticklabel_format(axis="y", useOffset=bool(moved < 1e-3))
    force_axis = axes[3]
    force_axis.plot(trial.time, sign * trial.grf[:, up], "-", color="black", linewidth=1.1)
    if mass is not None:
        force_axis.axhline(mass * GRAVITY, color="#555555", linestyle=":", linewidth=1.0)
    force_axis.axhline(_threshold_n(trial), color="#8c564b", linestyle="-.", linewidth=0.9)
    force_axis.set_ylabel("vertical GRF (N)", fontsize=8.5)
    return encode_png(figure)


def _known(values: np.ndarray | None) -> np.ndarray | None:
    """``values`` when any of it is finite, else None (an all-NaN panel is left out)."""
    return values if values is not None and np.isfinite(values).any() else None


def _figure_balance_time(trial: TrialResult) -> bytes:
    """The horizontal CoM-CoP distance (where the CoP is defined), the CoM velocity per axis and
    the margins of stability when the result has them, on the trial's time axis."""
    from matplotlib.lines import Line2D

    velocity, mos = (_known(trial.derived.get(name)) for name in ("velocity", "mos"))
    key = [Line2D([], [], color="black", label="horizontal CoM–CoP distance")]
    if velocity is not None:
        key += [
            Line2D([], [], color=AXIS_COLOURS[k], label=f"velocity {'xyz'[k]}") for k in range(3)
        ]
    if mos is not None:
        key += [
            Line2D([], [], color=_MOS_COLOUR, linestyle=style, label=f"MoS {name}")
            for name, style in _MOS_STYLES
        ]
    rows = 1 + (velocity is not None) + (mos is not None)
    figure, axes = _time_figure(trial, rows, "balance over time", key)
    first, second = horizontal_axes(trial.vertical_axis.index)
    gap = np.linalg.norm(trial.com[:, [first, second]] - trial.cop[:, [first, second]], axis=1)
    axes[0].plot(trial.time, np.where(cop_defined(trial), gap, np.nan), color="black", lw=1.1)
    axes[0].set_ylabel("|CoM − CoP| horiz. (m)", fontsize=8.5)
    row = 1
    if velocity is not None:
        for k in range(3):
            axes[row].plot(trial.time, velocity[:, k], color=AXIS_COLOURS[k], linewidth=1.1)
        axes[row].set_ylabel("CoM velocity (m/s)", fontsize=8.5)
        row += 1
    if mos is not None:
        for k, (_, style) in enumerate(_MOS_STYLES):
            axes[row].plot(trial.time, mos[:, k], style, color=_MOS_COLOUR, linewidth=1.1)
        axes[row].axhline(0.0, color="#555555", linewidth=0.8)
        axes[row].set_ylabel("margin of stability (m)", fontsize=8.5)
    return encode_png(figure)


def _figure_top_view(trial: TrialResult) -> bytes:
    """The CoP (where defined), kin CoM and fused CoM paths in the horizontal plane."""
    first, second = horizontal_axes(trial.vertical_axis.index)
    # The axis along which the CoM moves most on the abscissa (the progression for walking).
    spread = np.nan_to_num(column_range(trial.com[:, [first, second]]), nan=0.0)
    if spread[1] > spread[0]:
        first, second = second, first
    figure, axes = new_figure(_WIDTH_IN, 3.6, kind="top view", layout=None)
    figure.subplots_adjust(
        left=_LEFT_IN / _WIDTH_IN, right=1 - _RIGHT_IN / _WIDTH_IN, top=0.9, bottom=0.14
    )
    plane = axes[0, 0]
    cop = np.where(cop_defined(trial)[:, None], trial.cop, np.nan)
    plane.plot(cop[:, first], cop[:, second], "-", color="#9467bd", linewidth=0.8, label="CoP")
    plane.plot(trial.kin[:, first], trial.kin[:, second], ":", color="#555555", label="kin CoM")
    plane.plot(trial.com[:, first], trial.com[:, second], "-", color="black", label="fused CoM")
    known = np.flatnonzero(np.all(np.isfinite(trial.com[:, [first, second]]), axis=1))
    if len(known):
        start = trial.com[known[0]]
        plane.plot(start[first], start[second], "o", color="black", ms=5, label="CoM start")
    plane.set_xlabel(f"{'xyz'[first]} (m)")
    plane.set_ylabel(f"{'xyz'[second]} (m)")
    plane.grid(True, linewidth=0.4, alpha=0.5)
    plane.legend(loc="best", fontsize=8, framealpha=0.8)
    plane.set_title(f"{trial.label}: horizontal plane (top view)", fontsize=11)
    return encode_png(figure)


TIME_FIGURES = ("com and force", "balance", "top view")


def time_figure(trial: TrialResult, name: str) -> tuple[bytes, str]:
    """(PNG, caption) of one of the trial's :data:`TIME_FIGURES`."""
    rule = (
        "Shaded grey: no contact (flight); orange: the wrench incomplete (a foot off the "
        "plates), where the estimate leans on the markers. Vertical lines: gait events (left "
        "purple, right teal; strike solid, off dashed)."
    )
    if name == "com and force":
        return (
            _figure_com_force(trial),
            "CoM per axis, fused (solid) and kin, the geometric CoM of the markers (dotted), "
            f"and the vertical ground reaction on the subject. {rule}",
        )
    if name == "balance":
        derived = [n for n in ("velocity", "mos") if _known(trial.derived.get(n)) is not None]
        balance_words = " and ".join(
            {"velocity": "the CoM velocity (from the fusion)", "mos": "the margins of stability"}[n]
            for n in derived
        )
        return (
            _figure_balance_time(trial),
            "Horizontal distance between the fused CoM and the CoP, drawn only where the CoP is "
            f"defined (contact, wrench complete, |F| ≥ {_threshold_n(trial):g} N)"
            + (f"; {balance_words}" if derived else "")
            + f". {rule}",
        )
    if name == "top view":
        return (
            _figure_top_view(trial),
            "Top view: the fused CoM, kin CoM and CoP paths in the horizontal plane (CoP where "
            "defined, as above).",
        )
    raise ValueError(f"no time figure {name!r}; one of {TIME_FIGURES}")


def trial_time_figures(trial: TrialResult) -> list[tuple[bytes, str]]:
    """(PNG, caption) of the trial's time figures and top view, in the order of the report."""
    return [time_figure(trial, name) for name in TIME_FIGURES]
