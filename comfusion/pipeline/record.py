"""The Estimate: what :func:`comfusion.pipeline.estimate` returns for one trial (arrays in m,
m/s², N, lab frame of the file) and what the writers write."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..options import Options
from ..plates.vertical import VerticalAxis

if TYPE_CHECKING:
    from ..fusion.calibration import KinOffset


@dataclass(frozen=True)
class Estimate:
    """The result for one trial (arrays at the point rate, SI, lab frame)."""

    path: Path
    frame: np.ndarray  # (n,) C3D frame numbers
    time: np.ndarray  # (n,) s since the first frame
    com: np.ndarray  # (n, 3) m, fused
    kin: np.ndarray  # (n, 3) m, geometric
    cp: np.ndarray  # (n, 3) m, central-axis projection after the flight fallback
    acc: np.ndarray  # (n, 3) m/s², f/m - g
    grf: np.ndarray  # (n, 3) N
    cop: np.ndarray  # (n, 3) m
    contact: np.ndarray  # (n,) bool
    wrench_complete: np.ndarray  # (n,) bool
    mass_kg: float | None
    mass_source: str | None
    options: Options
    markerset: str | None
    point_rate_hz: float
    analog_rate_hz: float
    vertical_axis: VerticalAxis
    moment: np.ndarray | None = None  # (n, 3) N·m about the lab origin (None without plates)
    components: dict[str, np.ndarray] | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    crossovers_hz: np.ndarray | None = None  # (3, 2) per lab axis: f1, f2 actually used
    segment_names: tuple[str, ...] = ()
    segment_com: np.ndarray | None = None  # (n, S, 3) m, with Options(segments=True)
    segment_mass_kg: np.ndarray | None = None  # (S,) kg, from the mass used
    kin_cal: np.ndarray | None = None  # (n, 3) m, kin with the plate calibration applied
    kin_correction: KinOffset | None = None  # what kin_cal applies (None: nothing to apply)
    kin_learnt: KinOffset | None = None  # the offset this trial's own plates gave
    calibration_subject: dict | None = None  # who and which model the calibration is of
    subject: str | None = None  # the trial's subject name (SUBJECTS:NAMES), when it has one
    session_date: str | None = None  # the capture date the file records (comfusion.io.session)
    session_date_source: str | None = None  # the parameter it came from
    reconstructed: np.ndarray | None = None  # (n,) bool, frames holding markers not measured
    reconstruction: dict | None = None  # counts: see reconstruction_counts
    events: tuple = ()  # GaitEvents (comfusion.events): the file's, else detected
    file_events: int = 0  # entries of the file's own EVENT section (any label)
    velocity: np.ndarray | None = None  # (n, 3) m/s, from the fusion (--velocity, --balance)
    velocity_source: str | None = None
    xcom: np.ndarray | None = None  # (n, 3) m, extrapolated CoM (--balance)
    mos: np.ndarray | None = None  # (n, 2) m, margins of stability AP, ML
    inclination: np.ndarray | None = None  # (n, 2) rad, CoM-CoP inclination AP, ML
    leg_length_m: float | None = None  # the l of omega0 = sqrt(g / l)
    leg_length_source: str | None = None

    @property
    def n_frames(self) -> int:
        return len(self.frame)


# ----------------------------------------------------------------------------------------------
# 1. kinematics, 3. masks and mass, 4. plate cues
# ----------------------------------------------------------------------------------------------
