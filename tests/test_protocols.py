"""Marker protocols, subject-measurement units and the kinematic sanity rules (issue 12, items
1-3): every built-in protocol on a real file and on a simulated trial with its own labels and
anatomical placement, the fallbacks of set-ups that lack a landmark, label matching, the unit
of PROCESSING lengths decided against the markers, and results that are never decimetres off."""

from __future__ import annotations

import functools
import json
import re
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, shared_file
from hypothesis import given, settings
from hypothesis import strategies as st

import comfusion
from comfusion.body import (
    LANDMARKS,
    RULES,
    compute_kinematic_com,
    detect_markerset,
    load_markerset,
    markerset_coverage,
)
from comfusion.body.markersets import BUILTIN_MARKERSETS
from comfusion.errors import ComfusionError, DataWarning
from comfusion.io import Trial, read_trial
from comfusion.io.subject import decide_measurement_units
from comfusion.io.units import LENGTH_UNITS
from comfusion.options import Options
from comfusion.results.provenance import provenance
from comfusion.sim import SimulationConfig, simulate, write_simulation

MARKERSETS = REPO / "anthropometry" / "markersets"
# The built-in set each simulated protocol must be read with.
PROTOCOL_SETS = {
    "plugin-gait": "plugin-gait-fullbody",
    "cgm2": "cgm2",
    "davis": "davis-bts",
    "ior": "ior-fullbody",
    "helen-hayes": "helen-hayes",
    "codamotion": "codamotion-gait",
    "clusters": "clusters",
    "anatomical": "anatomical-landmarks",
}


def quiet(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return function(*args, **kwargs)


@functools.cache
def simulated(protocol: str, scenario: str = "standing", seed: int = 5):
    """A simulated trial with the protocol's labels, as a Trial (read like a lab file)."""
    config = SimulationConfig(scenario=scenario, duration_s=2.0, seed=seed, protocol=protocol)
    sim = simulate(config)
    folder = Path(tempfile.mkdtemp(prefix="comfusion-protocols-"))
    path = write_simulation(sim, folder / f"{protocol}_{scenario}.c3d")[0]
    return quiet(read_trial, path), sim


def as_trial(trial: Trial, drop=(), rename=None, extra=None) -> Trial:
    """``trial`` without the labels ``drop``, relabelled, with extra (label, (n, 3)) points."""
    keep = [i for i, label in enumerate(trial.labels) if label not in drop]
    labels = [trial.labels[i] for i in keep]
    points = trial.points[:, keep]
    for label, values in (extra or {}).items():
        labels.append(label)
        points = np.concatenate([points, values[:, None]], axis=1)
    if rename:
        labels = [rename(label) for label in labels]
    return replace(trial, labels=tuple(labels), points=points)


def marker(trial: Trial, label: str) -> np.ndarray:
    return trial.points[:, trial.labels.index(label)]


def inside_markers(trial: Trial, com: np.ndarray, margin: float = 0.0) -> bool:
    ok = np.isfinite(com).all(axis=1)
    low = np.nanmin(trial.points[ok], axis=1) - margin
    high = np.nanmax(trial.points[ok], axis=1) + margin
    com = com[ok]
    return bool(np.all((com >= low) & (com <= high)))


# ------------------------------------------------------------------------------------------
# every built-in protocol on a real file


REAL = [
    ("ezc3dtest_FP_Type1.c3d", "davis-bts", "lower+hat"),
    ("ezc3dtest_Qualisys.c3d", "ior-fullbody", "full"),
    ("ezc3dtest_FP_Type3.c3d", "clusters", "lower+hat"),
    ("c3dorg_mac_sample_jump2.c3d", "helen-hayes", "lower+hat"),
    ("qtm_cgm2_gait_type5_raw.c3d", "cgm2", "full"),
    ("bzoo_HC030A05_walk.c3d", "plugin-gait-fullbody", "full"),
    ("opensim_walking2.c3d", "anatomical-landmarks", "lower+hat"),
]


@pytest.mark.shared
@pytest.mark.parametrize(("name", "expected", "model"), REAL)
def test_each_protocol_serves_its_real_file(name, expected, model):
    trial = quiet(read_trial, shared_file(name), read_plates=False)
    result = quiet(compute_kinematic_com, trial)
    assert (result.markerset, result.model) == (expected, model)
    assert result.valid.mean() > (0.25 if "opensim" in name else 0.99)  # its medial markers
    assert inside_markers(trial, result.com)


@pytest.mark.shared
@pytest.mark.parametrize(
    ("name", "c7"), [("ezc3dtest_FP_Type1.c3d", "c7"), ("ezc3dtest_Qualisys.c3d", "CV7")]
)
def test_davis_and_ior_kinematic_com_at_the_usual_fraction_of_the_stature(name, c7):
    """FP_Type1 is in metres with Y up, Qualisys in mm with Z up: the CoM lies at 50-62 % of
    the stature, taken as the C7 marker's height over the feet / 0.87 (cervicale height)."""
    trial = quiet(read_trial, shared_file(name), read_plates=False)
    result = quiet(compute_kinematic_com, trial)
    up = np.zeros(3)
    up[int(np.argmax(np.nanmedian(np.abs(marker(trial, c7) - trial.points.mean(1)), 0)))] = 1
    feet = np.nanmin(trial.points @ up, axis=1)
    stature = (marker(trial, c7) @ up - feet) / 0.87
    fraction = np.nanmedian((result.com @ up - feet) / stature)
    assert 0.50 < fraction < 0.62, fraction


@pytest.mark.shared
def test_helen_hayes_as_evart_writes_it_falls_back_to_the_chord_rules():
    """EVaRT's trial has no medial markers: the chord rules with the wands serve, named once
    per side in the fallbacks (its analog layout is another matter, see the reader)."""
    import ezc3d

    labels = ezc3d.c3d(str(shared_file("c3dorg_evart_badfp.c3d")))["parameters"]["POINT"]["LABELS"][
        "value"
    ]
    assert detect_markerset(labels).name == "helen-hayes"
    plan = load_markerset("helen-hayes").plan(labels)
    assert plan.rule("knee", "L") == plan.rule("ankle", "R") == "chord"
    assert plan.fallbacks[0].startswith("left and right knee: no medial epicondyle marker")
    assert sum("no medial" in line for line in plan.fallbacks) == 2  # one line per joint


# ------------------------------------------------------------------------------------------
# every built-in protocol on a simulated trial with its labels and anatomical placement


@pytest.mark.parametrize("protocol", list(PROTOCOL_SETS))
def test_each_simulated_protocol_is_read_by_its_set(protocol):
    trial, sim = simulated(protocol)
    result = quiet(compute_kinematic_com, trial)
    assert result.markerset == PROTOCOL_SETS[protocol]
    # Against Plug-in Gait on the same body: the one-segment upper bodies add 1-3 cm (the
    # clusters set has no shoulder marker: its HAT is kept upright).
    pig = quiet(compute_kinematic_com, simulated("plugin-gait")[0]).com
    bound = {"full": 0.01, "lower+hat": 0.03}[result.model] + 0.01 * (protocol == "clusters")
    assert np.nanmax(np.linalg.norm(result.com - pig, axis=1)) < bound
    # Against the truth: the table's own bias (2-5 cm standing) is common to every protocol.
    assert np.nanmax(np.linalg.norm(result.com - sim.at_frames(sim.com), axis=1)) < 0.08


def test_davis_and_ior_within_3_cm_of_plug_in_gait_on_the_same_walking_body():
    reference, _ = simulated("plugin-gait", "treadmill-walk", seed=3)
    pig = quiet(compute_kinematic_com, reference).com
    for protocol in ("davis", "ior"):
        trial, _ = simulated(protocol, "treadmill-walk", seed=3)
        com = quiet(compute_kinematic_com, trial).com
        assert np.nanmax(np.linalg.norm(com - pig, axis=1)) < 0.03, protocol


# ------------------------------------------------------------------------------------------
# set-ups that lack a landmark: documented fallbacks, said once


def test_davis_without_malleoli_takes_the_ankle_from_the_foot_markers():
    trial, _ = simulated("davis")
    full = quiet(compute_kinematic_com, trial)
    with pytest.warns(DataWarning):
        result = compute_kinematic_com(as_trial(trial, drop=("r mall", "l mall")))
    assert result.rules["Lankle"] == result.rules["Rankle"] == "foot"
    assert sum("no malleolus marker" in note for note in result.notes) == 1  # one line
    assert np.nanmax(np.linalg.norm(result.com - full.com, axis=1)) < 0.005
    centre = np.linalg.norm(result.joint_centres["LAJC"] - full.joint_centres["LAJC"], axis=1)
    assert np.nanmedian(centre) < 0.03  # the ankle centre itself: within a few cm


def test_plug_in_gait_dynamic_forms_heels_fib_and_single_wrist_markers():
    trial, _ = simulated("plugin-gait")
    full = quiet(compute_kinematic_com, trial).com
    no_heels = quiet(compute_kinematic_com, as_trial(trial, drop=("LHEE", "RHEE")))
    assert no_heels.rules["Lfoot"] == "toe" and no_heels.model == "full"
    assert np.nanmax(np.linalg.norm(no_heels.com - full, axis=1)) < 0.003
    fib = as_trial(trial, rename=lambda x: x.replace("TIB", "FIB"))
    np.testing.assert_allclose(quiet(compute_kinematic_com, fib).com, full, atol=1e-12)
    wrists = {s + "WRI": 0.5 * (marker(trial, s + "WRA") + marker(trial, s + "WRB")) for s in "LR"}
    bars = ("LWRA", "LWRB", "RWRA", "RWRB", "LFIN", "RFIN")
    arms = quiet(compute_kinematic_com, as_trial(trial, drop=bars, extra=wrists))
    assert (arms.rules["Rwrist"], arms.rules["Rhand"]) == ("marker", "forearm")
    assert np.nanmax(np.linalg.norm(arms.com - full, axis=1)) < 0.005


def test_no_head_or_arm_markers_one_segment_said_once():
    trial, _ = simulated("plugin-gait")
    upper = ("LFHD", "RFHD", "LBHD", "RBHD", "LELB", "RELB", "LWRA", "LWRB", "RWRA", "RWRB")
    lower = as_trial(trial, drop=(*upper, "LFIN", "RFIN"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DataWarning)
        result = compute_kinematic_com(lower)
    assert (result.markerset, result.model, result.rules["hat"]) == (
        "plugin-gait-lowerbody",
        "lower+hat",
        "shoulders",
    )
    assert sum("ONE segment (HAT" in str(w.message) for w in caught) == 1  # one warning
    assert sum("ONE" in note and "HAT" in note for note in result.notes) == 1  # one note
    # The IOR set has both models: without arms it serves the HAT from the trial's markers.
    ior, _ = simulated("ior")
    bare = [x for x in ior.labels if not x[2:].startswith(("H", "RSP", "UHE", "WAND3", "WAND4"))]
    result = quiet(compute_kinematic_com, as_trial(ior, drop=set(ior.labels) - set(bare)))
    assert (result.markerset, result.model) == ("ior-fullbody", "lower+hat")
    assert any("the trial has no head or arm markers" in note for note in result.notes)


def test_helen_hayes_empty_medial_duplicate_uses_the_knee_width():
    trial, _ = simulated("helen-hayes")
    points = trial.points.copy()
    second = [i for i, x in enumerate(trial.labels) if x == "LKNE"][1]
    points[:, second] = np.nan  # the repeated label is there, its marker never seen
    result = quiet(compute_kinematic_com, replace(trial, points=points))
    assert result.rules["Lknee"] == "chord" and result.rules["Rknee"] == "midpoint"
    assert any(note.startswith("left knee: no medial epicondyle marker") for note in result.notes)
    assert result.valid.all()


# ------------------------------------------------------------------------------------------
# label matching and detection


@pytest.mark.parametrize(
    "rename",
    [
        lambda x: f"Pat01_{x}",
        lambda x: f"Jane Doe:{x}",
        lambda x: x.lower(),
        lambda x: re.sub(r"^([LR])", r"\1_", x),
    ],
)
def test_case_separators_and_subject_prefixes_are_ignored(rename):
    trial, _ = simulated("plugin-gait")
    base = quiet(compute_kinematic_com, trial)
    result = quiet(compute_kinematic_com, as_trial(trial, rename=rename))
    assert result.markerset == "plugin-gait-fullbody"
    np.testing.assert_array_equal(result.com, base.com)


def test_davis_labels_written_other_ways():
    trial, _ = simulated("davis")
    base = quiet(compute_kinematic_com, trial).com
    for rename in (lambda x: x.upper().replace(" ", "_"), lambda x: "S3-" + x.replace(" ", ".")):
        result = quiet(compute_kinematic_com, as_trial(trial, rename=rename))
        assert result.markerset == "davis-bts"
        np.testing.assert_array_equal(result.com, base)


@settings(max_examples=15, deadline=None)
@given(st.randoms(use_true_random=False))
def test_detection_does_not_depend_on_the_label_order(random):
    for protocol in ("plugin-gait", "cgm2", "ior", "helen-hayes"):
        trial, _ = simulated(protocol)
        labels = list(trial.labels)
        random.shuffle(labels)
        assert detect_markerset(labels).name == PROTOCOL_SETS[protocol]


def test_no_set_fits_error_names_the_nearest_set_by_anatomy():
    trial, _ = simulated("plugin-gait")
    labels = [x for x in trial.labels if x not in ("LASI", "LKNE", "LTHI")]
    with pytest.raises(ComfusionError) as caught:
        detect_markerset(labels)
    message = str(caught.value)
    assert "closest, 'plugin-gait-fullbody'" in message
    assert "left anterior superior iliac spine (LASI)" in message
    assert "left lateral femoral epicondyle (LKNE)" in message
    assert "\n" not in message
    coverage = {c.name: c for c in markerset_coverage(labels)}
    assert set(coverage) == set(BUILTIN_MARKERSETS) and not coverage["cgm2"].complete


# ------------------------------------------------------------------------------------------
# the default hip rule is the marker set's, and it is recorded


def test_hip_default_is_the_marker_sets_and_is_recorded(tmp_path):
    assert Options().hip is None
    trial, _ = simulated("plugin-gait")
    estimate = quiet(comfusion.estimate, trial, Options(method="kinematic"))
    assert estimate.options.hip == "harrington"
    assert provenance(estimate)["hip"] == "harrington"
    text = (MARKERSETS / "plugin-gait-lowerbody.toml").read_text()
    text = text.replace('name = "plugin-gait-lowerbody"', 'name = "davis-first"')
    path = tmp_path / "davis-first.toml"
    path.write_text(text.replace('hip = ["harrington", "davis"]', 'hip = ["davis", "harrington"]'))
    chosen = quiet(comfusion.estimate, trial, Options(method="kinematic", markerset=str(path)))
    assert chosen.options.hip == "davis"
    assert any("Davis et al. 1991" in note for note in chosen.notes)
    asked = quiet(
        comfusion.estimate,
        trial,
        Options(method="kinematic", markerset=str(path), hip="harrington"),
    )
    assert asked.options.hip == "harrington"


# ------------------------------------------------------------------------------------------
# units of the subject measurements


def metres_copy(source: Path, target: Path, *, processing_scale: float = 1.0) -> Path:
    """The trial converted to metres (points, plate corners and origins), PROCESSING lengths
    multiplied by ``processing_scale`` (1: left in mm, as Vicon writes them)."""
    import ezc3d

    c3d = ezc3d.c3d(str(source))
    points = c3d["data"]["points"]
    points[:3] *= 1e-3
    c3d["data"]["points"] = points
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    if "FORCE_PLATFORM" in c3d["parameters"]:
        for key in ("CORNERS", "ORIGIN"):
            value = np.asarray(c3d["parameters"]["FORCE_PLATFORM"][key]["value"]) * 1e-3
            c3d.add_parameter("FORCE_PLATFORM", key, value)
    if processing_scale != 1.0:
        for key, entry in c3d["parameters"]["PROCESSING"].items():
            lengths = ("Length", "Width", "Diameter", "Distance", "Offset", "Thickness")
            if not key.startswith("__") and key.endswith(lengths) and key != "HeadOffset":
                c3d.add_parameter("PROCESSING", key, np.asarray(entry["value"]) * processing_scale)
    c3d.write(str(target))
    return target


def test_a_simulated_trial_in_metres_gives_the_same_com(tmp_path):
    trial, _ = simulated("plugin-gait", "treadmill-walk", seed=3)
    metres = metres_copy(trial.path, tmp_path / "metres.c3d")
    before, after = (quiet(comfusion.estimate, p) for p in (trial.path, metres))
    assert np.nanmax(np.abs(after.com - before.com)) < 1e-4
    assert np.nanmax(np.abs(after.kin - before.kin)) < 1e-4
    assert quiet(read_trial, metres).subject.measurement_units["LLegLength"] == "mm"
    # QTM-style: the same measurements written in metres are read as metres.
    qtm = metres_copy(trial.path, tmp_path / "qtm.c3d", processing_scale=1e-3)
    decided = quiet(read_trial, qtm).subject.measurement_units
    assert decided["LLegLength"] == decided["RKneeWidth"] == "m"
    again = quiet(comfusion.estimate, qtm)
    assert np.nanmax(np.abs(again.kin - before.kin)) < 1e-4


@pytest.mark.shared
def test_the_bzoo_walk_in_metres_gives_the_same_com(tmp_path):
    source = shared_file("bzoo_HC030A05_walk.c3d")
    metres = metres_copy(source, tmp_path / "bzoo_m.c3d")
    before, after = (quiet(comfusion.estimate, p) for p in (source, metres))
    assert np.nanmax(np.abs(after.com - before.com)) < 1e-4
    assert after.mass_kg == pytest.approx(before.mass_kg)


def test_inspect_says_how_each_measurement_was_read(tmp_path):
    from click.testing import CliRunner

    from comfusion.app.cli import main

    trial, _ = simulated("plugin-gait")
    metres = metres_copy(trial.path, tmp_path / "m.c3d")
    result = CliRunner().invoke(main, ["inspect", str(metres), "--json"])
    described = json.loads(result.output)
    units = {m["name"]: m for m in described["measurement_units"]}
    assert (
        units["LLegLength"]["unit"] == "mm" and "marker reference" in units["LLegLength"]["basis"]
    )
    assert described["measurements"]["LLegLength"] == pytest.approx(units["LLegLength"]["value_m"])
    assert described["markerset_detected"] == "plugin-gait-fullbody"
    text = CliRunner().invoke(main, ["inspect", str(metres)]).output
    assert "LLegLength" in text and "unit decided by plausibility" in text


@pytest.mark.parametrize(
    ("unit", "written"), [("mm", 940.0), ("cm", 94.0), ("m", 0.94), ("in", 37.0)]
)
def test_leg_length_unit_from_the_marker_reference(unit, written):
    reference = {"LLegLength": (0.90, 0.80, 1.35)}
    values, units, basis = decide_measurement_units({"LLegLength": written}, ("mm",), reference)
    assert units["LLegLength"] == unit
    assert values["LLegLength"] == pytest.approx(written * LENGTH_UNITS[unit])
    assert "marker reference" in basis["LLegLength"]


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["mm", "cm", "m", "in"]),
    st.floats(0.5, 1.2),
    st.floats(0.09, 0.13),
    st.floats(0.9, 1.1),
)
def test_every_length_of_one_unit_is_read_back_in_metres(unit, leg_m, knee_ratio, skin):
    """A lab that writes one unit: the leg length decided against the markers, the knee width
    follows the leg length's unit (it is a plausible fraction of it in that unit only)."""
    scale = LENGTH_UNITS[unit]
    written = {"RLegLength": leg_m / scale, "RKneeWidth": knee_ratio * leg_m / scale}
    reference = {"RLegLength": (leg_m / skin, 0.80, 1.35)}
    values, units, _ = decide_measurement_units(written, ("mm",), reference)
    assert units == {"RLegLength": unit, "RKneeWidth": unit}
    assert values["RKneeWidth"] == pytest.approx(knee_ratio * leg_m)


def test_a_measurement_no_unit_makes_plausible_is_not_used():
    trial, _ = simulated("plugin-gait")
    subject = trial.subject
    written = {**subject.measurements_written, "LKneeWidth": 5000.0}
    _, units, _ = decide_measurement_units(written)
    broken = replace(
        subject,
        measurements={k: v for k, v in subject.measurements.items() if k != "LKneeWidth"},
        measurements_written=written,
        measurement_units=units,
    )
    with pytest.warns(DataWarning, match="LKneeWidth are implausible in every unit"):
        result = compute_kinematic_com(replace(trial, subject=broken))
    assert any("LKneeWidth 5000 not used" in note for note in result.notes)
    assert any("LKneeWidth not in the file: RKneeWidth used" in note for note in result.notes)


# ------------------------------------------------------------------------------------------
# kinematic sanity: nothing decimetres off is ever a result


def test_points_in_the_wrong_unit_are_refused():
    trial, _ = simulated("plugin-gait")
    with pytest.raises(ComfusionError, match="wrong point units or labels"):
        quiet(compute_kinematic_com, replace(trial, points=trial.points * 1000.0))


def test_a_marker_swapped_on_some_frames_leaves_those_frames_nan():
    trial, _ = simulated("plugin-gait")
    clean = quiet(compute_kinematic_com, trial).com
    points = trial.points.copy()
    left, right = trial.labels.index("LKNE"), trial.labels.index("RKNE")
    points[80:95, [left, right]] = points[80:95, [right, left]]
    with pytest.warns(DataWarning, match="frames 81-95"):
        result = compute_kinematic_com(replace(trial, points=points))
    assert np.isnan(result.com[80:95]).all() and not result.valid[80:95].any()
    np.testing.assert_allclose(result.com[:80], clean[:80], atol=1e-12)


def test_labels_wrong_throughout_are_refused():
    trial, _ = simulated("plugin-gait")
    swap = {"LKNE": "LTOE", "LTOE": "LKNE"}
    with pytest.raises(ComfusionError, match=r"wrong units, labels|labels on the wrong markers"):
        quiet(compute_kinematic_com, as_trial(trial, rename=lambda x: swap.get(x, x)))


@settings(max_examples=25, deadline=None)
@given(
    st.sampled_from(["plugin-gait", "davis", "ior"]),
    st.integers(0, 200),
    st.integers(0, 180),
    st.integers(1, 15),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1),
    st.floats(0.3, 1.0),
)
def test_a_jumping_marker_never_moves_the_result_by_decimetres(
    protocol, which, start, length, direction, size
):
    trial, _ = simulated(protocol)
    clean = quiet(compute_kinematic_com, trial).com
    points = trial.points.copy()
    jump = size * np.asarray(direction) / np.linalg.norm(direction)
    points[start : start + length, which % len(trial.labels)] += jump
    try:
        result = quiet(compute_kinematic_com, replace(trial, points=points))
    except ComfusionError:
        return  # refused in one line: not a wrong number
    error = np.linalg.norm(result.com - clean, axis=1)
    assert np.nanmax(error, initial=0.0) < 0.02


# ------------------------------------------------------------------------------------------
# the landmark names are documented in a file the wheel ships


def test_landmarks_and_rules_are_documented_in_landmarks_md():
    text = (MARKERSETS / "LANDMARKS.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `(\w+)` \| ([^|]+) \|", text, flags=re.M))
    for name, meaning in LANDMARKS.items():
        key = name if name in rows else name[1:]
        expected = meaning.split(" ", 1)[1] if key != name else meaning
        assert rows.get(key, "").strip() == expected, name
    for joint, rules in RULES.items():
        for rule in rules:
            assert f"| {joint} | `{rule}` |" in text, (joint, rule)
    assert "LANDMARKS.md" in (MARKERSETS / "plugin-gait-fullbody.toml").read_text()
    assert "markersets/*.md" in (REPO / "pyproject.toml").read_text()


def test_every_builtin_toml_maps_documented_landmarks_and_names_a_default_hip():
    for name in BUILTIN_MARKERSETS:
        markerset = load_markerset(name)
        assert set(markerset.landmarks) <= set(LANDMARKS)
        assert markerset.hip[0] == "harrington" and markerset.description
