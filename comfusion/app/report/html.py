"""The report's HTML: the facts at the top of each trial (subject, date, mass, method, quality
flags), the summary and settings tables, the figures embedded as base64 PNG, the study table and
the cross-trial overlay, the inline CSS (screen and print: A4 and Letter without clipping), and
:func:`build_report`, which reads the result files and writes the one self-contained file
atomically.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from ..._shared.files import atomic_path
from ...errors import ComfusionError
from ...results.readers import TrialResult, load_results
from .canvas import require_matplotlib, reusing_figures, start_reusing_figures
from .cycle_figures import cycle_figure, overlay_figure
from .cycles import SideCycle, trial_cycles
from .facts import TrialFacts, settings_rows, trial_facts
from .figures import TIME_FIGURES, axis_name, time_figure
from .summary import TrialSummary, summarize_trial

__all__ = ["ReportSummary", "build_report"]

# Below this many figures a worker process would cost more than it saves (its start and first
# figures of each layout).
_FIGURES_PER_WORKER = 6
# The figures' relative drawing costs (measured): the workers take the costly ones first, so
# that none is left with a large one at the end while the others wait.
_FIGURE_COST = {"overlay": 4, "cycle": 3, "com and force": 3, "balance": 2, "top view": 1}


@dataclass(frozen=True)
class ReportSummary:
    """What :func:`build_report` wrote: the number of trials and embedded figures, the output
    file and each trial's summary numbers."""

    n_trials: int
    figures: int
    output: Path
    trials: tuple[TrialSummary, ...] = ()


# Screen: a readable column. Print: 12 mm margins on whatever paper the printer has (A4 or
# Letter: the narrower, A4, is 186 mm inside them), tables laid out to the page width with
# wrapping cells, each trial on a new page, no figure or table row cut between pages.
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
margin:2em auto;max-width:62em;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.3em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:2em}h3{font-size:1.05em;margin-bottom:.3em}
.meta,.source{color:#555;font-size:.9em}.unknown{color:#a33;font-weight:600}
table{border-collapse:collapse;font-size:.9em;margin:.4em 0}
th,td{border:1px solid #ddd;padding:.2em .45em;text-align:left;vertical-align:top}
td.n{text-align:right;font-variant-numeric:tabular-nums}th{background:#f4f4f4}
table.facts th{width:11em}table.facts{width:100%}
table.study{table-layout:fixed;width:100%;font-size:.78em}
table.study th,table.study td{padding:.15em .25em;hyphens:auto}
table.study th{font-weight:600;text-align:center}table.study td.name{overflow-wrap:anywhere}
table.study td.n,table.study td.date{white-space:nowrap}
ul.flags{margin:.3em 0;padding-left:1.2em;color:#8a4b00}
.wide{overflow-x:auto}figure{margin:1em 0}figure img{max-width:100%;height:auto}
figcaption{font-size:.85em;color:#444}code{font-size:.9em;overflow-wrap:anywhere}
@page{margin:12mm}
@media print{
body{margin:0;max-width:none;padding:0;font-size:9.5pt}
h2{margin-top:0}section{break-before:page}#made+section{break-before:auto}
.wide{overflow:visible}table{width:100%;table-layout:fixed}
td{overflow-wrap:break-word}thead{display:table-header-group}
table.study{font-size:6.5pt}table.study th,table.study td{padding:.1em .2em}
h3{break-after:avoid}
tr,figure,table.facts{break-inside:avoid}
figure img{max-height:225mm;width:auto;max-width:100%}
a{color:inherit;text-decoration:none}
}
"""


def _number(value: float | None, digits: int) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.{digits}f}"


def _cell(key: str, value: float | None, digits: int) -> str:
    return f'<td class="n" data-key="{key}">{_number(value, digits)}</td>'


def _summary_cells(summary: TrialSummary) -> dict[str, str]:
    cells = {
        "frames": f'<td class="n" data-key="frames">{summary.frames}</td>',
        "duration_s": _cell("duration_s", summary.duration_s, 3),
        "speed_m_s": _cell("speed_m_s", summary.speed_m_s, 3),
        "contact_pct": _cell("contact_pct", summary.contact_pct, 1),
        "wrench_complete_pct": _cell("wrench_complete_pct", summary.wrench_complete_pct, 1),
        "events": f'<td class="n" data-key="events">{summary.n_events}</td>',
    }
    for axis, value in zip("xyz", summary.excursion_mm, strict=True):
        cells[f"excursion_{axis}_mm"] = _cell(f"excursion_{axis}_mm", value, 1)
    for axis, value in zip("xyz", summary.max_fused_minus_kin_mm, strict=True):
        cells[f"max_fused_kin_{axis}_mm"] = _cell(f"max_fused_kin_{axis}_mm", value, 1)
    for axis, value in zip("xyz", summary.velocity_range_m_s or (None,) * 3, strict=True):
        cells[f"velocity_range_{axis}_m_s"] = _cell(f"velocity_range_{axis}_m_s", value, 3)
    return cells


def _strides_text(cycles: dict[str, SideCycle]) -> str:
    if not cycles:
        return "—"
    return ", ".join(
        f"{'L' if side == 'left' else 'R'} {'?' if c.n_strides is None else c.n_strides}"
        for side, c in cycles.items()
    )


def _trial_summary_table(summary: TrialSummary, cycles: dict[str, SideCycle]) -> str:
    cells = _summary_cells(summary)
    up = summary.vertical_axis.index
    head = "".join(f"<th>{html.escape(axis_name(k, up))}</th>" for k in range(3))

    def single(label: str, key: str) -> str:
        return f"<tr><th>{label}</th>{cells[key].replace('<td', '<td colspan=3', 1)}</tr>"

    def triple(label: str, prefix: str, unit: str = "mm") -> str:
        row = "".join(cells[f"{prefix}_{axis}_{unit}"] for axis in "xyz")
        return f"<tr><th>{label}</th>{row}</tr>"

    velocity = (
        triple("CoM velocity range, max − min (m/s)", "velocity_range", "m_s")
        if summary.velocity_range_m_s is not None
        else ""
    )
    return (
        f"<table><tr><th></th>{head}</tr>"
        + triple("CoM excursion range, fused (mm)", "excursion")
        + velocity
        + triple("max |fused − kin| (mm)", "max_fused_kin")
        + single("mean progression speed, fused CoM (m/s)", "speed_m_s")
        + single("duration (s)", "duration_s")
        + single("frames", "frames")
        + single("contact (% of frames)", "contact_pct")
        + single("wrench complete (% of frames)", "wrench_complete_pct")
        + single("gait events", "events")
        + f"<tr><th>strides averaged</th><td colspan=3 data-key=strides>"
        f"{_strides_text(cycles)}</td></tr></table>"
    )


# The study table's number columns: (header, relative width, summary cell key). With the text
# columns' widths they are scaled to 100 %: fixed widths and cells that wrap between words
# (trial and subject names anywhere) keep the table inside 186 mm, A4's width within the print
# margins.
_STUDY_NUMBERS = (
    ("dur. (s)", 5.0, "duration_s"),
    ("speed (m/s)", 5.5, "speed_m_s"),
    ("x", 6.0, "excursion_x_mm"),
    ("y", 6.0, "excursion_y_mm"),
    ("z", 6.0, "excursion_z_mm"),
    ("contact (%)", 5.5, "contact_pct"),
    ("wrench compl. (%)", 6.2, "wrench_complete_pct"),
    ("x", 4.6, "max_fused_kin_x_mm"),
    ("y", 4.6, "max_fused_kin_y_mm"),
    ("z", 4.6, "max_fused_kin_z_mm"),
    ("events", 5.0, "events"),
)
# The methods as the study table names them (the legend under it spells them out).
_METHOD_SHORT = {
    "complementary": "compl.",
    "kalman": "Kalman",
    "masuya": "Masuya",
    "kinematic": "kin.",
}
STUDY_LEGEND = (
    "Method: compl. = complementary filter, Kalman = classical Kalman filter, Masuya = Kalman "
    "filter of Masuya & Sugihara, kin. = kinematic CoM only."
)


def _study_table(rows: Sequence[tuple[TrialResult, TrialSummary, TrialFacts, dict]]) -> str:
    """One row per trial: name, subject (when any trial records one), date, mass, method, the
    summary numbers, events and strides averaged per side."""
    subjects = any(facts.subject_origin.startswith("recorded") for _, _, facts, _ in rows)
    text_widths = [("trial", 12.0), ("date", 9.0), ("mass (kg)", 5.0), ("method", 7.0)]
    if subjects:
        text_widths.insert(1, ("subject", 9.0))
    widths = [w for _, w in text_widths] + [w for _, w, _ in _STUDY_NUMBERS] + [6.4]
    scale = 100.0 / sum(widths)
    columns = "".join(f'<col style="width:{w * scale:.2f}%">' for w in widths)
    head = "".join(f"<th rowspan=2>{label}</th>" for label, _ in text_widths)
    head += "".join(f"<th rowspan=2>{label}</th>" for label, _, _ in _STUDY_NUMBERS[:2])
    head += "<th colspan=3>CoM excursion (mm)</th>"
    head += "".join(f"<th rowspan=2>{label}</th>" for label, _, _ in _STUDY_NUMBERS[5:7])
    head += "<th colspan=3>max |fused − kin| (mm)</th><th rowspan=2>events</th>"
    head += "<th rowspan=2>strides (L, R)</th></tr><tr>" + "<th>x</th><th>y</th><th>z</th>" * 2
    body = []
    for index, (trial, summary, facts, cycles) in enumerate(rows, start=1):
        cells = _summary_cells(summary)
        method = (trial.settings or {}).get("method") or "unknown"
        method = _METHOD_SHORT.get(str(method), str(method))
        subject = f"<td class=name>{html.escape(facts.subject)}</td>" if subjects else ""
        body.append(
            f'<tr data-trial="{html.escape(summary.label)}"><td class=name>'
            f'<a href="#trial-{index}">{html.escape(summary.label)}</a></td>{subject}'
            f"<td class=date>{html.escape(facts.date)}</td>"
            + _cell("mass_kg", summary.mass_kg, 1)
            + f"<td>{html.escape(str(method))}</td>"
            + "".join(cells[key] for _, _, key in _STUDY_NUMBERS)
            + f"<td>{html.escape(_strides_text(cycles))}</td></tr>"
        )
    return (
        f'<table class="study"><colgroup>{columns}</colgroup><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def _facts_block(facts: TrialFacts) -> str:
    rows = (
        ("subject", facts.subject, facts.subject_origin),
        ("session date", facts.date, facts.date_origin),
        ("body mass", facts.mass, ""),
        ("method", facts.method, ""),
    )
    cells = "".join(
        f"<tr><th>{label}</th><td data-key={label.replace(' ', '_')}>{html.escape(value)}"
        + (f' <span class="source">({html.escape(origin)})</span>' if origin else "")
        + "</td></tr>"
        for label, value, origin in rows
    )
    flags = (
        "<ul class=flags>" + "".join(f"<li>{html.escape(f)}</li>" for f in facts.flags) + "</ul>"
        if facts.flags
        else ""
    )
    return f'<table class="facts">{cells}</table>{flags}'


def _settings_block(trial: TrialResult) -> str:
    if trial.settings is None:
        return (
            f'<p class="unknown" data-key="settings">{html.escape(trial.settings_origin)}</p>'
            f"<p>vertical axis: +z (assumed)</p>"
        )
    rows = "".join(
        f"<tr><th>{html.escape(label)}</th><td>{html.escape(value)}</td></tr>"
        for label, value in settings_rows(trial.settings)
    )
    notes = trial.settings.get("notes") or []
    if isinstance(notes, str):
        notes = [notes]
    notes_html = (
        "<p>Notes of the run:</p><ul>"
        + "".join(f"<li>{html.escape(str(note))}</li>" for note in notes)
        + "</ul>"
        if notes
        else ""
    )
    return (
        f'<p class="source">from the {html.escape(trial.settings_origin)}</p>'
        f'<table class="facts">{rows}</table>{notes_html}'
    )


def _figure_html(png: bytes, caption: str, label: str) -> str:
    encoded = base64.b64encode(png).decode("ascii")
    return (
        f'<figure><img src="data:image/png;base64,{encoded}" '
        f'alt="{html.escape(label)}: {html.escape(caption)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _trial_section(
    index: int,
    trial: TrialResult,
    summary: TrialSummary,
    facts: TrialFacts,
    cycles: dict,
    figures: Sequence[tuple[bytes, str]],
) -> str:
    return (
        f'<section id="trial-{index}"><h2>{html.escape(trial.label)}</h2>'
        f"{_facts_block(facts)}"
        f'<p class="source">result file: <code>{html.escape(trial.source)}</code></p>'
        f"<h3>Summary</h3>{_trial_summary_table(summary, cycles)}"
        f"<h3>Figures</h3>{''.join(_figure_html(p, c, trial.label) for p, c in figures)}"
        f"<h3>Settings of the run</h3>{_settings_block(trial)}</section>"
    )


def _document(heading: str, n_trials: int, study: str, sections: Sequence[str]) -> str:
    """The whole HTML document: head with the inline CSS, heading and provenance line, the study
    part (with several trials), then the trial sections."""
    from ... import __version__

    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(heading)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{html.escape(heading)}</h1>"
        f'<p class="meta" id="made">Made by comfusion {html.escape(__version__)} on {stamp} from '
        f"{n_trials} trial{'s' if n_trials != 1 else ''}. Positions in metres in the lab "
        "frame; fused = complementary/Kalman estimate, kin = geometric CoM from the markers.</p>"
        f"{study}{''.join(sections)}</body></html>\n"
    )


def _study(rows: list, overlay: tuple[bytes, str] | None) -> str:
    figure = _figure_html(*overlay, "all trials") if overlay else ""
    return (
        f"<h2>Study summary</h2>{_study_table(rows)}"
        "<p class=meta>Excursion: range of the fused CoM per lab axis. Speed: norm of the fused "
        "CoM's mean horizontal velocity. Percentages of all frames. Strides: complete strides "
        "averaged per side (L, R). Date: see each trial for where it comes from. "
        f"{STUDY_LEGEND}</p>"
        f"{figure}"
    )


def _figure_jobs(trials: list[TrialResult], cycles: list[dict]) -> list[tuple]:
    """The report's figures to draw, as (figure name, trial index or None, arguments): the
    cross-trial overlay (with several trials), then per trial its time figures and its gait
    cycle when it has one."""
    jobs: list[tuple] = [("overlay", None, (trials, cycles))] if len(trials) > 1 else []
    for index, (trial, by_side) in enumerate(zip(trials, cycles, strict=True)):
        jobs += [(name, index, (trial,)) for name in TIME_FIGURES]
        if by_side:
            jobs.append(("cycle", index, (trial, by_side)))
    return jobs


def _draw_figure(job: tuple) -> tuple[bytes, str] | None:
    name, _, arguments = job
    if name == "overlay":
        return overlay_figure(*arguments)
    if name == "cycle":
        return cycle_figure(*arguments)
    return time_figure(*arguments, name)


def _draw_figures(jobs_list: list[tuple], jobs: int | None) -> list[tuple[bytes, str] | None]:
    """Every figure of ``jobs_list``, in its order, drawn in ``jobs`` worker processes (None:
    one per CPU; drawing is nearly all of a report's time) or in this process (1, few figures,
    or not Linux: forking a process that has loaded matplotlib is safe only there). A process
    reuses its figures of one layout (:func:`.canvas.reusing_figures`); one figure a job, the
    costly ones first, keeps the workers equally busy to the end."""
    import multiprocessing
    import os
    import sys

    workers = min(jobs or os.cpu_count() or 1, math.ceil(len(jobs_list) / _FIGURES_PER_WORKER))
    if workers <= 1 or not sys.platform.startswith("linux"):
        with reusing_figures():
            return [_draw_figure(job) for job in jobs_list]
    from concurrent.futures import ProcessPoolExecutor

    # fork: the workers inherit matplotlib (imported by require_matplotlib) and this module.
    context = multiprocessing.get_context("fork")
    order = sorted(range(len(jobs_list)), key=lambda k: -_FIGURE_COST[jobs_list[k][0]])
    with ProcessPoolExecutor(workers, context, initializer=start_reusing_figures) as pool:
        drawn = dict(zip(order, pool.map(_draw_figure, [jobs_list[k] for k in order]), strict=True))
    return [drawn[k] for k in range(len(jobs_list))]


def build_report(
    inputs: list[str | Path],
    output: str | Path,
    *,
    title: str | None = None,
    jobs: int | None = None,
) -> ReportSummary:
    """Write ONE self-contained HTML report (inline CSS, figures as base64 PNG) of the result
    files ``inputs`` (contract CSV with optional sidecars, HDF5 study files, folders of those)
    to ``output``, atomically.

    Per trial: subject, session date, mass, method and quality flags; the summary numbers of
    :func:`summarize_trial`; the CoM per axis with the vertical ground reaction, the balance
    quantities over time and the top view (events and one shading rule on every time panel);
    the gait-cycle curves per side when the result has gait events or stride summaries; the
    settings of the run. With several trials, a study table and the cross-trial overlay of the
    gait cycles first. Horizontal and vertical follow each trial's recorded ``vertical_axis``.
    ``jobs``: worker processes drawing the trials' figures (None: one per CPU; 1: none).
    Raises :class:`ComfusionError` when matplotlib is missing or an input cannot be read."""
    require_matplotlib()
    output = Path(output)
    if output.is_dir():
        raise ComfusionError(
            "the report destination is a folder; name a file (report.html)", output
        )
    trials = load_results(inputs)
    summaries = [summarize_trial(trial) for trial in trials]
    facts = [trial_facts(t, s.wrench_complete_pct) for t, s in zip(trials, summaries, strict=True)]
    cycles = [trial_cycles(trial) for trial in trials]
    rows = list(zip(trials, summaries, facts, cycles, strict=True))
    jobs_list = _figure_jobs(trials, cycles)
    drawn = _draw_figures(jobs_list, jobs)
    per_trial: list[list] = [[] for _ in trials]
    overlay = None
    for (name, index, _), figure in zip(jobs_list, drawn, strict=True):
        if name == "overlay":
            overlay = figure
        else:
            per_trial[index].append(figure)
    sections = [
        _trial_section(index, *row, figures)
        for index, (row, figures) in enumerate(zip(rows, per_trial, strict=True), start=1)
    ]
    n_figures = sum(len(figures) for figures in per_trial) + int(overlay is not None)
    study = _study(rows, overlay) if len(trials) > 1 else ""
    heading = title or (
        f"comfusion report: {trials[0].label}"
        if len(trials) == 1
        else f"comfusion report: {len(trials)} trials"
    )
    document = _document(heading, len(trials), study, sections)
    with atomic_path(output, suffix=".html.part") as temporary:
        temporary.write_text(document, encoding="utf-8")
    return ReportSummary(
        n_trials=len(trials), figures=n_figures, output=output, trials=tuple(summaries)
    )
