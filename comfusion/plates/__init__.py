"""Force plates: what each plate measures, zeroing, the lab-frame wrench at the point rate, its
central axis, contact and completeness masks, and the body mass the plates tell.

Modules, left to right: ``wrench`` (plate types 1-5: force, moment, CoP; the total wrench at the
lab origin), ``zeroing`` (unloaded periods, offsets with drift, saturation), ``vertical`` (the
vertical axis from gravity and from the markers), ``resample`` (analog rate to point rate),
``masks`` (contact, feet off the plates or on other surfaces, force deficit), ``plausibility``
(plates and readings no person can produce, checks of the CoM estimates), ``signals``
(``plate_signals``: a trial's wrench at the point rate; ``usable_plate_signals``: and whether
it can describe the subject), ``central_axis`` (the wrench as a CoM sensor), ``mass`` (body mass
sources, force offsets of never-unloaded plates). Imports ``comfusion.io`` types,
``comfusion.options`` constants and ``comfusion._shared``; nothing to its right.
"""

from .central_axis import central_axis_at_height, central_axis_point, central_axis_projection
from .masks import (
    contact_mask,
    feet_off_plates,
    feet_still_off_plates,
    foot_markers,
    force_deficit,
    point_in_plate,
)
from .mass import mass_from_impulse, mass_from_standing, remove_force_offset, resolve_mass
from .plausibility import implausible_samples, markers_box, plate_geometry_problem
from .resample import resample_to_points
from .signals import PlateSignals, plate_signals, usable_plate_signals
from .vertical import VerticalAxis, markers_vertical, vertical_axis, verticals_disagree
from .wrench import (
    COP_THRESHOLD_N,
    PlateWrench,
    Wrench,
    combined_cop,
    cop_on_loaded_plates,
    plate_axes,
    plate_wrench,
    total_wrench,
)
from .zeroing import detect_unloaded, saturated_samples, zero_plate

__all__ = [
    "COP_THRESHOLD_N",
    "PlateSignals",
    "PlateWrench",
    "VerticalAxis",
    "Wrench",
    "central_axis_at_height",
    "central_axis_point",
    "central_axis_projection",
    "combined_cop",
    "contact_mask",
    "cop_on_loaded_plates",
    "detect_unloaded",
    "feet_off_plates",
    "feet_still_off_plates",
    "foot_markers",
    "force_deficit",
    "implausible_samples",
    "markers_box",
    "markers_vertical",
    "mass_from_impulse",
    "mass_from_standing",
    "plate_axes",
    "plate_geometry_problem",
    "plate_signals",
    "plate_wrench",
    "point_in_plate",
    "remove_force_offset",
    "resample_to_points",
    "resolve_mass",
    "saturated_samples",
    "total_wrench",
    "usable_plate_signals",
    "vertical_axis",
    "verticals_disagree",
    "zero_plate",
]
