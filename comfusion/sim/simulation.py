"""A simulated trial (:class:`Simulation`) and :func:`simulate`, which makes one: the seeded
streams, then body -> calibrated design -> pose -> dynamics -> wrench -> plates and markers,
and the diagnostics that show the trial is physical.

Seeding: ``SeedSequence(config.seed)`` is spawned into independent streams for the body, the
markers' noise, the soft-tissue artefact, the gaps, the plates' noise, the plates' geometry and
the motion design, so that changing one setting leaves the other draws alone and the same seed
gives byte-identical files.

Units: SI in the lab frame (x forward, y left, z up, the floor at z = 0, gravity (0, 0, -g)).
Analog-rate arrays have one row per analog sample (j at t = j / analog rate), point-rate arrays
one per point frame. Imports: ``calibration``, ``config``, ``dynamics``, ``geometry``,
``markers``, ``motion``, ``plates``, ``pose``, ``protocols``, ``signals`` and ``truebody`` of the
simulator (not ``write``), ``comfusion._shared``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._shared.arrays import runs
from .._shared.constants import GRAVITY
from ..errors import ComfusionError
from .calibration import calibrated_design
from .config import SimulationConfig
from .dynamics import contact_wrench, segment_dynamics
from .geometry import rotate
from .markers import bone_markers, measured_markers
from .motion import Design
from .plates import SimulatedPlate, distribute, make_plates, plate_layout
from .pose import pose
from .protocols import protocol_markers, protocol_sites
from .signals import PAD
from .truebody import JOINT_CENTRES, SEGMENTS, TrueBody, build_body, sole_points

__all__ = ["Simulation", "simulate"]


@dataclass(frozen=True)
class Simulation:
    """A simulated trial: what the C3D file holds, and the truth behind it (SI, lab frame).

    Analog-rate arrays have ``n_analog`` rows (sample j at t = j / analog rate); point-rate arrays
    ``n_frames`` rows (frame i at t = i / point rate = analog sample i x ratio).

    * markers (n_frames, M, 3), one per ``marker_labels`` (the protocol's; 36 for Plug-in Gait):
      as measured (noise, soft tissue, NaN gaps); markers_clean: on
      the bone, no noise or gaps. joint_centres (n_frames, J, 3), segment_com (n_frames, S, 3),
      segment_rotation (n_frames, S, 3, 3): the truth.
    * com, com_velocity, com_acceleration (n_analog, 3): m, m/s, m/s²; angular_momentum about
      the CoM (kg·m²/s) and its rate (N·m); force (N, on the subject) and moment (N·m, about the
      lab origin) of the total contact wrench; cop (m, NaN without contact).
    * foot_force, foot_cop (n_analog, 2, 3) and foot_free_moment (n_analog, 2) per foot
      (left, right); contact (n_analog, 2) bool: the foot carries load; wrench_complete
      (n_analog,) bool: every loaded foot stands on a plate.
    """

    config: SimulationConfig
    body: TrueBody
    marker_labels: tuple[str, ...]
    markers: np.ndarray
    markers_clean: np.ndarray
    joint_centre_labels: tuple[str, ...]
    joint_centres: np.ndarray
    segment_com: np.ndarray
    segment_rotation: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray
    angular_momentum_rate: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    foot_force: np.ndarray
    foot_cop: np.ndarray
    foot_free_moment: np.ndarray
    contact: np.ndarray
    wrench_complete: np.ndarray
    plates: tuple[SimulatedPlate, ...]
    events: tuple[tuple[str, str, float], ...]  # (label, context, time s), e.g. Foot Strike, Left
    processing: dict[str, float]  # PROCESSING values written (SI); empty when omitted
    diagnostics: dict[str, Any]

    @property
    def ratio(self) -> int:
        """Analog samples per point frame."""
        return round(self.config.analog_rate_hz / self.config.point_rate_hz)

    @property
    def n_frames(self) -> int:
        return self.markers.shape[0]

    @property
    def point_time_s(self) -> np.ndarray:
        """(n_frames,) s."""
        return np.arange(self.n_frames) / self.config.point_rate_hz

    @property
    def analog_time_s(self) -> np.ndarray:
        """(n_analog,) s."""
        return np.arange(len(self.force)) / self.config.analog_rate_hz

    def at_frames(self, analog: np.ndarray) -> np.ndarray:
        """An analog-rate array sampled at the point frames (no filtering: the instants)."""
        return analog[:: self.ratio][: self.n_frames]


@dataclass
class _TrueMotion:
    """The true motion at the analog samples, lab frame: times (n,) s, CoM and its derivatives
    (n, 3), L and L_dot (n, 3), segment CoMs (n, S, 3), frames (n, S, 3, 3), origins (n, S, 3),
    and per foot (``"l"``, ``"r"``) its contact index, CoP reference and load share."""

    t: np.ndarray
    c: np.ndarray
    cd: np.ndarray
    cdd: np.ndarray
    L: np.ndarray
    L_dot: np.ndarray
    seg_com: np.ndarray
    rotations: np.ndarray
    origins: np.ndarray
    feet: dict[str, dict[str, np.ndarray]]


def simulate(config: SimulationConfig | None = None) -> Simulation:
    """Simulate a trial (see ``comfusion.sim`` for the model); seeded by ``config.seed``.

    Raises ComfusionError for an invalid config.
    """
    cfg = (config or SimulationConfig()).resolved()
    streams = np.random.SeedSequence(cfg.seed).spawn(8)
    rng_body, rng_markers, rng_sta, rng_gaps, rng_noise, rng_plates = (
        np.random.default_rng(s) for s in streams[:6]
    )
    body = build_body(cfg, rng_body)
    ratio = round(cfg.analog_rate_hz / cfg.point_rate_hz)
    n_frames = max(2, round(cfg.duration_s * cfg.point_rate_hz))
    n_analog = n_frames * ratio
    span = (-1.5, n_analog * (1.0 / cfg.analog_rate_hz) + 0.5)
    design = calibrated_design(cfg, body, streams[6], *span)
    truth, max_extension = _true_motion(cfg, body, design, n_analog)
    diagnostics: dict[str, Any] = {"max_leg_extension": max_extension}
    if cfg.scenario == "treadmill-run":
        diagnostics["momentum_design"] = dict(design.momentum)
    force, moment = _wrench(cfg, design, truth, diagnostics)
    foot_force, foot_cop, foot_free, share, cop = distribute(cfg, force, moment, truth.feet)
    contact = share > 0
    corners = plate_layout(cfg, design, body)
    plates, complete, straddle = make_plates(
        cfg, corners, (foot_force, foot_cop, foot_free), contact, truth.rotations,
        truth.origins, body, rng_plates, rng_noise,
    )  # fmt: skip
    diagnostics["straddling_samples"] = float(straddle)
    if straddle and cfg.scenario.startswith("treadmill") and len(corners) == 2:
        raise ComfusionError(
            f"the feet straddle the split of the two treadmill belts (step width "
            f"{cfg.step_width_m:g} m); use a wider step_width_m or n_plates=1"
        )
    frames = truth.rotations[::ratio]
    labels, sites, placed = _protocol(cfg, body, streams[7])
    markers_clean, joint_centres = bone_markers(body, frames, truth.origins[::ratio], sites, placed)
    segments = [sites[site][0] for site in placed]
    markers = measured_markers(
        cfg, body, markers_clean, frames, rng_markers, rng_sta, rng_gaps, segments
    )
    diagnostics.update(_diagnostics(cfg, body, design, truth, foot_force, foot_cop, contact, force))
    return Simulation(
        config=cfg,
        body=body,
        marker_labels=labels,
        markers=markers,
        markers_clean=markers_clean,
        joint_centre_labels=JOINT_CENTRES,
        joint_centres=joint_centres,
        segment_com=truth.seg_com[::ratio],
        segment_rotation=frames,
        com=truth.c,
        com_velocity=truth.cd,
        com_acceleration=truth.cdd,
        angular_momentum=truth.L,
        angular_momentum_rate=truth.L_dot,
        force=force,
        moment=moment,
        cop=cop,
        foot_force=foot_force,
        foot_cop=foot_cop,
        foot_free_moment=foot_free,
        contact=contact,
        wrench_complete=complete,
        plates=tuple(plates),
        events=_events(design, cfg),
        processing=dict(body.measurements) if cfg.write_processing else {},
        diagnostics=diagnostics,
    )


def _protocol(cfg, body: TrueBody, seed: np.random.SeedSequence):
    """The labels the protocol writes, the sites they sit at and each marker's site name (the
    Plug-in Gait default draws nothing: its markers are the body's own)."""
    markers = protocol_markers(cfg.protocol)
    sites = dict(body.sites)
    if cfg.protocol != "plugin-gait":
        sites.update(protocol_sites(cfg, body, np.random.default_rng(seed)))
    return tuple(label for label, _ in markers), sites, [site for _, site in markers]


def _true_motion(cfg, body, design: Design, n_analog: int) -> tuple[_TrueMotion, float]:
    """The design posed at the analog samples, its dynamics, moved from the walkway to the lab
    frame (the treadmill belt frame moves at -belt_speed along x); and the largest leg
    extension."""
    h = 1.0 / cfg.analog_rate_hz
    # Padded sample grid: the 8th-order differences need PAD samples on each side.
    t_pad = np.arange(-PAD, n_analog + PAD) * h
    posed = pose(design, body, t_pad)
    c_ext, cd_ext, cdd_ext = design.com(t_pad)
    R, O = posed["R"], posed["O"]
    t = t_pad[PAD:-PAD]
    c, cd, cdd = (x[PAD:-PAD] for x in (c_ext, cd_ext, cdd_ext))
    L, L_dot, _, seg_com = segment_dynamics(R, O, body, h, c, cd, cdd)
    feet = {side: {k: v[PAD:-PAD] for k, v in posed["feet"][side].items()} for side in "lr"}
    # Walkway -> lab: the treadmill belt frame moves at -belt_speed along x.
    shift = design.lab_shift[None, :] - np.outer(t, [design.belt_speed, 0.0, 0.0])
    for side in "lr":
        feet[side]["cop"] = feet[side]["cop"] + shift
    truth = _TrueMotion(
        t=t,
        c=c + shift,
        cd=cd - np.array([design.belt_speed, 0.0, 0.0]),
        cdd=cdd,
        L=L,
        L_dot=L_dot,
        seg_com=seg_com + shift[:, None, :],
        rotations=R[PAD:-PAD],
        origins=O[PAD:-PAD] + shift[:, None, :],
        feet=feet,
    )
    return truth, float(posed["reach"].max())


def _wrench(cfg, design: Design, truth: _TrueMotion, diagnostics: dict) -> tuple:
    """The total contact force and moment (n, 3) of the true motion. Running: exactly ballistic
    in flight (c_dd = -g, zero wrench, L_dot = 0, set in ``truth``)."""
    flight = None
    if cfg.scenario == "treadmill-run":  # exactly ballistic in flight, exactly zero force
        flight = design.load_shape(truth.t) == 0
        truth.cdd[flight] = [0.0, 0.0, -GRAVITY]
    force, moment = contact_wrench(cfg.body_mass_kg, truth.c, truth.cdd, truth.L_dot, flight)
    if flight is not None:
        # Zero by construction in flight (the momentum design holds L constant there); the
        # finite differences of the segment motion deviate by a few N·m at most, next to
        # touch-down and toe-off.
        diagnostics["flight_max_abs_L_dot_fd_nm"] = float(np.abs(truth.L_dot[flight]).max())
        truth.L_dot[flight] = 0.0
    return force, moment


def _events(design: Design, cfg) -> tuple[tuple[str, str, float], ...]:
    """Foot strikes and foot offs within the trial, (label, context, time s), in time order."""
    if cfg.scenario == "standing":
        return ()
    events = []
    for c in design.contacts:
        context = "Left" if c.foot == 0 else "Right"
        for label, time in (("Foot Strike", c.t_on), ("Foot Off", c.t_off)):
            if 0.0 <= time < cfg.duration_s:
                events.append((label, context, round(float(time), 6)))
    return tuple(sorted(events, key=lambda e: (e[2], e[1], e[0])))


def _diagnostics(cfg, body, design, truth: _TrueMotion, foot_force, foot_cop, contact, force):
    """Numbers showing that the trial is physical, and the bias a table-based model starts with."""
    rotations, origins = truth.rotations, truth.origins
    out: dict[str, Any] = _table_com_bias(cfg, body, rotations, origins, truth.c)
    out.update(_foot_loading(cfg, body, rotations, origins, foot_force, foot_cop, contact))
    out.update(_sole_heights(body, rotations, origins))
    out["stance_slip_max_m"] = _stance_slip(body, design, rotations, origins, contact, cfg)
    out["peak_angular_momentum_kg_m2_s"] = float(np.linalg.norm(truth.L, axis=1).max())
    flight = ~contact.any(axis=1)
    out["flight_fraction"] = float(flight.mean())
    if np.any(flight):
        out["flight_max_abs_L_dot_nm"] = float(np.abs(truth.L_dot[flight]).max())
        out["flight_max_abs_force_n"] = float(np.abs(force[flight]).max())
    out["notes"] = list(design.notes)
    return out


def _table_com_bias(cfg, body, rotations, origins, com) -> dict[str, Any]:
    """Mean and RMS (m, per axis) of the table-based CoM minus the true CoM at the frames."""
    ratio = round(cfg.analog_rate_hz / cfg.point_rate_hz)
    table_mass = np.array([s.table_mass_kg for s in body.segments])
    table_com = np.array([s.table_com_scs_m for s in body.segments])
    points = origins[::ratio] + np.einsum("nsij,sj->nsi", rotations[::ratio], table_com)
    nominal = np.einsum("s,nsi->ni", table_mass, points) / table_mass.sum()
    bias = nominal - com[::ratio]
    return {
        "table_com_bias_mean_m": [float(v) for v in bias.mean(axis=0)],
        "table_com_bias_rms_m": [float(v) for v in np.sqrt((bias**2).mean(axis=0))],
    }


def _foot_loading(cfg, body, rotations, origins, foot_force, foot_cop, contact) -> dict:
    """How far each loaded foot's CoP leaves its sole outline (m), and the largest friction
    ratio |f_horizontal| / f_z, where the foot carries more than 0.2 body weights."""
    sole = sole_points(body)
    weight = cfg.body_mass_kg * GRAVITY
    worst = 0.0
    ratio_max = 0.0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        loaded = contact[:, k] & (foot_force[:, k, 2] > 0.2 * weight)  # CoP is meaningful
        if not np.any(loaded):
            continue
        local = np.einsum(
            "nji,nj->ni", rotations[loaded, s], foot_cop[loaded, k] - origins[loaded, s]
        )
        x_out = np.maximum(sole["heel"][0] - local[:, 0], local[:, 0] - sole["toe"][0])
        z_out = np.abs(local[:, 2]) - body.foot["half_width"]
        worst = max(worst, float(np.max(np.maximum(np.maximum(x_out, z_out), 0.0))))
        shear = np.linalg.norm(foot_force[loaded, k, :2], axis=1) / foot_force[loaded, k, 2]
        ratio_max = max(ratio_max, float(shear.max()))
    return {"foot_cop_outside_sole_max_m": worst, "friction_ratio_max": ratio_max}


def _sole_heights(body, rotations, origins) -> dict[str, float]:
    """Lowest sole point (heel, metatarsal heads; both edges) of either foot over the trial (no
    floor penetration), and the lowest toe tip (a rigid walking foot rolling over the metatarsal
    heads dips them into the floor; a running foot rolls over them), m."""
    sole = sole_points(body)
    lowest = np.inf
    for side in "lr":
        s = SEGMENTS.index(f"foot_{side}")
        for point in (sole["heel"], sole["pivot"]):
            for z in (-body.foot["half_width"], body.foot["half_width"]):
                p = origins[:, s] + rotate(rotations[:, s], point + np.array([0, 0, z]))
                lowest = min(lowest, float(p[:, 2].min()))
    toe = min(
        float(
            (origins[:, s] + rotate(rotations[:, s], sole["toe"] + np.array([0, 0, z])))[:, 2].min()
        )
        for s in (SEGMENTS.index("foot_l"), SEGMENTS.index("foot_r"))
        for z in (-body.foot["half_width"], body.foot["half_width"])
    )
    return {"lowest_sole_point_m": lowest, "lowest_toe_tip_m": toe}


def _stance_slip(body, design, rotations, origins, contact, cfg) -> float:
    """Largest horizontal travel (m) of a sole point (heel, metatarsal heads, toe tip; both
    edges) over the belt or floor while it touches the floor (within 1 mm) during one contact.
    Walking includes its designed heel slide just after heel strike."""
    sole = sole_points(body)
    t = np.arange(len(origins)) / cfg.analog_rate_hz
    worst = 0.0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        for start, stop in runs(contact[:, k]):
            for name in ("heel", "pivot", "toe"):
                for z in (-body.foot["half_width"], body.foot["half_width"]):
                    p = origins[start:stop, s] + rotate(
                        rotations[start:stop, s], sole[name] + np.array([0.0, 0.0, z])
                    )
                    on = p[:, 2] < 1e-3
                    if np.count_nonzero(on) > 1:
                        ground = p[on, :2] + np.outer(t[start:stop][on], [design.belt_speed, 0])
                        worst = max(worst, float(np.ptp(ground, axis=0).max()))
    return worst
