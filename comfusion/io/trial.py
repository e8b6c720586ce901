"""The ``Trial`` type: a C3D trial in SI units and the lab frame of the file.

What the reader (:mod:`.reader`) returns and everything downstream consumes: marker positions in
m (gaps NaN), per-plate analog channels converted to SI with the plate geometry in m, and subject
data (kg, m). Plate signals stay at the analog rate; what a plate measures is computed in
``comfusion.plates``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ComfusionError
from .events import FileEvent

__all__ = ["SUPPORTED_PLATE_TYPES", "ForcePlate", "SubjectInfo", "Trial", "strip_prefix"]

SUPPORTED_PLATE_TYPES = (1, 2, 3, 4, 5)


@dataclass(frozen=True)
class SubjectInfo:
    """Subject data found in the file (None where absent)."""

    name: str | None = None
    body_mass_kg: float | None = None
    body_mass_source: str | None = None  # e.g. "PROCESSING:Bodymass"
    height_m: float | None = None
    # Plug-in Gait subject measurements by their PROCESSING name, lengths in m, angles in rad.
    measurements: dict[str, float] = field(default_factory=dict)
    # The length measurements as written in the file, and the unit decided for each ("" when
    # no unit is plausible); see comfusion.io.subject.decide_measurement_units.
    measurements_written: dict[str, float] = field(default_factory=dict)
    measurement_units: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class ForcePlate:
    """One force plate as the file describes it: geometry, calibration and its channels.

    ``signals`` holds the plate's analog channels (``n`` samples at the analog rate) in the order
    ``FORCE_PLATFORM:CHANNEL`` gives, converted to SI: forces in N, moments in N·m, and for type 1
    the centre-of-pressure channels in m. For types 4 and 5 the channels are the calibration
    matrix's inputs (often volts) and ``calibration`` maps them to [F (N); M (N·m)] at the sensor
    origin. What the plate measures is computed in ``forceplates``.
    """

    index: int  # 1-based, as labs number plates
    type: int
    corners: np.ndarray  # (4, 3) m, lab frame, in FORCE_PLATFORM:CORNERS order
    origin: np.ndarray  # (3,) m, plate axes: sensor origin -> centre of the working surface
    channels: tuple[int, ...]  # 0-based analog channel indices
    signals: np.ndarray  # (n, 6) or (n, 8), SI
    calibration: np.ndarray | None = None  # (6, 6) or (6, 8), to N and N·m
    cop_polynomial: np.ndarray | None = None  # Kistler FPCOPPOLY (12,), applies to CoP in mm

    @property
    def centre(self) -> np.ndarray:
        """Centre of the working surface (mean of the corners), m, lab frame."""
        return self.corners.mean(axis=0)


@dataclass(frozen=True)
class Trial:
    """A C3D trial in SI units and the lab frame of the file.

    ``points`` holds every positional point (markers and virtual points such as a capture
    software's ``CentreOfMass``), shape (n_frames, n_points, 3), m, NaN in gaps. Model outputs that
    are not positions (angles, forces, moments, powers) are left out.
    """

    path: Path
    point_rate_hz: float
    analog_rate_hz: float
    first_frame: int  # C3D frame number (1-based) of row 0
    labels: tuple[str, ...]
    points: np.ndarray
    plates: tuple[ForcePlate, ...]
    plate_error: str | None  # why the plates could not be read (None when they were, or none)
    n_analog_samples: int
    analog_labels: tuple[str, ...]
    subject: SubjectInfo
    manufacturer: str | None = None
    software: str | None = None
    notes: tuple[str, ...] = ()  # what the reader had to work around
    events: tuple[FileEvent, ...] = ()  # the file's EVENT section (or header events)
    session_date: str | None = None  # capture date "YYYY-MM-DD[ HH:MM:SS]" as the file records it
    session_date_source: str | None = None  # the parameter it came from, e.g. PROCESSING:...

    @property
    def n_frames(self) -> int:
        """Number of point frames."""
        return self.points.shape[0]

    @property
    def duration_s(self) -> float:
        """Time from the first to the last point frame plus one frame period, s."""
        return self.n_frames / self.point_rate_hz

    @property
    def frame_numbers(self) -> np.ndarray:
        """C3D frame numbers of the rows (int)."""
        return self.first_frame + np.arange(self.n_frames)

    @property
    def time_s(self) -> np.ndarray:
        """Seconds since the first frame, one value per point frame."""
        return np.arange(self.n_frames) / self.point_rate_hz

    def gap_fraction(self) -> np.ndarray:
        """Fraction of frames in which each point is missing, (n_points,)."""
        if self.n_frames == 0:
            return np.ones(len(self.labels))
        return np.isnan(self.points[:, :, 0]).mean(axis=0)

    def find(self, name: str) -> int | None:
        """Index of the point called ``name``: exact label first, then ignoring a ``Subject:``
        prefix and letter case. Among duplicates the one with the fewest gaps wins."""
        candidates = [i for i, label in enumerate(self.labels) if label == name]
        if not candidates:
            wanted = name.casefold()
            candidates = [
                i for i, label in enumerate(self.labels) if strip_prefix(label).casefold() == wanted
            ]
        if not candidates:
            return None
        if len(candidates) == 1:
            return candidates[0]
        gaps = self.gap_fraction()
        return min(candidates, key=lambda i: gaps[i])

    def point(self, name: str) -> np.ndarray:
        """Trajectory of one point, (n_frames, 3) m; ComfusionError when absent."""
        index = self.find(name)
        if index is None:
            raise ComfusionError(f"no point labelled {name!r}").with_path(self.path)
        return self.points[:, index, :]


def strip_prefix(label: str) -> str:
    """Label without a Vicon-style ``Subject:`` prefix and surrounding blanks."""
    return label.rsplit(":", 1)[-1].strip()
