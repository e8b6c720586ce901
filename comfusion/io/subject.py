"""Subject data from C3D parameters: name, body mass, height and the Plug-in Gait measurements.

Vendors keep these under different groups and keys (Vicon ``PROCESSING``, others ``SUBJECT``,
``SUBJECTS``, ``PATIENT``); lengths come out in m, angles in rad, mass in kg.
"""

from __future__ import annotations

from .parameters import first_number, strings
from .trial import SubjectInfo

__all__ = ["subject_info"]

# Subject measurement parameters that are lengths in POINT units (Plug-in Gait names).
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
    "HeadOffset",
)
_PIG_ANGLES = ("LThighRotation", "RThighRotation", "LShankRotation", "RShankRotation")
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


def subject_info(params: dict, length_scale: float, stem: str) -> SubjectInfo:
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
    measurements: dict[str, float] = {}
    for key in _PIG_LENGTHS:
        value = first_number(params, "PROCESSING", key)
        if value is not None:
            measurements[key] = value * length_scale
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
    )
