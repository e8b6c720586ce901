"""Is what a trial says possible for a person in the markers' volume: its plates' descriptions
and readings, and the CoM estimates built from them?

A corrupted FORCE_PLATFORM or ANALOG parameter does not stop the reading: it makes a plate report
forces of 1e22 N, a centre of pressure 40 m off its surface, or a surface 1e10 m away. Each check
here names such a plate (it is then left out of the wrench, and a foot on it counts as a foot off
the plates) or flags the samples that are impossible (they are then not wrench-complete, like
saturated ones):

- :func:`plate_geometry_problem` — corners that make no plate (edges outside ``PLATE_EDGE_M``),
  corners metres away from the markers' volume (``MARKER_MARGIN_M``), an ORIGIN that puts the
  sensor farther from the surface than the plate is wide;
- :func:`implausible_samples` — a force above ``FORCE_LIMIT_N``, a centre of pressure off the
  plate by more than ``COP_MARGIN_M``, or a tangential force above ``FRICTION_LIMIT`` times the
  normal load, where the plate is loaded; a plate with more than ``BAD_FRACTION`` of its loaded
  samples impossible is left out whole (its calibration, channel units or ORIGIN are wrong).

And of the estimates (each a one-line cause, or None): :func:`markers_problem` (no marker
data at all), :func:`kin_outside_markers` (the body model's CoM far outside the markers: wrong
joint centres), :func:`fused_departure` (a fused CoM that leaves the kinematic one by more than
a wrench describing this body allows).

Inputs: ``ForcePlate`` records (m, lab frame), ``PlateWrench`` (N, N·m, analog rate), the
markers (n, k, 3) m and CoM trajectories (n, 3) m. Plain numpy; nothing reads files.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ComfusionError
from ..io.trial import ForcePlate, Trial
from .masks import point_in_plate
from .wrench import PlateWrench, plate_axes

__all__ = [
    "BAD_FRACTION",
    "COP_MARGIN_M",
    "FORCE_LIMIT_N",
    "FRICTION_LIMIT",
    "KIN_MARKER_MARGIN_M",
    "MARKER_MARGIN_M",
    "MAX_FUSED_DEPARTURE_M",
    "PLATE_EDGE_M",
    "fused_departure",
    "implausible_samples",
    "kin_outside_markers",
    "markers_box",
    "markers_problem",
    "plate_geometry_problem",
]

# A person's ground reaction stays below about 10 body weights of a 200 kg person (N).
FORCE_LIMIT_N = 20_000.0
# Edge lengths of a force plate (a small Kistler plate to a long treadmill belt), m.
PLATE_EDGE_M = (0.05, 5.0)
# A plate whose corners lie farther than this outside the markers' volume cannot carry the
# subject (m).
MARKER_MARGIN_M = 2.0
# A loaded plate's centre of pressure lies on its surface: this much outside is impossible (m),
# plus the CoP's own uncertainty at low load (moment noise over the normal load, N·m).
COP_MARGIN_M = 0.1
COP_MOMENT_NOISE_NM = 20.0
# Load (N, normal to the surface) above which the CoP and friction checks apply.
LOADED_N = 100.0
# Tangential over normal force: shoes on a plate slip well below 1.
FRICTION_LIMIT = 1.5
# A plate with more of its loaded samples impossible than this is left out whole.
BAD_FRACTION = 0.2
# The body model's CoM lies among its markers: this far outside their box in a frame, it is
# wrong (m).
KIN_MARKER_MARGIN_M = 0.3
# The fused CoM departs from kin by a few cm at most (model bias, soft tissue: 34 mm at worst on
# the real trials); this much means the wrench does not describe the body (m).
MAX_FUSED_DEPARTURE_M = 0.15


def markers_box(points: np.ndarray) -> np.ndarray | None:
    """(2, 3) m: the 1st and 99th percentiles of every marker position of the trial per lab axis
    (``points`` (n, k, 3) m, NaN gaps; a few stray points do not widen it); None without any."""
    finite = points[np.all(np.isfinite(points), axis=-1)]
    if len(finite) == 0:
        return None
    return np.percentile(finite, [1.0, 99.0], axis=0)


def plate_geometry_problem(plate: ForcePlate, box: np.ndarray | None) -> str | None:
    """Why a plate's CORNERS or ORIGIN cannot be a plate under the subject (None when they can).

    ``box`` (2, 3) m is the markers' volume (:func:`markers_box`); without it, only the plate's
    own shape and ORIGIN are checked."""
    corners = plate.corners
    edges = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)
    low, high = PLATE_EDGE_M
    if not np.all(np.isfinite(edges)) or edges.min() < low or edges.max() > high:
        return (
            f"FORCE_PLATFORM:CORNERS make edges of {edges.min():.3g}-{edges.max():.3g} m, "
            f"not a plate ({low:g}-{high:g} m)"
        )
    try:
        plate_axes(corners)
    except ComfusionError as error:
        return error.cause
    if box is not None:
        outside = np.maximum(box[0] - corners, corners - box[1]).clip(min=0.0)
        distance = float(np.linalg.norm(outside, axis=1).max())
        if distance > MARKER_MARGIN_M:
            return f"FORCE_PLATFORM:CORNERS lie {distance:.3g} m from the markers' volume"
    origin = np.abs(plate.origin[2:] if plate.type == 1 else plate.origin)
    span = float(edges.max())
    if origin.max() > span:
        return (
            f"FORCE_PLATFORM:ORIGIN puts the sensor {origin.max():.3g} m from the surface of a "
            f"plate {span:.3g} m across"
        )
    return None


def implausible_samples(wrench: PlateWrench, corners: np.ndarray) -> tuple[np.ndarray, str | None]:
    """(n,) bool samples a person cannot produce on this plate, and why the plate as a whole is
    wrong when more than ``BAD_FRACTION`` of its loaded samples are (else None).

    ``wrench`` is the plate's reading (lab frame, N, m) and ``corners`` (4, 3) m its surface."""
    force = wrench.force
    with np.errstate(invalid="ignore"):
        magnitude = np.linalg.norm(force, axis=1)
        normal = force @ wrench.normal
        tangential = np.linalg.norm(force - normal[:, None] * wrench.normal, axis=1)
        loaded = normal > LOADED_N
        too_strong = magnitude > FORCE_LIMIT_N
        slipping = loaded & (tangential > FRICTION_LIMIT * normal)
        margin = COP_MARGIN_M + COP_MOMENT_NOISE_NM / np.where(loaded, normal, np.inf)
        off_plate = loaded & _off_surface(wrench.cop, corners, wrench.normal, margin)
    bad = too_strong | slipping | off_plate
    considered = loaded | too_strong
    if not considered.any() or bad[considered].mean() <= BAD_FRACTION:
        return bad, None
    share = f"{100 * bad[considered].mean():.0f} % of its loaded samples"
    if too_strong[considered].mean() > BAD_FRACTION:
        reason = (
            f"forces reach {np.nanmax(magnitude):.3g} N on {share} (a person's stay below "
            f"{FORCE_LIMIT_N:g} N: check ANALOG:SCALE, GEN_SCALE, OFFSET and UNITS)"
        )
    elif off_plate[considered].mean() > BAD_FRACTION:
        reason = (
            f"the centre of pressure lies off the plate on {share} (check the moment channels' "
            "units, FORCE_PLATFORM:TYPE and ORIGIN)"
        )
    else:
        reason = (
            f"the tangential force exceeds {FRICTION_LIMIT:g} x the normal load on {share} "
            "(check the force channels' scales and FORCE_PLATFORM:CHANNEL)"
        )
    return bad, reason


def _off_surface(cop: np.ndarray, corners: np.ndarray, normal: np.ndarray, margin) -> np.ndarray:
    """(n,) bool: the CoP (n, 3) m lies farther than ``margin`` (m, scalar or (n,)) outside the
    plate's quadrilateral ``corners`` (in the plate's plane); NaN CoP: False."""
    with np.errstate(invalid="ignore"):
        known = np.all(np.isfinite(cop), axis=1)
        inside = point_in_plate(np.where(known[:, None], cop, 0.0), corners, normal, margin)
    return known & ~inside


def markers_problem(trial: Trial) -> str | None:
    """Why a trial has no marker data to build a CoM from (None when it has some)."""
    if not trial.labels:
        plates = f", {len(trial.plates)} force plates" if trial.plates else ""
        return (
            f"no markers: the file holds analog channels only ({len(trial.analog_labels)} "
            f"channels{plates}); the CoM needs marker trajectories"
        )
    if not np.isfinite(trial.points).any():
        return f"no markers: none of the {len(trial.labels)} points has data"
    return None


def kin_outside_markers(kin: np.ndarray, points: np.ndarray, frames: np.ndarray) -> str | None:
    """Why the body model's CoM ``kin`` (n, 3) m cannot be right: it lies more than
    ``KIN_MARKER_MARGIN_M`` outside the box of a frame's markers ``points`` (n, k, 3) m
    (``frames``: the C3D frame numbers, for the message); None when it stays among them."""
    seen = np.all(np.isfinite(kin), axis=1) & np.isfinite(points[:, :, 0]).any(axis=1)
    if not seen.any():
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanmin(points[seen], axis=1), np.nanmax(points[seen], axis=1)
    outside = np.linalg.norm(np.maximum(low - kin[seen], kin[seen] - high).clip(min=0), axis=1)
    worst = int(np.argmax(outside))
    if outside[worst] <= KIN_MARKER_MARGIN_M:
        return None
    return (
        f"the kinematic CoM lies {outside[worst]:.3g} m outside the markers (frame "
        f"{int(frames[seen][worst])}): the body model's joint centres are wrong (subject "
        "measurements in another unit?)"
    )


def fused_departure(com: np.ndarray, kin: np.ndarray, fs: float) -> str | None:
    """Why the fused CoM (n, 3) m cannot be right: it leaves the kinematic CoM by more than
    ``MAX_FUSED_DEPARTURE_M`` (``fs`` Hz, for the message); None when it stays near it."""
    with np.errstate(invalid="ignore"):
        distance = np.linalg.norm(com - kin, axis=1)
    if not np.isfinite(distance).any() or np.nanmax(distance) <= MAX_FUSED_DEPARTURE_M:
        return None
    worst = int(np.nanargmax(distance))
    return (
        f"the fused CoM leaves the kinematic CoM by {distance[worst]:.3g} m at {worst / fs:.2f} s "
        "(more than a wrench that describes this body allows)"
    )
