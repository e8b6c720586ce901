"""estimate(trial, options) -> Estimate: the chain from a read trial to the fused CoM, as public
steps that scripts and tests can call one by one.

1. :func:`kinematic_com` — markers -> the body model's CoM ``kin`` (m).
2. ``plate_signals`` (``comfusion.plates``) — plates -> the wrench at the lab origin, point rate.
3. :func:`contact_and_mass` — contact and wrench-complete masks, body mass and its source.
4. :func:`plate_cues` — ``acc`` = f/m - g (m/s²) and ``cp``, the central axis at kin's height (m).
   :func:`calibrate_kinematics` — kin's horizontal error measured by the plates on the
   wrench-complete frames (``comfusion.fusion.calibration``), optionally with a kept calibration,
   and ``kin_cal``, which stands in for the plates wherever kin did.
5. :func:`fusion_inputs` — what the estimator is given: gaps bridged, and kin_cal's own signals
   where the wrench does not describe the body, so that nothing of a wrong wrench is integrated.
6. :func:`fuse` — the chosen estimator (complementary, Kalman, Masuya) -> fused CoM.
7. :func:`hand_over` — back to kin where the wrench is incomplete, smoothly at the edges.

Plain functions over arrays (SI units, lab frame of the file) and dataclasses; the only file
reading is :func:`estimate` on a path and a ``--static`` trial. May import every package to its
left (io, body, plates, fusion); nothing to its right (results, app, study).
"""

from ..options import Options
from .calibration import KinCalibration, calibrate_kinematics, kept_calibration
from .chain import estimate, estimate_trial, reconstruction_counts
from .fusion_step import (
    Fused,
    FusionInputs,
    bridge_kin_gaps,
    fuse,
    fusion_inputs,
    hand_over,
    handover_weight,
)
from .kinematics_and_plates import (
    ContactState,
    contact_and_mass,
    kinematic_com,
    plate_cues,
    static_mass,
)
from .record import Estimate

__all__ = [
    "ContactState",
    "Estimate",
    "Fused",
    "FusionInputs",
    "KinCalibration",
    "Options",
    "bridge_kin_gaps",
    "calibrate_kinematics",
    "contact_and_mass",
    "estimate",
    "estimate_trial",
    "fuse",
    "fusion_inputs",
    "hand_over",
    "handover_weight",
    "kept_calibration",
    "kinematic_com",
    "plate_cues",
    "reconstruction_counts",
    "static_mass",
]
