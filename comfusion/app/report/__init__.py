"""The lab report: one self-contained HTML file made from the result files of ``comfusion run``.

The report reads only what the output contract promises (the CSV with its ``<csv>.json``
provenance sidecar, HDF5 files with one group per trial and the provenance as attributes), never the
pipeline, so it can be made anywhere from the files alone. Figures are drawn with matplotlib (an
optional extra, ``comfusion[report]``) on the Agg canvas and embedded as base64 PNG; the CSS is
inline; the file is written atomically.

Modules, along the way a report is made: reading the result files is the output contract's
(:mod:`comfusion.results.readers`: ``TrialResult``, ``load_results``, with the optional events,
derived quantities and stride summaries); ``summary`` (the summary numbers of a trial:
``TrialSummary``, ``summarize_trial``); ``facts`` (subject, date, mass, method, quality flags and
the labelled settings); ``cycles`` (gait-cycle curves per side from the events, the file's clock);
``canvas`` (figures on the Agg canvas, reused between figures of one layout; palette PNG);
``figures`` (time figures with one shading and event rule, the top view); ``cycle_figures``
(per-trial gait cycles, the cross-trial overlay); ``html`` (tables, sections, CSS for screen and
print, the figures drawn in worker processes, ``build_report``). Imports ``comfusion.results``,
``comfusion.events`` (stride summaries), ``comfusion.options`` (setting labels) and
``comfusion._shared``; nothing of the pipeline.
"""

from .html import ReportSummary, build_report
from .summary import TrialSummary, summarize_trial

__all__ = ["ReportSummary", "TrialSummary", "build_report", "summarize_trial"]
