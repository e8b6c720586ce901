"""Force plates from C3D parameters: checking the FORCE_PLATFORM description, and each plate's
geometry, calibration and analog channels in SI units.

Reads ``FORCE_PLATFORM:USED/TYPE/CHANNEL/CORNERS/ORIGIN/CAL_MATRIX/MATRIX_STORE/FPCOPPOLY`` and
``ANALOG:UNITS``; what the channels mean (forces, moments, CoP) is computed in ``comfusion.plates``.
"""

from __future__ import annotations

import numpy as np

from .parameters import first_number, number_array, parameter_value, strings
from .trial import SUPPORTED_PLATE_TYPES, ForcePlate
from .units import FORCE_UNITS, LENGTH_UNITS, MOMENT_UNITS

__all__ = ["plate_problem", "plates_from_parameters"]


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
    cal = parameter_value(params, "FORCE_PLATFORM", "CAL_MATRIX")
    cal = np.asarray(cal if cal is not None else [], dtype=float)
    if cal.ndim != 3 or cal.shape[2] <= index:
        return None
    store = strings(params, "FORCE_PLATFORM", "MATRIX_STORE")
    if cal.shape[:2] == (6, n_inputs) and not (store and store[0].upper() == "BYROW"):
        return cal[:, :, index]  # stored column by column (the C3D default, and ezc3d's reading)
    if cal.shape[:2] == (n_inputs, 6) and store and store[0].upper() == "BYROW":
        return cal[:, :, index].T
    if cal.shape[:2] == (6, n_inputs):
        return cal[:, :, index].reshape(-1, order="F").reshape(6, n_inputs)
    return None


def plates_from_parameters(
    params: dict, analogs: np.ndarray, length_scale: float, notes: list[str]
) -> tuple[ForcePlate, ...]:
    """Plate geometry and SI channel blocks from FORCE_PLATFORM and the scaled analogs (n_ch, n)."""
    used = int(first_number(params, "FORCE_PLATFORM", "USED") or 0)
    types = [int(t) for t in np.asarray(parameter_value(params, "FORCE_PLATFORM", "TYPE")).ravel()]
    table = np.asarray(parameter_value(params, "FORCE_PLATFORM", "CHANNEL"), dtype=int)
    if table.ndim == 1:
        table = table[:, None]
    all_corners = np.asarray(parameter_value(params, "FORCE_PLATFORM", "CORNERS"), dtype=float)
    all_corners = all_corners.reshape(-1, order="F")
    all_origins = np.asarray(parameter_value(params, "FORCE_PLATFORM", "ORIGIN"), dtype=float)
    all_origins = all_origins.reshape(-1, order="F")
    units = strings(params, "ANALOG", "UNITS")
    poly = parameter_value(params, "FORCE_PLATFORM", "FPCOPPOLY")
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
                tables = [FORCE_UNITS] * 3 + [LENGTH_UNITS] * 2 + [MOMENT_UNITS]
            elif plate_type == 2:
                defaults = [1.0] * 3 + [length_scale] * 3
                tables = [FORCE_UNITS] * 3 + [MOMENT_UNITS] * 3
            else:  # type 3: eight force channels
                defaults = [1.0] * 8
                tables = [FORCE_UNITS] * 8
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


def plate_problem(params: dict, n_channels: int) -> str | None:
    """Why the plate description cannot be used, before handing it to ezc3d; None if fine."""
    used = first_number(params, "FORCE_PLATFORM", "USED")
    if used is None or used <= 0:
        return None
    used = int(used)
    types = number_array(params, "FORCE_PLATFORM", "TYPE").ravel()
    if types.size < used:
        return f"FORCE_PLATFORM:TYPE lists {types.size} types for {used} plates"
    unsupported = sorted({int(t) for t in types[:used] if int(t) not in SUPPORTED_PLATE_TYPES})
    if unsupported:
        names = ", ".join(str(t) for t in unsupported)
        return f"force plate type {names} is not supported (supported types: 1, 2, 3, 4, 5)"
    channel = parameter_value(params, "FORCE_PLATFORM", "CHANNEL")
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
    corners = number_array(params, "FORCE_PLATFORM", "CORNERS")
    if corners.size < 12 * used:
        return f"FORCE_PLATFORM:CORNERS holds {corners.size} numbers for {used} plates"
    origin = number_array(params, "FORCE_PLATFORM", "ORIGIN")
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
