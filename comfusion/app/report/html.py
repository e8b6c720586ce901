"""The report's HTML: the settings-and-mass block, the per-trial summary table, the study table,
each trial's section with its figures embedded as base64 PNG, the inline CSS, and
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
from .figures import FIGURES, axis_name, require_matplotlib
from .summary import TrialSummary, recorded_mass, summarize_trial

__all__ = ["ReportSummary", "build_report"]


@dataclass(frozen=True)
class ReportSummary:
    """What :func:`build_report` wrote: the number of trials and embedded figures, the output
    file and each trial's summary numbers."""

    n_trials: int
    figures: int
    output: Path
    trials: tuple[TrialSummary, ...] = ()


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
margin:2em auto;max-width:60em;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.3em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:2em}h3{font-size:1.05em;margin-bottom:.3em}
.meta,.source{color:#555;font-size:.9em}.unknown{color:#a33;font-weight:600}
table{border-collapse:collapse;font-size:.9em;margin:.4em 0}
th,td{border:1px solid #ddd;padding:.2em .5em;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}th{background:#f4f4f4}
.wide{overflow-x:auto}figure{margin:1em 0}figure img{max-width:100%;height:auto}
figcaption{font-size:.85em;color:#444}code{font-size:.9em}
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
    }
    for axis, value in zip("xyz", summary.excursion_mm, strict=True):
        cells[f"excursion_{axis}_mm"] = _cell(f"excursion_{axis}_mm", value, 1)
    for axis, value in zip("xyz", summary.max_fused_minus_kin_mm, strict=True):
        cells[f"max_fused_kin_{axis}_mm"] = _cell(f"max_fused_kin_{axis}_mm", value, 1)
    return cells


def _trial_summary_table(summary: TrialSummary) -> str:
    cells = _summary_cells(summary)
    up = summary.vertical_axis.index
    head = "".join(f"<th>{html.escape(axis_name(k, up))}</th>" for k in range(3))

    def single(label: str, key: str) -> str:
        return f"<tr><th>{label}</th>{cells[key].replace('<td', '<td colspan=3', 1)}</tr>"

    def triple(label: str, prefix: str) -> str:
        row = "".join(cells[f"{prefix}_{axis}_mm"] for axis in "xyz")
        return f"<tr><th>{label}</th>{row}</tr>"

    return (
        f"<table><tr><th></th>{head}</tr>"
        + triple("CoM excursion range, fused (mm)", "excursion")
        + triple("max |fused − kin| (mm)", "max_fused_kin")
        + single("mean progression speed, fused CoM (m/s)", "speed_m_s")
        + single("duration (s)", "duration_s")
        + single("frames", "frames")
        + single("contact (% of frames)", "contact_pct")
        + single("wrench complete (% of frames)", "wrench_complete_pct")
        + "</table>"
    )


def _study_table(summaries: Sequence[TrialSummary], trials: Sequence[TrialResult]) -> str:
    header = (
        "<tr><th rowspan=2>trial</th><th rowspan=2>frames</th><th rowspan=2>duration (s)</th>"
        "<th colspan=3>CoM excursion, fused (mm)</th><th rowspan=2>speed (m/s)</th>"
        "<th rowspan=2>contact (%)</th><th rowspan=2>wrench complete (%)</th>"
        "<th colspan=3>max |fused − kin| (mm)</th><th rowspan=2>mass (kg)</th>"
        "<th rowspan=2>method</th></tr><tr>" + "<th>x</th><th>y</th><th>z</th>" * 2 + "</tr>"
    )
    rows = []
    order = (
        "frames",
        "duration_s",
        "excursion_x_mm",
        "excursion_y_mm",
        "excursion_z_mm",
        "speed_m_s",
        "contact_pct",
        "wrench_complete_pct",
        "max_fused_kin_x_mm",
        "max_fused_kin_y_mm",
        "max_fused_kin_z_mm",
    )
    for index, (summary, trial) in enumerate(zip(summaries, trials, strict=True)):
        cells = _summary_cells(summary)
        method = (trial.settings or {}).get("method") or "unknown"
        rows.append(
            f'<tr data-trial="{html.escape(summary.label)}"><td><a href="#trial-{index + 1}">'
            f"{html.escape(summary.label)}</a></td>"
            + "".join(cells[key] for key in order)
            + _cell("mass_kg", summary.mass_kg, 1)
            + f"<td>{html.escape(str(method))}</td></tr>"
        )
    return f'<div class="wide"><table>{header}{"".join(rows)}</table></div>'


def _display(value) -> str:
    if value is None or value == "":
        return "—"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {v}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return "; ".join(str(v) for v in value) or "—"
    return str(value)


# The settings table shows these provenance keys first, in this order, then the others sorted by
# name; mass, notes and units have their own lines.
_SETTINGS_FIRST = (
    "method",
    "mode",
    "f1_hz",
    "f2_hz",
    "crossover",
    "table",
    "sex",
    "markerset",
    "flight_threshold_n",
    "zero",
    "vertical_axis",
    "point_rate_hz",
    "analog_rate_hz",
    "comfusion_version",
    "fingerprint",
    "source",
    "source_sha256",
    "frames",
)
_SETTINGS_OWN_LINES = {"mass_kg", "mass_source", "notes", "units"}


def _settings_block(trial: TrialResult) -> str:
    if trial.settings is None:
        return (
            f'<p class="unknown" data-key="settings">{html.escape(trial.settings_origin)}</p>'
            f"<p>vertical axis: +z (assumed)</p>"
        )
    settings = dict(trial.settings)
    mass = recorded_mass(settings)
    mass_text = "unknown" if mass is None else f"{mass:g} kg"
    source = settings.get("mass_source")
    if source:
        mass_text += f" (from {source})"
    keys = [k for k in _SETTINGS_FIRST if k in settings] + sorted(
        k for k in settings if k not in _SETTINGS_FIRST and k not in _SETTINGS_OWN_LINES
    )
    rows = [f'<tr><th>mass used</th><td data-key="mass">{html.escape(mass_text)}</td></tr>']
    rows += [
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_display(settings[k]))}</td></tr>"
        for k in keys
    ]
    notes = settings.get("notes") or []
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
        f'<div class="wide"><table>{"".join(rows)}</table></div>{notes_html}'
    )


def _trial_section(index: int, trial: TrialResult, summary: TrialSummary) -> tuple[str, int]:
    figures = []
    for draw, caption in FIGURES:
        encoded = base64.b64encode(draw(trial)).decode("ascii")
        figures.append(
            f'<figure><img src="data:image/png;base64,{encoded}" '
            f'alt="{html.escape(trial.label)}: {html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    body = (
        f'<section id="trial-{index}"><h2>{html.escape(trial.label)}</h2>'
        f'<p class="source">result file: <code>{html.escape(trial.source)}</code></p>'
        f"<h3>Summary</h3>{_trial_summary_table(summary)}"
        f"<h3>Settings and mass</h3>{_settings_block(trial)}"
        f"<h3>Figures</h3>{''.join(figures)}</section>"
    )
    return body, len(figures)


def _document(
    trials: Sequence[TrialResult],
    summaries: Sequence[TrialSummary],
    sections: Sequence[str],
    title: str | None,
) -> str:
    """The whole HTML document: head with the inline CSS, heading and provenance line, the study
    table (with several trials), then the trial sections."""
    from ... import __version__

    heading = title or (
        f"comfusion report: {trials[0].label}"
        if len(trials) == 1
        else f"comfusion report: {len(trials)} trials"
    )
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    study = (
        f"<h2>Study summary</h2>{_study_table(summaries, trials)}"
        "<p class=meta>Excursion: range of the fused CoM per lab axis. Speed: norm of the fused "
        "CoM's mean horizontal velocity. Percentages of all frames.</p>"
        if len(trials) > 1
        else ""
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(heading)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{html.escape(heading)}</h1>"
        f'<p class="meta">Made by comfusion {html.escape(__version__)} on {stamp} from '
        f"{len(trials)} trial{'s' if len(trials) != 1 else ''}. Positions in metres in the lab "
        "frame; fused = complementary/Kalman estimate, kin = geometric CoM from the markers.</p>"
        f"{study}{''.join(sections)}</body></html>\n"
    )


def build_report(
    inputs: list[str | Path], output: str | Path, *, title: str | None = None
) -> ReportSummary:
    """Write ONE self-contained HTML report (inline CSS, figures as base64 PNG) of the result
    files ``inputs`` (contract CSV with optional sidecar, HDF5 study files, folders of those) to
    ``output``, atomically.

    Per trial: the fused vs kin CoM per axis against time, the CoM-CoP relation in the horizontal
    plane, the force profile, the settings and mass used, and the summary numbers of
    :func:`summarize_trial`; with several trials, a study table with one row per trial first.
    Horizontal and vertical follow each trial's recorded ``vertical_axis`` (+z by default).
    Raises :class:`ComfusionError` when matplotlib is missing or an input cannot be read."""
    require_matplotlib()
    output = Path(output)
    if output.is_dir():
        raise ComfusionError(
            "the report destination is a folder; name a file (report.html)", output
        )
    trials = load_results(inputs)
    summaries = [summarize_trial(trial) for trial in trials]
    sections, n_figures = [], 0
    for index, (trial, summary) in enumerate(zip(trials, summaries, strict=True), start=1):
        section, count = _trial_section(index, trial, summary)
        sections.append(section)
        n_figures += count
    document = _document(trials, summaries, sections, title)
    with atomic_path(output, suffix=".html.part") as temporary:
        temporary.write_text(document, encoding="utf-8")
    return ReportSummary(
        n_trials=len(trials), figures=n_figures, output=output, trials=tuple(summaries)
    )
