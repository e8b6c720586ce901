"""Marker gaps: reconstruction from rigid clusters and hinges, segments standing in, the fusion
across kinematic gaps, the outputs that say so, and the simulator's realistic gaps."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_trials import rms, simulated

from comfusion.body import compute_kinematic_com
from comfusion.body.reconstruction import (
    MAX_RESIDUAL_M,
    kabsch,
    reconstruct_landmarks,
    segment_stand_ins,
)
from comfusion.errors import DataWarning
from comfusion.io import read_trial
from comfusion.options import Options
from comfusion.pipeline import bridge_kin_gaps, estimate, fusion_inputs
from comfusion.results.csv_writer import estimate_columns
from comfusion.results.provenance import provenance
from comfusion.sim import SimulationConfig, scenario_config
from comfusion.sim.markers import _realistic_gaps

RNG = np.random.default_rng(7)


def rotations(n: int, rng=RNG, scale: float = 1.0) -> np.ndarray:
    """n proper rotations (n, 3, 3) from random rotation vectors of size up to ``scale`` rad."""
    vectors = rng.uniform(-scale, scale, (n, 3))
    out = np.empty((n, 3, 3))
    for k, v in enumerate(vectors):
        angle = np.linalg.norm(v)
        axis = v / angle
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        out[k] = np.eye(3) + np.sin(angle) * skew + (1 - np.cos(angle)) * skew @ skew
    return out


def moving(local: np.ndarray, rot: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Points fixed in a body (k, 3) in the lab as the body moves: (n, k, 3)."""
    return np.einsum("nij,kj->nki", rot, local) + shift[:, None]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 6))
def test_kabsch_recovers_any_rigid_motion(seed, k):
    rng = np.random.default_rng(seed)
    reference = rng.normal(0, 0.1, (k, 3))
    rot = rotations(5, rng, 3.0)
    shift = rng.normal(0, 1, (5, 3))
    got_rot, got_shift = kabsch(reference, moving(reference, rot, shift))
    np.testing.assert_allclose(got_rot, rot, atol=1e-9)
    np.testing.assert_allclose(got_shift, shift, atol=1e-9)


def thorax(n=300, noise=0.0, rng=RNG):
    """Four markers of one rigid body (C7, T10, CLAV, STRN) turning and walking."""
    local = np.array([[-0.08, 0, 0.05], [-0.1, 0, -0.2], [0.08, 0, 0.05], [0.1, 0, -0.12]])
    t = np.arange(n) / 100
    rot = rotations(n, np.random.default_rng(1), 0.4)
    shift = np.stack([1.2 * t, 0.02 * np.sin(6 * t), 1.3 + 0.02 * np.sin(11 * t)], axis=1)
    points = moving(local, rot, shift) + noise * rng.standard_normal((n, 4, 3))
    return dict(zip(("C7", "T10", "CLAV", "STRN"), points.transpose(1, 0, 2), strict=True))


def test_rigid_cluster_fills_a_gap_of_any_length_exactly():
    markers = thorax()
    truth = markers["CLAV"].copy()
    markers["CLAV"][40:260] = np.nan  # 2.2 s, far above any interpolation
    out, filled, records = reconstruct_landmarks(markers, first_frame=101)
    np.testing.assert_allclose(out["CLAV"], truth, atol=1e-9)
    np.testing.assert_array_equal(np.flatnonzero(filled["CLAV"]), np.arange(40, 260))
    (record,) = records
    assert (record.landmark, record.method, record.first_frame, record.last_frame) == (
        "CLAV", "rigid", 141, 360,
    )  # fmt: skip
    assert record.residual_mm < 1e-6 and not record.refused


def test_soft_tissue_noise_gives_a_small_reported_residual():
    markers = thorax(noise=0.004)
    truth = markers["STRN"].copy()
    markers["STRN"][100:200] = np.nan
    out, _, (record,) = reconstruct_landmarks(markers)
    error = np.linalg.norm(out["STRN"][100:200] - truth[100:200], axis=1)
    assert np.median(error) < 0.012
    assert 2 < record.residual_mm < 10 and record.error_mm < 15


def test_a_cluster_that_is_not_rigid_is_refused_and_stays_nan():
    markers = thorax()
    wobble = 0.06 * np.sin(np.arange(300) / 7)[:, None]  # 6 cm: no bone does that
    markers["T10"] = markers["T10"] + wobble
    markers["STRN"] = markers["STRN"] - wobble[::-1]
    markers["CLAV"][100:200] = np.nan
    out, filled, records = reconstruct_landmarks(markers)
    assert np.isnan(out["CLAV"][100:200]).all() and not filled["CLAV"].any()
    assert records and all(r.refused for r in records)
    assert "mm" in records[0].reason and records[0].max_residual_mm > 1e3 * MAX_RESIDUAL_M


def test_hinge_places_a_marker_with_two_partners_on_its_circle():
    # a thigh: hip centre, thigh marker and knee marker rigid, swinging about a fixed hip
    n = 400
    swing = 0.5 * np.sin(2 * np.pi * np.arange(n) / 110)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0] = rot[:, 2, 2] = np.cos(swing)
    rot[:, 0, 2], rot[:, 2, 0] = np.sin(swing), -np.sin(swing)
    rot[:, 1, 1] = 1
    hip = np.array([0.0, 0.0, 0.9])
    local = np.array([[0.0, 0.0, 0.0], [0.02, 0.09, -0.2], [0.0, 0.06, -0.42]])
    thigh = moving(local, rot, np.tile(hip, (n, 1)))
    # one pelvis marker on the swing axis: the knee keeps its angle about the thigh from it
    pelvis = np.tile([[0.0, 0.15, 0.9], [0.1, -0.12, 1.0], [-0.1, 0.0, 1.05]], (n, 1, 1))
    marks = {"LHJC": thigh[:, 0], "LTHI": thigh[:, 1], "LKNE": thigh[:, 2].copy()}
    marks |= dict(zip(("LASI", "RASI", "SACR"), pelvis.transpose(1, 0, 2), strict=True))
    truth = marks["LKNE"].copy()
    marks["LKNE"][150:290] = np.nan
    membership = {"LHJC": "thigh_l", "LTHI": "thigh_l", "LKNE": "thigh_l"}
    membership |= {"LASI": "pelvis", "RASI": "pelvis", "SACR": "pelvis"}
    out, _, (record,) = reconstruct_landmarks(marks, membership=membership)
    assert record.method == "hinge" and {"LHJC", "LTHI"} <= set(record.partners)
    np.testing.assert_allclose(out["LKNE"], truth, atol=1e-9)


def test_a_segment_stands_in_from_its_neighbours_frame():
    n = 50
    rot = rotations(n, np.random.default_rng(3), 0.5)
    origin = RNG.normal(0, 0.3, (n, 3))
    names = ("pelvis", "thigh_l", "leg_l")
    origins = np.stack([origin, origin + 0.1, origin + 0.2], axis=1)
    axes = np.stack([rot, rot, rot], axis=1)
    com = np.stack([origin, origin + rot @ [0.0, 0.0, -0.2], origin + 0.4], axis=1)
    com[10:20, 1] = np.nan  # the thigh cannot be built: from the pelvis's frame
    com[30:35, 2] = np.nan  # the leg: from the thigh's
    com[40:45, 0] = np.nan  # the pelvis never stands in
    out, stand_in = segment_stand_ins(com, names, origins, axes)
    np.testing.assert_allclose(out[10:20, 1], origin[10:20] + rot[10:20] @ [0.0, 0.0, -0.2])
    assert stand_in[10:20, 1].all() and stand_in[30:35, 2].all() and not stand_in[:, 0].any()
    assert np.isnan(out[40:45, 0]).all()


def test_bridge_is_exact_for_the_acceleration_it_integrates():
    fs = 100.0
    t = np.arange(300) / fs
    acc = np.stack([np.sin(3 * t), np.cos(2 * t), 0.5 + 0 * t], axis=1)
    kin = np.stack([-np.sin(3 * t) / 9, -np.cos(2 * t) / 4, 0.25 * t**2], axis=1)
    gappy = kin.copy()
    gappy[120:200] = np.nan
    bridged, mask = bridge_kin_gaps(gappy, acc, np.ones(300, bool), fs)
    np.testing.assert_array_equal(np.flatnonzero(mask), np.arange(120, 200))
    np.testing.assert_allclose(bridged[120:200], kin[120:200], atol=2e-5)  # trapezoid error
    incomplete = np.ones(300, bool)
    incomplete[150] = False  # the wrench is not the body's inside the gap: no bridge
    assert not bridge_kin_gaps(gappy, acc, incomplete, fs)[1].any()


@pytest.fixture(scope="module")
def walk():
    path, truth = simulated("treadmill-walk", 4.0, seed=41)  # shared with other test files
    return read_trial(path), truth[:, 1:4]


def with_gaps(trial, gaps):
    points = trial.points.copy()
    for label, start, stop in gaps:
        points[start:stop, trial.labels.index(label)] = np.nan
    return replace(trial, points=points)


def test_long_gaps_keep_the_kinematic_com_and_the_fused_accuracy(walk):
    trial, truth = walk
    gaps = [("CLAV", 50, 200), ("LKNE", 220, 330), ("RTOE", 250, 350), ("LFHD", 60, 240)]
    gappy = with_gaps(trial, gaps)
    with pytest.warns(DataWarning) as caught:
        result = estimate(gappy, Options())
    messages = [str(w.message) for w in caught]
    for label, _, _ in gaps:  # each reconstructed marker named once, or its segment
        assert sum(label in m for m in messages) <= 1
    assert np.isfinite(result.kin).all() and np.isfinite(result.com).all()
    reference = estimate(trial, Options())
    assert np.abs(result.kin - reference.kin).max() < 0.01
    horizontal = rms(result.com - truth)[:2]
    assert np.all(horizontal <= 1.1 * rms(reference.com - truth)[:2] + 2e-4)
    flagged = np.zeros(trial.n_frames, bool)
    for _, start, stop in gaps:
        flagged[start:stop] = True
    np.testing.assert_array_equal(result.reconstructed, flagged)
    counts = result.reconstruction
    assert counts["markers"] >= 3 and counts["longest_stretch_frames"] >= 150
    assert counts["frames"] == flagged.sum()


def test_fusion_runs_across_a_gap_where_the_pelvis_is_lost(walk):
    trial, truth = walk
    # every marker but the feet's (which tell the plates see every foot): the body is lost
    lost = [label for label in trial.labels if not label.endswith(("HEE", "TOE", "ANK"))]
    gappy = with_gaps(trial, [(label, 200, 260) for label in lost])
    for method in ("complementary", "masuya", "kalman"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            result = estimate(gappy, Options(method=method))
        assert np.isnan(result.kin[200:260]).all()  # kin: the body is undetermined there
        assert np.isfinite(result.com).all()  # the plates carry the fused CoM across
        gap_error = rms(result.com[200:260] - truth[200:260])[:2]
        assert np.all(gap_error < 0.02), method
    complete = np.ones(trial.n_frames, bool)
    complete[220] = False  # incomplete and kin missing: nothing tells the CoM there
    inputs = fusion_inputs(
        result.kin, result.acc, result.cp, complete, result.contact, result.grf,
        result.moment, result.vertical_axis, result.point_rate_hz,
    )  # fmt: skip
    assert not inputs.usable[200:260].any()


def test_outputs_carry_the_reconstructed_column_and_the_counts(walk, tmp_path):
    trial, _ = walk
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        result = estimate(with_gaps(trial, [("STRN", 200, 300)]), Options())
    names = [name for name, _, _ in estimate_columns(result)]
    assert names[names.index("wrench_complete") + 1] == "reconstructed"
    record = provenance(result)
    assert record["reconstruction"]["markers"] == 1
    assert record["reconstruction"]["longest_stretch_frames"] == 100
    json.dumps(record)
    h5py = pytest.importorskip("h5py")
    from comfusion.results.hdf5_writer import write_hdf5

    (group,) = write_hdf5([(result, None)], tmp_path / "study.h5")
    with h5py.File(tmp_path / "study.h5", "r") as h5:
        np.testing.assert_array_equal(h5[group]["reconstructed"][:], result.reconstructed)


def test_realistic_gaps_hit_the_occluded_segments_for_0_2_to_2_s():
    segments = ["head_neck", "torso", "hand_l", "thigh_r", "foot_l", "leg_l", "pelvis"] * 3
    cfg = SimulationConfig(gap_kind="realistic", duration_s=20.0)
    mask = _realistic_gaps(cfg, np.random.default_rng(0), 2000, segments)
    hit = {segments[i].rsplit("_", 1)[0] for i in np.flatnonzero(mask.any(axis=0))}
    assert hit <= {"head", "head_neck", "torso", "hand", "thigh", "foot"} and len(hit) >= 4
    lengths = [stop - start for i in range(len(segments)) for start, stop in _runs(mask[:, i])]
    assert len(lengths) >= 4 and all(15 <= n <= 400 for n in lengths)  # merged runs may grow
    assert not mask[:50].any() and not mask[-50:].any()
    assert scenario_config("standing+gaps").gap_kind == "realistic"


def _runs(mask):
    from comfusion._shared.arrays import runs

    return runs(mask)


def test_a_realistic_gappy_trial_is_covered_wherever_the_pelvis_is_seen():
    path, _ = simulated("treadmill-walk", 3.0, seed=41, gap_kind="realistic", gaps=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        body = compute_kinematic_com(read_trial(path))
    assert body.valid.mean() == 1.0
    assert body.reconstructed.any()
