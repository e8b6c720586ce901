"""Unit tests of the simulator modules' public functions (comfusion.sim.*), one group per module;
whole trials are tested in test_simulate.py."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from comfusion._shared.constants import GRAVITY
from comfusion.errors import ComfusionError
from comfusion.sim import MARKERS, SEGMENTS, SimulationConfig
from comfusion.sim.calibration import calibrated_design, scenario_design
from comfusion.sim.dynamics import contact_wrench, segment_dynamics
from comfusion.sim.feet import foot_rotation
from comfusion.sim.geometry import (
    axis_rotation,
    cross,
    facing,
    heading_vector,
    rotate,
    unit,
    unskew,
)
from comfusion.sim.markers import bone_markers, measured_markers
from comfusion.sim.motion import gait_angles
from comfusion.sim.plates import make_plates, plate_layout
from comfusion.sim.pose import pose
from comfusion.sim.protocols import PROTOCOLS, protocol_markers, protocol_sites
from comfusion.sim.running import running_design
from comfusion.sim.signals import (
    PAD,
    PeriodicSeries,
    band_noise,
    bump,
    early_bump,
    late_bump,
    periodic_first_difference,
    quintic,
    skewed_bump,
    smoothstep,
)
from comfusion.sim.standing import standing_design
from comfusion.sim.truebody import build_body, side_sign, sole_points
from comfusion.sim.walking import walking_design

QUIET = {
    "marker_noise_m": 0.0,
    "soft_tissue": False,
    "force_noise_n": 0.0,
    "moment_noise_nm": 0.0,
    "force_offset_n": 0.0,
    "moment_offset_nm": 0.0,
}


def _body(**changes):
    cfg = SimulationConfig(**changes).resolved()
    return cfg, build_body(cfg, np.random.default_rng(0))


def _numerical_derivative(f, t, h=1e-5):
    return (f(t + h) - f(t - h)) / (2 * h)


# geometry ------------------------------------------------------------------------------------


def test_geometry_rotations_cross_and_upright_frame():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-3, 3, 5)
    for axis in range(3):
        r = axis_rotation(axis, angles)
        assert r.shape == (5, 3, 3)
        assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-14)
        assert np.allclose(np.linalg.det(r), 1.0)
        assert np.allclose(r[:, axis, axis], 1.0)
    a, b = rng.standard_normal((2, 4, 3))
    assert np.allclose(cross(a, b), np.cross(a, b))
    turns = axis_rotation(2, angles[:4])
    assert np.allclose(rotate(turns, a), np.einsum("nij,nj->ni", turns, a))
    skew = np.array([[0, -a[0, 2], a[0, 1]], [a[0, 2], 0, -a[0, 0]], [-a[0, 1], a[0, 0], 0]])
    assert np.allclose(unskew(skew), a[0])
    assert np.allclose(np.linalg.norm(unit(a), axis=1), 1.0)
    # An upright segment facing +x: SCS X forward -> lab x, Y up -> lab z, Z right -> lab -y.
    assert np.allclose(facing(0.0), [[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.allclose(facing(math.pi / 2) @ [1.0, 0, 0], [0, 1, 0], atol=1e-15)
    assert np.allclose(heading_vector(0.4), facing(0.4) @ [1.0, 0, 0])


# signals -------------------------------------------------------------------------------------


def test_signals_blends_and_bumps_have_their_ends_and_peaks():
    x = np.linspace(0, 1, 1001)
    assert smoothstep(np.array([0.0]))[0] == 0.0 and smoothstep(np.array([1.0]))[0] == 1.0
    assert np.all(np.diff(smoothstep(x)) >= 0)
    for f, top in ((bump, 0.5), (late_bump, 10 / 13), (early_bump, 1 / 3)):
        values = f(x)
        assert values[0] == 0 and abs(values[-1]) < 1e-15
        assert abs(f(np.array([top]))[0] - 1.0) < 1e-12
    assert abs(skewed_bump(np.array([3 / 13]), 3, 10)[0] - 1.0) < 1e-12
    path = quintic(np.array([0.0, 1.0]), np.array([1.0, 2.0]), 0.0, np.array([3.0, 5.0]), 0.0)
    assert np.allclose(path, [[1.0, 2.0], [3.0, 5.0]])


def test_signals_periodic_series_and_difference_differentiate_a_sine():
    period, m = 0.8, 64
    t = np.arange(m) * period / m
    w = 2 * np.pi / period
    series = PeriodicSeries(0.0, period, np.sin(w * t)[:, None])
    probe = np.array([0.1, 0.37, 1.9])
    value, first, second = series(probe)
    assert np.allclose(value[:, 0], np.sin(w * probe), atol=1e-9)
    assert np.allclose(first[:, 0], w * np.cos(w * probe), atol=1e-7)
    assert np.allclose(second[:, 0], -(w**2) * np.sin(w * probe), atol=1e-5)
    difference = periodic_first_difference(m, period / m) @ np.sin(w * t)
    assert np.allclose(difference, w * np.cos(w * t), rtol=0, atol=1e-6 * w)


def test_signals_band_noise_has_unit_sd_in_its_band():
    noise = band_noise(np.random.default_rng(2), 4000, 2, 5.0, 50.0, 1000.0)
    assert noise.shape == (4000, 2)
    assert np.allclose(noise.std(axis=0), 1.0)
    spectrum = np.abs(np.fft.rfft(noise[:, 0])) ** 2
    f = np.fft.rfftfreq(4000, 1e-3)
    inside = spectrum[(f > 8) & (f < 40)].mean()
    assert spectrum[f < 1].mean() < 0.01 * inside and spectrum[f > 150].mean() < 0.01 * inside


# truebody and feet ---------------------------------------------------------------------------


def test_truebody_sole_and_sides():
    _, body = _body()
    sole = sole_points(body)
    assert sole["heel"][0] < 0 < sole["pivot"][0] < sole["toe"][0]
    assert sole["length"] == pytest.approx(sole["toe"][0] - sole["heel"][0])
    assert np.allclose(sole["heel"][1], -body.foot["ankle_height"])
    assert side_sign("r") == 1.0 and side_sign("l") == -1.0


def test_feet_rotation_pitches_the_toe_up():
    yaw = 0.3
    assert np.allclose(foot_rotation(yaw, 0.0), facing(yaw))
    toe_up = foot_rotation(yaw, 0.2) @ np.array([1.0, 0.0, 0.0])  # the foot's X axis, lab
    assert toe_up[2] == pytest.approx(math.sin(0.2))


# motion and the scenario designs -------------------------------------------------------------


@pytest.mark.parametrize("kind", ["walk", "run", "stand"])
def test_motion_gait_angles_cover_every_joint(kind):
    angles = gait_angles(kind, 1.1, 0.2, 1.0, np.random.default_rng(3))
    t = np.linspace(0, 3, 50)
    a = angles(t)
    joints = {"pelvis_yaw", "pelvis_roll", "pelvis_tilt", "torso_axial", "torso_lateral"}
    joints |= {"torso_flex", "head_yaw", "head_roll", "head_nod"}
    for side in "lr":
        joints |= {f"{j}_{side}" for j in ("shoulder_flex", "shoulder_abd", "elbow", "wrist")}
        joints.add(f"pronation_{side}")
    assert set(a) == joints and all(v.shape == t.shape for v in a.values())
    if kind == "run":  # periodic with the stride (the momentum design needs it)
        later = angles(t + 1.1)
        assert all(np.allclose(a[k], later[k]) for k in a)
    still = gait_angles(kind, 1.1, 0.2, 0.0, np.random.default_rng(3))(t)
    assert np.ptp(still["elbow_l"]) == 0.0  # gesticulation 0: the arms hang still


def _com_is_consistent(design, t):
    c, cd, cdd = design.com(t)
    assert np.allclose(cd, _numerical_derivative(lambda x: design.com(x)[0], t), atol=1e-6)
    assert np.allclose(cdd, _numerical_derivative(lambda x: design.com(x)[1], t), atol=1e-4)
    return c, cd, cdd


def test_standing_design_keeps_both_feet_down():
    cfg, body = _body(scenario="standing")
    design = standing_design(cfg, body, -1.0, 5.0, 0.95, np.random.default_rng(4))
    assert len(design.contacts) == 2
    assert all(c.t_on < -1.0 and c.t_off > 5.0 for c in design.contacts)
    c, _, _ = _com_is_consistent(design, np.linspace(0, 4, 30))
    assert np.all(np.abs(c[:, 2] - 0.95) < 0.005)


def test_walking_design_advances_at_the_speed():
    cfg, body = _body(scenario="overground-walk")
    design = walking_design(cfg, body, -1.0, 5.0, 0.9, np.random.default_rng(5))
    t = np.linspace(0, 4, 200)
    c, _, _ = _com_is_consistent(design, t)
    stride = 2 / cfg.step_frequency_hz
    assert design.stride_s == pytest.approx(stride)
    shifted = design.com(t + stride)[0]
    assert np.allclose(shifted[:, 0] - c[:, 0], cfg.speed_m_s * stride, atol=1e-9)
    feet = [c.foot for c in design.contacts]
    assert all(a != b for a, b in itertools.pairwise(feet))  # alternating


def test_running_design_flight_is_ballistic_and_stance_carries_the_weight():
    cfg, body = _body(scenario="treadmill-run")
    design = running_design(cfg, body, -1.0, 3.0, 0.95, np.random.default_rng(6))
    t = design.phase_s + np.arange(4000) * design.stride_s / 4000
    _, cd, cdd = design.com(t)
    flight = design.load_shape(t) == 0
    assert flight.any() and np.allclose(cdd[flight], [0.0, 0.0, -GRAVITY], atol=1e-9)
    assert abs(cdd[:, 2].mean()) < 1e-3  # the pulses carry the body weight over a stride
    assert cd[:, 0].mean() == pytest.approx(cfg.speed_m_s, abs=1e-3)


# calibration and pose ------------------------------------------------------------------------


def test_calibration_same_seed_same_design_and_reach_on_target():
    cfg, body = _body(scenario="standing", duration_s=2.0)
    seed = np.random.SeedSequence(7)
    a = scenario_design(cfg, body, -1.5, 2.5, 0.9, seed)
    b = scenario_design(cfg, body, -1.5, 2.5, 0.9, seed)
    t = np.linspace(0, 2, 11)
    assert np.array_equal(a.com(t)[0], b.com(t)[0])
    design = calibrated_design(cfg, body, seed, -1.5, 2.5)
    reach = pose(design, body, np.arange(-1.5, 2.5, 1 / 25.0), strict=False)["reach"]
    assert reach.max() == pytest.approx(0.998, abs=2e-4)


def test_pose_puts_the_com_on_the_design():
    cfg, body = _body(scenario="treadmill-walk")
    design = scenario_design(cfg, body, -1.0, 2.0, 0.9, np.random.SeedSequence(8))
    t = np.linspace(0, 1, 21)
    posed = pose(design, body, t)
    com_local = np.array([s.com_scs_m for s in body.segments])
    points = posed["O"] + np.einsum("nsij,sj->nsi", posed["R"], com_local)
    com = np.einsum("s,nsi->ni", body.masses, points) / body.masses.sum()
    assert np.allclose(com, design.com(t)[0], atol=1e-9)
    assert posed["R"].shape == (21, len(SEGMENTS), 3, 3)


# dynamics ------------------------------------------------------------------------------------


def test_dynamics_of_a_rigid_translation_and_the_static_wrench():
    _, body = _body()
    n, h = 20, 1e-3
    t = np.arange(-PAD, n + PAD) * h
    R = np.broadcast_to(np.eye(3), (len(t), len(SEGMENTS), 3, 3)).copy()
    O = np.zeros((len(t), len(SEGMENTS), 3)) + np.outer(t, [1.2, 0.0, 0.0])[:, None, :]
    com_local = np.array([s.com_scs_m for s in body.segments])
    c = (body.masses @ com_local) / body.masses.sum() + np.outer(t[PAD:-PAD], [1.2, 0, 0])
    cd = np.tile([1.2, 0.0, 0.0], (n, 1))
    L, L_dot, inertia, seg_com = segment_dynamics(R, O, body, h, c, cd, np.zeros((n, 3)))
    assert np.allclose(L, 0.0, atol=1e-9) and np.allclose(L_dot, 0.0, atol=1e-6)
    assert np.allclose(inertia, inertia.swapaxes(1, 2)) and seg_com.shape == (n, len(SEGMENTS), 3)
    c = np.array([[0.1, 0.2, 0.9], [0.0, 0.0, 1.0]])
    force, moment = contact_wrench(
        70.0, c, np.zeros((2, 3)), np.zeros((2, 3)), np.array([0, 1.0]) > 0
    )
    assert np.allclose(force[0], [0, 0, 70 * GRAVITY]) and np.allclose(force[1], 0.0)
    assert np.allclose(moment[0], np.cross(c[0], force[0])) and np.allclose(moment[1], 0.0)


# plates and markers --------------------------------------------------------------------------


def test_plates_carry_the_feet_wrench():
    cfg, body = _body(scenario="standing", **QUIET)
    design = scenario_design(cfg, body, -1.0, 2.0, 0.9, np.random.SeedSequence(10))
    t = np.arange(0, 0.5, 0.001)
    posed = pose(design, body, t)
    corners = plate_layout(cfg, design, body)
    assert len(corners) == 2
    n = len(t)
    foot_force = np.zeros((n, 2, 3))
    foot_force[:, :, 2] = 350.0
    foot_force[:, 0, 0] = 10.0
    foot_cop = np.stack([posed["feet"][side]["cop"] for side in "lr"], axis=1)
    contact = np.ones((n, 2), dtype=bool)
    rng = np.random.default_rng(11)
    plates, complete, straddle = make_plates(
        cfg, corners, (foot_force, foot_cop, np.zeros((n, 2))), contact, posed["R"], posed["O"],
        body, rng, rng,
    )  # fmt: skip
    assert complete.all() and straddle == 0
    assert np.allclose(sum(p.force for p in plates), foot_force.sum(axis=1))
    for plate in plates:  # the reaction in the plate's z-down axes: Fz negative under load
        assert plate.type == 2 and np.all(plate.signals[:, 2] < 0)
        assert np.allclose(plate.signals[:, :3], plate.force @ plate.axes)


def test_plates_overground_layout_lies_under_separate_steps():
    cfg, body = _body(scenario="overground-walk", duration_s=6.0, n_plates=4)
    design = scenario_design(cfg, body, -1.5, 6.5, 0.9, np.random.SeedSequence(12))
    corners = plate_layout(cfg, design, body)
    assert len(corners) == 4
    spans = sorted((cr[:, 0].min(), cr[:, 0].max()) for cr in corners)
    assert all(a[1] < b[0] for a, b in itertools.pairwise(spans))  # no overlap


def test_markers_on_the_bone_and_as_measured():
    cfg, body = _body(scenario="standing", gaps=3)
    design = scenario_design(cfg, body, -1.0, 2.0, 0.9, np.random.SeedSequence(9))
    posed = pose(design, body, np.arange(0, 1.0, 0.01))
    clean, joints = bone_markers(body, posed["R"], posed["O"])
    assert clean.shape == (100, 36, 3) and joints.shape[0] == 100
    pelvis = SEGMENTS.index("pelvis")
    assert np.allclose(joints[:, 0], posed["O"][:, pelvis])  # LJC is the pelvis origin
    quiet = SimulationConfig(scenario="standing", gaps=0, **QUIET).resolved()
    rngs = [np.random.default_rng(k) for k in range(3)]
    assert np.array_equal(measured_markers(quiet, body, clean, posed["R"], *rngs), clean)
    noisy = measured_markers(cfg, body, clean, posed["R"], *rngs)
    assert np.isnan(noisy).any() and not np.isnan(clean).any()


# protocols -----------------------------------------------------------------------------------


def test_protocol_sites_sit_where_their_anatomy_says():
    cfg, body = _body(scenario="standing", landmark_sd_m=0.0)
    sites = protocol_sites(cfg, body, np.random.default_rng(0))
    r = cfg.marker_diameter_m / 2
    for side in "lr":
        s = side.upper()
        kjc = body.sites[f"KJC_{side}"][1]
        lateral, medial = body.sites[f"{s}KNE"][1], sites[f"{s}KNM"][1]
        np.testing.assert_allclose((lateral + medial) / 2, kjc, atol=1e-12)  # epicondyles
        measured = body.measurements[f"{s}KneeWidth"] + 2 * r  # with the caliper's error
        assert np.linalg.norm(lateral - medial) == pytest.approx(measured, abs=0.005)
        ajc = body.sites[f"AJC_{side}"][1]
        np.testing.assert_allclose((body.sites[f"{s}ANK"][1] + sites[f"{s}ANM"][1]) / 2, ajc)
        heads = (sites[f"{s}MT1"][1] + sites[f"{s}MT5"][1]) / 2
        np.testing.assert_allclose(heads, body.sites[f"MIDMH15_{side}"][1], atol=1e-12)
        hand = (sites[f"{s}MH2"][1] + sites[f"{s}MH5"][1]) / 2
        np.testing.assert_allclose(hand, body.sites[f"MIDMH25_{side}"][1], atol=1e-12)
        # The medial markers lie on the medial side (the SCS's Z points right on both sides).
        assert side_sign(side) * (lateral - medial)[2] > 0
    c7, t10 = body.sites["C7"][1], body.sites["T10"][1]
    assert np.linalg.norm(sites["T8"][1] - c7) < np.linalg.norm(t10 - c7)


def test_protocol_markers_and_their_labels():
    assert protocol_markers("plugin-gait") == tuple((m, m) for m in MARKERS)
    for name in PROTOCOLS:
        labels = [label for label, _ in protocol_markers(name)]
        duplicates = {x for x in labels if labels.count(x) > 1}
        # Only Motion Analysis repeats a label: the medial knee and ankle markers.
        assert duplicates == ({"LKNE", "RKNE", "LANK", "RANK"} if name == "helen-hayes" else set())
    with pytest.raises(ComfusionError, match="unknown protocol 'vicon'"):
        SimulationConfig(protocol="vicon").resolved()
