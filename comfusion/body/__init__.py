"""The body model: from marker trajectories to the geometric (kinematic) centre of mass.

One module per concept; each imports only those above it in this list (plus numpy,
``comfusion.errors``, ``comfusion._shared`` and, for type hints, the Trial type of
``comfusion.io.trial``; nothing of plates, fusion, pipeline, results or app):

``tables``
    The anthropometric tables (Dumas et al. 2007, de Leva 1996) parsed from the packaged CSV
    files: :func:`load_table` -> :class:`AnthropometricTable` of :class:`SegmentRow`.
``labels``
    Label matching: case, separators, ``Subject:`` and shared prefixes, duplicate labels.
``markersets``
    Marker sets as data (TOML): which labels carry which landmark, which rules and models a set
    supports, the plan a trial's labels allow; :func:`load_markerset`, :func:`detect_markerset`,
    :func:`markerset_coverage`.
``geometry``
    Vector helpers, frames, the ISB pelvis frame (:func:`pelvis_axes`), the Plug-in Gait chord
    function (:func:`chord_joint_centre`) and wand rotation.
``gaps``
    :class:`GapRecord` and :func:`fill_gaps` (PCHIP over short interior gaps).
``measurements``
    The units of the subject measurements decided against the markers
    (:func:`measurement_units`), the subject's dimensions and their documented fallbacks
    (:data:`FALLBACK_WIDTH_RATIOS`, :data:`DEFAULT_MARKER_DIAMETER_M`).
``joints``
    Hip, lumbar, cervical, knee, ankle and upper-limb joint centres, and the fallback rules of
    sets that lack a landmark; the Plug-in Gait rules are described there.
``segments``
    :class:`SegmentGeometry` and :func:`segment_geometry`, the head-arms-trunk segment
    (:func:`hat_parameters`), :func:`segment_com`, :func:`segment_mass_fractions`,
    :func:`whole_body_com`; the landmark approximations for the tables' endpoints.
``sanity``
    :func:`check_kinematics`: joint centres and segment CoMs near their markers, plausible and
    stable segment lengths, the CoM inside the markers.
``model``
    :func:`compute_kinematic_com` -> :class:`KinematicCoM`: resolves the markers, loads the table
    once and runs the stages above in order, with notes on every rule and fallback used.

SI units (m, kg, rad) and the lab frame of the C3D file throughout.
"""

from comfusion.body.gaps import GapRecord, fill_gaps
from comfusion.body.geometry import chord_joint_centre, pelvis_axes
from comfusion.body.joints import hip_joint_centres, lumbar_joint_centre
from comfusion.body.markersets import (
    BUILTIN_MARKERSETS,
    LANDMARKS,
    RULES,
    Coverage,
    MarkerSet,
    Plan,
    detect_markerset,
    label_candidates,
    load_markerset,
    markerset_coverage,
    parse_markerset,
)
from comfusion.body.measurements import (
    DEFAULT_MARKER_DIAMETER_M,
    FALLBACK_WIDTH_RATIOS,
    MeasurementUnit,
    measurement_units,
)
from comfusion.body.model import KinematicCoM, compute_kinematic_com, trial_measurements
from comfusion.body.sanity import check_kinematics
from comfusion.body.segments import (
    HatParameters,
    SegmentGeometry,
    hat_parameters,
    segment_com,
    segment_geometry,
    segment_mass_fractions,
    whole_body_com,
)
from comfusion.body.tables import (
    SEXES,
    TABLE_NAMES,
    AnthropometricTable,
    SegmentRow,
    format_table,
    load_table,
    table_as_dict,
)

__all__ = [
    "BUILTIN_MARKERSETS",
    "DEFAULT_MARKER_DIAMETER_M",
    "FALLBACK_WIDTH_RATIOS",
    "LANDMARKS",
    "RULES",
    "SEXES",
    "TABLE_NAMES",
    "AnthropometricTable",
    "Coverage",
    "GapRecord",
    "HatParameters",
    "KinematicCoM",
    "MarkerSet",
    "MeasurementUnit",
    "Plan",
    "SegmentGeometry",
    "SegmentRow",
    "check_kinematics",
    "chord_joint_centre",
    "compute_kinematic_com",
    "detect_markerset",
    "fill_gaps",
    "format_table",
    "hat_parameters",
    "hip_joint_centres",
    "label_candidates",
    "load_markerset",
    "load_table",
    "lumbar_joint_centre",
    "markerset_coverage",
    "measurement_units",
    "parse_markerset",
    "pelvis_axes",
    "segment_com",
    "segment_geometry",
    "segment_mass_fractions",
    "table_as_dict",
    "trial_measurements",
    "whole_body_com",
]
