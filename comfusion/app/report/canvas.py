"""The report's drawing surface: matplotlib figures on the Agg canvas, reused between figures of
the same layout, and their encoding as palette PNG.

Most of a report's time is matplotlib making and laying out axes and ticks, not drawing the
data (a trial has a few hundred to a few thousand rows; the panels are ~700 px wide). Within
:func:`reusing_figures` (one report, in each drawing process or thread), a figure asked for
with a layout already drawn is that figure again with its data artists, legends and labels
removed: its axes, tick objects, spines and fonts are kept, which saves a quarter of the CPU
time of the 12-trial report's figures (40 % of the Python calls). A reused figure draws the
same pixels as a new one (tested); outside the context every figure is new.

matplotlib (the optional extra ``comfusion[report]``) and Pillow are imported only inside the
functions that draw or encode; :func:`require_matplotlib` says early when matplotlib is missing.
"""

from __future__ import annotations

import contextlib
import io
import threading
from collections.abc import Iterator

import numpy as np

from ...errors import ComfusionError

__all__ = [
    "DPI",
    "encode_png",
    "new_figure",
    "require_matplotlib",
    "reusing_figures",
    "without_labels",
]

DPI = 100
_NO_MATPLOTLIB = "the report needs matplotlib: pip install 'comfusion[report]'"
_PALETTE_COLOURS = 128
# .figures: layout key -> (figure, axes) while reusing_figures() is active in this thread (a
# figure is drawn by one thread at a time); None otherwise.
_state = threading.local()


def _reused() -> dict[tuple, tuple] | None:
    return getattr(_state, "figures", None)


def require_matplotlib() -> None:
    """Raise :class:`ComfusionError` with the install hint when matplotlib is missing; import
    what drawing needs, once here (worker processes forked after this inherit it)."""
    try:
        import matplotlib  # noqa: F401  (first: its submodules may be loaded without it)
        from matplotlib.backends import backend_agg  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError:
        raise ComfusionError(_NO_MATPLOTLIB) from None


@contextlib.contextmanager
def reusing_figures() -> Iterator[None]:
    """Within the block, :func:`new_figure` reuses figures of a layout already made in this
    thread (see the module doc); they are released at its end."""
    outer = _reused()
    _state.figures = {} if outer is None else outer
    try:
        yield
    finally:
        _state.figures = outer


def start_reusing_figures() -> None:
    """Reuse figures in this thread until it ends (a drawing worker's initializer)."""
    if _reused() is None:
        _state.figures = {}


def new_figure(
    width: float, height: float, rows: int = 1, columns: int = 1, *, kind: str = "", **grid
):
    """A matplotlib Figure of ``width`` x ``height`` inches on the Agg canvas with a rows x
    columns grid of axes (2-D array); ``grid``: ``layout`` (default "constrained") and the
    keywords of ``Figure.subplots``. Within :func:`reusing_figures`, a cleared figure of the same
    ``kind`` (the drawing function: it styles its figures the same way each time) and the same
    arguments when one was made before."""
    layout = grid.pop("layout", "constrained")
    key = (kind, float(width), float(height), rows, columns, layout, tuple(sorted(grid.items())))
    reused = _reused()
    if reused is not None and key in reused:
        figure, axes = reused[key]
        _clear(figure, axes)
        return figure, axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=DPI, layout=layout)
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False, **grid)
    if reused is not None and layout is None:  # a layout engine would move reused axes
        reused[key] = (figure, axes)
    return figure, axes


def without_labels(axes, *, xlabel: bool = True, title: bool = True) -> None:
    """Say that ``axes`` will show no x label (``xlabel``) and no title (``title``): matplotlib
    then does not place them at each draw, which measures every tick label and spine (some
    per cent of the drawing); no pixel changes, an empty label is not drawn."""
    for axis in np.ravel(axes):
        if xlabel:
            axis.xaxis.set_label_coords(0.5, 0.0)
        if title:
            axis.set_title("", y=1.0)


def _clear(figure, axes: np.ndarray) -> None:
    """Remove what the previous user of ``figure`` drew and labelled; keep axes and ticks."""
    figure.legends.clear()
    for text in list(figure.texts):
        text.remove()  # the suptitle too: suptitle() makes it anew
    for axis in axes.flat:
        for artist in [*axis.lines, *axis.collections, *axis.patches, *axis.texts]:
            artist.remove()
        if axis.legend_ is not None:
            axis.legend_.remove()
        axis.set_title("")
        axis.set_xlabel("")
        axis.set_ylabel("")
        axis.relim()
        axis.set_xlim(0.0, 1.0)  # the view limits of a new axes, until data or limits come
        axis.set_ylim(0.0, 1.0)
        axis.set_autoscale_on(True)
    figure.stale = True


def encode_png(figure) -> bytes:
    """The figure as PNG bytes, reduced to a 128-colour palette (line art loses nothing visible
    and the file shrinks about three times), white kept exactly white; plain RGBA PNG when
    Pillow is unavailable."""
    figure.canvas.draw()
    pixels = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    buffer = io.BytesIO()
    try:
        from PIL import Image

        # The fast octree is ~4x quicker than median cut here, and its largest colour error
        # is smaller; its white is off by one, so the palette entry nearest white is set white.
        palette = Image.fromarray(np.ascontiguousarray(pixels)).quantize(
            colors=_PALETTE_COLOURS, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
        )
    except (ImportError, AttributeError):  # no Pillow, or one older than 9.1: plain RGBA PNG
        figure.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
        return buffer.getvalue()
    colours = np.array(palette.getpalette(), dtype=np.int16).reshape(-1, 3)
    off_white = (255 - colours).sum(axis=1)
    whitest = int(np.argmin(off_white))
    if off_white[whitest] <= 6:
        colours[whitest] = 255
        palette.putpalette(colours.astype(np.uint8).ravel().tolist())
    palette.save(buffer, format="PNG")
    return buffer.getvalue()
