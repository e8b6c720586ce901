"""Tests for the body model: each joint-centre rule on exact geometry, a synthetic body built by
running the rules backwards, exact segment and whole-body CoMs for both tables, invariances,
gap rules, missing-data errors, and real trials from /work/shared/data."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion.body import (
    DEFAULT_MARKER_DIAMETER_M,
    chord_joint_centre,
    compute_kinematic_com,
    fill_gaps,
    hat_parameters,
    hip_joint_centres,
    load_markerset,
    load_table,
    lumbar_joint_centre,
    pelvis_axes,
    segment_com,
    segment_geometry,
    segment_mass_fractions,
    whole_body_com,
)
from comfusion.errors import ComfusionError, DataWarning
from comfusion.io import SubjectInfo, Trial, read_trial

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
R = 0.007  # marker radius of the synthetic subject (14 mm markers)
MEASUREMENTS = {
    "MarkerDiameter": 2 * R,
    "InterAsisDistance": 0.25,
    "LLegLength": 0.90,
    "RLegLength": 0.90,
    **{
        f"{s}{k}": v
        for s in "LR"
        for k, v in (
            ("KneeWidth", 0.10),
            ("AnkleWidth", 0.07),
            ("ShoulderOffset", 0.04),
            ("ElbowWidth", 0.07),
            ("WristWidth", 0.05),
            ("HandThickness", 0.03),
        )
    },
}


# ------------------------------------------------------------------------------------------
# geometry helpers (independent of comfusion.body)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation(axis, angle):
    """Rotation matrix about ``axis`` by ``angle`` rad (Rodrigues)."""
    k = unit(np.asarray(axis, dtype=float))
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross


def quaternion_rotation(q):
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def mid(a, b):
    return 0.5 * (a + b)


# ------------------------------------------------------------------------------------------
# a Plug-in Gait body built from known joint centres (body axes: X forward, Y up, Z right)


def build_body(pose: float = 0.0) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Markers placed so that every body-model rule recovers the chosen centres exactly.

    ``pose`` (about -1..1) bends the joints so that frames differ. Returns (markers, centres),
    each (3,) m. Centres defined by regressions (HJC, LJC, CJC, WJC) are computed here from the
    published formulas, independently of comfusion.body.
    """
    m, c = {}, {}
    # Pelvis with a 12 degree anterior tilt and a little rotation.
    pelvis = rotation([0, 0, 1], -0.21 + 0.05 * pose) @ rotation([0, 1, 0], 0.1 * pose)
    origin = np.array([0.0, 1.0, 0.0])
    width, depth = MEASUREMENTS["InterAsisDistance"], 0.16
    m["LASI"] = origin + pelvis @ [0, 0, -width / 2]
    m["RASI"] = origin + pelvis @ [0, 0, width / 2]
    m["SACR"] = origin + pelvis @ [-depth, 0, 0]
    pw, pd, ll = 1000 * width, 1000 * depth, 1000 * MEASUREMENTS["LLegLength"]
    for side, s in (("L", -1), ("R", 1)):  # Harrington et al. 2007, leg-length form (mm)
        local = (
            np.array(
                [-0.24 * pd - 9.9, -0.16 * pw - 0.04 * ll - 7.1, s * (0.28 * pd + 0.16 * pw + 7.9)]
            )
            / 1000
        )
        c[side + "HJC"] = origin + pelvis @ local
    c["LJC"] = origin + width * pelvis @ [-0.335, -0.032, 0.0]  # Dumas & Wojtusch 2018, male

    for side, s in (("L", -1), ("R", 1)):
        # Thigh: flexed, slightly abducted; the knee axis is the thigh's Z.
        thigh = pelvis @ rotation([0, 0, 1], 0.3 + 0.3 * pose) @ rotation([1, 0, 0], -s * 0.06)
        hjc = c[side + "HJC"]
        kjc = hjc - 0.42 * thigh[:, 1]
        kne = kjc + s * (0.05 + R) * thigh[:, 2]
        away = unit((kne - kjc) - np.dot(kne - kjc, unit(hjc - kne)) * unit(hjc - kne))
        m[side + "THI"] = kne + 0.4 * (hjc - kne) + 0.05 * away
        m[side + "KNE"], c[side + "KJC"] = kne, kjc
        # Leg: the knee flexes about the thigh's Z; the ankle axis is turned 10 degrees.
        leg = thigh @ rotation([0, 0, 1], -0.5 - 0.3 * pose) @ rotation([0, 1, 0], s * 0.17)
        ajc = kjc - 0.43 * leg[:, 1]
        ank = ajc + s * (0.035 + R) * leg[:, 2]
        away = unit((ank - ajc) - np.dot(ank - ajc, unit(kjc - ank)) * unit(kjc - ank))
        m[side + "TIB"] = ank + 0.35 * (kjc - ank) + 0.04 * away
        m[side + "ANK"], c[side + "AJC"] = ank, ajc
        foot = leg @ rotation([0, 0, 1], 0.15 * pose)
        m[side + "TOE"] = ajc + 0.14 * foot[:, 0] - 0.04 * foot[:, 1]
        m[side + "HEE"] = m[side + "TOE"] - 0.20 * foot[:, 0]

    # Torso and the Plug-in Gait thorax markers, leaning forward with the pose.
    torso = rotation([0, 0, 1], -0.05 - 0.05 * pose) @ rotation([0, 1, 0], 0.05 * pose)
    x_t, y_t, z_t = torso.T
    c["CJC"] = c["LJC"] + 0.48 * y_t
    marker_depth = 0.16  # C7 to CLAV marker centres
    angle, fraction = math.radians(8.0), 0.55  # Dumas et al. 2007, male
    m["C7"] = (
        c["CJC"]
        - R * x_t
        - fraction * (marker_depth - 2 * R) * (math.cos(angle) * x_t + math.sin(angle) * y_t)
    )
    m["CLAV"] = m["C7"] + marker_depth * x_t
    m["STRN"] = m["CLAV"] - 0.2 * y_t
    m["T10"] = m["C7"] - 0.2 * y_t
    c["SUP"], c["CERV"] = m["CLAV"] - R * x_t, m["C7"] + R * x_t
    # Head: the four markers around the head axis, the vertex 0.45 head lengths above them.
    head = torso @ rotation([0, 0, 1], 0.1 * pose)
    c["HV"] = c["CJC"] + 0.27 * head[:, 1]
    centre = c["HV"] - 0.45 * 0.18 * head[:, 1]
    for name, (f, w) in {
        "LFHD": (1, -1),
        "RFHD": (1, 1),
        "LBHD": (-1, -1),
        "RBHD": (-1, 1),
    }.items():
        m[name] = centre + 0.09 * f * head[:, 0] + 0.07 * w * head[:, 2]

    thorax_origin = m["CLAV"] - R * x_t
    for side, s in (("L", -1), ("R", 1)):
        # Shoulder: SJC in the thorax's frontal plane, SHO at the right angle above it.
        sjc = thorax_origin + s * 0.17 * z_t - 0.03 * y_t
        up = unit(0.17 * y_t + s * 0.03 * z_t)
        m[side + "SHO"] = sjc + (0.04 + R) * up
        # Elbow: EJC on the arm's long axis, ELB on the flexion axis (the arm's Z).
        arm = torso @ rotation([1, 0, 0], -s * 0.12) @ rotation([0, 0, 1], 0.2 * pose)
        ejc = sjc - 0.28 * arm[:, 1]
        d_elbow = 0.035 + R
        m[side + "ELB"] = ejc + s * d_elbow * arm[:, 2]
        flexion = 0.5 + 0.3 * pose
        q = 0.24 * (math.sin(flexion) * arm[:, 0] - math.cos(flexion) * arm[:, 1])
        # The wrist-bar midpoint must sit this far along the elbow axis for the Plug-in Gait
        # construction (plane of SJC, ELB and the normal of the arm-forearm plane) to be exact.
        t = s * d_elbow * (1 - np.dot(arm[:, 1], q) / 0.28)
        wri = ejc + q + t * arm[:, 2]
        bar = unit(arm[:, 2] - np.dot(arm[:, 2], unit(ejc - wri)) * unit(ejc - wri))
        m[side + "WRA"] = wri + s * 0.03 * bar
        m[side + "WRB"] = wri - s * 0.03 * bar
        palmar = unit(np.cross(ejc - wri, m[side + "WRA"] - m[side + "WRB"])) * s
        wjc = wri + (0.025 + R) * palmar
        # Hand: straight wrist; FIN dorsal of the hand centre, in the plane of WRI.
        y_hand = unit(ejc - wjc)
        hnd = wjc - 0.08 * y_hand
        dorsal = unit((wri - wjc) - np.dot(wri - wjc, y_hand) * y_hand)
        m[side + "FIN"] = hnd + (0.015 + R) * dorsal
        c.update({side + "SJC": sjc, side + "EJC": ejc, side + "WJC": wjc, side + "HND": hnd})
    return m, c


PIG_LABELS = tuple(load_markerset("plugin-gait-fullbody").required_landmarks)


def make_trial(frames: np.ndarray, labels=PIG_LABELS, measurements=None, first_frame=1) -> Trial:
    """A Trial from marker positions (n, P, 3) m."""
    return Trial(
        path=Path("synthetic.c3d"),
        point_rate_hz=100.0,
        analog_rate_hz=1000.0,
        first_frame=first_frame,
        labels=tuple(labels),
        points=np.asarray(frames, dtype=float),
        plates=(),
        plate_error=None,
        n_analog_samples=0,
        analog_labels=(),
        subject=SubjectInfo(
            name="synthetic",
            measurements=dict(MEASUREMENTS if measurements is None else measurements),
        ),
    )


def body_trial(n: int = 6, motion: float = 0.0, **kwargs):
    """n frames of the synthetic body, posed differently and moved rigidly frame by frame."""
    poses = np.linspace(-0.8, 0.8, n)
    frames, centres = [], []
    for i, pose in enumerate(poses):
        markers, truth = build_body(pose)
        turn = rotation([0, 1, 0], 0.4 * i) @ rotation([1, 0, 0], 0.05 * i)
        shift = np.array([0.3 * i + motion * math.sin(0.3 * i), 0.01 * i, -0.2 * i])
        frames.append([turn @ markers[label] + shift for label in PIG_LABELS])
        centres.append({k: turn @ v + shift for k, v in truth.items()})
    truth = {k: np.array([c[k] for c in centres]) for k in centres[0]}
    return make_trial(np.array(frames), **kwargs), truth


# ------------------------------------------------------------------------------------------
# rules on exact geometry


def test_chord_function_matches_the_published_plug_in_gait_example():
    # pyCGM's findJointC doctest (Plug-in Gait, mm): THI, HJC, KNE and delta 59.5 mm.
    thi = np.array([468.14532471, 325.09780884, 673.12591553])
    hjc = np.array([355.90861996, 365.38260964, 940.6974861])
    kne = np.array([452.35180664, 329.0609436, 524.77893066])
    kjc = chord_joint_centre(hjc, thi, kne, 59.5)
    np.testing.assert_allclose(kjc, [396.25286248, 347.91367254, 518.63620527], atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1),
    st.floats(0.2, 0.6),
    st.floats(0.02, 0.08),
    st.floats(0.1, 0.9),
    st.floats(0.01, 0.2),
)
def test_chord_function_recovers_a_constructed_centre(q, length, offset, along, away):
    frame = quaternion_rotation(q)
    centre = np.array([0.1, 0.9, -0.3])
    proximal = centre + length * frame[:, 1]
    marker = centre + offset * frame[:, 2]
    line = unit(proximal - marker)
    outward = unit((marker - centre) - np.dot(marker - centre, line) * line)
    reference = marker + along * (proximal - marker) + away * outward
    result = chord_joint_centre(proximal, reference, marker, offset)
    np.testing.assert_allclose(result, centre, atol=1e-10)
    assert math.isclose(np.linalg.norm(result - marker), offset, rel_tol=1e-10)


def test_chord_function_is_nan_when_the_offset_cannot_be_reached():
    result = chord_joint_centre([0, 1.0, 0], [0.2, 0.5, 0], [0.0, 0, 0], 1.5)
    assert np.isnan(result).all()


def test_pelvis_axes_are_the_isb_frame():
    frame = rotation([1, 2, 3], 0.7)
    origin = np.array([1.0, 2.0, 3.0])
    lasi, rasi = origin - 0.12 * frame[:, 2], origin + 0.12 * frame[:, 2]
    sacr = origin - 0.15 * frame[:, 0] + 0.01 * frame[:, 2]  # off the midline: still in-plane
    got_origin, axes = pelvis_axes(lasi, rasi, sacr)
    np.testing.assert_allclose(got_origin, origin, atol=1e-12)
    # The sacrum off the midline tilts nothing: the plane still contains X and Z.
    np.testing.assert_allclose(axes, frame, atol=1e-12)


@pytest.mark.parametrize("leg", [None, 0.92])
def test_harrington_regression_on_constructed_pelvis(leg):
    frame = rotation([0.3, 1, 0.2], 1.1)
    origin = np.array([0.5, 0.9, -0.2])
    width, depth = 0.23, 0.15
    lasi, rasi = origin - width / 2 * frame[:, 2], origin + width / 2 * frame[:, 2]
    sacr = origin - depth * frame[:, 0]
    left, right = hip_joint_centres(lasi, rasi, sacr, method="harrington", leg_length_m=leg)
    pw, pd = 230.0, 150.0
    if leg is None:
        expected = np.array([-0.24 * pd - 9.9, -0.30 * pw - 10.9, 0.33 * pw + 7.3])
    else:
        expected = np.array(
            [-0.24 * pd - 9.9, -0.16 * pw - 0.04 * 920 - 7.1, 0.28 * pd + 0.16 * pw + 7.9]
        )
    np.testing.assert_allclose(right, origin + frame @ (expected / 1000), atol=1e-12)
    np.testing.assert_allclose(left, origin + frame @ (expected * [1, 1, -1] / 1000), atol=1e-12)


def test_davis_regression_on_constructed_pelvis():
    frame = rotation([1, 0, 1], -0.4)
    origin = np.array([0.0, 1.0, 0.0])
    lasi, rasi = origin - 0.12 * frame[:, 2], origin + 0.12 * frame[:, 2]
    sacr = origin - 0.16 * frame[:, 0]
    left, right = hip_joint_centres(
        lasi, rasi, sacr, method="davis", leg_length_m=0.9, marker_radius_m=0.007
    )
    ll, theta, beta = 900.0, math.radians(28.4), math.radians(18.0)
    chord = 0.115 * ll - 15.3
    x_dis = 0.1288 * ll - 48.56  # Plug-in Gait's default ASIS-trochanter distance
    x = chord * math.cos(theta) * math.sin(beta) - (x_dis + 7) * math.cos(beta)
    up = -chord * math.cos(theta) * math.cos(beta) - (x_dis + 7) * math.sin(beta)
    lateral = 120.0 - chord * math.sin(theta)
    np.testing.assert_allclose(right, origin + frame @ ([x, up, lateral] / np.array(1000)))
    np.testing.assert_allclose(left, origin + frame @ ([x, up, -lateral] / np.array(1000)))
    with pytest.raises(ComfusionError, match="needs the leg length"):
        hip_joint_centres(lasi, rasi, sacr, method="davis")
    with pytest.raises(ComfusionError, match="unknown hip-joint-centre rule"):
        hip_joint_centres(lasi, rasi, sacr, method="bell")


def test_lumbar_joint_centre_regression():
    frame = rotation([0, 0, 1], 0.2)
    origin = np.array([0.0, 1.0, 0.0])
    lasi, rasi = origin - 0.13 * frame[:, 2], origin + 0.13 * frame[:, 2]
    sacr = origin - 0.16 * frame[:, 0]
    for sex, fraction in (("male", [-0.335, -0.032, 0]), ("female", [-0.340, 0.049, 0])):
        expected = origin + 0.26 * frame @ fraction
        np.testing.assert_allclose(lumbar_joint_centre(lasi, rasi, sacr, sex=sex), expected)


def test_every_rule_recovers_the_synthetic_body_exactly():
    trial, truth = body_trial(6)
    result = compute_kinematic_com(trial)
    assert result.markerset == "plugin-gait-fullbody"
    for name in ("LHJC", "RHJC", "LJC", "LKJC", "RKJC", "LAJC", "RAJC", "CJC", "HV"):
        np.testing.assert_allclose(result.joint_centres[name], truth[name], atol=1e-9, err_msg=name)
    for side in "LR":
        for joint in ("SJC", "EJC", "WJC", "HND"):
            name = side + joint
            np.testing.assert_allclose(
                result.joint_centres[name], truth[name], atol=1e-9, err_msg=name
            )
    assert result.valid.all()


def test_wand_rotation_offset_turns_the_knee_about_the_femur():
    trial, truth = body_trial(3)
    plain = compute_kinematic_com(trial)
    twisted = compute_kinematic_com(
        replace(trial, subject=SubjectInfo(measurements={**MEASUREMENTS, "RThighRotation": 0.2}))
    )
    hjc = truth["RHJC"]
    before, after = plain.joint_centres["RKJC"], twisted.joint_centres["RKJC"]
    # The centre stays at the same distance from the marker and at a right angle, but moves.
    kne = trial.points[:, PIG_LABELS.index("RKNE")]
    np.testing.assert_allclose(np.linalg.norm(after - kne, axis=1), 0.05 + R, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", hjc - after, kne - after), 0, atol=1e-9)
    assert np.all(np.linalg.norm(after - before, axis=1) > 0.005)
    np.testing.assert_allclose(twisted.joint_centres["LKJC"], plain.joint_centres["LKJC"])
    assert any("RThighRotation +11.5 deg" in note for note in twisted.notes)


# ------------------------------------------------------------------------------------------
# exact segment and whole-body CoMs from known geometry (both tables)


def skeleton(seed: int):
    """Known segment frames and the points segment_geometry needs (1 frame)."""
    rng = np.random.default_rng(seed)

    def frame():
        return rotation(rng.normal(size=3), rng.uniform(0, 2 * np.pi))

    p, frames = {}, {}
    pelvis = frame()
    origin = rng.normal(size=3)
    p["LASI"], p["RASI"] = origin - 0.12 * pelvis[:, 2], origin + 0.12 * pelvis[:, 2]
    p["SACR"] = origin - 0.15 * pelvis[:, 0]
    p["LJC"] = origin + pelvis @ [-0.08, -0.01, 0.0]
    frames["pelvis"] = pelvis
    for side, s in (("L", -1), ("R", 1)):
        p[side + "HJC"] = origin + pelvis @ [-0.05, -0.08, s * 0.09]
        for seg, proximal, distal, lateral, width in (
            ("thigh", "HJC", "KJC", "KNE", 0.057),
            ("leg", "KJC", "AJC", "ANK", 0.042),
            ("arm", "SJC", "EJC", "ELB", 0.04),
        ):
            if proximal not in ("HJC", "KJC") and side + proximal not in p:
                p[side + proximal] = rng.normal(size=3)
            f = frame()
            p[side + distal] = p[side + proximal] - rng.uniform(0.25, 0.45) * f[:, 1]
            p[side + lateral] = p[side + distal] + s * width * f[:, 2]
            frames[f"{seg}_{side.lower()}"] = f
        foot = frames[f"leg_{side.lower()}"] @ rotation([0, 0, 1], rng.uniform(-0.5, 0.5))
        p[side + "TOE"] = p[side + "AJC"] + foot @ [0.15, -0.05, 0.0]
        p[side + "HEE"] = p[side + "TOE"] - 0.2 * foot[:, 0]
        frames[f"foot_{side.lower()}"] = foot
        forearm = frame()
        p[side + "WJC"] = p[side + "EJC"] - 0.25 * forearm[:, 1]
        p[side + "WRA"] = p[side + "WJC"] + s * 0.03 * forearm[:, 2] + 0.01 * forearm[:, 0]
        p[side + "WRB"] = p[side + "WJC"] - s * 0.03 * forearm[:, 2] + 0.01 * forearm[:, 0]
        hand = forearm @ rotation([0, 0, 1], rng.uniform(-0.6, 0.6))
        p[side + "HND"] = p[side + "WJC"] - 0.08 * hand[:, 1]
        frames[f"forearm_{side.lower()}"], frames[f"hand_{side.lower()}"] = forearm, hand
    torso = frame()
    p["CJC"] = p["LJC"] + 0.48 * torso[:, 1]
    p["SUP"] = p["CJC"] + torso @ [0.07, -0.02, 0.0]
    p["CERV"] = p["CJC"] + torso @ [-0.07, 0.01, 0.0]
    head = frame()
    p["HV"] = p["CJC"] + 0.27 * head[:, 1]
    for name, f, w in (("LFHD", 1, -1), ("RFHD", 1, 1), ("LBHD", -1, -1), ("RBHD", -1, 1)):
        p[name] = p["HV"] + head @ [0.09 * f, -0.08, 0.07 * w]
    frames["torso"], frames["head_neck"] = torso, head
    return {k: v[None, :] for k, v in p.items()}, frames


def dumas_truth(p, frames, table):
    """Segment CoMs from the known frames and the published rows (right side mirrored z)."""
    ends = {
        "head_neck": ("CJC", "HV"),
        "torso": ("CJC", "LJC"),
        "arm": ("SJC", "EJC"),
        "forearm": ("EJC", "WJC"),
        "hand": ("WJC", "HND"),
        "thigh": ("HJC", "KJC"),
        "leg": ("KJC", "AJC"),
        "foot": ("AJC", "TOE"),
    }
    coms, masses = {}, {}
    for name, frame in frames.items():
        base, side = (name[:-2], name[-1].upper()) if name[-2:] in ("_l", "_r") else (name, "")
        row = table.row(base)
        if base == "pelvis":
            d = mid(p["LHJC"], p["RHJC"])[0] - p["LJC"][0]
            length = math.hypot(d @ frame[:, 0], d @ frame[:, 1])
            origin = p["LJC"][0]
        else:
            a, b = ends[base]
            origin = p[side + a if side else a][0]
            length = np.linalg.norm(p[side + b if side else b][0] - origin)
        local = np.array(row.com) * (length * (np.array([1, 1, -1]) if side == "L" else 1))
        coms[name], masses[name] = origin + frame @ local, row.mass_fraction
    return coms, masses


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("sex", ["male", "female"])
def test_dumas_geometry_returns_the_exact_segment_and_whole_body_coms(seed, sex):
    p, frames = skeleton(seed)
    table = load_table("dumas", sex)
    geometry = segment_geometry(p, table, model="full")
    coms, masses = dumas_truth(p, frames, table)
    assert set(geometry) == set(coms)
    for name, g in geometry.items():
        np.testing.assert_allclose(g.axes[0], frames[name], atol=1e-10, err_msg=name)
        np.testing.assert_allclose(segment_com(g, table)[0], coms[name], atol=1e-12)
    names = tuple(geometry)
    per_segment = np.stack([segment_com(geometry[n], table) for n in names], axis=1)
    wbc = whole_body_com(per_segment, segment_mass_fractions(names, table))
    expected = sum(masses[n] * coms[n] for n in names) / sum(masses.values())
    np.testing.assert_allclose(wbc[0], expected, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 5])
def test_de_leva_geometry_returns_the_exact_segment_and_whole_body_coms(seed):
    p, _ = skeleton(seed)
    table = load_table("deleva", "male")
    r = 0.005
    geometry = segment_geometry(p, table, model="full", marker_radius_m=r)
    q = {k: v[0] for k, v in p.items()}
    ends = {"head_neck": (q["HV"], q["CERV"]), "trunk": (q["SUP"], mid(q["LHJC"], q["RHJC"]))}
    for s in "LR":
        lmal = q[s + "ANK"] - r * unit(q[s + "ANK"] - q[s + "AJC"])
        heel = q[s + "HEE"] + r * unit(q[s + "TOE"] - q[s + "HEE"])
        tip = heel + (q[s + "TOE"] - heel) / 0.72
        for seg, a, b in (
            ("arm", "SJC", "EJC"),
            ("forearm", "EJC", "WJC"),
            ("hand", "WJC", "HND"),
            ("thigh", "HJC", "KJC"),
        ):
            ends[f"{seg}_{s.lower()}"] = (q[s + a], q[s + b])
        ends[f"leg_{s.lower()}"] = (q[s + "KJC"], lmal)
        ends[f"foot_{s.lower()}"] = (heel, tip)
    rows = {
        "head_neck": "head_neck_alt_vert_cerv",
        "trunk": "trunk",
        "arm": "upper_arm",
        "forearm": "forearm",
        "hand": "hand",
        "thigh": "thigh",
        "leg": "shank",
        "foot": "foot",
    }
    assert set(geometry) == set(ends)
    total, weighted = 0.0, 0.0
    for name, (a, b) in ends.items():
        row = table.row(rows[name.split("_")[0] if name != "head_neck" else name])
        expected = a + row.com[1] * (b - a)  # de Leva: CoM along the line between endpoints
        np.testing.assert_allclose(segment_com(geometry[name], table)[0], expected, atol=1e-12)
        total += row.mass_fraction
        weighted = weighted + row.mass_fraction * expected
    names = tuple(geometry)
    per_segment = np.stack([segment_com(geometry[n], table) for n in names], axis=1)
    wbc = whole_body_com(per_segment, segment_mass_fractions(names, table))
    np.testing.assert_allclose(wbc[0], weighted / total, atol=1e-12)


@pytest.mark.parametrize("table", ["dumas", "deleva"])
@pytest.mark.parametrize("sex", ["male", "female"])
def test_hat_parameters_equal_the_full_body_in_the_neutral_posture(table, sex):
    """The HAT's CoM is that of head, trunk and arms stacked with the table's mean lengths, as
    the full-body pipeline computes it for that posture (independent code paths)."""
    tab = load_table(table, sex)
    hat = hat_parameters(tab)
    rows = (
        ("head_neck", "torso", "arm", "forearm", "hand")
        if table == "dumas"
        else ("head_neck_alt_vert_cerv", "trunk", "upper_arm", "forearm", "hand")
    )
    mass = tab.row(rows[0]).mass_fraction + tab.row(rows[1]).mass_fraction
    mass += 2 * sum(tab.row(n).mass_fraction for n in rows[2:])
    assert math.isclose(hat.mass_fraction, mass, rel_tol=1e-12)
    length = {k: tab.row(k).mean_length_m for k in rows}
    x, up, right = np.eye(3)[:, None, :]  # (1, 3) each: forward, up, right
    zero = np.zeros((1, 3))
    p = {"LASI": zero - 0.12 * right, "RASI": zero + 0.12 * right, "SACR": zero - 0.15 * x}
    for s, sign in (("L", -1), ("R", 1)):
        p[s + "HJC"] = zero - 0.08 * up + sign * 0.09 * right
        p[s + "KJC"], p[s + "AJC"] = p[s + "HJC"] - 0.4 * up, p[s + "HJC"] - 0.8 * up
        p[s + "KNE"], p[s + "ANK"] = p[s + "KJC"] + sign * right, p[s + "AJC"] + sign * right
        p[s + "HEE"], p[s + "TOE"] = p[s + "AJC"] - 0.1 * x, p[s + "AJC"] + 0.1 * x
    if table == "dumas":
        base = p["LJC"] = zero
        p["CJC"] = base + length["torso"] * up
        p["SUP"], p["CERV"] = p["CJC"] + 0.07 * x, p["CJC"] - 0.07 * x
        p["HV"] = p["CJC"] + length["head_neck"] * up
        shoulder = p["CJC"] - 0.10 * length["torso"] * up  # the HAT's nominal shoulder drop
    else:
        base = mid(p["LHJC"], p["RHJC"])
        p["CJC"] = p["SUP"] = p["CERV"] = base + length["trunk"] * up  # CERV level with SUPR
        p["HV"] = p["CERV"] + length[rows[0]] * up
        shoulder = base + tab.row("trunk_alt_mids_midh").mean_length_m * up
    for name, f, w in (("LFHD", 1, -1), ("RFHD", 1, 1), ("LBHD", -1, -1), ("RBHD", -1, 1)):
        p[name] = p["HV"] + 0.09 * f * x - 0.08 * up + 0.07 * w * right
    for s, sign in (("L", -1), ("R", 1)):
        p[s + "SJC"] = shoulder + sign * 0.18 * right
        p[s + "EJC"] = p[s + "SJC"] - length[rows[2]] * up
        p[s + "WJC"] = p[s + "EJC"] - length["forearm"] * up
        p[s + "HND"] = p[s + "WJC"] - length["hand"] * up
        p[s + "ELB"] = p[s + "EJC"] + sign * 0.03 * right
        p[s + "WRA"], p[s + "WRB"] = p[s + "WJC"] + sign * right, p[s + "WJC"] - sign * right
    geometry = segment_geometry(p, tab, model="full")
    parts = [
        k for k in geometry if k not in ("pelvis",) and not k.startswith(("thigh", "leg", "foot"))
    ]
    coms = np.stack([segment_com(geometry[k], tab) for k in parts], axis=1)
    composed = whole_body_com(coms, segment_mass_fractions(parts, tab))[0]
    expected = base[0] + np.asarray(hat.com_fraction) * hat.reference_length_m
    np.testing.assert_allclose(composed, expected, atol=1e-12)


def test_whole_body_com_small_exact_cases_and_errors():
    coms = np.array([[[0.0, 0, 0], [1.0, 2, 3]], [[1.0, 1, 1], [np.nan, 0, 0]]])
    np.testing.assert_allclose(whole_body_com(coms, np.array([3.0, 1.0]))[0], [0.25, 0.5, 0.75])
    assert np.isnan(whole_body_com(coms, np.array([3.0, 1.0]))[1]).all()  # never drops a segment
    with pytest.raises(ComfusionError, match="2 segments but 3 masses"):
        whole_body_com(coms, np.ones(3))
    with pytest.raises(ComfusionError, match="non-negative"):
        whole_body_com(coms, np.array([1.0, -1.0]))
    with pytest.raises(ComfusionError, match="shape"):
        whole_body_com(coms[0], np.ones(2))


def test_segment_masses_follow_the_body_mass_or_are_absent():
    trial, _ = body_trial(3)
    without = compute_kinematic_com(trial)
    with_mass = compute_kinematic_com(trial, mass_kg=70.0)
    assert without.segment_mass_kg is None
    assert math.isclose(with_mass.segment_mass_kg.sum(), 70.0, rel_tol=1e-12)
    np.testing.assert_array_equal(without.com, with_mass.com)
    np.testing.assert_allclose(without.segment_mass_fraction.sum(), 1.0)
    table = load_table("dumas")
    thigh = without.segment_names.index("thigh_l")
    expected = table.row("thigh").mass_fraction / table.mass_fraction_total()
    assert math.isclose(without.segment_mass_fraction[thigh], expected, rel_tol=1e-12)


def test_segments_option_returns_per_segment_coms_consistent_with_the_whole_body():
    trial, _ = body_trial(4)
    result = compute_kinematic_com(trial, table="deleva", segments=True)
    assert result.segment_com.shape == (4, len(result.segment_names), 3)
    np.testing.assert_allclose(
        whole_body_com(result.segment_com, result.segment_mass_fraction), result.com
    )
    assert compute_kinematic_com(trial).segment_com is None


# ------------------------------------------------------------------------------------------
# invariances


rotations = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.2
)
shifts = st.lists(st.floats(-5, 5), min_size=3, max_size=3)


@settings(max_examples=15, deadline=None)
@given(rotations, shifts, st.sampled_from(["dumas", "deleva"]), st.booleans())
def test_rigid_motion_of_all_markers_moves_the_com_the_same_way(q, shift, table, measured):
    trial, _ = body_trial(4, measurements=MEASUREMENTS if measured else {})
    turn, shift = quaternion_rotation(q), np.array(shift)
    moved = replace(trial, points=trial.points @ turn.T + shift)
    base = compute_kinematic_com(trial, table=table).com
    np.testing.assert_allclose(
        compute_kinematic_com(moved, table=table).com, base @ turn.T + shift, atol=1e-9
    )


@settings(max_examples=10, deadline=None)
@given(rotations, shifts, st.sampled_from(["dumas", "deleva"]))
def test_rigid_motion_with_the_hat_models(q, shift, table):
    trial, _ = body_trial(4)
    turn, shift = quaternion_rotation(q), np.array(shift)
    moved = replace(trial, points=trial.points @ turn.T + shift)
    shoulders = load_markerset("plugin-gait-lowerbody")  # the shoulder markers are there
    upright = replace(
        shoulders,
        name="lower-upright",
        rules=MappingProxyType({**shoulders.rules, "hat": ("pelvis",)}),
    )
    thorax = replace(
        shoulders,
        name="lower-thorax",
        rules=MappingProxyType({**shoulders.rules, "hat": ("thorax",)}),
    )
    up = trial.points[0, PIG_LABELS.index("C7")] - trial.points[0, PIG_LABELS.index("LANK")]
    for markerset, vertical in ((upright, up), (shoulders, None), (thorax, None)):
        base = compute_kinematic_com(trial, table=table, markerset=markerset, vertical=vertical)
        turned_up = None if vertical is None else turn @ vertical
        result = compute_kinematic_com(moved, table=table, markerset=markerset, vertical=turned_up)
        np.testing.assert_allclose(result.com, base.com @ turn.T + shift, atol=1e-9)


def mirrored(trial: Trial, plane_normal: np.ndarray) -> Trial:
    """Reflect all markers through a plane and swap the left and right labels."""
    n = unit(plane_normal)
    reflect = np.eye(3) - 2 * np.outer(n, n)
    swapped = [{"L": "R", "R": "L"}.get(x[0], x[0]) + x[1:] for x in trial.labels]
    return replace(trial, points=trial.points @ reflect.T, labels=tuple(swapped)), reflect


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.2))
def test_mirroring_left_and_right_mirrors_the_com(normal):
    trial, _ = body_trial(4)
    mirror, reflect = mirrored(trial, np.array(normal))
    # de Leva's rows are one-dimensional: the mirror law is exact.
    base = compute_kinematic_com(trial, table="deleva").com
    np.testing.assert_allclose(
        compute_kinematic_com(mirror, table="deleva").com, base @ reflect.T, atol=1e-9
    )
    # Dumas's axial rows (head, torso, pelvis) carry small published lateral CoM offsets, which a
    # mirrored body does not mirror: the difference is exactly twice their weighted sum.
    result = compute_kinematic_com(trial, table="dumas")
    table = load_table("dumas")
    offset = 0.0
    for name in ("head_neck", "torso", "pelvis"):
        g = result.geometry[name]
        fraction = result.segment_mass_fraction[result.segment_names.index(name)]
        offset = offset + fraction * table.row(name).com[2] * g.length[:, None] * g.axes[:, :, 2]
    expected = result.com @ reflect.T - 2 * offset @ reflect.T
    np.testing.assert_allclose(compute_kinematic_com(mirror).com, expected, atol=1e-9)


# ------------------------------------------------------------------------------------------
# gaps and missing data


def moving_trial(n=60):
    """The synthetic body translated along a smooth path (so interpolation has work to do)."""
    markers, _ = build_body(0.2)
    t = np.arange(n) / 100.0
    path = np.stack([1.2 * t + 0.05 * np.sin(6 * t), 0.02 * np.sin(11 * t), 0.1 * t**2], axis=1)
    frames = np.array([[markers[x] + p for x in PIG_LABELS] for p in path])
    return make_trial(frames, first_frame=101)


def test_short_gap_is_filled_by_pchip_and_recorded():
    trial = moving_trial()
    truth = compute_kinematic_com(trial).com
    points = trial.points.copy()
    thi = PIG_LABELS.index("LTHI")
    points[20:25, thi] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)  # a filled gap is not a data problem
        result = compute_kinematic_com(replace(trial, points=points))
    assert result.valid.all()
    np.testing.assert_allclose(result.com, truth, atol=2e-5)
    assert [(g.marker, g.first_frame, g.last_frame, g.filled) for g in result.gaps] == [
        ("LTHI", 121, 125, True)
    ]
    assert any("PCHIP" in note for note in result.notes)


def test_long_gap_is_reconstructed_or_stood_in_and_named_once():
    trial = moving_trial()
    points = trial.points.copy()
    points[10:30, PIG_LABELS.index("RFIN")] = np.nan  # 20 frames > 10
    points[40:43, PIG_LABELS.index("LTOE"), 1] = np.nan  # one coordinate missing: a gap too
    with pytest.warns(DataWarning, match=r"111-130") as caught:
        result = compute_kinematic_com(replace(trial, points=points), max_gap_frames=2)
    assert sum("RFIN" in str(w.message) or "hand_r" in str(w.message) for w in caught) == 1
    assert result.valid.all() and np.isfinite(result.com).all()  # the pelvis is seen throughout
    expected = np.zeros(60, bool)
    expected[10:30] = expected[40:43] = True
    np.testing.assert_array_equal(result.reconstructed, expected)
    records = {(g.marker, g.first_frame, g.last_frame, g.filled) for g in result.gaps}
    assert records == {("RFIN", 111, 130, False), ("LTOE", 141, 143, False)}


def test_gap_at_the_edges_is_never_interpolated_but_reconstructed():
    trial = moving_trial()
    points = trial.points.copy()
    points[:2, PIG_LABELS.index("C7")] = np.nan
    with pytest.warns(DataWarning, match="C7 reconstructed on 2 frames"):
        result = compute_kinematic_com(replace(trial, points=points))
    assert result.valid.all()
    assert all(not g.filled for g in result.gaps)
    np.testing.assert_array_equal(np.flatnonzero(result.reconstructed), [0, 1])
    exact = compute_kinematic_com(trial)
    assert np.abs(result.com - exact.com).max() < 1e-3


def test_pelvis_lost_leaves_kin_nan_there():
    trial = moving_trial()
    points = trial.points.copy()
    points[20:35] = np.nan  # every marker: nothing determines the body there
    with pytest.warns(DataWarning, match="kinematic CoM is NaN on 15 frames"):
        result = compute_kinematic_com(replace(trial, points=points))
    np.testing.assert_array_equal(np.flatnonzero(~result.valid), np.arange(20, 35))


def test_max_gap_frames_is_configurable():
    trial = moving_trial()
    points = trial.points.copy()
    points[20:26, PIG_LABELS.index("LKNE")] = np.nan  # 6 frames
    gappy = replace(trial, points=points)
    assert compute_kinematic_com(gappy, max_gap_frames=6).valid.all()
    with pytest.warns(DataWarning, match="LKNE reconstructed on 6 frames"):
        longer = compute_kinematic_com(gappy, max_gap_frames=5)  # not interpolated: rebuilt
    assert longer.valid.all() and [r.landmark for r in longer.reconstructions] == ["LKNE"]
    with pytest.raises(ComfusionError, match="must not be negative"):
        compute_kinematic_com(gappy, max_gap_frames=-1)
    with pytest.raises(ComfusionError, match="whole number"):
        compute_kinematic_com(gappy, max_gap_frames=2.5)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=30, max_size=30),
    st.integers(1, 25),
    st.integers(1, 4),
)
def test_pchip_fill_stays_between_the_samples_that_bound_the_gap(values, start, length):
    series = np.cumsum(np.array(values))[:, None] * [1.0, -2.0, 0.5]
    stop = min(start + length, len(series) - 1)
    gappy = series.copy()
    gappy[start:stop] = np.nan
    filled, runs = fill_gaps(gappy, max_gap_frames=4)
    assert runs == [(start, stop - 1, True)]
    low = np.minimum(series[start - 1], series[stop])
    high = np.maximum(series[start - 1], series[stop])
    assert np.all(filled[start:stop] >= low - 1e-12) and np.all(filled[start:stop] <= high + 1e-12)
    np.testing.assert_array_equal(filled[~np.isnan(gappy[:, 0])], series[~np.isnan(gappy[:, 0])])


def test_pchip_fill_is_exact_on_straight_lines():
    line = np.arange(20.0)[:, None] * [0.1, 0.2, -0.3] + 1.0
    gappy = line.copy()
    gappy[5:9] = np.nan
    filled, _ = fill_gaps(gappy, 4)
    np.testing.assert_allclose(filled, line, atol=1e-12)


def test_absent_and_never_seen_markers_raise_naming_all_of_them():
    trial = moving_trial(10)
    keep = [i for i, x in enumerate(PIG_LABELS) if x not in ("LTHI", "SACR")]
    points = trial.points[:, keep].copy()
    labels = [PIG_LABELS[i] for i in keep]
    points[:, labels.index("RTHI")] = np.nan
    broken = replace(trial, labels=tuple(labels), points=points)
    with pytest.raises(ComfusionError) as caught:
        compute_kinematic_com(broken, markerset="plugin-gait-fullbody")
    message = str(caught.value)
    assert message.startswith("synthetic.c3d: marker set 'plugin-gait-fullbody' needs markers")
    assert "left lateral thigh wand or thigh-cluster marker (orientation only) (LTHI)" in message
    assert (
        "right lateral thigh wand or thigh-cluster marker (orientation only) (RTHI): no valid"
        in message
    )
    assert "sacrum, midway between the posterior superior iliac spines (SACR|LPSI+RPSI)" in message


def test_a_never_seen_finger_marker_falls_back_to_the_forearm_rule():
    trial = moving_trial(10)
    points = trial.points.copy()
    points[:, PIG_LABELS.index("RFIN")] = np.nan
    result = compute_kinematic_com(replace(trial, points=points))
    assert result.rules["Rhand"] == "forearm" and result.rules["Lhand"] == "chord"
    assert any(note.startswith("right hand: no hand marker") for note in result.notes)
    assert result.valid.all()
    # The hand is 0.6 % of the body: the whole-body CoM moves by millimetres at most.
    assert np.max(np.abs(result.com - compute_kinematic_com(trial).com)) < 0.003


def test_psis_markers_stand_in_for_the_sacrum():
    trial = moving_trial(5)
    sacr = trial.points[:, PIG_LABELS.index("SACR")]
    labels = [x for x in PIG_LABELS if x != "SACR"] + ["LPSI", "RPSI"]
    offset = np.array([0.0, 0.0, 0.05])
    points = np.concatenate(
        [
            np.delete(trial.points, PIG_LABELS.index("SACR"), axis=1),
            (sacr - offset)[:, None],
            (sacr + offset)[:, None],
        ],
        axis=1,
    )
    result = compute_kinematic_com(replace(trial, labels=tuple(labels), points=points))
    np.testing.assert_allclose(result.com, compute_kinematic_com(trial).com, atol=1e-12)


def test_option_errors():
    trial = moving_trial(5)
    with pytest.raises(ComfusionError, match="unknown anthropometric table"):
        compute_kinematic_com(trial, table="winter")
    with pytest.raises(ComfusionError, match="unknown sex"):
        compute_kinematic_com(trial, sex="other")
    with pytest.raises(ComfusionError, match="positive number of kg"):
        compute_kinematic_com(trial, mass_kg=0.0)
    davis_only = replace(load_markerset("plugin-gait-fullbody"), hip=("davis",))
    with pytest.raises(ComfusionError, match="hip rule 'harrington' is not supported"):
        compute_kinematic_com(trial, markerset=davis_only, hip="harrington")
    assert compute_kinematic_com(trial, markerset=davis_only).hip == "davis"  # the set's default
    with pytest.raises(ComfusionError, match="segment geometry needs the points"):
        segment_geometry({"LASI": np.zeros((1, 3))}, load_table("dumas"))


def test_fallbacks_are_named_in_the_notes():
    trial = moving_trial(5)
    result = compute_kinematic_com(replace(trial, subject=SubjectInfo()), hip="davis")
    notes = " | ".join(result.notes)
    for key in (
        "MarkerDiameter",
        "InterAsisDistance",
        "LLegLength",
        "RKneeWidth",
        "LAnkleWidth",
        "RShoulderOffset",
        "LElbowWidth",
        "RWristWidth",
        "LHandThickness",
        "LAsisTrocanterDistance",
    ):
        assert f"{key} not in the file" in notes, key
    assert f"{1000 * DEFAULT_MARKER_DIAMETER_M:.0f} mm assumed" in notes
    assert np.isfinite(result.com).all()
    measured = " | ".join(compute_kinematic_com(trial).notes)
    assert "not in the file" not in measured


def test_hat_models_name_their_uncertainty():
    trial = moving_trial(5)
    result = compute_kinematic_com(trial, markerset="plugin-gait-lowerbody")
    assert result.segment_names[:2] == ("hat", "pelvis")
    assert any(note.startswith("HAT: head, arms and trunk as ONE") for note in result.notes)
    full = compute_kinematic_com(trial)
    # On the synthetic adult, the upright HAT lands within a few cm of the full body.
    assert np.all(np.abs(result.com - full.com) < 0.04)


# ------------------------------------------------------------------------------------------
# real trials


def real(name: str) -> Trial:
    if not (DATA / name).is_file():
        pytest.skip(f"shared data not available at {DATA}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return read_trial(DATA / name)


@pytest.mark.shared
def test_plug_in_gait_joint_centres_match_vicons_own_outputs():
    trial = real("bzoo_HC030A05_walk.c3d")
    result = compute_kinematic_com(trial, hip="davis")
    # Davis is exactly Vicon's hip; the other centres agree to the ~2 mm by which Vicon's lateral
    # offsets differ from (width + MarkerDiameter) / 2.
    for mine, vicon, bound in (
        ("LHJC", "LHJC", 1e-4),
        ("RHJC", "RHJC", 1e-4),
        ("LKJC", "LFEO", 3e-3),
        ("RKJC", "RFEO", 3e-3),
        ("LAJC", "LTIO", 3e-3),
        ("RAJC", "RTIO", 3e-3),
        ("LSJC", "LCLO", 3e-3),
        ("REJC", "RHUO", 3e-3),
        ("LWJC", "LRAO", 3e-3),
    ):
        difference = np.abs(np.nanmean(result.joint_centres[mine] - trial.point(vicon), axis=0))
        assert np.all(difference < bound), (mine, difference)


@pytest.mark.shared
@pytest.mark.parametrize("table", ["dumas", "deleva"])
def test_kin_against_vicons_centre_of_mass(table):
    """Bound: Vicon's Plug-in Gait CoM (Dempster table) sits 49 mm anterior of the contact
    wrench's central axis in this walk and 31 mm anterior of the static trial's mean CoP, where
    Dumas's kin is within 1 and 8 mm; so up to 60 mm apart in progression (y), while the
    tables agree to 15 mm across and vertically. Decimetres would be a bug."""
    trial = real("bzoo_HC030A05_walk.c3d")
    difference = compute_kinematic_com(trial, table=table).com - trial.point("CentreOfMass")
    mean = np.nanmean(difference, axis=0)
    assert abs(mean[0]) < 0.015 and abs(mean[2]) < 0.015 and abs(mean[1]) < 0.060
    # The shapes agree: what remains after the offset is below 1 cm RMS on every axis.
    assert np.all(np.sqrt(np.nanmean((difference - mean) ** 2, axis=0)) < 0.010)


@pytest.mark.shared
def test_static_kin_sits_over_the_mean_centre_of_pressure():
    from comfusion.plates import plate_wrench

    trial = real("bzoo_HC030A01_static.c3d")
    cop = np.nanmean(plate_wrench(trial.plates[0]).cop, axis=0)
    for table in ("dumas", "deleva"):
        com = np.nanmean(compute_kinematic_com(trial, table=table).com, axis=0)
        assert np.all(np.abs(com[:2] - cop[:2]) < 0.015), table


@pytest.mark.shared
def test_other_real_trials_are_served_or_refused_clearly():
    jump = compute_kinematic_com(real("c3dorg_mac_sample_jump2.c3d"))
    assert jump.markerset == "helen-hayes" and jump.valid.all()
    assert jump.geometry["hat"].length[0] > 0.3
    running = compute_kinematic_com(
        real("pyorerun_running_0002.c3d"), markerset="example-qualisys-running"
    )
    assert running.valid.all() and any("LegLength not in the file" in n for n in running.notes)
    qtm = compute_kinematic_com(real("qtm_cgm2_gait_type5_raw.c3d"))  # LTOE on the midfoot
    assert qtm.markerset == "cgm2" and qtm.valid.all()
    pig = compute_kinematic_com(
        real("qtm_cgm2_gait_type5_raw.c3d"), markerset="plugin-gait-fullbody"
    )
    np.testing.assert_array_equal(qtm.com, pig.com)  # same landmarks, same rules here
    opensim = compute_kinematic_com(real("opensim_walking2.c3d"))
    assert opensim.markerset == "anatomical-landmarks" and opensim.model == "lower+hat"
    with pytest.raises(ComfusionError, match="no built-in marker set matches"):
        compute_kinematic_com(real("c3dorg_type4.c3d"))


@pytest.mark.shared
def test_thirty_seconds_at_100_hz_is_fast():
    trial = real("bzoo_HC030A05_walk.c3d")
    repeats = -(-3000 // trial.n_frames)
    long = replace(trial, points=np.tile(trial.points, (repeats, 1, 1))[:3000])
    compute_kinematic_com(long)  # warm the table caches
    start = time.perf_counter()
    result = compute_kinematic_com(long)
    elapsed = time.perf_counter() - start
    assert result.com.shape == (3000, 3)
    assert elapsed < 0.5, elapsed  # typically ~0.05 s; generous for slow CI machines


def helen_hayes_trial(medial_first: bool = False) -> tuple[Trial, dict]:
    """The synthetic body labelled as Motion Analysis Cortex does: medial knee and ankle markers
    carry the same labels as the lateral ones, toes are L.TO/R.TO, the sacrum VSAC."""
    trial, truth = body_trial(4)
    points = {x: trial.points[:, i] for i, x in enumerate(PIG_LABELS)}
    labels, columns = [], []
    for side in "LR":
        for joint, centre in (("KNE", "KJC"), ("ANK", "AJC")):
            lateral = points[side + joint]
            medial = 2 * truth[side + centre] - lateral  # the epicondyle/malleolus opposite
            pair = [medial, lateral] if medial_first else [lateral, medial]
            labels += [side + joint, side + joint]
            columns += pair
    rename = {"SACR": "VSAC", "LTOE": "L.TO", "RTOE": "R.TO"}
    for x in ("LASI", "RASI", "SACR", "LHEE", "RHEE", "LTOE", "RTOE", "LSHO", "RSHO"):
        labels.append(rename.get(x, x))
        columns.append(points[x])
    return make_trial(np.stack(columns, axis=1), labels=labels, measurements={}), truth


def test_helen_hayes_midpoint_rule_and_swapped_duplicate_labels():
    trial, truth = helen_hayes_trial()
    result = compute_kinematic_com(trial)
    assert result.markerset == "helen-hayes"
    for name in ("LKJC", "RKJC", "LAJC", "RAJC"):
        np.testing.assert_allclose(result.joint_centres[name], truth[name], atol=1e-12)
    swapped, _ = helen_hayes_trial(medial_first=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DataWarning)
        again = compute_kinematic_com(swapped)
    messages = sorted(
        str(w.message).split(" were")[0] for w in caught if "swapped" in str(w.message)
    )
    assert messages == ["LANK and LANM", "LKNE and LKNM", "RANK and RANM", "RKNE and RKNM"]
    assert sum("ONE segment (HAT" in str(w.message) for w in caught) == 1  # said once
    np.testing.assert_allclose(again.com, result.com, atol=1e-12)
    assert sum("were swapped" in note for note in again.notes) == 4
