"""The C3D reader: the left edge of the data flow.

``read_trial`` checks the file's layout (:mod:`.layout`) before ezc3d parses it, then converts what
ezc3d returns into a :class:`~.trial.Trial`: markers in m with gaps as NaN, the plates' channels in
SI (:mod:`.plate_parameters`), the subject data (:mod:`.subject`). It owns the knowledge of C3D
point parameters and of ezc3d's data layout.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..errors import ComfusionError, DataWarning
from .events import file_events
from .layout import check_c3d_layout
from .parameters import first_number, point_labels, strings
from .plate_parameters import plate_problem, plates_from_parameters
from .session import session_date
from .subject import subject_info
from .trial import ForcePlate, Trial
from .units import LENGTH_UNITS

__all__ = ["native_crash_report", "read_trial"]

# POINT sub-groups that hold model outputs which are not positions (degrees, N, N·m, W, ...).
_NON_POSITION_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


# A human body's markers lie a median 0.25-0.6 m from their median point in every frame, whatever
# the lab (measured on every real and simulated trial, children included); a tenth or ten times
# that is a length unit the data are not in.
BODY_RADIUS_M = (0.07, 2.0)
# Markers on a moving person move a median 0-3 m/s between frames (running); data misread with
# the wrong stride or number format jump by metres from frame to frame.
MARKER_SPEED_LIMIT_M_S = 15.0


# A marker sample that leaves both its neighbours faster than this while they agree with each
# other (a corrupted value, a ghost) is a gap: no marker moves so, m/s (none does on the real
# trials, at most 11 m/s).
SPIKE_SPEED_M_S = 30.0
# ... and more of them than this share of the samples is not a few bad values but a misread file.
SPIKE_SHARE_LIMIT = 0.01


def _drop_spikes(points: np.ndarray, rate_hz: float, notes: list[str]) -> None:
    """Turn single-frame marker spikes of ``points`` (n, k, 3) m into gaps (NaN), in place."""
    if len(points) < 3:
        return
    limit = SPIKE_SPEED_M_S / rate_hz
    with np.errstate(invalid="ignore"):
        into = np.linalg.norm(points[1:-1] - points[:-2], axis=2)
        out_of = np.linalg.norm(points[2:] - points[1:-1], axis=2)
        across = np.linalg.norm(points[2:] - points[:-2], axis=2)
        spike = (into > limit) & (out_of > limit) & (across < limit)
    if spike.any():
        share = spike.sum() / max(1, np.isfinite(points[:, :, 0]).sum())
        if share > SPIKE_SHARE_LIMIT:
            raise ComfusionError(
                f"{100 * share:.3g} % of the marker samples jump more than {limit:.2g} m away "
                "and back within a frame: the data section is misread or POINT:RATE "
                f"({rate_hz:g} Hz) is wrong"
            )
        frames, markers = np.nonzero(spike)
        points[frames + 1, markers] = np.nan
        notes.append(
            f"{len(frames)} marker sample(s) jump more than {limit:.2g} m away and back within a "
            "frame (a corrupted value or a ghost): treated as gaps"
        )


def _point_unit(params: dict) -> str | None:
    """POINT:UNITS in lower case when it names a length unit we know, else None."""
    units = strings(params, "POINT", "UNITS")
    unit = units[0].lower() if units and units[0] else ""
    return unit if unit in LENGTH_UNITS else None


def body_radius_m(points: np.ndarray) -> float | None:
    """Median over frames of the median distance (m) of a frame's markers from their median
    point (``points`` (n, k, 3) m, NaN gaps); None without a frame of three markers."""
    seen = np.sum(np.isfinite(points[:, :, 0]), axis=1) >= 3
    if not seen.any():
        return None
    frames = points[seen]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        centre = np.nanmedian(frames, axis=1, keepdims=True)
        return float(np.nanmedian(np.nanmedian(np.linalg.norm(frames - centre, axis=2), axis=1)))


def _fitting_units(radius_m: float, scale: float) -> list[str]:
    """Length units in which the raw marker data would make a human-sized body."""
    low, high = BODY_RADIUS_M
    return [u for u, f in LENGTH_UNITS.items() if low <= radius_m / scale * f <= high]


def _check_marker_cloud(points: np.ndarray, unit: str | None, rate_hz: float, notes: list[str]):
    """The markers in m (n, k, 3) must make a human body (size from ``BODY_RADIUS_M``) moving at
    human speeds. Returns the length scale to apply to ``points`` (1.0, or the mm -> m factor
    when POINT:UNITS is missing and the data are plainly in m); raises ComfusionError when the
    declared unit or the data section cannot be right."""
    radius = body_radius_m(points)
    if radius is None:
        return 1.0
    low, high = BODY_RADIUS_M
    if not low <= radius <= high:
        scale = LENGTH_UNITS[unit] if unit else LENGTH_UNITS["mm"]
        fits = _fitting_units(radius, scale)
        if unit is None and fits:
            best = min(fits, key=lambda u: abs(np.log(radius / scale * LENGTH_UNITS[u] / 0.4)))
            notes.append(
                f"POINT:UNITS is missing or unknown; the markers make a human body in {best}: "
                f"read as {best}"
            )
            return LENGTH_UNITS[best] / scale
        declared = f"POINT:UNITS {unit!r}" if unit else "mm (POINT:UNITS is missing)"
        hint = f" (in {' or '.join(fits)} they would: fix POINT:UNITS)" if fits else ""
        raise ComfusionError(
            f"the markers are not a human body in {declared}: they lie a median {radius:.3g} m "
            f"from their centre, a person's lie {low:g}-{high:g} m{hint}"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        step = np.linalg.norm(np.diff(points, axis=0), axis=2) * rate_hz
        speed = float(np.nanmedian(step)) if np.isfinite(step).any() else 0.0
    if speed > MARKER_SPEED_LIMIT_M_S:
        raise ComfusionError(
            f"the markers jump a median {speed:.3g} m/s from frame to frame (a person's move "
            f"below {MARKER_SPEED_LIMIT_M_S:g}): the data section is misread or POINT:RATE "
            f"({rate_hz:g} Hz) is wrong"
        )
    return 1.0


def _capture_stem(path: Path) -> str:
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:16]
    return f"comfusion-ezc3d-{digest}"


@contextlib.contextmanager
def _native_stderr(path: Path):
    """Send what the C3D library writes to the process's stderr (file descriptor 2) into a file
    while it reads ``path``; yields a list that receives the text afterwards. When the library
    aborts the process (a C++ ``terminate called ...``), the file stays behind for
    :func:`native_crash_report`, so that the text ends in the one-line error, not on stderr."""
    folder, stem = Path(tempfile.gettempdir()), _capture_stem(path)
    for stale in folder.glob(stem + "-*.stderr"):  # left by an earlier crash on this trial
        stale.unlink(missing_ok=True)
    capture = folder / f"{stem}-{os.getpid()}.stderr"
    text: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        handle = capture.open("w+b")
    except OSError:  # no descriptor 2 or no temporary folder: read without the capture
        yield text
        return
    try:
        os.dup2(handle.fileno(), 2)
        try:
            yield text
        finally:
            os.dup2(saved, 2)
            handle.seek(0)
            text.append(" ".join(handle.read().decode("utf-8", "replace").split()))
    finally:
        os.close(saved)
        handle.close()
        capture.unlink(missing_ok=True)


def native_crash_report(path: str | Path) -> str | None:
    """What the C3D library wrote to stderr while reading ``path`` in a process that it then
    killed (one line, None when nothing was left behind); the capture files are removed."""
    found = sorted(Path(tempfile.gettempdir()).glob(_capture_stem(Path(path)) + "-*.stderr"))
    texts = []
    for capture in found:
        with contextlib.suppress(OSError):
            texts.append(" ".join(capture.read_text("utf-8", "replace").split()))
            capture.unlink()
    text = " ".join(dict.fromkeys(t for t in texts if t))
    return text[:500] or None


def _read_c3d(path: Path):
    """ezc3d's reading of the file, its stderr folded into the error (or a note)."""
    import ezc3d  # deferred: the CLI's --help must not pay for it

    with _native_stderr(path) as said:
        try:
            c3d = ezc3d.c3d(str(path))
        except (RuntimeError, OSError, ValueError, IndexError) as error:
            c3d, failure = None, str(error)
    native = said[0] if said else ""
    if c3d is None:
        detail = failure + (f"; ezc3d: {native}" if native else "")
        raise ComfusionError(f"not a readable C3D file ({detail})") from None
    return c3d, native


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
    """:func:`read_trial` without the file's name in its errors: the layout checked, the file
    parsed, then its markers, analog layout, plates and subject converted (SI, lab frame)."""
    layout = _checked_layout(path)
    notes: list[str] = []
    c3d, native = _read_c3d(path)
    if native:
        notes.append(f"ezc3d: {native}")
    params = c3d["parameters"]
    point_rate = first_number(params, "POINT", "RATE") or layout.point_rate_hz
    if not point_rate or point_rate <= 0 or not math.isfinite(point_rate):
        raise ComfusionError(f"invalid point rate {point_rate!r} Hz")
    raw_points = np.asarray(c3d["data"]["points"])
    n_frames = raw_points.shape[2]
    _check_frames_read(n_frames, layout)
    labels, points, length_scale = _marker_points(c3d, raw_points, point_rate, notes)
    analogs = np.asarray(c3d["data"]["analogs"])[0]  # (n_channels, n_samples), scaled by ezc3d
    n_channels, n_samples = analogs.shape
    samples_per_frame = n_samples // n_frames if n_frames else 0
    plate_error = _analog_layout_problem(params, layout, point_rate, n_channels, samples_per_frame)
    plates: tuple[ForcePlate, ...] = ()
    if read_plates and plate_error is None:
        plates, plate_error = _plates(params, analogs, length_scale, notes)
    subject = subject_info(params, length_scale, path.stem)
    date, date_source = session_date(params)
    for note in notes:
        warnings.warn(f"{path}: {note}", DataWarning, stacklevel=3)
    return Trial(
        path=path,
        point_rate_hz=float(point_rate),
        analog_rate_hz=float(point_rate * samples_per_frame),
        first_frame=int(c3d["header"]["points"]["first_frame"]) + 1,
        labels=labels,
        points=points,
        plates=plates,
        plate_error=plate_error,
        n_analog_samples=int(n_samples),
        analog_labels=tuple(strings(params, "ANALOG", "LABELS")[:n_channels]),
        subject=subject,
        manufacturer=_manufacturer_field(params, "COMPANY"),
        software=_manufacturer_field(params, "SOFTWARE"),
        notes=tuple(notes),
        events=file_events(params, c3d["header"]),
        session_date=date,
        session_date_source=date_source,
    )


def _checked_layout(path: Path):
    """The file's layout (:func:`.layout.check_c3d_layout`) once it is known to be a file with
    frames, all of which it holds; ComfusionError otherwise."""
    if not path.exists():
        raise ComfusionError("no such file")
    if path.is_dir():
        raise ComfusionError("is a directory, not a C3D file")
    layout = check_c3d_layout(path)
    if layout.first_frame >= 1 and layout.last_frame == layout.first_frame - 1:
        raise ComfusionError("the trial has zero frames")
    declared = layout.declared_frames
    if declared is not None and layout.bytes_per_frame and layout.frames_in_file() < declared:
        raise ComfusionError(
            f"truncated C3D file: it declares {declared} frames, its {layout.file_size} "
            f"bytes hold {layout.frames_in_file()}"
        )
    return layout


def _check_frames_read(n_frames: int, layout) -> None:
    """ComfusionError when ezc3d read no frame, or fewer than the header declares."""
    if n_frames == 0:
        raise ComfusionError("the trial has zero frames")
    declared = layout.declared_frames
    if declared is not None and layout.bytes_per_frame and n_frames < declared - 1:
        # ezc3d stops at the end of the file: fewer frames than declared means another stride
        raise ComfusionError(
            f"inconsistent layout: ezc3d read {n_frames} of the {declared} frames the file "
            "declares (the data section is not laid out as the header says)"
        )


def _marker_points(
    c3d, raw_points: np.ndarray, point_rate: float, notes: list[str]
) -> tuple[tuple[str, ...], np.ndarray, float]:
    """The positional points' labels, their samples (n_frames, k, 3) in m with gaps and spikes
    as NaN, and the length scale (m per file unit; POINT:UNITS, corrected when the markers
    plainly make a body in another unit). Model outputs (angles, forces, ...) are left out."""
    params = c3d["parameters"]
    unit = _point_unit(params)
    length_scale = LENGTH_UNITS[unit] if unit else LENGTH_UNITS["mm"]
    labels = point_labels(params, raw_points.shape[1])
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
    _drop_spikes(points, point_rate, notes)
    correction = _check_marker_cloud(points, unit, point_rate, notes)
    if correction != 1.0:
        length_scale *= correction
        points *= correction
    elif unit is None:
        named = [u.lower() for u in strings(params, "POINT", "UNITS")[:1] if u] or ["(missing)"]
        notes.append(f"POINT:UNITS {named[0]!r} is not a length unit we know; assumed mm")
    return tuple(labels[i] for i in keep), points, length_scale


def _analog_layout_problem(
    params: dict, layout, point_rate: float, n_channels: int, samples_per_frame: int
) -> str | None:
    """Why the analog samples cannot be placed in time (ANALOG:RATE / POINT:RATE disagrees with
    the samples per frame read or stored), None when they can; a ComfusionError when ezc3d read
    the frames with the wrong stride (every frame after the first misread)."""
    analog_rate_param = first_number(params, "ANALOG", "RATE")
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
            return (
                f"analog layout is inconsistent: ANALOG:RATE {analog_rate_param:g} Hz over "
                f"POINT:RATE {point_rate:g} Hz is {declared_ratio:g} samples per frame, the header "
                f"stores {layout.analog_samples_per_frame} and {samples_per_frame} were read; the "
                "analog samples cannot be placed in time"
            )
    return None


def _plates(
    params: dict, analogs: np.ndarray, length_scale: float, notes: list[str]
) -> tuple[tuple[ForcePlate, ...], str | None]:
    """The force plates of FORCE_PLATFORM (SI, lab frame; ``analogs`` (n_channels, n_samples)
    scaled) and why their description cannot be used (None when it can, or there are none)."""
    if not (first_number(params, "FORCE_PLATFORM", "USED") or 0) > 0:
        return (), None
    problem = plate_problem(params, len(analogs))
    if problem is not None:
        return (), problem
    if not np.all(np.isfinite(analogs)):
        notes.append("analog channels hold NaN or infinite samples; they are treated as gaps")
    return plates_from_parameters(params, analogs, length_scale, notes), None


def _manufacturer_field(params: dict, name: str) -> str | None:
    """MANUFACTURER:<name> (upper case, or capitalised as some systems write it): its first
    string, None when absent."""
    found = strings(params, "MANUFACTURER", name) or strings(
        params, "MANUFACTURER", name.capitalize()
    )
    return found[0] if found else None
