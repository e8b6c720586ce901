"""The C3D reader: the left edge of the data flow.

``read_trial`` checks the file's layout (:mod:`.layout`) before ezc3d parses it, then converts what
ezc3d returns into a :class:`~.trial.Trial`: markers in m with gaps as NaN, the plates' channels in
SI (:mod:`.plate_parameters`), the subject data (:mod:`.subject`). It owns the knowledge of C3D
point parameters and of ezc3d's data layout.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import ComfusionError, DataWarning
from .events import file_events
from .layout import check_c3d_layout
from .parameters import first_number, point_labels, strings
from .plate_parameters import plate_problem, plates_from_parameters
from .subject import subject_info
from .trial import ForcePlate, Trial
from .units import LENGTH_UNITS

__all__ = ["read_trial"]

# POINT sub-groups that hold model outputs which are not positions (degrees, N, N·m, W, ...).
_NON_POSITION_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def _length_scale(params: dict, notes: list[str]) -> float:
    units = strings(params, "POINT", "UNITS")
    unit = units[0].lower() if units and units[0] else ""
    if unit in LENGTH_UNITS:
        return LENGTH_UNITS[unit]
    notes.append(f"POINT:UNITS {unit or '(missing)'!r} is not a length unit we know; assumed mm")
    return 1e-3


def _declared_frames(layout) -> int | None:
    """Frame count the raw header declares; None when it cannot be told (ezc3d rewrites
    POINT:FRAMES to what it read, and the header's 16-bit last frame wraps on long trials)."""
    span = layout.last_frame - layout.first_frame + 1
    return span if layout.first_frame >= 1 and span > 0 else None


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
    point_rate = first_number(params, "POINT", "RATE") or layout.point_rate_hz
    if not point_rate or point_rate <= 0 or not math.isfinite(point_rate):
        raise ComfusionError(f"invalid point rate {point_rate!r} Hz")
    raw_points = np.asarray(c3d["data"]["points"])
    n_points, n_frames = raw_points.shape[1], raw_points.shape[2]
    if n_frames == 0:
        raise ComfusionError("the trial has zero frames")

    length_scale = _length_scale(params, notes)
    labels = point_labels(params, n_points)
    non_positional = set()
    for group in _NON_POSITION_GROUPS:
        non_positional.update(strings(params, "POINT", group))
    keep = [i for i, label in enumerate(labels) if label not in non_positional]
    xyz = raw_points[:3][:, keep, :]  # (3, n_kept, n_frames)
    residuals = c3d["data"]["meta_points"]["residuals"][0][keep, :]
    with np.errstate(invalid="ignore"):
        gap = (residuals < 0) | np.all(xyz == 0, axis=0) | np.any(~np.isfinite(xyz), axis=0)
    points = np.transpose(xyz, (2, 1, 0)) * length_scale  # (n_frames, n_kept, 3)
    points[gap.T] = np.nan

    analogs = np.asarray(c3d["data"]["analogs"])[0]  # (n_channels, n_samples), scaled by ezc3d
    n_channels, n_samples = analogs.shape
    analog_labels = tuple(strings(params, "ANALOG", "LABELS")[:n_channels])
    samples_per_frame = n_samples // n_frames if n_frames else 0
    analog_rate = point_rate * samples_per_frame
    analog_rate_param = first_number(params, "ANALOG", "RATE")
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
    has_plates = (first_number(params, "FORCE_PLATFORM", "USED") or 0) > 0
    plates: tuple[ForcePlate, ...] = ()
    if read_plates and has_plates and plate_error is None:
        plate_error = plate_problem(params, n_channels)
        if plate_error is None:
            if not np.all(np.isfinite(analogs)):
                notes.append(
                    "analog channels hold NaN or infinite samples; they are treated as gaps"
                )
            plates = plates_from_parameters(params, analogs, length_scale, notes)
    subject = subject_info(params, length_scale, path.stem)
    manufacturer = strings(params, "MANUFACTURER", "COMPANY") or strings(
        params, "MANUFACTURER", "Company"
    )
    software = strings(params, "MANUFACTURER", "SOFTWARE") or strings(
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
        events=file_events(params, c3d["header"]),
    )
