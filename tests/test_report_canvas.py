"""The report's drawing surface (comfusion.app.report.canvas): a figure reused for another
trial draws exactly the pixels a new figure would, and the palette PNG keeps the picture
(white exactly white, nearly every pixel within a few levels of what matplotlib drew)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from test_report import RATE, record, synthetic

from comfusion.app.report import canvas, cycle_figures, html
from comfusion.app.report import figures as report_figures
from comfusion.app.report.cycles import trial_cycles
from comfusion.events import GaitEvent
from comfusion.results.readers import TrialResult

pytest.importorskip("matplotlib")


def _trial(seed: int, mass: float | None, label: str, cop: bool = True) -> TrialResult:
    """A synthetic 3 s result with gait events (two strides a side) and a velocity; without
    body mass when ``mass`` is None, with the CoP nowhere defined unless ``cop``."""
    data = synthetic(seed=seed)
    if not cop:
        data["cop"][:] = np.nan
    rng = np.random.default_rng(seed)
    events = []
    for side, shift in (("left", 0.2), ("right", 0.7)):
        for k in range(3):
            strike = 0.16 + shift + k * 1.0 + 0.01 * seed
            for kind, at in (("foot_strike", strike), ("foot_off", strike + 0.6)):
                events.append(GaitEvent(at, round(at * RATE) + 1, side, kind, "plates"))
    settings = record()
    if mass is None:
        del settings["mass_kg"]  # no body-weight line: a reused figure must lose it
    return TrialResult(
        label=label,
        source=label,
        **{k: data[k] for k in ("time", "frame", "com", "kin", "cp", "acc", "grf", "cop")},
        contact=data["contact"],
        wrench_complete=data["wrench_complete"],
        settings=settings,
        events=tuple(sorted(events, key=lambda e: e.time_s)),
        derived={"velocity": rng.normal(0, 1, (len(data["time"]), 3))},
    )


@pytest.fixture
def pixels(monkeypatch):
    """The figures' pixels (RGBA) as drawn, instead of their PNG, and the figures."""
    drawn = []

    def keep(figure) -> bytes:
        figure.canvas.draw()
        drawn.append((figure, np.asarray(figure.canvas.buffer_rgba()).copy()))
        return b""

    for module in (report_figures, cycle_figures):
        monkeypatch.setattr(module, "encode_png", keep)
    return drawn


def test_a_reused_figure_draws_the_pixels_of_a_new_one(pixels):
    first, second = _trial(1, 72.0, "first"), _trial(2, None, "second", cop=False)
    trials, cycles = [first, second], [trial_cycles(first), trial_cycles(second)]
    assert all(cycles)
    jobs = html._figure_jobs(trials, cycles)  # the overlay, 3 time figures and a cycle each
    assert len(jobs) == 1 + 2 * 4
    second_jobs = [job for job in jobs if job[1] == 1]
    for job in second_jobs:
        html._draw_figure(job)
    new = list(pixels)
    pixels.clear()
    with canvas.reusing_figures():
        for job in [*jobs, *second_jobs]:  # the second trial's figures after the first's
            html._draw_figure(job)
    reused = pixels[len(jobs) :]
    # Each of the second trial's figures is one the first trial drew on: reused ...
    drew = zip(jobs, pixels[: len(jobs)], strict=True)
    first_figures = [id(figure) for (_, index, _), (figure, _) in drew if index == 0]
    assert [id(figure) for figure, _ in reused] == first_figures
    # ... drawing exactly what a new figure draws.
    for (name, _, _), (_, fresh), (_, again) in zip(second_jobs, new, reused, strict=True):
        assert fresh.shape == again.shape, name
        assert np.array_equal(fresh, again), (name, int((fresh != again).any(axis=2).sum()))
    assert canvas._reused() is None  # released after the block


def test_figures_are_new_outside_the_reuse_block(pixels):
    trial = _trial(3, 72.0, "t")
    report_figures.trial_time_figures(trial)
    report_figures.trial_time_figures(trial)
    assert len({id(figure) for figure, _ in pixels}) == 6


def test_palette_png_keeps_the_picture():
    from matplotlib.image import imread

    figure, axes = canvas.new_figure(8.0, 3.0, layout=None)
    axis = axes[0, 0]
    t = np.linspace(0, 3, 300)
    for k, colour in enumerate(report_figures.AXIS_COLOURS):
        axis.plot(t, np.sin(t + k), color=colour, linewidth=1.4)
    axis.axvspan(1.0, 1.5, color="#ff7f0e", alpha=0.22)
    axis.set_ylabel("CoM x (m)")
    axis.grid(True, linewidth=0.4, alpha=0.5)
    png = canvas.encode_png(figure)
    drawn = np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(int)
    decoded = np.round(imread(io.BytesIO(png), format="png")[..., :3] * 255).astype(int)
    assert decoded.shape == drawn.shape
    white = (drawn == 255).all(axis=2)
    assert white.mean() > 0.5 and (decoded[white] == 255).all()  # the page stays white
    error = np.abs(decoded - drawn).max(axis=2)
    assert np.mean(error > 24) < 0.005, np.mean(error > 24)
    assert error.mean() < 1.0
