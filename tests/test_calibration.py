"""Plate-calibrated kinematics (comfusion.fusion.calibration and its place in the pipeline):
the force-weighted offset and its heading frame on exact cases, the decision and combination
rules, kept calibrations (save, apply, refuse), and simulated trials with ground truth."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_trials import simulated

from comfusion.app.cli import main
from comfusion.errors import ComfusionError, DataWarning
from comfusion.fusion import calibration as cal
from comfusion.pipeline import Options, estimate
from comfusion.results.contract import CSV_COLUMNS, PROVENANCE_KEYS

UP = np.array([0.0, 0.0, 1.0])
FS = 100.0


def turning_subject(n: int = 600, turn_rad: float = np.pi / 2):
    """Hip joint centres (n, 3) m of a subject walking on and turning by ``turn_rad``."""
    yaw = np.linspace(0.0, turn_rad, n)
    right = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros(n)], axis=1)  # +x forward at yaw 0
    centre = np.stack([np.linspace(0, 3, n), np.zeros(n), np.full(n, 0.9)], axis=1)
    return centre - 0.08 * right, centre + 0.08 * right, yaw


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


# ----------------------------------------------------------------------------------------------
# exact cases
# ----------------------------------------------------------------------------------------------


def test_heading_axes_follow_the_hips_and_fall_back_to_the_lab():
    left, right, yaw = turning_subject()
    axes, frame = cal.heading_axes(left, right, UP, FS)
    assert frame == "heading"
    middle = slice(100, 500)  # away from the low pass's ends
    expected_forward = np.stack([np.cos(yaw), np.sin(yaw), 0 * yaw], axis=1)
    np.testing.assert_allclose(axes[middle, 0], expected_forward[middle], atol=0.02)
    np.testing.assert_allclose(axes[:, 1], np.cross(UP, axes[:, 0]), atol=1e-12)
    lab, frame = cal.heading_axes(None, None, UP, FS, 7)
    assert frame == "lab" and lab.shape == (7, 2, 3)
    np.testing.assert_allclose(lab[3], [[1, 0, 0], [0, 1, 0]])


def test_force_weighting_removes_the_angular_momentum_term():
    """cp - c = (up x L_dot) / f_z in stance: weighted by f_z it sums to ΔL (0 over a cycle);
    unweighted it biases the mean."""
    n = 400
    t = np.arange(n) / FS
    left, right, _ = turning_subject(n, 0.0)
    axes, _ = cal.heading_axes(left, right, UP, FS)
    fz = 700 + 500 * np.sin(2 * np.pi * 2 * t)  # light at touch-down and take-off
    moment_rate = 30 * np.sin(2 * np.pi * 2 * t)  # N·m, its integral over whole cycles is zero
    true_offset = np.array([0.012, -0.004])
    kin = np.zeros((n, 3))
    cp = np.zeros((n, 3))
    cp[:, 0] = true_offset[0] + moment_rate / fz
    cp[:, 1] = true_offset[1]
    used = np.ones(n, bool)
    weighted = cal.estimate_offset(kin, cp, fz, used, axes, FS)
    flat = cal.estimate_offset(kin, cp, np.ones(n), used, axes, FS)
    np.testing.assert_allclose(weighted.offset_m, true_offset, atol=2e-4)
    assert abs(flat.offset_m[0] - true_offset[0]) > 5e-3  # what the force weighting avoids
    assert weighted.frames == n and weighted.windows == ((0, n - 1),)
    assert np.all(weighted.se_m >= cal.SE_FLOOR_M)
    unzeroed = cal.estimate_offset(kin, cp, fz, used, axes, FS, zeroed=False)
    np.testing.assert_array_equal(unzeroed.offset_m, weighted.offset_m)
    assert np.all(unzeroed.se_m >= np.hypot(cal.SE_FLOOR_M, cal.UNZEROED_SE_M) - 1e-12)


@settings(max_examples=25, deadline=None)
@given(
    forward=st.floats(-0.05, 0.05),
    left=st.floats(-0.05, 0.05),
    turn=st.floats(-np.pi, np.pi),
)
def test_an_offset_in_the_heading_frame_is_recovered_whatever_the_turn(forward, left, turn):
    lhip, rhip, _ = turning_subject(300, turn)
    axes, _ = cal.heading_axes(lhip, rhip, UP, FS)
    kin = np.zeros((300, 3))
    cp = cal.apply_offset(kin, axes, [forward, left])
    found = cal.estimate_offset(kin, cp, np.full(300, 700.0), np.ones(300, bool), axes, FS)
    np.testing.assert_allclose(found.offset_m, [forward, left], atol=1e-9)


def test_too_few_frames_give_no_offset():
    kin = np.zeros((100, 3))
    axes, _ = cal.heading_axes(None, None, UP, FS, 100)
    used = np.zeros(100, bool)
    used[:10] = True  # 0.1 s < MIN_COMPLETE_S
    assert cal.estimate_offset(kin, kin + 0.01, np.full(100, 700.0), used, axes, FS) is None


def test_decide_applies_only_what_exceeds_its_error():
    offset = cal.KinOffset(np.array([0.010, 0.001]), np.array([0.002, 0.002]), 500, (), "trial",
                           np.zeros(2, bool))  # fmt: skip
    decided = cal.decide(offset)
    assert decided.applied.tolist() == [True, False]
    np.testing.assert_allclose(decided.applied_m, [0.010, 0.0])
    assert "applied except left" in decided.note and "\n" not in decided.note
    none = cal.decide(cal.KinOffset(np.array([0.001, 0.001]), np.array([0.002, 0.002]), 500, (),
                                    "trial", np.zeros(2, bool)))  # fmt: skip
    assert not none.applied.any() and "not applied" in none.note


def test_combine_weighs_by_inverse_variance():
    own = cal.KinOffset(np.array([0.01, 0.0]), np.array([0.002, 0.004]), 100, (), "trial",
                        np.zeros(2, bool))  # fmt: skip
    kept = cal.KinOffset(np.array([0.02, 0.01]), np.array([0.002, 0.002]), 0, (), "calibration k",
                         np.zeros(2, bool))  # fmt: skip
    both = cal.combine(own, kept)
    np.testing.assert_allclose(both.offset_m, [0.015, 0.008])
    left_se = 1 / np.sqrt(1 / 0.004**2 + 1 / 0.002**2)
    np.testing.assert_allclose(both.se_m, [0.002 / np.sqrt(2), left_se])
    assert cal.combine(None, kept) is kept


def test_stance_weighted_cp_keeps_the_weighted_mean():
    n = 600
    t = np.arange(n) / FS
    step = 2 * np.pi * 2.8 * t  # running: 2.8 steps per second
    fz = 900 + 800 * np.sin(step)
    kin = np.zeros((n, 3))
    cp = np.zeros((n, 3))
    cp[:, 0] = 0.01 + 40 * np.sin(step) / fz
    used = np.ones(n, bool)
    used[:50] = False
    out = cal.stance_weighted_cp(cp, kin, fz, used, FS)
    np.testing.assert_array_equal(out[:50], cp[:50])  # not used: as given
    middle = slice(150, 450)
    unweighted_bias = np.mean(cp[middle, 0]) - 0.01
    assert abs(unweighted_bias) > 5e-3  # what the plain low band would keep
    assert abs(np.mean(out[middle, 0]) - 0.01) < 0.1 * abs(unweighted_bias)
    assert np.ptp(out[middle, 0]) < 0.1 * np.ptp(cp[middle, 0])


def test_compatibility_is_checked_against_the_stated_tolerances():
    subject = {"mass_kg": 70.0, "height_m": 1.75, "labels": list("ABCDEFGHIJ"), "table": "dumas",
               "sex": "male", "hip": "harrington", "markerset": "plugin-gait-fullbody"}  # fmt: skip
    record = cal.calibration_record(
        cal.KinOffset(np.array([0.01, 0.0]), np.array([0.002, 0.002]), 100, (), "trial",
                      np.zeros(2, bool)), subject, {"source": "a.c3d"})  # fmt: skip
    cal.check_compatible(record, {**subject, "mass_kg": 72.0})  # 3 %: the same subject
    kept = cal.offset_from_record(record, "k.json")
    np.testing.assert_allclose(kept.offset_m, [0.01, 0.0])
    refusals = {
        "body mass": {"mass_kg": 80.0},
        "stature": {"height_m": 1.60},
        "marker set": {"labels": list("ABCDEFGH")},
        "table": {"table": "deleva"},
    }
    for cause, change in refusals.items():
        with pytest.raises(ComfusionError, match=cause):
            cal.check_compatible(record, {**subject, **change})
    with pytest.raises(ComfusionError, match="not a comfusion calibration"):
        cal.offset_from_record({"offset_mm": 3}, "x.json")


# ----------------------------------------------------------------------------------------------
# simulated trials: the pipeline, outputs, kept calibrations
# ----------------------------------------------------------------------------------------------


def quiet_estimate(path, **settings):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return estimate(path, Options(**settings))


def horizontal_rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x).all(axis=1)]
    return float(np.sqrt(np.mean(np.sum(x[:, :2] ** 2, axis=1))))


@pytest.fixture(scope="module")
def walk():
    return simulated("treadmill-walk", 4.0, seed=41)


def test_a_mismatched_table_is_calibrated_on_the_plates(walk):
    path, truth = walk
    true = truth[:, 1:4]
    result = quiet_estimate(path, table="deleva")
    n = result.n_frames
    assert result.kin_correction is not None and result.kin_correction.applied.any()
    assert horizontal_rms(result.kin_cal - true[:n]) < 0.5 * horizontal_rms(result.kin - true[:n])
    raw = quiet_estimate(path, table="deleva", kin_calibration="off")
    assert raw.kin_correction is None
    np.testing.assert_array_equal(raw.kin_cal, raw.kin)
    np.testing.assert_array_equal(result.kin, raw.kin)  # kin stays the raw model
    assert any("plate calibration of kin" in note for note in result.notes)


def test_the_calibration_is_in_the_outputs_and_their_provenance(walk, tmp_path):
    path, _ = walk
    output = tmp_path / "walk.com.csv"
    assert cli("run", path, "-o", output, "--table", "deleva", "-q").exit_code == 0
    header = output.read_text().splitlines()[0].split(",")
    assert header[: len(CSV_COLUMNS)] == CSV_COLUMNS
    following = [c for c in header[len(CSV_COLUMNS) :] if c.startswith("kin_cal")]
    assert following == ["kin_cal_x", "kin_cal_y", "kin_cal_z"]  # after the contract's header
    record = json.loads((tmp_path / "walk.com.csv.json").read_text())
    assert list(record) == list(PROVENANCE_KEYS)
    correction = record["kin_correction"]
    assert correction["applied"] and correction["complete_frames"] > 100
    assert correction["offset_mm"]["forward"] < -5  # de Leva puts this CoM behind the true one
    assert record["kin_calibration"] == "offset"


def test_a_kept_calibration_helps_a_walkway_pass_of_the_same_subject(tmp_path):
    # the same seed simulates the same body; 8 s of treadmill (4 s left 5 mm in the offset)
    treadmill, _ = simulated("treadmill-walk", 8.0, seed=41)
    walkway, truth = simulated("overground-walk", 6.0, seed=41, n_plates=1)
    kept = tmp_path / "subject.calibration.json"
    done = cli("run", treadmill, "-o", tmp_path / "t.csv", "--save-calibration", kept, "-q")
    assert done.exit_code == 0, done.stderr
    record = json.loads(kept.read_text())
    assert record["format"] == cal.CALIBRATION_FORMAT and record["source_sha256"]
    assert {"mass_kg", "height_m", "labels", "table", "sex", "hip", "comfusion_version"} <= set(
        record
    )
    own = quiet_estimate(walkway)
    helped = quiet_estimate(walkway, calibration=str(kept))
    assert helped.kin_correction.source == f"calibration {kept.name}"
    off = ~helped.wrench_complete
    true = truth[: helped.n_frames, 1:4]
    raw_error = horizontal_rms((helped.kin - true)[off])
    assert horizontal_rms((helped.com - true)[off]) < 0.6 * raw_error
    assert horizontal_rms((helped.com - true)[off]) <= horizontal_rms((own.com - true)[off]) + 1e-3
    # another subject (mass beyond 5 %) is refused in one line
    refused = cli("run", walkway, "-o", tmp_path / "w.csv", "--calibration", kept, "--mass", 60)
    assert refused.exit_code == 1
    assert "another subject: body mass" in refused.stderr
    two = cli("run", treadmill, walkway, "-o", f"{tmp_path}/", "--save-calibration", kept)
    assert two.exit_code != 0 and "one trial's calibration" in two.stderr
