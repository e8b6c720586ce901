"""Subject measurements: their units decided against the markers, and the dimensions the joint
rules use (the file's measurements, else documented fallbacks).

Owns :data:`DEFAULT_MARKER_DIAMETER_M`, :data:`FALLBACK_WIDTH_RATIOS`,
:class:`MeasurementUnit` / :func:`measurement_units` (the marker references against which
:func:`comfusion.io.subject.decide_measurement_units` decides each PROCESSING length's unit:
leg length against the ASIS-malleolus marker distance, inter-ASIS distance against the ASIS
markers, knee/ankle/elbow widths against the lateral-medial marker distance when both markers
exist; the others follow the leg length's unit and plausible fractions of it) and
:class:`SubjectDimensions` / :func:`subject_dimensions`.

Units and frames: points (n, 3) m, lab frame of the file; measurements in m (rotations rad).

May import: :mod:`.geometry`, :mod:`.markersets` (the Plan type), ``comfusion.io`` (the unit
decision and the SubjectInfo type), ``comfusion.errors``.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from comfusion.body.geometry import mid, norm
from comfusion.body.markersets import Plan
from comfusion.io.subject import decide_measurement_units

if TYPE_CHECKING:
    from comfusion.io.trial import SubjectInfo

__all__ = [
    "DEFAULT_MARKER_DIAMETER_M",
    "FALLBACK_WIDTH_RATIOS",
    "MARKER_REFERENCE_RATIOS",
    "MeasurementUnit",
    "SubjectDimensions",
    "measurement_units",
    "subject_dimensions",
]

#: Marker diameter assumed when PROCESSING:MarkerDiameter is absent (m).
DEFAULT_MARKER_DIAMETER_M = 0.014
#: Widths assumed when the file lacks them, as fractions of the leg length. Knee, elbow, wrist, hand
#: and shoulder: the example adult of the Plug-in Gait documentation (leg length 940 mm; 105, 74,
#: 55, 34 and 40 mm); ankle: 70 mm, a typical adult bimalleolar width. Real subjects differ by
#: 10-25 % (an error e in a width moves the joint centre by about e/2).
FALLBACK_WIDTH_RATIOS: Mapping[str, float] = MappingProxyType(
    {
        "KneeWidth": 0.112,
        "AnkleWidth": 0.074,
        "ElbowWidth": 0.079,
        "WristWidth": 0.059,
        "HandThickness": 0.036,
        "ShoulderOffset": 0.043,
    }
)


#: Plausible ratio of each measurement to its marker reference (lowest, highest): leg length
#: (ASIS to medial malleolus, Vicon) to the longest ASIS-marker to malleolus-marker distance of
#: the trial; inter-ASIS distance to the median ASIS-marker distance; a joint width to the
#: lateral-medial marker distance less one marker diameter. Wide enough for soft tissue and
#: placement; narrow enough that no other unit (x 2.54 and more) fits.
MARKER_REFERENCE_RATIOS: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "LegLength": (0.80, 1.35),
        "InterAsisDistance": (0.75, 1.30),
        "KneeWidth": (0.65, 1.50),
        "AnkleWidth": (0.65, 1.50),
        "ElbowWidth": (0.65, 1.50),
    }
)
# The reference distance of each measurement: (landmark, landmark), per side where sided.
_REFERENCE_MARKERS = {
    "LegLength": ("ASI", "ANK"),
    "KneeWidth": ("KNE", "KNM"),
    "AnkleWidth": ("ANK", "ANM"),
    "ElbowWidth": ("ELB", "ELM"),
}


@dataclass(frozen=True)
class MeasurementUnit:
    """How one PROCESSING length was read: the value as written, the unit decided (``""``: no
    plausible unit, the measurement is not used), the value in m (None when not used) and the
    basis of the decision (one line)."""

    name: str
    written: float
    unit: str
    value_m: float | None
    basis: str


def _reference_lengths(
    lm: Mapping[str, np.ndarray], radius: float
) -> dict[str, tuple[float, float, float]]:
    """Marker references (length m, lowest and highest ratio) of the measurements ``lm`` has."""
    references: dict[str, tuple[float, float, float]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if "LASI" in lm and "RASI" in lm:
            width = float(np.nanmedian(norm(lm["RASI"] - lm["LASI"])))
            references["InterAsisDistance"] = (width, *MARKER_REFERENCE_RATIOS["InterAsisDistance"])
        for family, (a, b) in _REFERENCE_MARKERS.items():
            for side in "LR":
                if side + a not in lm or side + b not in lm:
                    continue
                distance = norm(lm[side + a] - lm[side + b])
                if family == "LegLength":  # the leg at its straightest
                    length = float(np.nanpercentile(distance, 95))
                else:
                    length = float(np.nanmedian(distance)) - 2 * radius
                references[side + family] = (length, *MARKER_REFERENCE_RATIOS[family])
    return {k: v for k, v in references.items() if math.isfinite(v[0]) and v[0] > 0}


def measurement_units(
    subject: SubjectInfo, lm: Mapping[str, np.ndarray] | None = None
) -> tuple[dict[str, float], list[MeasurementUnit]]:
    """The subject's measurements (m) with each length's unit decided against the markers of
    ``lm`` (landmark trajectories, (n, 3) m; None: from the file alone), and the decisions.

    Angles and the height of :class:`~comfusion.io.trial.SubjectInfo` pass through; lengths no
    unit makes plausible are left out (the rules then use their fallbacks).
    """
    written = dict(subject.measurements_written)
    if not written:
        return dict(subject.measurements), []
    io_units = Counter(u for u in subject.measurement_units.values() if u)
    preferred = tuple(u for u, _ in io_units.most_common()) + ("mm",)
    diameter, _, _ = decide_measurement_units(
        {k: v for k, v in written.items() if k == "MarkerDiameter"}, preferred
    )
    radius = diameter.get("MarkerDiameter", DEFAULT_MARKER_DIAMETER_M) / 2
    references = _reference_lengths(lm, radius) if lm is not None else {}
    values, units, basis = decide_measurement_units(written, preferred, references)
    measurements = {k: v for k, v in subject.measurements.items() if k not in written}
    measurements.update(values)
    if "Height" in subject.measurements and "Height" not in values:
        # no unit plausible against the leg length: io.subject's magnitude rule stands
        measurements["Height"] = subject.measurements["Height"]
    decisions = [
        MeasurementUnit(key, written[key], units[key], values.get(key), basis[key])
        for key in written
    ]
    return measurements, decisions


@dataclass
class SubjectDimensions:
    """The subject measurements the rules use (m; rotations in rad) and how each was obtained.

    ``values`` holds the per-side widths etc. by Plug-in Gait name, e.g. "LKneeWidth";
    ``notes`` names every fallback used.
    """

    radius: float
    pelvic_width: float
    pelvic_depth: float
    leg_length: dict[str, float]  # per side "L"/"R"
    leg_length_measured: bool
    values: dict[str, float]
    notes: list[str]


def _median_distance(a: np.ndarray, b: np.ndarray) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmedian(norm(a - b)))


def _measured(measurements: Mapping[str, float], key: str) -> float | None:
    """A positive, finite measurement from the file, else None."""
    value = measurements.get(key)
    if value is None or not math.isfinite(value) or value <= 0:
        return None
    return float(value)


def subject_dimensions(
    measurements: Mapping[str, float], lm: Mapping[str, np.ndarray], plan: Plan, hip: str
) -> SubjectDimensions:
    """Marker radius, pelvic width and depth, leg lengths and the widths the rules of ``plan``
    and ``hip`` need, from ``measurements`` (the trial's PROCESSING values, m, units already
    decided) or the fallbacks."""
    notes: list[str] = []
    diameter = _measured(measurements, "MarkerDiameter")
    if diameter is None:
        diameter = DEFAULT_MARKER_DIAMETER_M
        notes.append(f"MarkerDiameter not in the file: {1000 * diameter:.0f} mm assumed")
    width = _measured(measurements, "InterAsisDistance")
    if width is None:
        width = _median_distance(lm["RASI"], lm["LASI"])
        notes.append(
            f"InterAsisDistance not in the file: {width:.3f} m, the median ASIS-marker distance"
        )
    depth = _median_distance(mid(lm["LASI"], lm["RASI"]), lm["SACR"])
    leg, leg_measured = _leg_lengths(measurements, lm, notes)
    values = _widths(measurements, plan, leg, notes)
    values.update(_wand_rotations(measurements, plan, notes))
    if hip == "davis":
        values.update(_asis_trochanter_distances(measurements, leg, notes))
    return SubjectDimensions(diameter / 2, width, depth, leg, leg_measured, values, notes)


def _leg_lengths(
    measurements: Mapping[str, float], lm: Mapping[str, np.ndarray], notes: list[str]
) -> tuple[dict[str, float], bool]:
    """Leg length per side: the file's, the other side's, else ASI-KNE + KNE-ANK (KNE-HEE
    without a malleolus marker)."""
    leg: dict[str, float] = {}
    leg_measured = False
    for side, other in (("L", "R"), ("R", "L")):
        value = _measured(measurements, f"{side}LegLength")
        if value is not None:
            leg_measured = True
        elif (value := _measured(measurements, f"{other}LegLength")) is not None:
            leg_measured = True
            notes.append(f"{side}LegLength not in the file: {other}LegLength used")
        else:
            ankle = "ANK" if side + "ANK" in lm else "HEE"
            value = _median_distance(lm[side + "ASI"], lm[side + "KNE"]) + _median_distance(
                lm[side + "KNE"], lm[side + ankle]
            )
            notes.append(
                f"{side}LegLength not in the file: {value:.3f} m from the markers "
                f"(median ASI-KNE plus KNE-{ankle} distance)"
            )
        leg[side] = value
    return leg, leg_measured


def _width_keys(plan: Plan) -> list[str]:
    """The width measurements the plan's rules use."""

    def any_side(joint: str, *rules: str) -> bool:
        return any(plan.rule(joint, s) in rules for s in "LR")

    keys: list[str] = []
    if any_side("knee", "chord"):
        keys.append("KneeWidth")
    if any_side("ankle", "chord", "foot"):
        keys.append("AnkleWidth")
    if plan.model == "full":
        keys.append("ShoulderOffset")
        if any_side("elbow", "chord"):
            keys.append("ElbowWidth")
        if any_side("wrist", "bar", "marker"):
            keys.append("WristWidth")
        if any_side("hand", "chord"):
            keys.append("HandThickness")
    return keys


def _widths(
    measurements: Mapping[str, float],
    plan: Plan,
    leg: Mapping[str, float],
    notes: list[str],
) -> dict[str, float]:
    """Joint widths the chord and upper-limb rules need: the file's, the other side's, else
    :data:`FALLBACK_WIDTH_RATIOS` x leg length."""
    values: dict[str, float] = {}
    for key in _width_keys(plan):
        for side, other in (("L", "R"), ("R", "L")):
            value = _measured(measurements, side + key)
            if value is None and (value := _measured(measurements, other + key)) is not None:
                notes.append(f"{side}{key} not in the file: {other}{key} used")
            if value is None:
                value = FALLBACK_WIDTH_RATIOS[key] * leg[side]
                notes.append(
                    f"{side}{key} not in the file: {1000 * value:.0f} mm = "
                    f"{FALLBACK_WIDTH_RATIOS[key]} x {side}LegLength"
                )
            values[side + key] = value
    return values


def _wand_rotations(
    measurements: Mapping[str, float], plan: Plan, notes: list[str]
) -> dict[str, float]:
    """The file's non-zero ThighRotation/ShankRotation (rad) for the chord rules in use."""
    values: dict[str, float] = {}
    twists = []
    for key, joint in (("ThighRotation", "knee"), ("ShankRotation", "ankle")):
        for side in "LR":
            value = measurements.get(side + key)
            chord = plan.rule(joint, side) == "chord"
            if chord and value is not None and math.isfinite(value) and value != 0:
                values[side + key] = float(value)
                twists.append(f"{side}{key} {math.degrees(value):+.1f} deg")
    if twists:
        notes.append(
            "Plug-in Gait wand rotation offsets from the file applied (wand turned about the "
            "segment's long axis before the chord function): " + ", ".join(twists)
        )
    return values


def _asis_trochanter_distances(
    measurements: Mapping[str, float], leg: Mapping[str, float], notes: list[str]
) -> dict[str, float]:
    """ASIS-trochanter distance per side for the Davis rule: the file's, the other side's, else
    0.1288 x leg length - 48.56 mm."""
    values: dict[str, float] = {}
    for side, other in (("L", "R"), ("R", "L")):
        key = "AsisTrocanterDistance"
        value = _measured(measurements, side + key) or _measured(measurements, other + key)
        if value is None:
            value = 0.1288 * leg[side] - 0.04856
            notes.append(
                f"{side}{key} not in the file: {1000 * value:.0f} mm = 0.1288 x LegLength "
                "- 48.56 mm (Plug-in Gait)"
            )
        values[side + key] = value
    return values
