"""The report's figures, one trial each: fused vs kin CoM per axis, the CoM-CoP relation in the
horizontal plane, the ground reaction force; drawn with matplotlib on the Agg canvas and encoded
as PNG bytes.

matplotlib (the optional extra ``comfusion[report]``) and Pillow are imported only inside the
functions that draw or encode; :func:`require_matplotlib` says early when matplotlib is missing.
Shading: frames without contact (flight, grey) and frames whose wrench is incomplete (a foot off
the plates, orange), each run of frames a band covering half a frame period either side.
"""

from __future__ import annotations

import io
import math

import numpy as np

from ..._shared.arrays import runs
from ..._shared.constants import GRAVITY
from ...errors import ComfusionError
from ...results.readers import TrialResult
from .summary import column_range, horizontal_axes, recorded_mass

__all__ = ["FIGURES", "axis_name", "require_matplotlib"]

_AXIS_COLOURS = ("#1f77b4", "#2ca02c", "#d62728")  # x blue, y green, z red, as in the paper
_INCOMPLETE_COLOUR = "#ff7f0e"
_FLIGHT_COLOUR = "#7f7f7f"
_DPI = 100
_NO_MATPLOTLIB = "the report needs matplotlib: pip install 'comfusion[report]'"


def require_matplotlib() -> None:
    """Raise :class:`ComfusionError` with the install hint when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ComfusionError(_NO_MATPLOTLIB) from None


def axis_name(index: int, up: int) -> str:
    """``x``, ``y`` or ``z``, with `` (vertical)`` for the vertical axis ``up``."""
    return "xyz"[index] + (" (vertical)" if index == up else "")


def _new_figure(width: float, height: float, rows: int = 1, **grid):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, squeeze=False, **grid)[:, 0]
    return figure, axes


def _png(figure) -> bytes:
    """The figure as PNG bytes, reduced to a 128-colour palette (line art loses nothing visible
    and the file shrinks two to three times); plain RGBA PNG when Pillow is unavailable."""
    figure.canvas.draw()
    pixels = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    buffer = io.BytesIO()
    try:
        from PIL import Image

        palette = Image.fromarray(np.ascontiguousarray(pixels)).quantize(
            colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
        )
    except (ImportError, AttributeError):  # no Pillow, or one older than 9.1: plain RGBA PNG
        figure.savefig(buffer, format="png", dpi=_DPI, metadata={"Software": None})
        return buffer.getvalue()
    palette.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def _runs(mask: np.ndarray, time: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) in s of each run of True frames; a frame covers half a period either side."""
    spans = runs(mask)
    if not spans:
        return []
    starts = np.array([start for start, _ in spans])
    ends = np.array([stop - 1 for _, stop in spans])
    half = 0.5 * float(np.median(np.diff(time))) if len(time) > 1 else 0.005
    left = time[starts] - half
    right = time[ends] + half
    return list(zip(left.tolist(), (right - left).tolist(), strict=True))


def _shade(axis, mask: np.ndarray, time: np.ndarray, colour: str, alpha: float, **style) -> bool:
    spans = _runs(mask, time)
    if spans:
        axis.broken_barh(
            spans,
            (0, 1),
            transform=axis.get_xaxis_transform(),
            facecolor=colour,
            alpha=alpha,
            linewidth=0,
            zorder=0,
            **style,
        )
    return bool(spans)


def _shade_contact(axis, trial: TrialResult) -> list:
    """Shade the flight frames (no contact, the wrench complete) and the wrench-incomplete frames
    in contact; the legend handles of the shadings drawn."""
    flight = _shade(axis, ~trial.contact & trial.wrench_complete, trial.time, _FLIGHT_COLOUR, 0.25)
    incomplete = _shade(
        axis, ~trial.wrench_complete & trial.contact, trial.time, _INCOMPLETE_COLOUR, 0.22
    )
    return _shade_handles(incomplete, flight)


def _shade_handles(incomplete: bool, flight: bool) -> list:
    from matplotlib.patches import Patch

    handles = []
    if flight:
        handles.append(Patch(facecolor=_FLIGHT_COLOUR, alpha=0.25, label="no contact (flight)"))
    if incomplete:
        handles.append(Patch(facecolor=_INCOMPLETE_COLOUR, alpha=0.22, label="wrench incomplete"))
    return handles


def _figure_com(trial: TrialResult) -> bytes:
    """Fused (solid) and geometric (dotted) CoM per axis against time, as Fig. 8-9 of Carpentier
    et al. 2015, with the wrench-incomplete frames shaded."""
    up = trial.vertical_axis.index
    figure, axes = _new_figure(8.0, 6.4, rows=3, sharex=True)
    incomplete = ~trial.wrench_complete
    for k, axis in enumerate(axes):
        colour = _AXIS_COLOURS[k]
        _shade(axis, incomplete, trial.time, _INCOMPLETE_COLOUR, 0.22)
        axis.plot(trial.time, trial.com[:, k], "-", color=colour, linewidth=1.5, label="fused")
        axis.plot(trial.time, trial.kin[:, k], ":", color=colour, linewidth=1.6, label="kin")
        axis.set_ylabel(f"{axis_name(k, up)} (m)")
        axis.ticklabel_format(axis="y", useOffset=False)
        axis.grid(True, linewidth=0.4, alpha=0.5)
        if k == 0:
            handles, _ = axis.get_legend_handles_labels()
            axis.legend(
                handles=handles + _shade_handles(incomplete.any(), False),
                labels=["fused CoM", "kin (geometric) CoM"]
                + (["wrench incomplete"] if incomplete.any() else []),
                loc="best",
                fontsize=8,
                framealpha=0.8,
            )
    axes[-1].set_xlabel("time (s)")
    figure.suptitle(f"{trial.label}: centre of mass, fused (solid) vs kin (dotted)", fontsize=11)
    return _png(figure)


def _figure_com_cop(trial: TrialResult) -> bytes:
    """Horizontal plane (CoM and CoP paths) and the horizontal CoM-CoP distance against time."""
    first, second = horizontal_axes(trial.vertical_axis.index)
    # Put the axis along which the CoM moves most on the abscissa (the progression for walking).
    spread = np.nan_to_num(column_range(trial.com[:, [first, second]]), nan=0.0)
    if spread[1] > spread[0]:
        first, second = second, first
    figure, (plane, distance_axis) = _new_figure(8.0, 6.4, rows=2, height_ratios=[1.2, 1.0])
    _plane_panel(plane, trial, first, second)
    _distance_panel(distance_axis, trial, first, second)
    figure.suptitle(f"{trial.label}: centre of mass and centre of pressure", fontsize=11)
    return _png(figure)


def _plane_panel(plane, trial: TrialResult, first: int, second: int) -> None:
    """The CoP, kin CoM and fused CoM paths on the lab axes ``first`` (abscissa) and ``second``,
    the fused CoM's first known point marked."""
    plane.plot(
        trial.cop[:, first], trial.cop[:, second], "-", color="#9467bd", linewidth=0.8, label="CoP"
    )
    plane.plot(
        trial.kin[:, first],
        trial.kin[:, second],
        ":",
        color="#555555",
        linewidth=1.2,
        label="kin CoM",
    )
    plane.plot(
        trial.com[:, first],
        trial.com[:, second],
        "-",
        color="black",
        linewidth=1.5,
        label="fused CoM",
    )
    known = np.flatnonzero(np.all(np.isfinite(trial.com[:, [first, second]]), axis=1))
    if len(known):
        plane.plot(
            trial.com[known[0], first],
            trial.com[known[0], second],
            "o",
            color="black",
            markersize=5,
            label="CoM start",
        )
    plane.set_xlabel(f"{'xyz'[first]} (m)")
    plane.set_ylabel(f"{'xyz'[second]} (m)")
    plane.set_title("horizontal plane (top view)", fontsize=10)
    plane.grid(True, linewidth=0.4, alpha=0.5)
    plane.legend(loc="best", fontsize=8, framealpha=0.8)


def _distance_panel(axis, trial: TrialResult, first: int, second: int) -> None:
    """The horizontal fused CoM-CoP distance against time, flight and wrench-incomplete shaded."""
    gap = trial.com[:, [first, second]] - trial.cop[:, [first, second]]
    shading = _shade_contact(axis, trial)
    axis.plot(
        trial.time,
        np.linalg.norm(gap, axis=1),
        "-",
        color="black",
        linewidth=1.2,
        label="|CoM − CoP| horizontal",
    )
    axis.set_xlabel("time (s)")
    axis.set_ylabel("horizontal CoM–CoP distance (m)")
    axis.grid(True, linewidth=0.4, alpha=0.5)
    handles, _ = axis.get_legend_handles_labels()
    axis.legend(handles=handles + shading, loc="best", fontsize=8, framealpha=0.8)


def _figure_force(trial: TrialResult) -> bytes:
    """Vertical GRF and |GRF| against time, contact/flight and wrench-incomplete shading."""
    up, sign = trial.vertical_axis.index, trial.vertical_axis.sign
    figure, (axis,) = _new_figure(8.0, 3.8)
    shading = _shade_contact(axis, trial)
    axis.plot(
        trial.time,
        np.linalg.norm(trial.grf, axis=1),
        "--",
        color="black",
        linewidth=1.0,
        label="|GRF|",
        zorder=3,  # over the vertical component, which it equals when the push is vertical
    )
    axis.plot(
        trial.time,
        sign * trial.grf[:, up],
        "-",
        color=_AXIS_COLOURS[up],
        linewidth=1.4,
        label=f"vertical GRF ({trial.vertical_axis.label})",
    )
    settings = trial.settings or {}
    mass = recorded_mass(settings)
    if mass is not None:
        axis.axhline(
            mass * GRAVITY,
            color="#555555",
            linestyle=":",
            linewidth=1.0,
            label=f"body weight ({mass:g} kg × g)",
        )
    threshold = settings.get("flight_threshold_n")
    if isinstance(threshold, int | float) and math.isfinite(threshold):
        axis.axhline(
            threshold,
            color="#8c564b",
            linestyle="-.",
            linewidth=0.9,
            label=f"flight threshold ({threshold:g} N)",
        )
    axis.set_xlabel("time (s)")
    axis.set_ylabel("force on the subject (N)")
    axis.grid(True, linewidth=0.4, alpha=0.5)
    handles, _ = axis.get_legend_handles_labels()
    axis.legend(
        handles=handles + shading,
        loc="best",
        fontsize=8,
        framealpha=0.8,
    )
    axis.set_title(f"{trial.label}: ground reaction force", fontsize=11)
    return _png(figure)


# (draw, caption) of each figure of a trial, in the order of the report.
FIGURES = (
    (
        _figure_com,
        "CoM per axis against time: fused (solid) and kin, the geometric CoM of the markers "
        "(dotted); shaded: frames where the wrench is incomplete (a contact off the plates).",
    ),
    (
        _figure_com_cop,
        "Top: the fused CoM, kin CoM and CoP paths in the horizontal plane. Bottom: the "
        "horizontal distance between the fused CoM and the CoP (undefined without contact).",
    ),
    (
        _figure_force,
        "Vertical ground reaction and its norm; grey: flight (no contact, the wrench complete), "
        "orange: the wrench incomplete (a foot on the floor off the plates).",
    ),
)
