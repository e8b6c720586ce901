"""Mutations of C3D files for fuzzing: truncations, flipped bytes, absurd parameter values,
NaN/inf analogs, huge frame counts. Each mutation is a pure function of (bytes, rng)."""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np

from comfusion.io.layout import parameter_records


def _section(data: bytes) -> tuple[int, bytes]:
    start = (data[0] - 1) * 512
    return start, data[start : start + data[start + 2] * 512]


def _records(data: bytes):
    try:
        start, section = _section(data)
        return list(parameter_records(section, "<", start))
    except Exception:
        return []


def truncate(data: bytes, rng: np.random.Generator) -> bytes:
    """Cut the file anywhere (header, parameters, data)."""
    return data[: int(rng.integers(0, len(data)))]


def _parameter_end(data: bytes) -> int:
    """Byte offset where the parameter section ends (the file length when unreadable)."""
    try:
        start = (data[0] - 1) * 512
        return min(len(data), start + data[start + 2] * 512)
    except IndexError:
        return len(data)


def flip_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    """Overwrite 1-8 random bytes, mostly in the header and parameter section."""
    out = bytearray(data)
    limit = len(out) if rng.random() < 0.3 else _parameter_end(data)
    for _ in range(int(rng.integers(1, 9))):
        out[int(rng.integers(0, max(1, limit)))] = int(rng.integers(0, 256))
    return bytes(out)


_ABSURD_FLOATS = [0.0, -1.0, 1e30, -1e30, float("nan"), float("inf"), 1e-30, 3.3e6]
_ABSURD_INTS = [0, -1, 32767, -32768, 255, 1000]


def absurd_parameter(data: bytes, rng: np.random.Generator) -> bytes:
    """Set one numeric parameter (rates, USED, FRAMES, SCALE, CHANNEL, CORNERS...) to an
    absurd value."""
    records = [r for r in _records(data) if r.group_id > 0 and r.data_type in (1, 2, 4)]
    if not records:
        return flip_bytes(data, rng)
    record = records[int(rng.integers(0, len(records)))]
    count = int(np.prod(record.dimensions)) if record.dimensions else 1
    if count == 0:
        return data
    out = bytearray(data)
    index = int(rng.integers(0, count))
    size = abs(record.data_type)
    offset = record.data_offset + index * size
    if record.data_type == 4:
        value = _ABSURD_FLOATS[int(rng.integers(0, len(_ABSURD_FLOATS)))]
        struct.pack_into("<f", out, offset, value)
    elif record.data_type == 2:
        struct.pack_into("<h", out, offset, _ABSURD_INTS[int(rng.integers(0, len(_ABSURD_INTS)))])
    else:
        out[offset] = int(rng.integers(0, 256))
    return bytes(out)


def huge_frame_count(data: bytes, rng: np.random.Generator) -> bytes:
    """Claim far more frames than the file holds (header last frame and POINT:FRAMES)."""
    out = bytearray(data)
    struct.pack_into("<h", out, 8, int(rng.choice([32767, 30000, 65535 - 65536])))
    for record in _records(bytes(out)):
        if record.name.upper() in ("FRAMES", "LONG_FRAMES") and record.data_type in (2, 4):
            fmt = "<h" if record.data_type == 2 else "<f"
            struct.pack_into(fmt, out, record.data_offset, 32767 if fmt == "<h" else 1e9)
    return bytes(out)


def nan_analogs(data: bytes, rng: np.random.Generator) -> bytes:
    """Write NaN/inf into the data section (float files) or extreme integers (integer files)."""
    out = bytearray(data)
    header_words = struct.unpack("<12h", bytes(out[:24]))
    data_start = (header_words[8] - 1) * 512
    if data_start <= 0 or data_start >= len(out) - 8:
        return flip_bytes(data, rng)
    value = float(rng.choice([float("nan"), float("inf"), -float("inf"), 1e38]))
    for _ in range(int(rng.integers(1, 50))):
        offset = int(rng.integers(data_start, len(out) - 4)) // 4 * 4
        struct.pack_into("<f", out, offset, value)
    return bytes(out)


MUTATIONS: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "truncate": truncate,
    "flip_bytes": flip_bytes,
    "absurd_parameter": absurd_parameter,
    "huge_frame_count": huge_frame_count,
    "nan_analogs": nan_analogs,
}


def mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    """One random mutation (name, mutated bytes); sometimes two stacked."""
    names = list(MUTATIONS)
    name = names[int(rng.integers(0, len(names)))]
    out = MUTATIONS[name](data, rng)
    if rng.random() < 0.2:
        second = names[int(rng.integers(0, len(names)))]
        out = MUTATIONS[second](out, rng)
        name = f"{name}+{second}"
    return name, out
