"""Gait events, gait cycles and balance measures: what a lab does with the CoM.

Events (``GaitEvent``: time on the file's clock, C3D frame, side, kind, source) come from the
file's own ``EVENT`` section (``read_events``), else are detected (``detect_events``): force
plate thresholds where a foot lands on a plate, the Zeni et al. (2008) marker rule calibrated
against the plate events elsewhere; ``trial_events`` is "the file's, else detected". From the
events: strides and gait-cycle-normalised curves with mean ± SD per side (``stride_summaries``),
and with the CoM and its velocity the extrapolated CoM, margins of stability and CoM-CoP
inclination angles (``balance_measures``; the pure array functions are in ``balance``).

Modules, left to right: ``gait_event`` (the type and its clock), ``from_file``, ``landmarks``
(foot and pelvis markers, direction of progression), ``from_plates``, ``from_markers``,
``detect``, ``compare`` (events against a reference), ``cycles``, ``balance``, ``measures``.
Imports ``comfusion.io``, ``comfusion.plates``, ``comfusion._shared``; SI units, lab frame.
"""

from .balance import (
    MarginOfStability,
    extrapolated_com,
    ground_velocity,
    inclination_angles,
    lateral_border,
    margin_of_stability,
    pendulum_length,
    stance_masks,
)
from .compare import EventMatch, frame_errors, match_events
from .cycles import (
    CYCLE_PERCENT,
    Stride,
    StrideSummary,
    normalise_cycle,
    stride_curves,
    stride_summaries,
    strides,
)
from .detect import alternating, calibrate_marker_events, detect_events, trial_events
from .from_file import gait_event_from_file, read_events
from .from_markers import MIN_STRIDE_S, marker_events
from .from_plates import PLATE_THRESHOLD_N, plate_contacts, plate_events, plate_wrenches
from .gait_event import KINDS, SIDES, SOURCES, GaitEvent, capture_time, event_frame, select_events
from .landmarks import FOOT_LANDMARKS, FootMarkers, foot_landmarks, progression_direction
from .measures import BalanceMeasures, balance_measures, base_of_support, walking_direction

__all__ = [
    "CYCLE_PERCENT",
    "FOOT_LANDMARKS",
    "KINDS",
    "MIN_STRIDE_S",
    "PLATE_THRESHOLD_N",
    "SIDES",
    "SOURCES",
    "BalanceMeasures",
    "EventMatch",
    "FootMarkers",
    "GaitEvent",
    "MarginOfStability",
    "Stride",
    "StrideSummary",
    "alternating",
    "balance_measures",
    "base_of_support",
    "calibrate_marker_events",
    "capture_time",
    "detect_events",
    "event_frame",
    "extrapolated_com",
    "foot_landmarks",
    "frame_errors",
    "gait_event_from_file",
    "ground_velocity",
    "inclination_angles",
    "lateral_border",
    "margin_of_stability",
    "marker_events",
    "match_events",
    "normalise_cycle",
    "pendulum_length",
    "plate_contacts",
    "plate_events",
    "plate_wrenches",
    "progression_direction",
    "read_events",
    "select_events",
    "stance_masks",
    "stride_curves",
    "stride_summaries",
    "strides",
    "trial_events",
    "walking_direction",
]
