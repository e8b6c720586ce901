"""Mutations of C3D files for fuzzing: truncations, flipped bytes, absurd parameter values,
NaN/inf analogs, huge frame counts, and semantic mutations that keep the file readable but make
its numbers wrong (point units, plate origins and types, analog scales, offsets, units and rates,
spikes in the analog data, the header's scale sign, doubled channel counts, body masses, trials
of 1-3 frames). Each mutation is a pure function of (bytes, rng)."""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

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


# ----------------------------------------------------------------------------------------------
# Semantic mutations: the file stays readable, its numbers become wrong


def _find(data: bytes, group: str, name: str):
    """The parameter record GROUP:NAME of the file, or None."""
    records = _records(data)
    groups = {-r.group_id: r.name.upper() for r in records if r.group_id < 0}
    for record in records:
        if record.group_id > 0 and groups.get(record.group_id) == group and record.name == name:
            return record
    return None


def _set_numbers(data: bytes, group: str, name: str, values) -> bytes | None:
    """The file with the first values of a numeric parameter replaced (None when absent)."""
    record = _find(data, group, name)
    if record is None or record.data_type not in (1, 2, 4):
        return None
    count = int(np.prod(record.dimensions)) if record.dimensions else 1
    values = list(values)[:count]
    fmt = {4: "<f", 2: "<h", 1: "<b"}[record.data_type]
    out = bytearray(data)
    for i, value in enumerate(values):
        value = int(np.clip(value, -32768, 32767)) if record.data_type != 4 else value
        struct.pack_into(fmt, out, record.data_offset + i * abs(record.data_type), value)
    return bytes(out)


def _set_text(data: bytes, group: str, name: str, text: str) -> bytes | None:
    """The file with every entry of a character parameter set to ``text`` (padded to width)."""
    record = _find(data, group, name)
    if record is None or record.data_type != -1 or not record.dimensions:
        return None
    width = record.dimensions[0]
    count = int(np.prod(record.dimensions[1:])) if len(record.dimensions) > 1 else 1
    entry = text.encode("latin-1")[:width].ljust(width, b" ")
    out = bytearray(data)
    out[record.data_offset : record.data_offset + width * count] = entry * count
    return bytes(out)


def _header(data: bytes) -> tuple[int, ...]:
    return struct.unpack("<12h", data[:24])


def point_units(data: bytes, rng: np.random.Generator) -> bytes:
    """POINT:UNITS another length unit than the data are in (m, cm, in, ft, dm on mm data)."""
    unit = str(rng.choice(["m", "cm", "in", "ft", "dm"]))
    return _set_text(data, "POINT", "UNITS", unit) or flip_bytes(data, rng)


def plate_origin(data: bytes, rng: np.random.Generator) -> bytes:
    """FORCE_PLATFORM:ORIGIN z of the first plate at 1e9 or 1e4 (file units)."""
    z = float(rng.choice([1e9, 1e4, -1e4]))
    return _set_numbers(data, "FORCE_PLATFORM", "ORIGIN", [0.0, 0.0, z]) or data


def plate_corners(data: bytes, rng: np.random.Generator) -> bytes:
    """FORCE_PLATFORM:CORNERS of the first plate scaled by 1e3-1e9 or moved kilometres away."""
    record = _find(data, "FORCE_PLATFORM", "CORNERS")
    if record is None or record.data_type != 4:
        return data
    raw = np.frombuffer(data, "<f4", 12, record.data_offset).astype(float)
    if rng.random() < 0.5:
        raw = raw * float(rng.choice([1e3, 1e6, 1e9]))
    else:
        raw = raw + float(rng.choice([1e6, -3e6]))
    return _set_numbers(data, "FORCE_PLATFORM", "CORNERS", raw) or data


def plate_type(data: bytes, rng: np.random.Generator) -> bytes:
    """FORCE_PLATFORM:TYPE of every plate changed to another supported type (2 -> 1, ...)."""
    record = _find(data, "FORCE_PLATFORM", "TYPE")
    if record is None or record.data_type != 2:
        return data
    count = int(np.prod(record.dimensions)) if record.dimensions else 1
    return _set_numbers(data, "FORCE_PLATFORM", "TYPE", [int(rng.choice([1, 2, 3, 4]))] * count)


def analog_scale(data: bytes, rng: np.random.Generator) -> bytes:
    """ANALOG:GEN_SCALE 1e20 (or 1e3, 1e-3), or ANALOG:OFFSET -32768 on every channel."""
    if rng.random() < 0.5:
        value = float(rng.choice([1e20, 1e3, 1e-3]))
        return _set_numbers(data, "ANALOG", "GEN_SCALE", [value]) or data
    return _set_numbers(data, "ANALOG", "OFFSET", [-32768] * 4096) or data


def analog_units(data: bytes, rng: np.random.Generator) -> bytes:
    """ANALOG:UNITS of every channel "Nm" (or "V", "kN")."""
    return _set_text(data, "ANALOG", "UNITS", str(rng.choice(["Nm", "V", "kN"]))) or data


def analog_rate(data: bytes, rng: np.random.Generator) -> bytes:
    """ANALOG:RATE 1e9 (or 0, or twice the true rate)."""
    record = _find(data, "ANALOG", "RATE")
    if record is None or record.data_type != 4:
        return data
    rate = struct.unpack_from("<f", data, record.data_offset)[0]
    return _set_numbers(data, "ANALOG", "RATE", [float(rng.choice([1e9, 0.0, 2 * rate]))])


def analog_used_doubled(data: bytes, rng: np.random.Generator) -> bytes:
    """ANALOG:USED twice what the data section holds."""
    record = _find(data, "ANALOG", "USED")
    if record is None or record.data_type != 2:
        return data
    used = struct.unpack_from("<h", data, record.data_offset)[0]
    return _set_numbers(data, "ANALOG", "USED", [2 * used]) or data


def _data_section(data: bytes) -> tuple[int, int, int, bool]:
    """(data offset, points, analog values per frame, float data) from the header."""
    words = _header(data)
    scale = struct.unpack_from("<f", data, 12)[0]
    return (words[8] - 1) * 512, words[1], words[2], scale < 0


def analog_spikes(data: bytes, rng: np.random.Generator) -> bytes:
    """1 % of the analog samples at -1e30 (float files; integer files: -32768), or one flipped
    byte in the analog data."""
    offset, n_points, n_analog, is_float = _data_section(data)
    word = 4 if is_float else 2
    stride = (4 * n_points + n_analog) * word
    if not n_analog or offset <= 0 or stride <= 0 or offset + stride > len(data):
        return flip_bytes(data, rng)
    frames = (len(data) - offset) // stride
    out = bytearray(data)
    one_byte = rng.random() < 0.5
    count = 1 if one_byte else max(1, frames * n_analog // 100)
    for _ in range(count):
        frame, channel = int(rng.integers(0, frames)), int(rng.integers(0, n_analog))
        at = offset + frame * stride + (4 * n_points + channel) * word
        if one_byte:
            out[at + int(rng.integers(0, word))] ^= 1 << int(rng.integers(0, 8))
        elif is_float:
            struct.pack_into("<f", out, at, -1e30)
        else:
            struct.pack_into("<h", out, at, -32768)
    return bytes(out)


def header_scale(data: bytes, rng: np.random.Generator) -> bytes:
    """The header's POINT:SCALE -0.0 (or its sign flipped): the number format misdeclared."""
    out = bytearray(data)
    scale = struct.unpack_from("<f", data, 12)[0]
    struct.pack_into("<f", out, 12, -0.0 if rng.random() < 0.5 else -scale)
    return bytes(out)


def point_scale(data: bytes, rng: np.random.Generator) -> bytes:
    """POINT:SCALE (the parameter) multiplied by 10, 1000 or -1 (integer files scale by it)."""
    record = _find(data, "POINT", "SCALE")
    if record is None or record.data_type != 4:
        return data
    scale = struct.unpack_from("<f", data, record.data_offset)[0]
    factor = float(rng.choice([10.0, 1000.0, -1.0, 0.0]))
    return _set_numbers(data, "POINT", "SCALE", [scale * factor]) or data


def body_mass(data: bytes, rng: np.random.Generator) -> bytes:
    """PROCESSING:Bodymass 500 kg or 1e6 kg (or 2x the true one)."""
    record = _find(data, "PROCESSING", "BODYMASS") or _find(data, "PROCESSING", "Bodymass")
    if record is None or record.data_type != 4:
        return data
    mass = struct.unpack_from("<f", data, record.data_offset)[0]
    value = float(rng.choice([500.0, 1e6, 2 * mass]))
    struct_out = bytearray(data)
    struct.pack_into("<f", struct_out, record.data_offset, value)
    return bytes(struct_out)


def few_frames(data: bytes, rng: np.random.Generator) -> bytes:
    """The trial cut to its first 1-3 frames, with consistent header and POINT:FRAMES."""
    offset, n_points, n_analog, is_float = _data_section(data)
    stride = (4 * n_points + n_analog) * (4 if is_float else 2)
    words = _header(data)
    if offset <= 0 or stride <= 0 or words[3] < 1:
        return data
    keep = int(rng.integers(1, 4))
    out = bytearray(data[: offset + keep * stride])
    struct.pack_into("<h", out, 8, words[3] + keep - 1)
    return _set_numbers(bytes(out), "POINT", "FRAMES", [keep]) or bytes(out)


MUTATIONS: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "truncate": truncate,
    "flip_bytes": flip_bytes,
    "absurd_parameter": absurd_parameter,
    "huge_frame_count": huge_frame_count,
    "nan_analogs": nan_analogs,
}
# The semantic mutations, named after what they change.
SEMANTIC: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "point_units": point_units,
    "plate_origin": plate_origin,
    "plate_corners": plate_corners,
    "plate_type": plate_type,
    "analog_scale": analog_scale,
    "analog_units": analog_units,
    "analog_rate": analog_rate,
    "analog_used_doubled": analog_used_doubled,
    "analog_spikes": analog_spikes,
    "header_scale": header_scale,
    "point_scale": point_scale,
    "body_mass": body_mass,
    "few_frames": few_frames,
}


def mutate(data: bytes, rng: np.random.Generator, semantic: float = 0.0) -> tuple[str, bytes]:
    """One random mutation (name, mutated bytes); sometimes two stacked. With probability
    ``semantic`` it is one of ``SEMANTIC`` (0: the structural mutations only, as before)."""
    table = SEMANTIC if semantic and rng.random() < semantic else MUTATIONS
    names = list(table)
    name = names[int(rng.integers(0, len(names)))]
    out = table[name](data, rng)
    if rng.random() < 0.2:
        second = names[int(rng.integers(0, len(names)))]
        out = table[second](out, rng)
        name = f"{name}+{second}"
    return name, out


# ----------------------------------------------------------------------------------------------
# Checking what a fuzzed run wrote

# A done output's CoM must lie within the markers' bounding box grown by this, m.
BOX_MARGIN_M = 0.5


def markers_box(path: Path) -> np.ndarray | None:
    """(2, 3) m: the bounding box of every marker comfusion reads from ``path`` (None when it
    cannot read it or there are none)."""
    import warnings

    from comfusion.errors import ComfusionError
    from comfusion.io import read_trial

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            points = read_trial(path).points
    except ComfusionError:
        return None
    finite = points[np.all(np.isfinite(points), axis=-1)]
    return np.stack([finite.min(axis=0), finite.max(axis=0)]) if len(finite) else None


def read_com(csv: Path) -> dict[int, np.ndarray]:
    """C3D frame number -> the output's CoM (m) of one result CSV."""
    table = np.genfromtxt(csv, delimiter=",", names=True)
    table = np.atleast_1d(table)
    com = np.column_stack([table["com_x"], table["com_y"], table["com_z"]])
    return {int(f): c for f, c in zip(table["frame"], com, strict=True)}


def outside_box(com: np.ndarray, box: np.ndarray | None) -> bool:
    """Some finite CoM row (n, 3) m lies outside ``box`` (2, 3) m grown by ``BOX_MARGIN_M``."""
    if box is None:
        return False
    finite = com[np.all(np.isfinite(com), axis=1)]
    return bool(np.any(finite < box[0] - BOX_MARGIN_M) or np.any(finite > box[1] + BOX_MARGIN_M))
