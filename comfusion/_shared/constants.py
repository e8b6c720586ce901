"""Physical constants, in SI units, shared by every part of comfusion."""

from __future__ import annotations

GRAVITY = 9.80665  # m/s², standard gravity (ISO 80000-3); the value the simulator imposes too
