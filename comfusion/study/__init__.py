"""Study: metrics against ground truth and the validation harness that compares the estimators.

The map:

- :mod:`.metrics`: the error metrics (Masuya & Sugihara eq. 31-32: :func:`mame`, :func:`rmse`;
  the error RMS in the bands of the paper's Fig. 6: :func:`band_rms`), the checks that need no
  truth (:func:`mid_flight_acceleration_error` over :func:`flight_phases`,
  :func:`transition_spike` at contact transitions, :func:`dynamic_consistency` with the
  plates' force) and a method's score over trials (:func:`score_method`, :class:`MethodScore`);
- :mod:`.validate`: the harness of ``comfusion validate``: simulate trials, run every method
  through the reader and pipeline, score and tabulate (:func:`run_validation`).

Imports: study/ may use :mod:`comfusion.fusion`, :mod:`comfusion.sim`, :mod:`comfusion.pipeline`
(study is right of the pipeline), :mod:`comfusion.errors` and :mod:`comfusion._shared`; the
heavy ones (pipeline, sim) only inside the harness's functions.
"""

from .metrics import (
    BANDS,
    MethodScore,
    band_rms,
    dynamic_consistency,
    flight_phases,
    mame,
    mid_flight_acceleration_error,
    rmse,
    score_method,
    transition_spike,
)
from .validate import (
    SCENARIOS,
    VARIANTS,
    CaseResult,
    format_validation,
    run_case,
    run_validation,
    scores_as_dict,
)

__all__ = [
    "BANDS",
    "SCENARIOS",
    "VARIANTS",
    "CaseResult",
    "MethodScore",
    "band_rms",
    "dynamic_consistency",
    "flight_phases",
    "format_validation",
    "mame",
    "mid_flight_acceleration_error",
    "rmse",
    "run_case",
    "run_validation",
    "score_method",
    "scores_as_dict",
    "transition_spike",
]
