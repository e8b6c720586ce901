"""Structural check of a C3D file before ezc3d parses it.

ezc3d reads whatever the header and parameter section say; a file cut inside its parameter section
or with corrupted record offsets can crash it (segmentation fault) instead of raising. This module
walks the 512-byte header and the parameter records with bounds checks, in pure Python, so that a
damaged file is reported as a one-line error naming the cause. It owns no science and reads only
the first blocks of the file (the parameter section), never the data section.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import ComfusionError

__all__ = ["C3DLayout", "ParameterRecord", "check_c3d_layout", "parameter_records"]

_BLOCK = 512
_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}


@dataclass(frozen=True)
class C3DLayout:
    """What the header and parameter section declare about the file's layout."""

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
    """Validate the header and parameter section of a C3D file; return its declared layout.

    Raises ComfusionError (without the path; the caller attaches it) when the file is empty, is
    not a C3D file, is cut inside its header or parameter section, or its parameter records point
    outside the section. The data section is not read here; ``frames_in_file`` lets the reader
    compare the declared frame count with what the file can hold.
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
        n_blocks = section_head[2]
        processor = _PROCESSORS.get(section_head[3])
        if processor is None:
            raise ComfusionError(f"corrupt C3D file: unknown processor type {section_head[3]}")
        section_end = param_offset + n_blocks * _BLOCK
        if n_blocks == 0:
            raise ComfusionError("corrupt C3D file: empty parameter section")
        if size < section_end:
            raise ComfusionError(
                f"truncated C3D file: {size} bytes, its parameter section alone needs {section_end}"
            )
        handle.seek(param_offset)
        section = handle.read(n_blocks * _BLOCK)

    endian = ">" if processor == "MIPS" else "<"
    words = struct.unpack(endian + "12h", head[:24])
    n_points = words[1]
    analog_per_frame = words[2]
    first_frame = words[3]
    last_frame = words[4]
    scale = _read_float(head[12:16], processor)
    data_start_block = words[8]
    analog_samples_per_frame = words[9]
    rate = _read_float(head[20:24], processor)
    if n_points < 0 or analog_per_frame < 0 or analog_samples_per_frame < 0:
        raise ComfusionError("corrupt C3D header: negative point or analog counts")
    if data_start_block < 1:
        raise ComfusionError(f"corrupt C3D header: data section at block {data_start_block}")
    if data_start_block - 1 < param_block - 1 + n_blocks:
        raise ComfusionError("corrupt C3D header: data section overlaps the parameter section")
    records = list(parameter_records(section, endian, param_offset))
    _check_counts(records, section, endian, param_offset, n_points, analog_per_frame)
    return C3DLayout(
        processor=processor,
        n_points=n_points,
        analog_per_frame=analog_per_frame,
        analog_samples_per_frame=analog_samples_per_frame,
        first_frame=first_frame,
        last_frame=last_frame,
        float_data=scale < 0,
        data_start_block=data_start_block,
        point_rate_hz=rate,
        file_size=size,
    )


def _first_int(record, section: bytes, endian: str, base: int) -> int | None:
    """The first value of an integer (or byte, or float) parameter record."""
    offset = record.data_offset - base
    if record.data_type == 2 and offset + 2 <= len(section):
        return struct.unpack_from(endian + "h", section, offset)[0]
    if record.data_type == 1 and offset + 1 <= len(section):
        return struct.unpack_from("b", section, offset)[0]
    if record.data_type == 4 and offset + 4 <= len(section):
        value = struct.unpack_from(endian + "f", section, offset)[0]
        return int(value) if value == value and abs(value) < 2**31 else -1
    return None


def _check_counts(records, section, endian, base, n_points, analog_per_frame) -> None:
    """Counts the reader allocates from must agree with the header and be sane: POINT:USED
    and ANALOG:USED against the header, ROTATION:USED and RATIO non-negative and small (a
    corrupted count otherwise makes ezc3d allocate gigabytes and fail after minutes)."""
    groups = {-r.group_id: r.name.upper() for r in records if r.group_id < 0}
    values = {}
    for record in records:
        if record.group_id > 0 and record.data_type != -1 and record.dimensions in ((), (1,)):
            key = (groups.get(record.group_id), record.name.upper())
            values[key] = _first_int(record, section, endian, base)
    used = values.get(("POINT", "USED"))
    if used is not None and used != n_points:
        raise ComfusionError(
            f"corrupt C3D file: POINT:USED is {used} but the header counts {n_points} points"
        )
    channels = values.get(("ANALOG", "USED"))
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
        value = values.get(("ROTATION", name))
        if value is not None and not 0 <= value <= 10_000:
            raise ComfusionError(f"corrupt C3D file: ROTATION:{name} is {value}")


@dataclass(frozen=True)
class ParameterRecord:
    """One group or parameter record of the parameter section, with byte offsets in the file."""

    group_id: int  # negative for a group record, the owning group's id for a parameter
    name: str
    data_type: int  # -1 char, 1 byte, 2 int16, 4 float; 0 for groups
    dimensions: tuple[int, ...]
    data_offset: int  # file offset of the first value byte (of the description for groups)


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
            record = ParameterRecord(group_id, name, data_type, dims, base + dims_end)
        else:  # a group: description only
            if body + 1 > end:
                raise ComfusionError("corrupt C3D parameter section: a group runs past its end")
            desc_end = body + 1 + section[body]
            record = ParameterRecord(group_id, name, 0, (), base + body)
        if desc_end > end:
            raise ComfusionError("corrupt C3D parameter section: a description runs past its end")
        yield record
        if next_offset == 0:
            return
        next_pos = offset_pos + next_offset
        if next_pos <= pos or next_pos > end:
            raise ComfusionError(
                "corrupt C3D parameter section: a record points outside the section"
            )
        pos = next_pos
