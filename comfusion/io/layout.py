"""Structural check of a C3D file before ezc3d parses it.

ezc3d reads whatever the header and parameter section say; a file cut inside its parameter section
or with corrupted record offsets can crash it (segmentation fault) instead of raising, and counts
it allocates from can make it work for minutes. This module walks the 512-byte header and the
parameter records with bounds checks, in pure Python, so that a damaged file is reported as a
one-line error naming the cause. It owns no science and reads only the first blocks of the file
(the parameter section), never the data section.

Where the header and the parameter section disagree, the file is read as ezc3d reads it (the
independent ``c3d`` package agrees): the data start at the header's block (word 9), whatever the
parameter section's block count or POINT:DATA_START say; the parameter records run to their
terminator; POINT:USED, POINT:FRAMES (when not 0), ANALOG:USED and ANALOG:RATE / POINT:RATE (when
POINT:RATE is at least 1 Hz) override the header's counts. Only what then cannot be read is
refused: records that run into the data or past the end of the file, a frame stride other than
the header's (every frame would be misread), a number format the data section's size contradicts.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import ComfusionError

__all__ = ["C3DLayout", "ParameterRecord", "check_c3d_layout", "parameter_records"]

_BLOCK = 512
_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}
_MAX_DIMENSIONS = 7  # of a parameter, by the C3D format


@dataclass(frozen=True)
class C3DLayout:
    """What the header and parameter section declare about the file's layout, reconciled as
    ezc3d reconciles them."""

    processor: str
    n_points: int
    analog_per_frame: int  # analog measurements per frame = channels x samples per frame
    analog_samples_per_frame: int
    first_frame: int  # 1-based, as stored in the header
    last_frame: int  # as stored (16-bit: wraps for long trials)
    float_data: bool
    data_start_block: int
    point_rate_hz: float
    file_size: int
    declared_frames: int | None = None  # POINT:FRAMES, else the header's span; None: unknown
    parameters_end: int = 0  # byte offset just after the last parameter record

    @property
    def bytes_per_frame(self) -> int:
        """Bytes one frame of points and analogs takes in the data section."""
        word = 4 if self.float_data else 2
        return (4 * self.n_points + self.analog_per_frame) * word

    @property
    def data_offset(self) -> int:
        """Byte offset of the data section."""
        return (self.data_start_block - 1) * _BLOCK

    def frames_in_file(self) -> int:
        """Whole frames the data section of the file can hold."""
        if self.bytes_per_frame == 0:
            return 0
        return max(0, (self.file_size - self.data_offset) // self.bytes_per_frame)


def _read_float(raw: bytes, processor: str) -> float:
    if processor == "MIPS":
        return struct.unpack(">f", raw)[0]
    if processor == "DEC":
        # VAX F-float: 16-bit halves swapped relative to IEEE little-endian; the exponent bias and
        # the hidden-bit position together make the value a quarter of the IEEE reading.
        return struct.unpack("<f", raw[2:4] + raw[0:2])[0] / 4.0
    return struct.unpack("<f", raw)[0]


def check_c3d_layout(path: str | Path) -> C3DLayout:
    """Validate the header and parameter section of a C3D file; return its layout as ezc3d will
    read it.

    Raises ComfusionError (without the path; the caller attaches it) when the file is empty, is
    not a C3D file, is cut inside its header or parameter section, its parameter records point
    outside the file or run into the data section, or ezc3d would read its frames with another
    stride or number format than the data section holds. The data section is not read here;
    ``frames_in_file`` lets the reader compare the declared frame count with what the file can
    hold.
    """
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        raise ComfusionError("empty file (0 bytes), not a C3D file")
    with path.open("rb") as handle:
        head = handle.read(_BLOCK)
        if len(head) < _BLOCK or head[1] != 0x50:
            raise ComfusionError("not a C3D file (no C3D header signature in the first 512 bytes)")
        param_block = head[0]
        if param_block < 2:
            raise ComfusionError(f"not a C3D file (parameter section at block {param_block})")
        param_offset = (param_block - 1) * _BLOCK
        handle.seek(param_offset)
        section_head = handle.read(4)
        if len(section_head) < 4:
            raise ComfusionError("truncated C3D file: it ends before its parameter section")
        processor = _PROCESSORS.get(section_head[3])
        if processor is None:
            raise ComfusionError(f"corrupt C3D file: unknown processor type {section_head[3]}")
        endian = ">" if processor == "MIPS" else "<"
        words = struct.unpack(endian + "12h", head[:24])
        data_start_block = words[8]
        if data_start_block < 1:
            raise ComfusionError(f"corrupt C3D header: data section at block {data_start_block}")
        # The records run to their terminator, before or after the end the section's block count
        # declares (ezc3d reads them either way): read to the later of that end and the data
        # start, within the file.
        declared_end = param_offset + section_head[2] * _BLOCK
        limit = min(size, max(declared_end, (data_start_block - 1) * _BLOCK, param_offset + 4))
        handle.seek(param_offset)
        section = handle.read(limit - param_offset)
    records, parameters_end = _walk(section, endian, param_offset, ends_file=limit == size)
    n_points, analog_per_frame = words[1], words[2]
    analog_samples_per_frame = words[9]
    if n_points < 0 or analog_per_frame < 0 or analog_samples_per_frame < 0:
        raise ComfusionError("corrupt C3D header: negative point or analog counts")
    data_offset = (data_start_block - 1) * _BLOCK
    if data_offset < parameters_end:
        raise ComfusionError(
            f"corrupt C3D file: the parameter records run to byte {parameters_end}, into the "
            f"data section the header starts at block {data_start_block} (byte {data_offset})"
        )
    values = _scalar_values(records, section, processor, param_offset)
    _check_counts(values, n_points, analog_per_frame)
    _check_stride(values, analog_per_frame, analog_samples_per_frame)
    _check_scale_tables(records, values, n_points)
    scale = _read_float(head[12:16], processor)
    layout = C3DLayout(
        processor=processor,
        n_points=n_points,
        analog_per_frame=analog_per_frame,
        analog_samples_per_frame=analog_samples_per_frame,
        first_frame=words[3],
        last_frame=words[4],
        float_data=scale < 0,
        data_start_block=data_start_block,
        point_rate_hz=_read_float(head[20:24], processor),
        file_size=size,
        declared_frames=_declared_frames(values, words[3], words[4]),
        parameters_end=parameters_end,
    )
    _check_number_format(layout, scale)
    return layout


def _walk(section: bytes, endian: str, base: int, ends_file: bool):
    """The records of the parameter section and the file offset just after the last one; a
    record cut by the end of the file is a truncation, one pointing elsewhere a corruption."""
    records: list[ParameterRecord] = []
    try:
        records.extend(parameter_records(section, endian, base))
    except ComfusionError as error:
        if ends_file and ("past its end" in error.cause or "outside" in error.cause):
            cause = "truncated C3D file: it ends inside its parameter section"
            raise ComfusionError(cause) from None
        raise
    return records, max((r.end for r in records), default=base + 4)


def _first_value(record, section: bytes, processor: str, base: int) -> float | None:
    """The first value of a numeric (integer, byte or float) parameter record."""
    offset = record.data_offset - base
    endian = ">" if processor == "MIPS" else "<"
    if record.data_type == 2 and offset + 2 <= len(section):
        return float(struct.unpack_from(endian + "h", section, offset)[0])
    if record.data_type == 1 and offset + 1 <= len(section):
        return float(struct.unpack_from("b", section, offset)[0])
    if record.data_type == 4 and offset + 4 <= len(section):
        return float(_read_float(section[offset : offset + 4], processor))
    return None


def _scalar_values(records, section, processor, base) -> dict[tuple[str | None, str], float | None]:
    """(GROUP, NAME) -> the first value of every scalar numeric parameter."""
    groups = {-r.group_id: r.name.upper() for r in records if r.group_id < 0}
    values = {}
    for record in records:
        if record.group_id > 0 and record.data_type != -1 and record.dimensions in ((), (1,)):
            key = (groups.get(record.group_id), record.name.upper())
            values[key] = _first_value(record, section, processor, base)
    return values


def _as_count(value: float | None) -> int | None:
    """A count parameter as an int (-1 for a value that is not a finite, int-sized number)."""
    if value is None:
        return None
    return int(value) if math.isfinite(value) and abs(value) < 2**31 else -1


def _check_counts(values, n_points: int, analog_per_frame: int) -> None:
    """Counts the reader allocates from must agree with the header and be sane: POINT:USED
    and ANALOG:USED against the header, ROTATION:USED and RATIO non-negative and small (a
    corrupted count otherwise makes ezc3d allocate gigabytes and fail after minutes)."""
    used = _as_count(values.get(("POINT", "USED")))
    if used is not None and used != n_points:
        raise ComfusionError(
            f"corrupt C3D file: POINT:USED is {used} but the header counts {n_points} points"
        )
    channels = _as_count(values.get(("ANALOG", "USED")))
    if channels is not None and (channels < 0 or (channels == 0) != (analog_per_frame == 0)):
        raise ComfusionError(
            f"corrupt C3D file: ANALOG:USED is {channels} but the header stores "
            f"{analog_per_frame} analog values per frame"
        )
    if channels and analog_per_frame % channels:
        raise ComfusionError(
            f"corrupt C3D file: {analog_per_frame} analog values per frame is not a whole "
            f"number of samples of ANALOG:USED = {channels} channels"
        )
    for name in ("USED", "RATIO"):
        value = _as_count(values.get(("ROTATION", name)))
        if value is not None and not 0 <= value <= 10_000:
            raise ComfusionError(f"corrupt C3D file: ROTATION:{name} is {value}")


def _check_scale_tables(records, values, n_points: int) -> None:
    """ezc3d indexes ANALOG:SCALE and ANALOG:OFFSET (continued by SCALE2, OFFSET2...) for every
    one of ANALOG:USED channels, and POINT:SCALE's first value, without bounds checks: a table
    that is missing or too short makes it read outside its memory (a segmentation fault)."""
    groups = {-r.group_id: r.name.upper() for r in records if r.group_id < 0}
    counts: dict[tuple[str | None, str], int] = {}
    for record in records:
        if record.group_id > 0 and record.data_type in (1, 2, 4):
            name = record.name.upper().rstrip("0123456789")
            key = (groups.get(record.group_id), name)
            size = math.prod(record.dimensions) if record.dimensions else 1
            counts[key] = counts.get(key, 0) + size
    channels = _as_count(values.get(("ANALOG", "USED"))) or 0
    for name in ("SCALE", "OFFSET"):  # a missing one ezc3d creates empty
        have = counts.get(("ANALOG", name), 0)
        if channels > 0 and have < channels:
            raise ComfusionError(
                f"corrupt C3D file: ANALOG:{name} holds {have} values for {channels} channels"
            )
    if n_points and counts.get(("POINT", "SCALE")) == 0:
        raise ComfusionError("corrupt C3D file: POINT:SCALE holds no value")


def _check_stride(values, analog_per_frame: int, samples_per_frame: int) -> None:
    """ezc3d steps through the data section with ANALOG:USED x int(ANALOG:RATE / POINT:RATE)
    analog values per frame (when POINT:RATE >= 1 Hz; else the header's samples per frame):
    when that differs from what the header stores, every frame after the first is misread (and
    an absurd ratio makes ezc3d allocate for minutes). Refused before ezc3d reads anything."""
    channels = _as_count(values.get(("ANALOG", "USED")))
    point_rate = values.get(("POINT", "RATE"))
    analog_rate = values.get(("ANALOG", "RATE"))
    if not channels or point_rate is None or analog_rate is None:
        return
    if not (math.isfinite(point_rate) and point_rate >= 1):
        return  # ezc3d keeps the header's samples per frame
    ratio = analog_rate / point_rate
    per_frame = int(ratio) if math.isfinite(ratio) and 0 <= ratio < 2**31 else None
    if per_frame is None or channels * per_frame != analog_per_frame:
        rate_fits = samples_per_frame and channels * samples_per_frame == analog_per_frame
        fix = (
            "fix ANALOG:RATE to the header's samples per frame times POINT:RATE"
            if rate_fits
            else "ANALOG:USED does not match the channels the data section holds"
        )
        raise ComfusionError(
            f"inconsistent analog layout: ezc3d would read ANALOG:USED x ANALOG:RATE / "
            f"POINT:RATE = {channels} x {analog_rate:g} / {point_rate:g} Hz analog values per "
            f"frame where the header stores {analog_per_frame} ({samples_per_frame} samples per "
            f"frame), every frame with the wrong stride ({fix})"
        )


def _declared_frames(values, first_frame: int, last_frame: int) -> int | None:
    """The frame count ezc3d reads: POINT:FRAMES when positive (it overrides the header), else
    the header's span; None when neither tells (the 16-bit last frame wraps on long trials)."""
    frames = values.get(("POINT", "FRAMES"))
    if frames is not None and math.isfinite(frames) and 0 < frames < 2**31:
        return int(frames)
    span = last_frame - first_frame + 1
    return span if first_frame >= 1 and span > 0 else None


def _check_number_format(layout: C3DLayout, scale: float) -> None:
    """The header's scale factor says float data (negative) or integer data; ezc3d follows it.
    When the data section holds exactly (within its last block) the other format's frames and
    not the declared format's, every value would be misread: refused with the cause."""
    frames = layout.declared_frames
    values_per_frame = 4 * layout.n_points + layout.analog_per_frame
    if not frames or not values_per_frame:
        return
    available = layout.file_size - layout.data_offset
    declared = frames * values_per_frame * (4 if layout.float_data else 2)
    other = frames * values_per_frame * (2 if layout.float_data else 4)
    if 0 <= available - other < _BLOCK and not 0 <= available - declared < _BLOCK:
        said, held = ("float", "integer") if layout.float_data else ("integer", "float")
        raise ComfusionError(
            f"corrupt C3D header: its scale factor ({scale:g}) declares {said} data but the data "
            f"section holds exactly {frames} frames of {held} data (ezc3d would misread every "
            "value)"
        )


@dataclass(frozen=True)
class ParameterRecord:
    """One group or parameter record of the parameter section, with byte offsets in the file."""

    group_id: int  # negative for a group record, the owning group's id for a parameter
    name: str
    data_type: int  # -1 char, 1 byte, 2 int16, 4 float; 0 for groups
    dimensions: tuple[int, ...]
    data_offset: int  # file offset of the first value byte (of the description for groups)
    end: int = 0  # file offset just after the record (its description)


def parameter_records(section: bytes, endian: str = "<", base: int = 0):
    """Yield the records of a parameter section (bytes from its first block), checking every
    length and offset; ``base`` is the section's offset in the file. Raises ComfusionError on the
    first record that points outside the section."""
    end = len(section)
    pos = 4
    while pos + 2 <= end:
        n_chars = struct.unpack_from("b", section, pos)[0]
        if n_chars == 0:
            return
        name_len = abs(n_chars)
        offset_pos = pos + 2 + name_len
        if offset_pos + 2 > end:
            raise ComfusionError("corrupt C3D parameter section: a record runs past its end")
        group_id = struct.unpack_from("b", section, pos + 1)[0]
        name = section[pos + 2 : offset_pos].decode("latin-1")
        next_offset = struct.unpack_from(endian + "h", section, offset_pos)[0]
        body = offset_pos + 2
        if group_id > 0:  # a parameter: type, dimensions, data, description
            if body + 2 > end:
                raise ComfusionError("corrupt C3D parameter section: a parameter runs past its end")
            data_type = struct.unpack_from("b", section, body)[0]
            n_dims = section[body + 1]
            if data_type not in (-1, 1, 2, 4):
                raise ComfusionError(
                    f"corrupt C3D parameter section: parameter type {data_type} is not a C3D type"
                )
            if n_dims > _MAX_DIMENSIONS:  # ezc3d would loop over their product for minutes
                raise ComfusionError(
                    f"corrupt C3D parameter section: parameter {name!r} has {n_dims} dimensions "
                    f"(a C3D parameter has at most {_MAX_DIMENSIONS})"
                )
            dims_end = body + 2 + n_dims
            if dims_end > end:
                raise ComfusionError("corrupt C3D parameter section: dimensions run past its end")
            dims = tuple(section[body + 2 : dims_end])
            n_values = 1
            for dim in dims:
                n_values *= dim
            data_end = dims_end + n_values * abs(data_type)
            if data_end + 1 > end:
                raise ComfusionError(
                    "corrupt C3D parameter section: a parameter's values run past its end"
                )
            desc_end = data_end + 1 + section[data_end]
            data_offset = base + dims_end
            data_type_kept = data_type
        else:  # a group: description only
            if body + 1 > end:
                raise ComfusionError("corrupt C3D parameter section: a group runs past its end")
            desc_end = body + 1 + section[body]
            data_offset, data_type_kept, dims = base + body, 0, ()
        if desc_end > end:
            raise ComfusionError("corrupt C3D parameter section: a description runs past its end")
        yield ParameterRecord(group_id, name, data_type_kept, dims, data_offset, base + desc_end)
        if next_offset == 0:
            return
        next_pos = offset_pos + next_offset
        if next_pos <= pos or next_pos > end:
            raise ComfusionError(
                "corrupt C3D parameter section: a record points outside the section"
            )
        if next_pos != desc_end:  # ezc3d refuses it too, after working through the rest
            raise ComfusionError(
                f"corrupt C3D parameter section: record {name!r} ends at byte {base + desc_end} "
                f"but the next one starts at byte {base + next_pos}"
            )
        pos = next_pos
