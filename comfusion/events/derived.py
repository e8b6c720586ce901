"""The derived outputs of one estimate (``--balance``): the extrapolated CoM, the margins of
stability and the CoM-CoP inclination, with the pendulum length they use and where it came from.

The pendulum length ``l`` of ``omega0 = sqrt(g / l)`` is the subject's leg length when the file
carries it (Plug-in Gait ``LLegLength``/``RLegLength``, the mean of the sides given), else the
mean height of the hip joint centres above the ankle markers over the trial (the body model's
hip centres, passed in). Both are independent of the CoM estimate, so an estimate and a
reference CoM are compared with the same ``l``.

Pure functions over a read trial and arrays (SI, lab frame); the pipeline calls
:func:`derived_measures` once per trial.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from ..io.trial import Trial
from .gait_event import SIDES, GaitEvent
from .landmarks import foot_landmarks
from .measures import balance_measures

__all__ = ["DerivedMeasures", "derived_measures", "leg_length"]

LEG_LENGTH_SOURCE = "leg length (subject measurements)"
HIP_HEIGHT_SOURCE = "hip joint centre height above the ankle markers"


@dataclass(frozen=True)
class DerivedMeasures:
    """XCoM (n, 3) m, margins of stability (n, 2) m (AP, ML), inclination (n, 2) rad (sagittal
    / AP, frontal / ML), and the pendulum length (m) with its source."""

    xcom: np.ndarray
    mos: np.ndarray
    inclination: np.ndarray
    length_m: float
    length_source: str


def leg_length(
    trial: Trial, hip_centres: Mapping[str, np.ndarray] | None = None, up: np.ndarray | None = None
) -> tuple[float, str]:
    """(l in m, its source): the mean of the file's ``LLegLength``/``RLegLength`` (m), else the
    mean height along ``up`` of the hip joint centres (``LHJC``/``RHJC``, (n, 3) m) above the
    ankle markers. ComfusionError when neither is available."""
    given = [trial.subject.measurements.get(f"{s}LegLength") for s in ("L", "R")]
    given = [v for v in given if v is not None and math.isfinite(v) and v > 0]
    if given:
        return float(np.mean(given)), LEG_LENGTH_SOURCE
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    hips = [c for name, c in (hip_centres or {}).items() if name in ("LHJC", "RHJC")]
    ankles = [f.ankle for s in SIDES if (f := foot_landmarks(trial, s)).ankle is not None]
    if hips and ankles:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            hip = np.nanmean(np.stack(hips) @ up, axis=0)
            ankle = np.nanmean(np.stack(ankles) @ up, axis=0)
            length = float(np.nanmean(hip - ankle))
        if math.isfinite(length) and length > 0:
            return length, HIP_HEIGHT_SOURCE
    raise ComfusionError(
        "no pendulum length for the balance measures: no LegLength in the file, and no hip "
        "joint centres and ankle markers"
    ).with_path(trial.path)


def derived_measures(
    trial: Trial,
    events: Sequence[GaitEvent],
    com: np.ndarray,
    velocity: np.ndarray,
    cop: np.ndarray | None,
    up: np.ndarray,
    hip_centres: Mapping[str, np.ndarray] | None = None,
) -> DerivedMeasures:
    """The balance outputs of a trial: ``com`` (n, 3) m and ``velocity`` (n, 3) m/s (the
    fusion's), ``cop`` (n, 3) m or None, ``up`` (3,) unit; the pendulum length by
    :func:`leg_length`. The margins are NaN where no foot is in stance (no events: every
    frame), the inclination where the CoP is undefined."""
    length, source = leg_length(trial, hip_centres, up)
    measures = balance_measures(trial, events, com, velocity, cop=cop, up=up, length_m=length)
    n = len(com)
    if measures.sagittal_deg is None:
        inclination = np.full((n, 2), np.nan)
    else:
        inclination = np.radians(np.column_stack([measures.sagittal_deg, measures.frontal_deg]))
    mos = np.column_stack([measures.margin.ap, measures.margin.ml])
    return DerivedMeasures(measures.xcom, mos, inclination, length, source)
