"""Tests for comfusion.sim (simulate and write_simulation, and the modules' helpers): the
synthetic body, the physics of the truth (eq. 3-6), the wrench split over feet and plates, the
files and their round trip through the project's reader and through ezc3d."""

from __future__ import annotations

import csv
import itertools
import json
import math
import warnings

import ezc3d
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion._shared.constants import GRAVITY
from comfusion.body.tables import load_table
from comfusion.errors import ComfusionError
from comfusion.io import read_trial
from comfusion.plates import plate_wrench, total_wrench
from comfusion.sim import MARKERS, SEGMENTS, SimulationConfig, simulate, write_simulation
from comfusion.sim.feet import Contact, foot_states, roll_ramp, stance_end
from comfusion.sim.plates import distribute
from comfusion.sim.signals import FourierSeries, differentiate, quintic_c2
from comfusion.sim.truebody import TABLE_ROW, build_body, neutral_pelvis_height, sole_points

UP = np.array([0.0, 0.0, 1.0])
QUIET = {  # no measurement error of any kind: geometry tests
    "marker_noise_m": 0.0,
    "soft_tissue": False,
    "landmark_sd_m": 0.0,
    "measurement_sd_m": 0.0,
    "force_noise_n": 0.0,
    "moment_noise_nm": 0.0,
    "force_offset_n": 0.0,
    "moment_offset_nm": 0.0,
}


@pytest.fixture(scope="module")
def walk():
    return simulate(SimulationConfig(scenario="treadmill-walk", duration_s=2.0, seed=3, gaps=3))


@pytest.fixture(scope="module")
def run():
    return simulate(SimulationConfig(scenario="treadmill-run", duration_s=2.0, seed=4))


@pytest.fixture(scope="module")
def split_run():
    """Running on a split-belt treadmill: each foot on its own plate."""
    return simulate(SimulationConfig(scenario="treadmill-run", duration_s=1.0, seed=2, n_plates=2))


@pytest.fixture(scope="module")
def overground():
    config = SimulationConfig(scenario="overground-walk", duration_s=4.5, seed=5, plate_type=4)
    return simulate(config)


@pytest.fixture(scope="module")
def quiet_walk():
    return simulate(SimulationConfig(scenario="treadmill-walk", duration_s=1.5, seed=6, **QUIET))


@pytest.fixture(scope="module")
def standing():
    config = SimulationConfig(scenario="standing", duration_s=2.0, seed=7, n_plates=1)
    return simulate(config)


def all_sims(request):
    return [request.getfixturevalue(n) for n in ("walk", "run", "overground", "standing")]


# ----------------------------------------------------------------------------------------------
# Config


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"scenario": "jogging"}, "unknown scenario"),
        ({"analog_rate_hz": 1050.0}, "whole multiple"),
        ({"plate_type": 3}, "plate_type"),
        ({"force_noise_n": -1.0}, "non-negative"),
        ({"scenario": "treadmill-walk", "n_plates": 3}, "n_plates"),
        ({"scenario": "treadmill-run", "n_plates": 3}, "n_plates"),
        ({"scenario": "treadmill-run", "speed_m_s": 5.0}, "speed_m_s"),
        ({"noise_high_hz": 600.0}, "Nyquist"),
        ({"duration_s": 0.0}, "positive"),
        ({"sex": "other"}, "sex"),
    ],
)
def test_invalid_configs_raise_one_line_errors(changes, message):
    with pytest.raises(ComfusionError, match=message) as info:
        simulate(SimulationConfig(**changes))
    assert "\n" not in str(info.value)


def test_scenario_defaults_are_filled_in():
    walk = SimulationConfig(scenario="treadmill-walk").resolved()
    run = SimulationConfig(scenario="treadmill-run").resolved()
    over = SimulationConfig(scenario="overground-walk").resolved()
    assert (walk.speed_m_s, walk.n_plates) == (1.25, 2)
    assert (run.speed_m_s, run.n_plates, run.step_frequency_hz) == (3.0, 1, 2.8)
    assert over.n_plates == 3
    # every option carries help text for the command line
    for field in SimulationConfig.__dataclass_fields__.values():
        assert field.metadata.get("help"), field.name


def test_overground_too_short_for_its_plates():
    with pytest.raises(ComfusionError, match="too few"):
        simulate(SimulationConfig(scenario="overground-walk", duration_s=2.0, n_plates=3))


# ----------------------------------------------------------------------------------------------
# Body


def test_true_masses_make_the_body_and_differ_from_the_table(walk):
    body = walk.body
    assert math.isclose(body.masses.sum(), walk.config.body_mass_kg, rel_tol=1e-12)
    table = np.array([s.table_mass_kg for s in body.segments])
    log_ratio = np.log(body.masses / table)
    assert 0.05 < np.abs(log_ratio).mean() < 0.5  # about 20 % per segment
    assert [s.name for s in body.segments] == list(SEGMENTS)


def test_unperturbed_body_is_the_table_renormalised():
    config = SimulationConfig(mass_perturbation=0, com_perturbation=0, inertia_perturbation=0)
    body = build_body(config.resolved(), np.random.default_rng(0))
    table = load_table("dumas", "male")
    fractions = np.array([table.row(TABLE_ROW[n]).mass_fraction for n in SEGMENTS])
    np.testing.assert_allclose(body.masses, 75.0 * fractions / fractions.sum(), rtol=1e-12)
    for s in body.segments:
        np.testing.assert_allclose(s.com_scs_m, s.table_com_scs_m, atol=1e-15)
        # the table's tensor, up to the clip of tiny negative second moments
        np.testing.assert_allclose(
            s.inertia_scs_kg_m2 * s.table_mass_kg / s.mass_kg,
            s.table_inertia_scs_kg_m2,
            atol=2e-3 * np.abs(s.table_inertia_scs_kg_m2).max(),
        )


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.5))
def test_perturbed_inertia_tensors_are_physical(seed, spread):
    config = SimulationConfig(inertia_perturbation=spread, mass_perturbation=spread).resolved()
    body = build_body(config, np.random.default_rng(seed))
    assert math.isclose(body.masses.sum(), 75.0, rel_tol=1e-12)
    for s in body.segments:
        tensor = s.inertia_scs_kg_m2
        np.testing.assert_allclose(tensor, tensor.T, atol=1e-15)
        moments = np.linalg.eigvalsh(tensor)
        assert moments.min() > 0
        assert moments[0] + moments[1] >= moments[2] * (1 - 1e-9)  # triangle inequality


def test_seed_changes_the_body_and_stature_is_exact():
    a = build_body(SimulationConfig(seed=1).resolved(), np.random.default_rng(1))
    b = build_body(SimulationConfig(seed=2).resolved(), np.random.default_rng(2))
    assert not np.allclose(a.masses, b.masses)
    for body in (a, b):
        lengths = {s.name: s.length_m for s in body.segments}
        stature = (
            body.foot["ankle_height"]
            + lengths["leg_l"]
            + lengths["thigh_l"]
            + neutral_pelvis_height({"MIDH": body.sites["MIDH"][1]})
            + lengths["torso"]
            + lengths["head_neck"]
        )
        assert math.isclose(stature, 1.75, rel_tol=1e-9)


# ----------------------------------------------------------------------------------------------
# Physics of the truth


@pytest.mark.parametrize("name", ["walk", "run", "overground", "standing"])
def test_com_is_the_mass_weighted_segment_com(request, name):
    sim = request.getfixturevalue(name)
    weighted = np.einsum("s,nsi->ni", sim.body.masses, sim.segment_com) / sim.body.mass_kg
    np.testing.assert_allclose(weighted, sim.at_frames(sim.com), atol=1e-9)


@pytest.mark.parametrize("name", ["walk", "run", "overground", "standing"])
def test_wrench_satisfies_newton_euler(request, name):
    sim = request.getfixturevalue(name)
    m = sim.body.mass_kg
    lifted = sim.com_acceleration + GRAVITY * UP
    np.testing.assert_allclose(sim.force, m * lifted, atol=1e-9)
    np.testing.assert_allclose(
        sim.moment, m * np.cross(sim.com, lifted) + sim.angular_momentum_rate, atol=1e-7
    )
    # L_dot is the derivative of L, and c_dd of c (independent second-order differences); in
    # flight L_dot is exactly zero, and L constant to the momentum design's accuracy (tested
    # with the flight)
    h = 1 / sim.config.analog_rate_hz
    inner = slice(2, -2)
    rate = np.gradient(sim.angular_momentum, h, axis=0)[inner]
    scale = np.abs(sim.angular_momentum_rate).max() + 1.0
    # (running: away from flight by 5 samples, where L_dot leaves zero steeply)
    flying = np.convolve((~sim.contact.any(axis=1)).astype(float), np.ones(11), "same") > 0
    grounded = ~flying[inner] | (name != "run")
    assert np.abs(rate - sim.angular_momentum_rate[inner])[grounded].max() < 0.02 * scale
    acc = np.gradient(np.gradient(sim.com, h, axis=0), h, axis=0)[inner]
    assert np.abs(acc - sim.com_acceleration[inner]).max() < 0.02 * (
        np.abs(sim.com_acceleration).max() + 1
    )


def test_running_flight_is_ballistic_with_zero_wrench(run):
    flight = ~run.contact.any(axis=1)
    assert 0.15 < flight.mean() < 0.45
    ballistic = np.broadcast_to([0.0, 0.0, -GRAVITY], (flight.sum(), 3))
    np.testing.assert_array_equal(run.com_acceleration[flight], ballistic)
    np.testing.assert_array_equal(run.force[flight], 0.0)
    np.testing.assert_array_equal(run.moment[flight], 0.0)
    np.testing.assert_array_equal(run.angular_momentum_rate[flight], 0.0)
    # L of the segments is constant in flight, to the momentum design's accuracy: within each
    # flight it moves by far less than it does over a stride
    L = run.angular_momentum
    edges = np.flatnonzero(np.diff(flight.astype(int)))
    spans = [(a + 1, b + 1) for a, b in itertools.pairwise(edges) if flight[a + 1]]
    assert spans
    in_flight = max(float(np.ptp(L[a:b], axis=0).max()) for a, b in spans)
    assert in_flight < 0.02 * np.ptp(L, axis=0).max()
    assert run.diagnostics["flight_max_abs_L_dot_fd_nm"] < 3.0
    # yet L changes in stance, by the moment of the contact force about the CoM
    assert np.abs(run.angular_momentum_rate).max() > 10


RUN_BOUND_L = 8.0  # kg·m²/s: a few kg·m²/s peak in running (Hinrichs 1987), not tens


def _sole_local_cop(sim, k):
    """Loaded (> 20 % BW) CoP of foot k in its SCS, (n, 3), and the sole outline."""
    side = "lr"[k]
    s = SEGMENTS.index(f"foot_{side}")
    weight = sim.body.mass_kg * GRAVITY
    loaded = sim.foot_force[:, k, 2] > 0.2 * weight
    rotations = sim.segment_rotation[:, s]
    ajc = sim.joint_centres[:, sim.joint_centre_labels.index(f"AJC_{side}")]
    # foot pose at the analog samples: hold each frame's pose for its ratio samples
    index = np.minimum(np.arange(len(sim.force)) // sim.ratio, sim.n_frames - 1)
    exact = np.arange(len(sim.force)) % sim.ratio == 0
    pick = loaded & exact
    local = np.einsum(
        "nji,nj->ni", rotations[index[pick]], sim.foot_cop[pick, k] - ajc[index[pick]]
    )
    return local, sole_points(sim.body), sim.body.foot["half_width"]


@pytest.mark.parametrize("name", ["run", "split_run"])
def test_running_cop_stays_on_the_stance_sole(request, name):
    sim = request.getfixturevalue(name)
    for k in range(2):
        local, sole, half = _sole_local_cop(sim, k)
        assert len(local) > 20
        assert local[:, 0].min() >= sole["heel"][0] - 1e-3
        assert local[:, 0].max() <= sole["toe"][0] + 1e-3
        assert np.abs(local[:, 2]).max() <= half + 1e-3
        # and it rolls from the rear foot to the forefoot
        assert local[:, 0].max() - local[:, 0].min() > 0.4 * sole["length"]
    assert sim.diagnostics["foot_cop_outside_sole_max_m"] < 1e-3


@pytest.mark.parametrize("name", ["run", "split_run"])
def test_running_feet_neither_slip_nor_sink(request, name):
    sim = request.getfixturevalue(name)
    speed = sim.config.speed_m_s
    t = sim.point_time_s
    sole = sole_points(sim.body)
    half = sim.body.foot["half_width"]
    contact = sim.at_frames(sim.contact)
    worst = 0.0
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        ajc = sim.joint_centres[:, sim.joint_centre_labels.index(f"AJC_{side}")]
        for point in ("heel", "pivot", "toe"):
            for z in (-half, half):
                local = sole[point] + np.array([0.0, 0.0, z])
                p = ajc + np.einsum("nij,j->ni", sim.segment_rotation[:, s], local)
                assert p[:, 2].min() > -1e-6  # never below the floor, in stance or swing
                on_belt = p[:, :2] + np.outer(t, [speed, 0.0])  # the belt's frame
                edges = np.flatnonzero(np.diff(np.r_[0, contact[:, k].astype(int), 0]))
                for a, b in zip(edges[0::2], edges[1::2], strict=True):
                    touching = p[a:b, 2] < 1e-3
                    if touching.sum() > 1:
                        worst = max(worst, float(np.ptp(on_belt[a:b][touching], axis=0).max()))
    assert worst < 0.005  # m: no slip (the model's feet are planted exactly)
    assert sim.diagnostics["stance_slip_max_m"] < 0.005


@pytest.mark.parametrize("name", ["run", "split_run"])
def test_running_angular_momentum_is_small(request, name):
    sim = request.getfixturevalue(name)
    L = sim.angular_momentum
    assert np.linalg.norm(L, axis=1).max() < RUN_BOUND_L
    assert sim.diagnostics["peak_angular_momentum_kg_m2_s"] < RUN_BOUND_L
    design = sim.diagnostics["momentum_design"]
    # realistic trunk motion: the momentum design's trunk corrections stay small
    assert design["torso_flex_correction_deg"] < 10
    assert design["torso_lateral_correction_deg"] < 10


def test_split_belt_running_loads_each_plate_with_one_foot(split_run):
    sim = split_run
    assert len(sim.plates) == 2
    assert sim.wrench_complete.all()
    assert sim.diagnostics["straddling_samples"] == 0
    left, right = (p.force[:, 2] for p in sim.plates)  # plate 1 is the left belt (y > 0)
    np.testing.assert_allclose(left, sim.foot_force[:, 0, 2], atol=1e-9)
    np.testing.assert_allclose(right, sim.foot_force[:, 1, 2], atol=1e-9)
    total = sum(p.force for p in sim.plates)
    np.testing.assert_allclose(total, sim.force, atol=1e-8)
    # the flight phases leave both belts unloaded
    flight = ~sim.contact.any(axis=1)
    assert flight.any()
    assert np.abs(left[flight]).max() == 0 and np.abs(right[flight]).max() == 0


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 2.0), st.floats(0.01, 0.99))
def test_roll_profile_joins_rest_and_turning(rate, w):
    h = 1e-5

    def f(x):
        return float(roll_ramp(np.array([x]), rate)[0])

    assert f(0.0) == 0.0 and math.isclose(f(1.0), 1.0)
    assert (f(w + h) - f(w - h)) / (2 * h) >= -1e-9  # monotonic
    slope_end = (f(1.0) - f(1.0 - h)) / h
    assert math.isclose(slope_end, rate, abs_tol=1e-3)
    curvature_end = (f(1.0) - 2 * f(1.0 - h) + f(1.0 - 2 * h)) / h**2
    assert abs(curvature_end) < 1e-2 * (1 + rate)


def test_stance_end_states_match_the_stance_motion(run):
    """stance_end gives the swing the foot's position, velocity and acceleration at toe-off and
    touch-down (C2 joins); compare with differences of the stance motion itself."""
    body = run.body
    c = Contact(
        foot=0, t_on=0.0, t_off=0.25, heel=np.array([0.1, 0.05, 0.0]), yaw=0.05,
        pitch_on=math.radians(8), pitch_off=math.radians(40), flat=0.15, heel_off=0.6,
        cop=(0.2, 0.7), ramp=0.0, rate_on=1.5, rate_off=2.0, roll_point="toe",
    )  # fmt: skip
    h = 1e-4
    for end, times in (("on", np.array([0.0, h, 2 * h])), ("off", 0.25 - np.array([0, h, 2 * h]))):
        _, ajc, index, _, _ = foot_states(times, [c], body, 0.0)
        assert np.all(index == 0)
        position, velocity, acceleration, *_ = stance_end(c, body, end)
        sign = 1.0 if end == "on" else -1.0
        np.testing.assert_allclose(ajc[0], position, atol=1e-12)
        np.testing.assert_allclose(sign * (ajc[1] - ajc[0]) / h, velocity, atol=2e-3)
        second = (ajc[2] - 2 * ajc[1] + ajc[0]) / h**2
        np.testing.assert_allclose(second, acceleration, atol=0.5)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=7, max_size=7), st.floats(0.0, 2.0))
def test_fourier_corrections_differentiate_exactly(coefficients, t):
    series = FourierSeries(0.1, 0.7, 3, np.array(coefficients)[:, None])
    h = 1e-5
    times = np.array([t - h, t, t + h])
    value = series.basis(times) @ series.coefficients
    rate = series.basis(times, 1) @ series.coefficients
    acceleration = series.basis(times, 2) @ series.coefficients
    np.testing.assert_allclose((value[2] - value[0]) / (2 * h), rate[1], atol=1e-5)
    np.testing.assert_allclose((rate[2] - rate[0]) / (2 * h), acceleration[1], atol=1e-3)
    # periodic
    np.testing.assert_allclose(series(np.array([t + 0.7])), series(np.array([t])), atol=1e-9)


def test_gesticulation_makes_angular_momentum_vary(walk, standing):
    assert np.ptp(walk.angular_momentum, axis=0).min() > 0.5
    assert np.ptp(standing.angular_momentum, axis=0).max() > 0.2
    still = simulate(
        SimulationConfig(scenario="standing", duration_s=2.0, seed=7, gesticulation=0.0)
    )
    assert (
        np.ptp(still.angular_momentum, axis=0).max()
        < np.ptp(standing.angular_momentum, axis=0).max()
    )


@pytest.mark.parametrize("name", ["walk", "run", "overground", "standing"])
def test_feet_wrenches_add_up_to_the_total(request, name):
    sim = request.getfixturevalue(name)
    force = sim.foot_force.sum(axis=1)
    cop = np.nan_to_num(sim.foot_cop)
    moment = (
        np.cross(cop, sim.foot_force).sum(axis=1) + sim.foot_free_moment.sum(axis=1)[:, None] * UP
    )
    np.testing.assert_allclose(force, sim.force, atol=1e-8)
    np.testing.assert_allclose(moment, sim.moment, atol=1e-6)
    loaded = sim.contact
    assert np.all(sim.foot_force[loaded][:, 2] > 0)  # feet only push
    assert np.all(np.abs(sim.foot_cop[loaded][:, 2]) < 1e-12)  # CoP on the floor


@pytest.mark.parametrize("name", ["walk", "overground", "standing"])
def test_walking_contacts_are_physical(request, name):
    sim = request.getfixturevalue(name)
    d = sim.diagnostics
    assert d["foot_cop_outside_sole_max_m"] < 0.005
    assert d["lowest_sole_point_m"] > -1e-6
    assert d["friction_ratio_max"] < 0.5
    assert d["straddling_samples"] == 0
    assert d["max_leg_extension"] < 0.9995


def test_stance_foot_is_planted_on_the_belt(quiet_walk):
    sim = quiet_walk
    speed = sim.config.speed_m_s
    for k, side in enumerate("lr"):
        s = SEGMENTS.index(f"foot_{side}")
        rotation = sim.segment_rotation[:, s]
        flat = np.abs(rotation[:, 2, 0]) < 1e-12  # foot X axis horizontal
        loaded = sim.at_frames(sim.contact[:, k])
        ankle = sim.joint_centres[:, sim.joint_centre_labels.index(f"AJC_{side}")]
        velocity = np.gradient(ankle, 1 / sim.config.point_rate_hz, axis=0)
        inner = flat & loaded
        inner[[0, -1]] = False
        inner &= np.roll(inner, 1) & np.roll(inner, -1)  # both neighbours flat too
        assert inner.sum() > 20
        belt = np.broadcast_to([-speed, 0.0, 0.0], (inner.sum(), 3))
        np.testing.assert_allclose(velocity[inner], belt, atol=1e-6)


def test_overground_has_steps_off_the_plates(overground):
    complete = overground.wrench_complete
    assert 0.1 < complete.mean() < 0.9
    total = sum(p.force for p in overground.plates)
    np.testing.assert_allclose(total[complete], overground.force[complete], atol=1e-8)
    missing = ~complete
    lost = np.abs(total[missing] - overground.force[missing]).max(axis=1)
    assert np.median(lost) > 100  # a whole foot's load is missing, not just noise
    moment = sum(np.cross(p.centre, p.force) + p.moment for p in overground.plates)
    np.testing.assert_allclose(moment[complete], overground.moment[complete], atol=1e-6)


def test_table_bias_is_reported(walk):
    bias = np.asarray(walk.diagnostics["table_com_bias_rms_m"])
    assert bias.shape == (3,)
    assert 1e-4 < bias.max() < 0.08  # millimetres to a few centimetres, as the paper's 20 %


# ----------------------------------------------------------------------------------------------
# Markers and the Plug-in Gait conventions


def _marker(sim, label):
    return sim.markers_clean[:, MARKERS.index(label)]


def _centre(sim, label):
    return sim.joint_centres[:, sim.joint_centre_labels.index(label)]


def test_pig_chord_rules_recover_knee_and_ankle(quiet_walk):
    sim = quiet_walk
    m = sim.processing
    diameter = m["MarkerDiameter"]
    for side in "LR":
        s = side.lower()
        hjc, kjc, ajc = _centre(sim, f"HJC_{s}"), _centre(sim, f"KJC_{s}"), _centre(sim, f"AJC_{s}")
        kne, thi = _marker(sim, f"{side}KNE"), _marker(sim, f"{side}THI")
        ank, tib = _marker(sim, f"{side}ANK"), _marker(sim, f"{side}TIB")
        half = (m[f"{side}KneeWidth"] + diameter) / 2
        np.testing.assert_allclose(np.linalg.norm(kne - kjc, axis=1), half, atol=1e-9)
        cosine = np.einsum("ni,ni->n", hjc - kjc, kne - kjc)
        np.testing.assert_allclose(cosine, 0.0, atol=1e-9)  # angle HJC-KJC-KNE = 90 degrees
        normal = np.cross(hjc - kjc, kne - kjc)
        np.testing.assert_allclose(np.einsum("ni,ni->n", normal, thi - kjc), 0.0, atol=1e-9)
        half = (m[f"{side}AnkleWidth"] + diameter) / 2
        np.testing.assert_allclose(np.linalg.norm(ank - ajc, axis=1), half, atol=1e-9)
        normal = np.cross(kjc - ajc, ank - ajc)
        np.testing.assert_allclose(np.einsum("ni,ni->n", normal, tib - ajc), 0.0, atol=1e-9)
        elb, ejc = _marker(sim, f"{side}ELB"), _centre(sim, f"EJC_{s}")
        half = (m[f"{side}ElbowWidth"] + diameter) / 2
        np.testing.assert_allclose(np.linalg.norm(elb - ejc, axis=1), half, atol=1e-9)
        wrist = (_marker(sim, f"{side}WRA") + _marker(sim, f"{side}WRB")) / 2
        np.testing.assert_allclose(wrist, _centre(sim, f"WJC_{s}"), atol=1e-9)


def test_harrington_on_the_markers_gives_the_true_hip(quiet_walk):
    sim = quiet_walk
    lasi, rasi = _marker(sim, "LASI"), _marker(sim, "RASI")
    sacr = _marker(sim, "SACR")
    np.testing.assert_allclose(
        np.linalg.norm(rasi - lasi, axis=1), sim.processing["InterAsisDistance"], atol=1e-9
    )
    origin = (lasi + rasi) / 2
    z = (rasi - lasi) / np.linalg.norm(rasi - lasi, axis=1, keepdims=True)
    x = origin - sacr
    x -= np.einsum("ni,ni->n", x, z)[:, None] * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    pw = np.linalg.norm(rasi - lasi, axis=1)
    pd = np.linalg.norm(origin - sacr, axis=1)
    for side, sign in (("r", 1.0), ("l", -1.0)):
        local = np.column_stack(
            [-0.24 * pd - 0.0099, -0.30 * pw - 0.0109, sign * (0.33 * pw + 0.0073)]
        )
        hjc = origin + local[:, :1] * x + local[:, 1:2] * y + local[:, 2:] * z
        np.testing.assert_allclose(hjc, _centre(sim, f"HJC_{side}"), atol=1e-9)


def test_cervical_regression_on_the_markers(quiet_walk):
    sim = quiet_walk
    c7, clav = _marker(sim, "C7"), _marker(sim, "CLAV")
    width = np.linalg.norm(clav - c7, axis=1, keepdims=True)
    u = (clav - c7) / width
    torso_z = sim.segment_rotation[:, SEGMENTS.index("torso"), :, 2]
    v = np.cross(torso_z, u)  # in the sagittal plane, upwards
    angle, fraction = math.radians(8.0), 0.55
    cjc = c7 + fraction * width * (math.cos(angle) * u + math.sin(angle) * v)
    # landmark vs marker positions differ by the marker radius: ~1 mm here
    assert np.linalg.norm(cjc - _centre(sim, "CJC"), axis=1).max() < 0.002


def test_measured_markers_carry_noise_and_gaps(walk):
    difference = walk.markers - walk.markers_clean
    gaps = np.isnan(walk.markers[:, :, 0])
    assert gaps.any()
    assert not np.isnan(walk.markers_clean).any()
    spread = np.nanstd(difference, axis=0)
    thigh = spread[MARKERS.index("LTHI")].mean()
    head = spread[MARKERS.index("LFHD")].mean()
    assert 0.0015 < thigh < 0.012  # soft tissue on the thigh (8 mm RMS) plus 1 mm noise
    assert head < thigh


# ----------------------------------------------------------------------------------------------
# Files: round trip, ezc3d, reproducibility


@pytest.fixture(scope="module")
def written(tmp_path_factory, walk, overground):
    folder = tmp_path_factory.mktemp("simulated")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return {
            "walk": write_simulation(walk, folder / "walk.c3d"),
            "overground": write_simulation(overground, folder / "overground"),
        }


def test_three_files_are_written(written):
    for paths in written.values():
        assert [p.name.split(".", 1)[1] for p in paths] == ["c3d", "truth.csv", "truth.json"]
        assert all(p.stat().st_size > 0 for p in paths)


@pytest.mark.parametrize("name", ["walk", "overground"])
def test_reader_round_trip(request, written, name):
    sim = request.getfixturevalue(name)
    trial = read_trial(written[name][0])
    assert trial.labels == MARKERS
    assert (trial.point_rate_hz, trial.analog_rate_hz) == (100.0, 1000.0)
    assert trial.n_frames == sim.n_frames
    np.testing.assert_array_equal(np.isnan(trial.points), np.isnan(sim.markers))
    np.testing.assert_allclose(trial.points, sim.markers, atol=1e-6, equal_nan=True)
    assert trial.subject.body_mass_kg == pytest.approx(sim.body.mass_kg)
    assert trial.subject.height_m == pytest.approx(1.75)
    for key, value in sim.processing.items():
        if key in trial.subject.measurements:
            assert trial.subject.measurements[key] == pytest.approx(value, abs=1e-6)
    assert {p.type for p in trial.plates} == {sim.config.plate_type}
    wrenches = [plate_wrench(p) for p in trial.plates]
    for plate, wrench in zip(sim.plates, wrenches, strict=True):
        np.testing.assert_allclose(wrench.centre, plate.centre, atol=1e-6)
        error = wrench.force - plate.force
        # the noise added: ~10 N on the total, split over the plates, plus a constant offset
        per_plate = sim.config.force_noise_n / math.sqrt(len(sim.plates))
        np.testing.assert_allclose(error.std(axis=0), per_plate, rtol=0.25)
    total = total_wrench(wrenches, trial.analog_rate_hz, UP)
    complete = sim.wrench_complete
    error = total.force[complete] - sim.force[complete]
    assert np.abs(error.mean(axis=0)).max() < 25
    assert error.std(axis=0).max() < 1.3 * sim.config.force_noise_n


def test_noise_free_plates_reproduce_the_truth(tmp_path):
    for plate_type in (2, 4):
        config = SimulationConfig(
            scenario="overground-walk", duration_s=4.5, seed=8, plate_type=plate_type, **QUIET
        )
        sim = simulate(config)
        paths = write_simulation(sim, tmp_path / f"type{plate_type}")
        trial = read_trial(paths[0])
        wrenches = [plate_wrench(p) for p in trial.plates]
        for plate, wrench in zip(sim.plates, wrenches, strict=True):
            # float32 storage: about 1e-7 relative
            np.testing.assert_allclose(wrench.force, plate.force, atol=2e-3)
            np.testing.assert_allclose(wrench.moment, plate.moment, atol=2e-3)
        total = total_wrench(wrenches, trial.analog_rate_hz, UP)
        ok = sim.wrench_complete
        np.testing.assert_allclose(total.force[ok], sim.force[ok], atol=5e-3)
        np.testing.assert_allclose(total.moment[ok], sim.moment[ok], atol=2e-2)
        loaded = ok & (sim.force[:, 2] > 200)
        np.testing.assert_allclose(total.cop[loaded], sim.cop[loaded], atol=1e-4)
        if plate_type == 4:
            calibration = sim.plates[0].calibration
            assert np.abs(calibration - np.diag(np.diag(calibration))).max() > 0


@pytest.mark.parametrize("name", ["walk", "overground"])
def test_ezc3d_platform_extraction_agrees(request, written, name):
    trial = read_trial(written[name][0])
    ours = [plate_wrench(p, cop_threshold_n=50.0) for p in trial.plates]
    c3d = ezc3d.c3d(str(written[name][0]), extract_forceplat_data=True)
    for platform, wrench in zip(c3d["data"]["platform"], ours, strict=True):
        np.testing.assert_allclose(platform["force"].T, wrench.force, atol=1e-6)
        cop = platform["center_of_pressure"].T / 1000.0
        loaded = ~np.isnan(wrench.cop[:, 0])
        assert loaded.any()
        np.testing.assert_allclose(cop[loaded], wrench.cop[loaded], atol=1e-6)


def test_ground_reaction_reads_as_labs_write_it(written, walk):
    c3d = ezc3d.c3d(str(written["walk"][0]))
    labels = c3d["parameters"]["ANALOG"]["LABELS"]["value"]
    analog = c3d["data"]["analogs"][0]
    fz = analog[labels.index("Fz1")]
    assert np.median(fz[fz < -100]) < 0  # loaded plate: negative Fz in its z-down axes
    origin = np.asarray(c3d["parameters"]["FORCE_PLATFORM"]["ORIGIN"]["value"])
    assert np.all(origin[2] > 0)  # the Vicon convention
    assert c3d["parameters"]["ANALOG"]["UNITS"]["value"][3] == "Nmm"
    processing = c3d["parameters"]["PROCESSING"]
    assert processing["Height"]["value"][0] == pytest.approx(1750.0)
    assert 0.05 < processing["LKneeWidth"]["value"][0] / 1000 < 0.15
    assert "EVENT" in c3d["parameters"]


def test_processing_can_be_omitted(tmp_path, standing):
    config = SimulationConfig(scenario="standing", duration_s=1.0, seed=1, write_processing=False)
    paths = write_simulation(simulate(config), tmp_path / "bare")
    trial = read_trial(paths[0])
    assert trial.subject.body_mass_kg is None
    assert trial.subject.measurements == {}
    # the plates still tell the mass: quiet standing carries the body weight
    total = total_wrench([plate_wrench(p) for p in trial.plates], 1000.0, UP)
    assert total.force[:, 2].mean() / GRAVITY == pytest.approx(75.0, abs=1.0)


def test_files_are_byte_for_byte_reproducible(tmp_path):
    config = SimulationConfig(scenario="treadmill-walk", duration_s=1.0, seed=11, gaps=1)
    first = write_simulation(simulate(config), tmp_path / "a" / "trial")
    second = write_simulation(simulate(config), tmp_path / "b" / "trial")
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    other = write_simulation(simulate(SimulationConfig(duration_s=1.0, seed=12)), tmp_path / "c")
    assert other[0].read_bytes() != first[0].read_bytes()


def test_truth_csv_and_json(written, walk):
    csv_path, json_path = written["walk"][1], written["walk"][2]
    with csv_path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    header = rows[0]
    assert header[:12] == [
        "time", "com_x", "com_y", "com_z", "acc_x", "acc_y", "acc_z",
        "dL_x", "dL_y", "dL_z", "contact", "wrench_complete",
    ]  # fmt: skip
    assert len(rows) - 1 == walk.n_frames
    com = np.array([[float(v) for v in row[1:4]] for row in rows[1:]])
    np.testing.assert_allclose(com, walk.at_frames(walk.com), atol=1e-9)
    contact = np.array([int(row[10]) for row in rows[1:]])
    np.testing.assert_array_equal(contact, walk.at_frames(walk.contact).any(axis=1))
    document = json.loads(json_path.read_text(encoding="utf-8"))
    assert document["config"]["seed"] == 3
    assert document["files"]["c3d"] == "walk.c3d"
    segments = document["body"]["segments"]
    assert [s["name"] for s in segments] == list(SEGMENTS)
    assert sum(s["mass_kg"] for s in segments) == pytest.approx(75.0)


# ----------------------------------------------------------------------------------------------
# Helpers


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=9, max_size=9))
def test_eighth_order_differences_are_exact_for_octics(coefficients):
    h = 0.01
    t = np.arange(-4, 44) * h
    polynomial = np.polynomial.Polynomial(coefficients)
    value, first, second = differentiate(polynomial(t), h)
    inner = t[4:-4]
    np.testing.assert_allclose(value, polynomial(inner), atol=1e-12)
    np.testing.assert_allclose(first, polynomial.deriv()(inner), atol=1e-7)
    np.testing.assert_allclose(second, polynomial.deriv(2)(inner), atol=1e-4)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=6, max_size=6),
    st.floats(0.05, 2.0),
)
def test_quintic_bridge_matches_its_ends(ends, length):
    p0, v0, a0, p1, v1, a1 = (np.array([e]) for e in ends)
    x = np.array([0.0, 1.0])
    h = 1e-5

    def value(xx):
        return quintic_c2(np.asarray(xx, float), p0, v0, a0, p1, v1, a1, length)[:, 0]

    np.testing.assert_allclose(value(x), [ends[0], ends[3]], atol=1e-9)
    slope = (value(x + h) - value(x - h)) / (2 * h) / length
    np.testing.assert_allclose(slope, [ends[1], ends[4]], atol=1e-4 * (1 + abs(length)))
    curvature = (value(x + h) - 2 * value(x) + value(x - h)) / h**2 / length**2
    np.testing.assert_allclose(curvature, [ends[2], ends[5]], atol=2e-2 * (1 + length**-2))


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.0, 1.0),
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    st.floats(300, 1500),
    st.floats(-30, 30),
)
def test_distribution_over_two_feet_adds_up(share, dx, dy, load, free):
    n = 1
    force = np.array([[0.1 * load, -0.05 * load, load]])
    cop_total = np.array([0.1 + dx, dy, 0.0])
    moment = np.cross(cop_total, force[0]) + free * UP
    feet = {
        side: {
            "share": np.array([s]),
            "cop": np.array([[x, y, 0.0]]),
            "contact": np.array([0]),
        }
        for side, s, x, y in (("l", share, 0.3, 0.1), ("r", 1 - share, -0.1, -0.1))
    }
    config = SimulationConfig(scenario="treadmill-walk").resolved()
    f, cop, free_moment, _shares, total_cop = distribute(config, force, moment[None], feet)
    assert f.shape == (n, 2, 3)
    np.testing.assert_allclose(f.sum(axis=1), force, atol=1e-9)
    rebuilt = np.cross(np.nan_to_num(cop), f).sum(axis=1) + free_moment.sum(axis=1)[:, None] * UP
    np.testing.assert_allclose(rebuilt, moment[None], atol=1e-7)
    np.testing.assert_allclose(total_cop[0, :2], cop_total[:2], atol=1e-9)
