"""Force plates: their layout per scenario, the split of the contact wrench over the feet and the
plates under them, and the channels a C3D file holds (:class:`SimulatedPlate`).

The total wrench is split over the feet in contact (load shares, heel-to-toe CoP, an internal
push-apart pair in double support) so that the parts add up to the total exactly; each foot's
part goes to the plate under its sole centre. Plates carry that wrench in their own z-down axes
(the reaction on the subject, as labs' files hold it; Vicon ORIGIN convention) plus band-limited
noise and constant channel offsets; type 2 in N and N·mm, type 4 in volts with a 6 x 6
calibration matrix.

Layouts: a treadmill (one plate, or two belts split at y = 0), a standing pair, and an
overground walkway of AMTI-sized plates (0.464 x 0.508 m) under chosen steps.

Units: m, N, N·m in the lab frame (channels: N, N·mm or V). Imports: ``config``, ``geometry``,
``motion``, ``signals`` and ``truebody`` of the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ComfusionError
from .config import SimulationConfig
from .geometry import heading_vector, rotate, unit
from .motion import Design
from .signals import band_noise
from .truebody import SEGMENTS, TrueBody, sole_points

__all__ = ["SimulatedPlate", "distribute", "make_plates", "plate_layout"]


@dataclass(frozen=True)
class SimulatedPlate:
    """One force plate as written to the C3D file, with its true (noise-free) load.

    ``corners`` (4, 3) m in FORCE_PLATFORM:CORNERS order (plate x = corner 1 - corner 2, y =
    corner 1 - corner 4, z = x cross y, pointing down). ``origin`` (3,) m is FORCE_PLATFORM:ORIGIN
    as Vicon writes it: from the surface centre to the sensor origin in plate axes (z > 0).
    ``signals`` (n_analog, 6) are the channel values in ``channel_units`` (type 2: N and N·mm of
    the reaction on the subject in plate axes, moments about the sensor origin; type 4: volts,
    mapped to [N; N·mm] by ``calibration``). ``force`` and ``moment`` are the true reaction on
    the subject in the lab frame (N) and its moment about the surface centre (N·m), no noise.
    """

    index: int
    type: int
    corners: np.ndarray
    origin: np.ndarray
    calibration: np.ndarray | None
    channel_labels: tuple[str, ...]
    channel_units: tuple[str, ...]
    channel_scale: np.ndarray
    signals: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre of the working surface, m, lab frame."""
        return self.corners.mean(axis=0)

    @property
    def axes(self) -> np.ndarray:
        """(3, 3) plate axes in lab coordinates (columns x, y, z)."""
        return _plate_axes(self.corners)


def _plate_axes(corners: np.ndarray) -> np.ndarray:
    """(3, 3) axes (columns x, y, z) of a plate with ``corners`` in FORCE_PLATFORM order."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    x, y = x / np.linalg.norm(x), y / np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _rectangle(x0: float, x1: float, y0: float, y1: float, flipped: bool) -> np.ndarray:
    """Corners (4, 3) of a plate on the floor; plate x along +x (or -x when ``flipped``)."""
    if flipped:
        points = [(x0, y1), (x1, y1), (x1, y0), (x0, y0)]
    else:
        points = [(x1, y0), (x0, y0), (x0, y1), (x1, y1)]
    return np.array([[px, py, 0.0] for px, py in points])


def plate_layout(cfg: SimulationConfig, design: Design, body: TrueBody) -> list[np.ndarray]:
    """Plate corners (lab frame) for the scenario."""
    n = cfg.n_plates
    if cfg.scenario in ("treadmill-walk", "treadmill-run"):
        if n == 1:
            return [_rectangle(-1.0, 1.0, -0.5, 0.5, False)]
        return [
            _rectangle(-0.9, 0.9, 0.005, 0.505, False),
            _rectangle(-0.9, 0.9, -0.505, -0.005, False),
        ]
    if cfg.scenario == "standing":
        if n == 1:
            return [_rectangle(-0.232, 0.232, -0.254, 0.254, False)]
        return [
            _rectangle(-0.232, 0.232, 0.005, 0.513, False),
            _rectangle(-0.232, 0.232, -0.513, -0.005, True),
        ]
    return _overground_layout(cfg, design, body)


def _overground_layout(cfg: SimulationConfig, design: Design, body: TrueBody) -> list[np.ndarray]:
    """AMTI-sized plates (0.464 x 0.508 m) centred under chosen steps, the rest of the steps on
    the floor. Pattern: two consecutive steps on plates, one off, ..."""
    n = cfg.n_plates
    sole = sole_points(body)
    steps = [c for c in design.contacts if c.t_on >= 0.05 and c.t_off <= cfg.duration_s - 0.05]
    half_x = 0.232
    centres = []
    for c in steps:
        middle = c.heel + heading_vector(c.yaw) * sole["length"] / 2 + design.lab_shift
        centres.append(float(middle[0]))
    step_length = np.median(np.diff(centres)) if len(centres) > 1 else 0.0
    adjacent_ok = step_length > 2 * half_x + 0.02
    pattern = [0, 1] if adjacent_ok else [0]
    period = 3 if adjacent_ok else 2
    chosen = []
    j = 1  # leave the first full step off the plates
    while len(chosen) < n and j < len(centres):
        for offset in pattern:
            if len(chosen) < n and j + offset < len(centres):
                chosen.append(j + offset)
        j += period
    if len(chosen) < n:
        raise ComfusionError(
            f"an overground trial of {cfg.duration_s:g} s has {len(steps)} whole steps, too few "
            f"for {n} plates; lengthen duration_s or lower n_plates"
        )
    return [
        _rectangle(centres[k] - half_x, centres[k] + half_x, -0.254, 0.254, flipped=bool(i % 2))
        for i, k in enumerate(chosen)
    ]


def _in_rectangle(points: np.ndarray, corners: np.ndarray, margin: float = 0.0) -> np.ndarray:
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return (
        (points[..., 0] >= lo[0] - margin)
        & (points[..., 0] <= hi[0] + margin)
        & (points[..., 1] >= lo[1] - margin)
        & (points[..., 1] <= hi[1] + margin)
    )


def distribute(cfg: SimulationConfig, force, moment, feet):
    """Split the total wrench over the feet in contact.

    Each loaded foot i gets the load share a_i of the force plus, in double support, an internal
    push-apart force along the line between the feet; every foot's CoP is its reference point
    moved by the same vector, so that sum(a_i p_i) is the CoP of the total, and the free moment
    is shared like the load. The per-foot moments about the origin then add up to the total.
    Returns per-foot force (n, 2, 3), CoP (n, 2, 3) (NaN unloaded), free moment (n, 2), load
    share (n, 2) and the total CoP (n, 3).
    """
    n = len(force)
    fz = force[:, 2]
    loaded_total = fz > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-moment[:, 1] / fz, moment[:, 0] / fz, np.zeros(n)])
    cop[~loaded_total] = np.nan
    free = np.nan_to_num(moment[:, 2] - (cop[:, 0] * force[:, 1] - cop[:, 1] * force[:, 0]))
    share = np.stack([feet["l"]["share"], feet["r"]["share"]], axis=1)
    reference = np.stack([feet["l"]["cop"], feet["r"]["cop"]], axis=1)
    in_contact = np.stack([feet["l"]["contact"] >= 0, feet["r"]["contact"] >= 0], axis=1)
    if cfg.scenario == "standing":
        # weight shift follows the lateral CoP
        with np.errstate(divide="ignore", invalid="ignore"):
            left = (cop[:, 1] - reference[:, 1, 1]) / (reference[:, 0, 1] - reference[:, 1, 1])
        left = np.clip(np.nan_to_num(left, nan=0.5), 0.0, 1.0)
        share = np.column_stack([left, 1 - left])
    share = np.where(in_contact & loaded_total[:, None], share, 0.0)
    total_share = share.sum(axis=1)
    ok = total_share > 0
    share[ok] /= total_share[ok, None]
    ref_cop = np.einsum("nk,nki->ni", share, np.nan_to_num(reference))
    shift = np.where(ok[:, None], cop - ref_cop, 0.0)
    foot_cop = np.where(
        (share > 0)[:, :, None], np.nan_to_num(reference) + shift[:, None, :], np.nan
    )
    foot_force = share[:, :, None] * force[:, None, :]
    double = (share[:, 0] > 0) & (share[:, 1] > 0) & (cfg.scenario != "standing")
    if np.any(double):
        # In double support the reactions also push each foot towards the other (braking on the
        # leading foot, propulsion on the trailing one); the pair has no net force or moment.
        between = np.where(double[:, None], foot_cop[:, 1] - foot_cop[:, 0], 1.0)
        between[:, 2] = 0.0
        between = unit(between)
        push = np.where(double, 0.32 * share[:, 0] * share[:, 1] * fz, 0.0)  # <= 0.08 fz
        foot_force[:, 0] += push[:, None] * between
        foot_force[:, 1] -= push[:, None] * between
    foot_free = share * free[:, None]
    return foot_force, foot_cop, foot_free, share, cop


def make_plates(
    cfg: SimulationConfig,
    corners: list[np.ndarray],
    feet_wrench: tuple[np.ndarray, np.ndarray, np.ndarray],
    contact: np.ndarray,
    rotations: np.ndarray,
    origins: np.ndarray,
    body: TrueBody,
    rng_plates: np.random.Generator,
    rng_noise: np.random.Generator,
) -> tuple[list[SimulatedPlate], np.ndarray, int]:
    """Per-plate true wrench, channel signals with noise and offsets, and the completeness flag.

    ``feet_wrench``: per-foot force (n, 2, 3) N, CoP (n, 2, 3) m and free moment (n, 2) N·m, as
    ``distribute`` returns them; ``contact`` (n, 2) bool; ``rotations`` and ``origins`` the
    segment frames (lab). Returns the plates, wrench_complete (n,) and the count of samples
    where a foot on a plate has a sole corner off it.
    """
    foot_force, foot_cop, foot_free = feet_wrench
    assigned = _plate_under_feet(corners, contact, rotations, origins, body)
    complete = np.all(~contact | (assigned >= 0), axis=1)
    straddle = _straddling_samples(corners, assigned, rotations, origins, body)
    plates = []
    treadmill = cfg.scenario.startswith("treadmill")
    up = np.array([0.0, 0.0, 1.0])
    n = len(foot_force)
    for p, cr in enumerate(corners):
        centre = cr.mean(axis=0)
        f = np.zeros((n, 3))
        m = np.zeros((n, 3))
        for k in range(2):
            on = assigned[:, k] == p
            f[on] += foot_force[on, k]
            m[on] += (
                np.cross(foot_cop[on, k] - centre, foot_force[on, k]) + foot_free[on, k, None] * up
            )
        depth = rng_plates.uniform(45.0, 60.0) if treadmill else rng_plates.uniform(36.0, 42.0)
        origin = (
            np.array([rng_plates.uniform(-1.5, 1.5), rng_plates.uniform(-1.5, 1.5), depth]) * 1e-3
        )
        plates.append(
            _plate_channels(cfg, p, cr, origin, f, m, len(corners), rng_plates, rng_noise)
        )
    return plates, complete, straddle


def _plate_under_feet(corners, contact, rotations, origins, body) -> np.ndarray:
    """(n, 2) index of the plate each loaded foot stands on (its sole centre), -1 if none."""
    sole = sole_points(body)
    middle = (sole["heel"] + sole["toe"]) / 2
    standing_on = np.stack(
        [
            origins[:, SEGMENTS.index(f"foot_{side}")]
            + rotate(rotations[:, SEGMENTS.index(f"foot_{side}")], middle)
            for side in "lr"
        ],
        axis=1,
    )
    assigned = np.full((len(contact), 2), -1)
    for p, cr in enumerate(corners):
        assigned[contact & _in_rectangle(standing_on, cr)] = p
    return assigned


def _straddling_samples(corners, assigned, rotations, origins, body) -> int:
    """Samples x sole corners of feet on a plate that lie off it (by more than 2 mm). Feet partly
    on a plate would make the split unphysical; the layouts avoid it, and the count is
    reported."""
    sole = sole_points(body)
    half = body.foot["half_width"]
    straddle = 0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        for x in (sole["heel"][0], sole["toe"][0]):
            for z in (-half, half):
                point = origins[:, s] + rotate(rotations[:, s], np.array([x, sole["heel"][1], z]))
                for p, cr in enumerate(corners):
                    on = assigned[:, k] == p
                    straddle += int(np.count_nonzero(on & ~_in_rectangle(point, cr, 0.002)))
    return straddle


def _plate_channels(cfg, p: int, cr, origin, f, m, count: int, rng_plates, rng_noise):
    """Plate ``p`` (0-based) with corners ``cr`` and sensor ``origin`` carrying the true force
    ``f`` and moment ``m`` about its centre (lab): the channels with noise and offsets (the
    total's noise SD shared over ``count`` plates), in the configured plate type."""
    n = len(f)
    force_sd = cfg.force_noise_n / math.sqrt(count)
    moment_sd = cfg.moment_noise_nm / math.sqrt(count)
    axes = _plate_axes(cr)
    noise = band_noise(rng_noise, n, 6, cfg.noise_low_hz, cfg.noise_high_hz, cfg.analog_rate_hz)
    noise *= np.r_[np.full(3, force_sd), np.full(3, moment_sd)]
    offset = (
        rng_noise.standard_normal(6)
        * np.r_[np.full(3, cfg.force_offset_n), np.full(3, cfg.moment_offset_nm)]
    )
    force_plate = f @ axes + noise[:, :3] + offset[:3]
    moment_centre = m @ axes + noise[:, 3:] + offset[3:]
    moment_sensor = moment_centre + np.cross(force_plate, origin)  # about the sensor origin
    physical = np.column_stack([force_plate, moment_sensor * 1000.0])  # N and N·mm
    labels = tuple(f"{q}{p + 1}" for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
    if cfg.plate_type == 4:
        sensitivity = np.array([500.0, 500.0, 1000.0, 2.0e5, 2.0e5, 1.0e5])  # N/V, N·mm/V
        crosstalk = rng_plates.uniform(-0.015, 0.015, (6, 6))
        np.fill_diagonal(crosstalk, 0.0)
        calibration = sensitivity[:, None] * (np.eye(6) + crosstalk)
        signals = np.linalg.solve(calibration, physical.T).T
        units = ("V",) * 6
        scale = np.full(6, 10.0 / 32768.0)  # a +-10 V, 16-bit converter
    else:
        calibration = None
        signals = physical
        units = ("N", "N", "N", "Nmm", "Nmm", "Nmm")
        scale = np.ones(6)
    return SimulatedPlate(
        index=p + 1,
        type=cfg.plate_type,
        corners=cr,
        origin=origin,
        calibration=calibration,
        channel_labels=labels,
        channel_units=units,
        channel_scale=scale,
        signals=signals,
        force=f,
        moment=m,
    )
