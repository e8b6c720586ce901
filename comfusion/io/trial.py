"""The ``Trial`` type and the C3D reader: markers in metres, plate outputs, subject metadata.

This module is the left edge of the data flow. It owns everything that knows C3D parameter names
and units; what leaves it is SI in the lab frame of the file: marker positions in m (gaps NaN),
per-plate ground reaction on the subject (N), moment about the plate's surface centre (N·m), the
plate geometry (m), and subject data (kg, m). Plate signals stay at the analog rate; resampling,
zeroing, centre of pressure and the total wrench are in ``forceplates``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ComfusionError, DataWarning
from .layout import check_c3d_layout

__all__ = [
    "SUPPORTED_PLATE_TYPES",
    "ForcePlate",
    "SubjectInfo",
    "Trial",
    "read_trial",
    "strip_prefix",
]

SUPPORTED_PLATE_TYPES = (1, 2, 3, 4, 5)

# Metres per unit of POINT:UNITS.
_LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254, "ft": 0.3048}
# Newtons per unit of a force channel, newton-metres per unit of a moment channel.
_FORCE_UNITS = {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605}
_MOMENT_UNITS = {
    "nmm": 1e-3,
    "n.mm": 1e-3,
    "n·mm": 1e-3,
    "n*mm": 1e-3,
    "nm": 1.0,
    "n.m": 1.0,
    "n·m": 1.0,
    "n*m": 1.0,
    "knm": 1e3,
}
# POINT sub-groups that hold model outputs which are not positions (degrees, N, N·m, W, ...).
_NON_POSITION_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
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


@dataclass(frozen=True)
class SubjectInfo:
    """Subject data found in the file (None where absent)."""

    name: str | None = None
    body_mass_kg: float | None = None
    body_mass_source: str | None = None  # e.g. "PROCESSING:Bodymass"
    height_m: float | None = None
    # Plug-in Gait subject measurements by their PROCESSING name, lengths in m, angles in rad.
    measurements: dict[str, float] = field(default_factory=dict)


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


def _value(params: dict, group: str, name: str):
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def _array(params: dict, group: str, name: str) -> np.ndarray:
    """Parameter values as a float array (empty when absent or not numeric)."""
    value = _value(params, group, name)
    try:
        return np.asarray(value if value is not None else [], dtype=float)
    except (TypeError, ValueError):
        return np.asarray([], dtype=float)


def _first_number(params: dict, group: str, name: str) -> float | None:
    value = _value(params, group, name)
    if value is None:
        return None
    array = np.asarray(value).ravel()
    if array.size == 0 or array.dtype.kind not in "fiu":
        return None
    number = float(array[0])
    return number if math.isfinite(number) else None


def _strings(params: dict, group: str, name: str) -> list[str]:
    value = _value(params, group, name)
    if value is None:
        return []
    if isinstance(value, str):
        return [value.strip()]
    return [str(v).strip() for v in value]


def _point_labels(params: dict, n_points: int) -> list[str]:
    """POINT:LABELS, continued by LABELS2, LABELS3... as Vicon writes for > 255 points."""
    labels = _strings(params, "POINT", "LABELS")
    suffix = 2
    while len(labels) < n_points and _value(params, "POINT", f"LABELS{suffix}") is not None:
        labels += _strings(params, "POINT", f"LABELS{suffix}")
        suffix += 1
    labels = labels[:n_points]
    labels += [f"point_{i + 1}" for i in range(len(labels), n_points)]
    return labels


def _length_scale(params: dict, notes: list[str]) -> float:
    units = _strings(params, "POINT", "UNITS")
    unit = units[0].lower() if units and units[0] else ""
    if unit in _LENGTH_UNITS:
        return _LENGTH_UNITS[unit]
    notes.append(f"POINT:UNITS {unit or '(missing)'!r} is not a length unit we know; assumed mm")
    return 1e-3


def _subject_info(params: dict, length_scale: float, stem: str) -> SubjectInfo:
    names = _strings(params, "SUBJECTS", "NAMES")
    name = names[0] if names and names[0] else None
    if name is None:
        first = _strings(params, "PROCESSING", "First name")
        last = _strings(params, "PROCESSING", "Last name")
        joined = " ".join(s for s in (first[:1] + last[:1]) if s)
        name = joined or None
    mass = mass_source = None
    for group, key in _MASS_KEYS:
        value = _first_number(params, group, key)
        if value is not None and value > 0:
            mass, mass_source = value, f"{group}:{key}"
            break
    height = None
    for group, key in _HEIGHT_KEYS:
        value = _first_number(params, group, key)
        if value is not None and value > 0:
            # Vicon writes mm; some tools write cm or m. A human is 0.3-3 m tall.
            height = value / 1000 if value > 300 else value / 100 if value > 3 else value
            break
    measurements: dict[str, float] = {}
    for key in _PIG_LENGTHS:
        value = _first_number(params, "PROCESSING", key)
        if value is not None:
            measurements[key] = value * length_scale
    for key in _PIG_ANGLES:
        value = _first_number(params, "PROCESSING", key)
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


def _declared_frames(layout) -> int | None:
    """Frame count the raw header declares; None when it cannot be told (ezc3d rewrites
    POINT:FRAMES to what it read, and the header's 16-bit last frame wraps on long trials)."""
    span = layout.last_frame - layout.first_frame + 1
    return span if layout.first_frame >= 1 and span > 0 else None


def _channel_factors(units: list[str], channels: tuple[int, ...], table: dict, default: float):
    """SI factor of each channel's ANALOG:UNITS; ``default`` where the unit is empty or unknown."""
    factors, unknown = [], []
    for channel in channels:
        unit = units[channel].lower().replace(" ", "") if channel < len(units) else ""
        if unit in table:
            factors.append(table[unit])
        else:
            factors.append(default)
            if unit:
                unknown.append(unit)
    return np.array(factors), unknown


def _calibration(params: dict, index: int, n_inputs: int) -> np.ndarray | None:
    cal = _value(params, "FORCE_PLATFORM", "CAL_MATRIX")
    cal = np.asarray(cal if cal is not None else [], dtype=float)
    if cal.ndim != 3 or cal.shape[2] <= index:
        return None
    store = _strings(params, "FORCE_PLATFORM", "MATRIX_STORE")
    if cal.shape[:2] == (6, n_inputs) and not (store and store[0].upper() == "BYROW"):
        return cal[:, :, index]  # stored column by column (the C3D default, and ezc3d's reading)
    if cal.shape[:2] == (n_inputs, 6) and store and store[0].upper() == "BYROW":
        return cal[:, :, index].T
    if cal.shape[:2] == (6, n_inputs):
        return cal[:, :, index].reshape(-1, order="F").reshape(6, n_inputs)
    return None


def _read_plates(
    params: dict, analogs: np.ndarray, length_scale: float, notes: list[str]
) -> tuple[ForcePlate, ...]:
    """Plate geometry and SI channel blocks from FORCE_PLATFORM and the scaled analogs (n_ch, n)."""
    used = int(_first_number(params, "FORCE_PLATFORM", "USED") or 0)
    types = [int(t) for t in np.asarray(_value(params, "FORCE_PLATFORM", "TYPE")).ravel()]
    table = np.asarray(_value(params, "FORCE_PLATFORM", "CHANNEL"), dtype=int)
    if table.ndim == 1:
        table = table[:, None]
    all_corners = np.asarray(_value(params, "FORCE_PLATFORM", "CORNERS"), dtype=float)
    all_corners = all_corners.reshape(-1, order="F")
    all_origins = np.asarray(_value(params, "FORCE_PLATFORM", "ORIGIN"), dtype=float)
    all_origins = all_origins.reshape(-1, order="F")
    units = _strings(params, "ANALOG", "UNITS")
    poly = _value(params, "FORCE_PLATFORM", "FPCOPPOLY")
    poly = np.asarray(poly, dtype=float).reshape(-1, order="F") if poly is not None else None
    plates = []
    for i in range(used):
        plate_type = types[i]
        n_inputs = 8 if plate_type in (3, 5) else 6
        channels = tuple(int(c) - 1 for c in table[:n_inputs, i])
        corners = all_corners[12 * i : 12 * (i + 1)].reshape(4, 3) * length_scale
        origin = all_origins[3 * i : 3 * (i + 1)] * length_scale
        if plate_type == 1:
            origin = np.array([0.0, 0.0, origin[2]])
        # Vicon and Qualisys store ORIGIN as centre -> sensor origin (z > 0 in the plate's
        # z-down axes); the C3D documentation as origin -> centre (z < 0). Resolve by the sign.
        if origin[2] > 0:
            origin = -origin
        signals = analogs[list(channels), :].T.astype(float)
        calibration = None
        cop_polynomial = None
        if plate_type in (4, 5):
            calibration = _calibration(params, i, n_inputs)
            # The matrix outputs N and N x POINT:UNITS (the convention ezc3d also assumes).
            calibration = calibration * np.r_[np.ones(3), np.full(3, length_scale)][:, None]
        else:
            if plate_type == 1:
                defaults = [1.0] * 3 + [length_scale] * 2 + [length_scale]
                tables = [_FORCE_UNITS] * 3 + [_LENGTH_UNITS] * 2 + [_MOMENT_UNITS]
            elif plate_type == 2:
                defaults = [1.0] * 3 + [length_scale] * 3
                tables = [_FORCE_UNITS] * 3 + [_MOMENT_UNITS] * 3
            else:  # type 3: eight force channels
                defaults = [1.0] * 8
                tables = [_FORCE_UNITS] * 8
            factors, unknown = [], []
            for channel, unit_table, default in zip(channels, tables, defaults, strict=True):
                f, bad = _channel_factors(units, (channel,), unit_table, default)
                factors.append(f[0])
                unknown += bad
            if unknown:
                notes.append(
                    f"plate {i + 1}: channel units {sorted(set(unknown))} not recognised; "
                    "assumed N, and N x POINT:UNITS for moments"
                )
            signals = signals * np.array(factors)
            if plate_type == 3 and poly is not None and poly.size >= 12 * (i + 1):
                coefficients = poly[12 * i : 12 * (i + 1)]
                if np.any(coefficients != 0):
                    cop_polynomial = coefficients
        plates.append(
            ForcePlate(
                index=i + 1,
                type=plate_type,
                corners=corners,
                origin=origin,
                channels=channels,
                signals=signals,
                calibration=calibration,
                cop_polynomial=cop_polynomial,
            )
        )
    return tuple(plates)


def _plate_problem(params: dict, n_channels: int) -> str | None:
    """Why the plate description cannot be used, before handing it to ezc3d; None if fine."""
    used = _first_number(params, "FORCE_PLATFORM", "USED")
    if used is None or used <= 0:
        return None
    used = int(used)
    types = _array(params, "FORCE_PLATFORM", "TYPE").ravel()
    if types.size < used:
        return f"FORCE_PLATFORM:TYPE lists {types.size} types for {used} plates"
    unsupported = sorted({int(t) for t in types[:used] if int(t) not in SUPPORTED_PLATE_TYPES})
    if unsupported:
        names = ", ".join(str(t) for t in unsupported)
        return f"force plate type {names} is not supported (supported types: 1, 2, 3, 4, 5)"
    channel = _value(params, "FORCE_PLATFORM", "CHANNEL")
    table = np.asarray(channel if channel is not None else [], dtype=float)
    if table.ndim == 1:
        table = table[:, None]
    for i in range(used):
        needed = 8 if int(types[i]) in (3, 5) else 6
        if table.ndim != 2 or table.shape[0] < needed or table.shape[1] <= i:
            return (
                f"FORCE_PLATFORM:CHANNEL is malformed: plate {i + 1} (type {int(types[i])}) needs "
                f"{needed} channel numbers, the parameter has shape {tuple(table.shape)}"
            )
        numbers = table[:needed, i]
        bad = [int(c) for c in numbers if c < 1 or c > n_channels]
        if bad:
            return (
                f"FORCE_PLATFORM:CHANNEL of plate {i + 1} names analog channel {bad[0]}, but the "
                f"file has {n_channels} analog channels"
            )
    corners = _array(params, "FORCE_PLATFORM", "CORNERS")
    if corners.size < 12 * used:
        return f"FORCE_PLATFORM:CORNERS holds {corners.size} numbers for {used} plates"
    origin = _array(params, "FORCE_PLATFORM", "ORIGIN")
    if origin.size < 3 * used:
        return f"FORCE_PLATFORM:ORIGIN holds {origin.size} numbers for {used} plates"
    if not np.all(np.isfinite(corners)) or not np.all(np.isfinite(origin)):
        return "FORCE_PLATFORM:CORNERS or ORIGIN contains non-finite numbers"
    for i in range(used):
        plate_type = int(types[i])
        if plate_type in (4, 5):
            n_inputs = 8 if plate_type == 5 else 6
            if _calibration(params, i, n_inputs) is None:
                return (
                    f"plate {i + 1} is type {plate_type} but FORCE_PLATFORM:CAL_MATRIX does not "
                    f"hold a 6 x {n_inputs} matrix for it"
                )
    return None


def read_trial(path: str | Path, *, read_plates: bool = True) -> Trial:
    """Read a C3D file into a :class:`Trial` (SI units, lab frame of the file).

    Markers are converted with POINT:UNITS; samples with a negative residual, all-zero
    coordinates or NaN become NaN. Analog channels are scaled by ezc3d (ANALOG:SCALE, GEN_SCALE,
    OFFSET). Plates of types 1-4 are extracted; when the plate description cannot be used (an
    unsupported type, a malformed FORCE_PLATFORM:CHANNEL, inconsistent analog layout) the trial
    is still returned, with no plates and the reason in ``plate_error``.

    Raises ComfusionError (naming the file) when the file does not exist, is not a C3D file, is
    truncated or corrupt, or holds no frames.
    """
    path = Path(path)
    try:
        return _read_trial(path, read_plates)
    except ComfusionError as error:
        raise error.with_path(path) from None


def _read_trial(path: Path, read_plates: bool) -> Trial:
    if not path.exists():
        raise ComfusionError("no such file")
    if path.is_dir():
        raise ComfusionError("is a directory, not a C3D file")
    layout = check_c3d_layout(path)
    if layout.first_frame >= 1 and layout.last_frame == layout.first_frame - 1:
        raise ComfusionError("the trial has zero frames")
    declared = _declared_frames(layout)
    if declared is not None and layout.bytes_per_frame and layout.frames_in_file() < declared:
        raise ComfusionError(
            f"truncated C3D file: its header declares {declared} frames, its {layout.file_size} "
            f"bytes hold {layout.frames_in_file()}"
        )
    import ezc3d  # deferred: the CLI's --help must not pay for it

    notes: list[str] = []
    try:
        c3d = ezc3d.c3d(str(path))
    except (RuntimeError, OSError, ValueError) as error:
        raise ComfusionError(f"not a readable C3D file ({error})") from None
    params = c3d["parameters"]
    point_rate = _first_number(params, "POINT", "RATE") or layout.point_rate_hz
    if not point_rate or point_rate <= 0 or not math.isfinite(point_rate):
        raise ComfusionError(f"invalid point rate {point_rate!r} Hz")
    raw_points = np.asarray(c3d["data"]["points"])
    n_points, n_frames = raw_points.shape[1], raw_points.shape[2]
    if n_frames == 0:
        raise ComfusionError("the trial has zero frames")

    length_scale = _length_scale(params, notes)
    labels = _point_labels(params, n_points)
    non_positional = set()
    for group in _NON_POSITION_GROUPS:
        non_positional.update(_strings(params, "POINT", group))
    keep = [i for i, label in enumerate(labels) if label not in non_positional]
    xyz = raw_points[:3][:, keep, :]  # (3, n_kept, n_frames)
    residuals = c3d["data"]["meta_points"]["residuals"][0][keep, :]
    with np.errstate(invalid="ignore"):
        gap = (residuals < 0) | np.all(xyz == 0, axis=0) | np.any(~np.isfinite(xyz), axis=0)
    points = np.transpose(xyz, (2, 1, 0)) * length_scale  # (n_frames, n_kept, 3)
    points[gap.T] = np.nan

    analogs = np.asarray(c3d["data"]["analogs"])[0]  # (n_channels, n_samples), scaled by ezc3d
    n_channels, n_samples = analogs.shape
    analog_labels = tuple(_strings(params, "ANALOG", "LABELS")[:n_channels])
    samples_per_frame = n_samples // n_frames if n_frames else 0
    analog_rate = point_rate * samples_per_frame
    analog_rate_param = _first_number(params, "ANALOG", "RATE")
    plate_error = None
    if layout.analog_per_frame and samples_per_frame != layout.analog_samples_per_frame:
        # ezc3d steps through the data section with ANALOG:RATE / POINT:RATE samples per frame;
        # when that disagrees with the header, every frame after the first is misread.
        ratio = f"{analog_rate_param / point_rate:g}" if analog_rate_param else "unknown"
        raise ComfusionError(
            f"inconsistent analog layout: the header stores {layout.analog_samples_per_frame} "
            f"analog samples per frame but ANALOG:RATE / POINT:RATE is {ratio}, so ezc3d reads "
            "the frames with the wrong stride (fix ANALOG:RATE to a whole multiple of "
            "POINT:RATE matching the header)"
        )
    if n_channels and analog_rate_param and samples_per_frame:
        declared_ratio = analog_rate_param / point_rate
        if layout.analog_samples_per_frame != samples_per_frame or not math.isclose(
            declared_ratio, samples_per_frame, rel_tol=1e-6
        ):
            plate_error = (
                f"analog layout is inconsistent: ANALOG:RATE {analog_rate_param:g} Hz over "
                f"POINT:RATE {point_rate:g} Hz is {declared_ratio:g} samples per frame, the header "
                f"stores {layout.analog_samples_per_frame} and {samples_per_frame} were read; the "
                "analog samples cannot be placed in time"
            )
    has_plates = (_first_number(params, "FORCE_PLATFORM", "USED") or 0) > 0
    plates: tuple[ForcePlate, ...] = ()
    if read_plates and has_plates and plate_error is None:
        plate_error = _plate_problem(params, n_channels)
        if plate_error is None:
            if not np.all(np.isfinite(analogs)):
                notes.append(
                    "analog channels hold NaN or infinite samples; they are treated as gaps"
                )
            plates = _read_plates(params, analogs, length_scale, notes)
    subject = _subject_info(params, length_scale, path.stem)
    manufacturer = _strings(params, "MANUFACTURER", "COMPANY") or _strings(
        params, "MANUFACTURER", "Company"
    )
    software = _strings(params, "MANUFACTURER", "SOFTWARE") or _strings(
        params, "MANUFACTURER", "Software"
    )
    for note in notes:
        warnings.warn(f"{path}: {note}", DataWarning, stacklevel=3)
    return Trial(
        path=path,
        point_rate_hz=float(point_rate),
        analog_rate_hz=float(analog_rate),
        first_frame=int(c3d["header"]["points"]["first_frame"]) + 1,
        labels=tuple(labels[i] for i in keep),
        points=points,
        plates=plates,
        plate_error=plate_error,
        n_analog_samples=int(n_samples),
        analog_labels=analog_labels,
        subject=subject,
        manufacturer=manufacturer[0] if manufacturer else None,
        software=software[0] if software else None,
        notes=tuple(notes),
    )
