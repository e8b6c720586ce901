"""What each plate measures, and the total wrench: ground reaction on the subject in the lab
frame, moment about the plate's surface centre, centre of pressure, and their sum at the lab origin.

Input: ``ForcePlate`` records from the reader (channels in SI, geometry in m). Plain numpy over
whole arrays at the analog rate; nothing reads files.

Plate axes follow the C3D convention (and ezc3d): x from corner 2 to corner 1, y from corner 4 to
corner 1, z = x cross y, which points into the plate for the usual corner order (z down). The
channels of real files hold the reaction on the subject in those axes, so a loaded plate reads a
negative Fz and the lab-frame force points up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from ..io.trial import ForcePlate

__all__ = [
    "COP_THRESHOLD_N",
    "PlateWrench",
    "Wrench",
    "combined_cop",
    "cop_on_loaded_plates",
    "plate_axes",
    "plate_frame_outputs",
    "plate_wrench",
    "total_wrench",
]

# Below this vertical load (N) a plate's centre of pressure is noise: it is reported as NaN.
COP_THRESHOLD_N = 20.0


@dataclass(frozen=True)
class PlateWrench:
    """What one plate measured, lab frame, at the analog rate (n samples)."""

    index: int
    force: np.ndarray  # (n, 3) N, ground reaction on the subject
    moment: np.ndarray  # (n, 3) N·m about ``centre``
    cop: np.ndarray  # (n, 3) m, NaN where the normal load is below the CoP threshold
    free_moment: np.ndarray  # (n,) N·m about the outward surface normal at the CoP
    centre: np.ndarray  # (3,) m, centre of the working surface
    normal: np.ndarray  # (3,) unit outward normal of the working surface (towards the subject)

    @property
    def moment_at_origin(self) -> np.ndarray:
        """(n, 3) N·m, moment of this plate's reaction about the lab origin."""
        return np.cross(self.centre, self.force) + self.moment


@dataclass(frozen=True)
class Wrench:
    """Total contact wrench on the subject, lab frame, ``n`` samples at ``rate_hz``.

    ``force`` f = sum f_i (N) and ``moment`` tau = sum (c_i x f_i + m_i) about the lab origin
    (N·m), as eq. (5) of the paper defines them. ``cop`` is the combined centre of
    pressure (m, NaN without load). ``plate_force`` keeps each plate's force (n, P, 3) for reports.
    """

    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    plate_force: np.ndarray
    rate_hz: float


def plate_axes(corners: np.ndarray) -> np.ndarray:
    """(3, 3) plate axes in lab coordinates (columns x, y, z) from (4, 3) corners in m."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    axes = np.column_stack([x, y, z])
    norms = np.linalg.norm(axes, axis=0)
    if not np.all(np.isfinite(norms)) or np.any(norms == 0):
        raise ComfusionError("FORCE_PLATFORM:CORNERS describe a plate with no area")
    return axes / norms


def plate_frame_outputs(plate: ForcePlate, signals: np.ndarray):
    """Force (N) and moment about the surface centre (N·m), both in plate axes, (n, 3) each;
    for type 1 also the CoP (m, plate axes) its channels carry."""
    s = signals
    r = plate.origin  # sensor origin -> surface centre, plate axes
    cop_channels = None
    if plate.type == 1:
        force = s[:, 0:3]
        cop_channels = np.column_stack([s[:, 3], s[:, 4], np.zeros(len(s))])
        moment = np.cross(cop_channels, force)
        moment[:, 2] += s[:, 5]
    elif plate.type == 2:
        force = s[:, 0:3]
        moment = s[:, 3:6] + np.cross(force, r)
    elif plate.type == 3:
        # Kistler: fx12, fx34, fy14, fy23, fz1..fz4; ORIGIN = (a, b, az0), az0 the depth of the
        # sensor plane below the surface (negative in the plate's z-down axes).
        a, b = abs(r[0]), abs(r[1])
        az0 = -abs(r[2])
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = s.T
        force = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        moment = np.column_stack(
            [
                b * (fz1 + fz2 - fz3 - fz4),
                a * (fz2 + fz3 - fz1 - fz4),
                b * (fx34 - fx12) + a * (fy14 - fy23),
            ]
        )
        moment = moment + np.cross(force, np.array([0.0, 0.0, az0]))
    elif plate.type in (4, 5):
        if plate.calibration is None:
            raise ComfusionError(f"plate {plate.index}: type {plate.type} needs a CAL_MATRIX")
        out = s @ plate.calibration.T
        force = out[:, 0:3]
        moment = out[:, 3:6] + np.cross(force, r)
    else:
        raise ComfusionError(f"force plate type {plate.type} is not supported")
    return force, moment, cop_channels


def _kistler_cop_offset(cop_mm: np.ndarray, c: np.ndarray) -> np.ndarray:
    """FPCOPPOLY correction (Kistler's polynomial, as ezc3d applies it), x/y offsets in mm."""
    x, y = cop_mm[:, 0], cop_mm[:, 1]
    dx = (c[0] * y**4 + c[1] * y**2 + c[2]) * x**3 + (c[3] * y**4 + c[4] * y**2 + c[5]) * x
    dy = (c[6] * x**4 + c[7] * x**2 + c[8]) * y**3 + (c[9] * x**4 + c[10] * x**2 + c[11]) * y
    return np.column_stack([dx, dy, np.zeros_like(dx)])


def plate_wrench(
    plate: ForcePlate,
    *,
    offsets: np.ndarray | None = None,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> PlateWrench:
    """Ground reaction, moment about the surface centre and CoP of one plate, lab frame.

    ``offsets`` (n_channels,) or (n, n_channels) in the channels' SI units are subtracted from
    the channels first (see :func:`zero_plate`). The CoP is the point of the working surface where
    the moment of the reaction has no tangential part; it is NaN where the load normal to the
    surface is below ``cop_threshold_n``. For type-3 plates with ``FPCOPPOLY`` the Kistler
    correction moves the CoP, and the moment is rebuilt about the corrected point so that the
    wrench stays consistent with it.
    """
    signals = plate.signals if offsets is None else plate.signals - offsets
    axes = plate_axes(plate.corners)
    force_p, moment_p, cop_channels = plate_frame_outputs(plate, signals)
    fz = force_p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        loaded = np.abs(fz) >= cop_threshold_n
        if cop_channels is not None:
            cop_p = cop_channels.copy()
        else:
            cop_p = np.column_stack([-moment_p[:, 1] / fz, moment_p[:, 0] / fz, np.zeros_like(fz)])
        free_p = moment_p[:, 2] - (cop_p[:, 0] * force_p[:, 1] - cop_p[:, 1] * force_p[:, 0])
    if plate.cop_polynomial is not None:
        corrected = cop_p - _kistler_cop_offset(cop_p * 1000.0, plate.cop_polynomial) / 1000.0
        rebuilt = np.cross(corrected, force_p)
        rebuilt[:, 2] += free_p
        keep = loaded[:, None]
        moment_p = np.where(keep, rebuilt, moment_p)
        cop_p = np.where(keep, corrected, cop_p)
    cop_p[~loaded] = np.nan
    centre = plate.corners.mean(axis=0)
    cop = centre + cop_p @ axes.T
    free = np.where(loaded, -free_p, np.nan)  # about the outward normal = -z of the plate
    return PlateWrench(
        index=plate.index,
        force=force_p @ axes.T,
        moment=moment_p @ axes.T,
        cop=cop,
        free_moment=free,
        centre=centre,
        normal=-axes[:, 2],
    )


def combined_cop(force: np.ndarray, moment: np.ndarray, up: np.ndarray, height: np.ndarray):
    """Centre of pressure of a total wrench on the horizontal plane at ``height`` (m along ``up``).

    ``force`` (n, 3) N and ``moment`` (n, 3) N·m about the lab origin; ``height`` scalar or (n,).
    The CoP is the point of the plane about which the moment is normal to the plane:
    p = c0 + up x (tau - c0 x f) / (up . f) with c0 = height * up. NaN where up . f is zero.
    """
    c0 = np.asarray(height, dtype=float).reshape(-1, 1) * up
    tau0 = moment - np.cross(c0, force)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c0 + np.cross(up, tau0) / (force @ up)[:, None]


def cop_on_loaded_plates(
    force: np.ndarray,
    moment: np.ndarray,
    plate_loads: np.ndarray,
    plate_heights: np.ndarray,
    up: np.ndarray,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> np.ndarray:
    """Combined CoP (n, 3) m of a total wrench (force N, moment N·m about the lab origin) on the
    horizontal plane at the load-weighted height of the loaded plates: ``plate_loads`` (n, P) N
    along ``up``, ``plate_heights`` (P,) m. NaN where the total vertical load is below
    ``cop_threshold_n``."""
    positive = np.clip(plate_loads, 0.0, None)
    total = positive.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.where(total > 0, positive @ plate_heights / total, plate_heights.mean())
        cop = combined_cop(force, moment, up, height)
        cop[~((force @ up) >= cop_threshold_n)] = np.nan
    return cop


def total_wrench(
    plates: list[PlateWrench] | tuple[PlateWrench, ...],
    rate_hz: float,
    up: np.ndarray,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> Wrench:
    """Sum plate wrenches into the total wrench about the lab origin (at the plates' rate).

    The combined CoP lies on the horizontal plane at the load-weighted height of the loaded
    plates' surfaces, and is NaN where the total vertical load is below ``cop_threshold_n``.
    """
    if not plates:
        raise ComfusionError("the trial has no force plates")
    force = sum(p.force for p in plates)
    moment = sum(p.moment_at_origin for p in plates)
    loads = np.stack([p.force @ up for p in plates], axis=1)
    heights = np.array([p.centre @ up for p in plates])
    cop = cop_on_loaded_plates(force, moment, loads, heights, up, cop_threshold_n)
    return Wrench(
        force=force,
        moment=moment,
        cop=cop,
        plate_force=np.stack([p.force for p in plates], axis=1),
        rate_hz=rate_hz,
    )
