"""Units at the reader's edge: SI factors of the length, force and moment units C3D files use.

The only place that knows unit names; everything past the reader is in metres, newtons and
newton-metres.
"""

from __future__ import annotations

__all__ = ["FORCE_UNITS", "LENGTH_UNITS", "MOMENT_UNITS"]

# Metres per unit of POINT:UNITS.
LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254, "ft": 0.3048}
# Newtons per unit of a force channel, newton-metres per unit of a moment channel.
FORCE_UNITS = {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605}
MOMENT_UNITS = {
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
