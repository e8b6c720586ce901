"""Subject data from C3D parameters: name, body mass, height and the Plug-in Gait measurements,
and the unit each length measurement is written in.

Vendors keep these under different groups and keys (Vicon ``PROCESSING``, others ``SUBJECT``,
``SUBJECTS``, ``PATIENT``); lengths come out in m, angles in rad, mass in kg.

**Units of the measurements.** ``PROCESSING`` has no unit attribute that tools honour: Vicon
writes millimetres whatever ``POINT:UNITS`` says, QTM writes some values in metres, other tools
the point unit. :func:`decide_measurement_units` decides each length's unit by plausibility:
against a reference length from the markers when the caller has one (the body model does:
``comfusion.body.measurements``), else against the leg length (widths and distances as plausible
fractions of it, :data:`PLAUSIBLE_MEASUREMENTS`), else against the plausible human range of the
measurement. The candidates are tried in the order: the leg length's unit (one lab writes one
unit), millimetres (Vicon), the point unit, cm, m, in; a value no unit makes plausible is not
used (the body model then uses its documented fallback). From the file alone
(:func:`subject_info`) no marker reference is used.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType

from .parameters import first_number, strings
from .trial import SubjectInfo
from .units import LENGTH_UNITS

__all__ = ["PLAUSIBLE_MEASUREMENTS", "UNIT_CANDIDATES", "decide_measurement_units", "subject_info"]

# Subject measurement parameters that are lengths (Plug-in Gait names).
_PIG_LENGTHS = (
    "MarkerDiameter",
    "Height",
    "InterAsisDistance",
    "LLegLength",
    "RLegLength",
    "LKneeWidth",
    "RKneeWidth",
    "LAnkleWidth",
    "RAnkleWidth",
    "LShoulderOffset",
    "RShoulderOffset",
    "LElbowWidth",
    "RElbowWidth",
    "LWristWidth",
    "RWristWidth",
    "LHandThickness",
    "RHandThickness",
    "LAsisTrocanterDistance",
    "RAsisTrocanterDistance",
    "PelvisLength",
    "LFemurLength",
    "RFemurLength",
    "LTibiaLength",
    "RTibiaLength",
    "LFootLength",
    "RFootLength",
)
# Angles (rad, as Vicon stores them), kept as written.
_PIG_ANGLES = (
    "LThighRotation",
    "RThighRotation",
    "LShankRotation",
    "RShankRotation",
    "HeadOffset",
)
#: Plausible human values of each length (children to large adults): absolute range (m) and the
#: range of its ratio to the leg length. Keys without the L/R side prefix.
PLAUSIBLE_MEASUREMENTS: Mapping[str, tuple[float, float, float, float]] = MappingProxyType(
    {
        "LegLength": (0.30, 1.40, 1.0, 1.0),
        "MarkerDiameter": (0.003, 0.040, 0.0, math.inf),
        "Height": (0.50, 2.50, 1.45, 2.40),
        "InterAsisDistance": (0.10, 0.50, 0.15, 0.45),
        "KneeWidth": (0.04, 0.20, 0.07, 0.20),
        "AnkleWidth": (0.03, 0.15, 0.04, 0.13),
        "ShoulderOffset": (0.01, 0.15, 0.015, 0.12),
        "ElbowWidth": (0.03, 0.15, 0.04, 0.14),
        "WristWidth": (0.02, 0.12, 0.03, 0.10),
        "HandThickness": (0.01, 0.08, 0.015, 0.07),
        "AsisTrocanterDistance": (0.01, 0.25, 0.01, 0.20),
        "PelvisLength": (0.03, 0.40, 0.05, 0.30),
        "FemurLength": (0.15, 0.70, 0.30, 0.60),
        "TibiaLength": (0.15, 0.70, 0.30, 0.60),
        "FootLength": (0.08, 0.40, 0.12, 0.40),
    }
)
#: Units tried for a measurement after its leg length's unit and before the point unit's peers.
UNIT_CANDIDATES = ("mm", "cm", "m", "in")
# Where vendors keep body mass and height, in the order we trust them.
_MASS_KEYS = (
    ("PROCESSING", "Bodymass"),
    ("PROCESSING", "BodyMass"),
    ("PROCESSING", "Weight"),
    ("SUBJECT", "WEIGHT"),
    ("SUBJECT", "MASS"),
    ("SUBJECT", "BODY_MASS"),
    ("SUBJECTS", "WEIGHT"),
    ("SUBJECTS", "MASS"),
    ("PATIENT", "WEIGHT"),
)
_HEIGHT_KEYS = (
    ("PROCESSING", "Height"),
    ("SUBJECT", "HEIGHT"),
    ("SUBJECTS", "HEIGHT"),
    ("PATIENT", "HEIGHT"),
)


def _family(key: str) -> str:
    """``"LKneeWidth"`` -> ``"KneeWidth"`` (the key of :data:`PLAUSIBLE_MEASUREMENTS`)."""
    if key[:1] in "LR" and key[1:] in PLAUSIBLE_MEASUREMENTS:
        return key[1:]
    return key


def decide_measurement_units(
    written: Mapping[str, float],
    preferred: Sequence[str] = ("mm",),
    references: Mapping[str, tuple[float, float, float]] | None = None,
) -> tuple[dict[str, float], dict[str, str], dict[str, str]]:
    """Each length measurement's unit, decided by plausibility (see the module docstring).

    ``written``: the values as the file holds them, by PROCESSING name. ``preferred``: units to
    try first (after the leg length's), e.g. ``("mm", "m")`` for Vicon mm and the point unit.
    ``references``: for some keys, (a reference length from the markers in m, lowest and highest
    plausible ratio of the measurement to it). Returns the values in m (only those decided),
    the unit of each key (``""``: no plausible unit, not used) and a one-line basis per key.
    """
    order = tuple(dict.fromkeys([*preferred, *UNIT_CANDIDATES]))
    references = references or {}
    values: dict[str, float] = {}
    units: dict[str, str] = {}
    basis: dict[str, str] = {}
    legs = [k for k in written if _family(k) == "LegLength"]
    for key in [*legs, *(k for k in written if k not in legs)]:
        value = written[key]
        if not math.isfinite(value) or value <= 0:
            units[key], basis[key] = "", "not a positive number: not used"
            continue
        leg_units = [units[k] for k in legs if units.get(k)]
        candidates = tuple(dict.fromkeys([*leg_units, *order]))
        unit, why = _decide(key, value, candidates, references.get(key), values, legs)
        units[key], basis[key] = unit, why
        if unit:
            values[key] = value * LENGTH_UNITS[unit]
    return values, units, basis


def _decide(
    key: str,
    value: float,
    candidates: Sequence[str],
    reference: tuple[float, float, float] | None,
    decided: Mapping[str, float],
    legs: Sequence[str],
) -> tuple[str, str]:
    """The unit of one measurement and the one-line reason (see decide_measurement_units)."""
    family = _family(key)
    low, high, ratio_low, ratio_high = PLAUSIBLE_MEASUREMENTS.get(
        family, (1e-3, 3.0, 0.0, math.inf)
    )
    if reference is not None and reference[0] > 0 and math.isfinite(reference[0]):
        length, lo, hi = reference
        centre = math.sqrt(lo * hi)
        fits = [u for u in candidates if lo <= value * LENGTH_UNITS[u] / length <= hi]
        if fits:
            best = min(fits, key=lambda u: abs(math.log(value * LENGTH_UNITS[u] / length / centre)))
            ratio = value * LENGTH_UNITS[best] / length
            return best, f"{ratio:.2f} x its marker reference ({length:.3f} m)"
        return "", (
            f"matches its marker reference ({length:.3f} m) in no unit "
            f"({', '.join(candidates)}): not used"
        )
    side = key[0] if key[:1] in "LR" and family != key else ""
    leg = decided.get(f"{side}LegLength") or next((decided[k] for k in legs if k in decided), None)
    if leg is not None and family not in ("LegLength", "MarkerDiameter"):
        fits = [
            u
            for u in candidates
            if ratio_low <= value * LENGTH_UNITS[u] / leg <= ratio_high
            and low <= value * LENGTH_UNITS[u] <= high
        ]
        if fits:
            ratio = value * LENGTH_UNITS[fits[0]] / leg
            return fits[0], f"{ratio:.3f} x the leg length, plausible"
        return "", f"a plausible fraction of the leg length in no unit ({', '.join(candidates)})"
    fits = [u for u in candidates if low <= value * LENGTH_UNITS[u] <= high]
    if fits:
        return fits[0], f"within the plausible {low:g}-{high:g} m"
    return "", f"within the plausible {low:g}-{high:g} m in no unit ({', '.join(candidates)})"


def subject_info(params: dict, length_scale: float, stem: str) -> SubjectInfo:
    """Subject name, body mass, height and the measurements of a C3D parameter dict;
    ``length_scale`` the metres per POINT:UNITS unit (its unit is tried after mm)."""
    names = strings(params, "SUBJECTS", "NAMES")
    name = names[0] if names and names[0] else None
    if name is None:
        first = strings(params, "PROCESSING", "First name")
        last = strings(params, "PROCESSING", "Last name")
        joined = " ".join(s for s in (first[:1] + last[:1]) if s)
        name = joined or None
    mass = mass_source = None
    for group, key in _MASS_KEYS:
        value = first_number(params, group, key)
        if value is not None and value > 0:
            mass, mass_source = value, f"{group}:{key}"
            break
    height = None
    for group, key in _HEIGHT_KEYS:
        value = first_number(params, group, key)
        if value is not None and value > 0:
            # Vicon writes mm; some tools write cm or m. A human is 0.3-3 m tall.
            height = value / 1000 if value > 300 else value / 100 if value > 3 else value
            break
    written: dict[str, float] = {}
    for key in _PIG_LENGTHS:
        value = first_number(params, "PROCESSING", key)
        if value is not None:
            written[key] = float(value)
    point_unit = [u for u, scale in LENGTH_UNITS.items() if math.isclose(scale, length_scale)]
    measurements, units, _ = decide_measurement_units(written, ("mm", *point_unit[:1]))
    for key in _PIG_ANGLES:
        value = first_number(params, "PROCESSING", key)
        if value is not None:
            measurements[key] = value  # Vicon stores these in radians
    if height is not None:
        measurements["Height"] = height
    return SubjectInfo(
        name=name or stem,
        body_mass_kg=mass,
        body_mass_source=mass_source,
        height_m=height,
        measurements=measurements,
        measurements_written=written,
        measurement_units=units,
    )
