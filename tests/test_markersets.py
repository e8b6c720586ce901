"""Tests for comfusion.body.markersets: packaged TOML sets, label matching, coverage and
detection."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion.body.markersets import (
    BUILTIN_MARKERSETS,
    LANDMARKS,
    MarkerSet,
    detect_markerset,
    label_candidates,
    load_markerset,
    markerset_coverage,
    parse_markerset,
)
from comfusion.errors import ComfusionError

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def words(text: str) -> list[str]:
    return text.split()


PIG_FULL = words(
    "LFHD RFHD LBHD RBHD C7 T10 CLAV STRN RBAK LSHO LELB LWRA LWRB LFIN RSHO RELB RWRA RWRB "
    "RFIN LASI RASI LPSI RPSI LTHI LKNE LTIB LANK LHEE LTOE RTHI RKNE RTIB RANK RHEE RTOE"
)
PIG_LOWER = words("LASI RASI SACR LTHI LKNE LTIB LANK LHEE LTOE RTHI RKNE RTIB RANK RHEE RTOE")
# Motion Analysis Sample_Jump2.c3d labels (duplicates: the medial knee and ankle markers).
MAC_JUMP = words(
    "THEA FHEA RHEA RSHO ROFF RELB RWRI LSHO LELB LWRI RASI LASI VSAC RTHI RKNE RKNE RSHA RANK "
    "RANK RHEE R.TO LTHI LKNE LKNE LSHA LANK LANK LHEE L.TO VMID VPEL VRHI VLHI"
)

MINIMAL = """
name = "tiny"
model = "lower+hat"
[rules]
hip = "davis"
knee = "midpoint"
ankle = "midpoint"
hat = "pelvis"
[landmarks]
LASI = "LA"
RASI = "RA"
SACR = ["SA", ["LP", "RP"]]
LKNE = "LK"
RKNE = "RK"
LKNM = "LK#2"
RKNM = "RK#2"
LANK = "LN"
RANK = "RN"
LANM = "LM"
RANM = "RM"
LHEE = "LH"
RHEE = "RH"
LTOE = "LT"
RTOE = "RT"
"""


def test_every_packaged_set_loads_and_maps_what_its_rules_need():
    for name in (*BUILTIN_MARKERSETS, "example-qualisys-running"):
        markerset = load_markerset(name)
        assert markerset.name == name
        assert markerset.description
        assert set(markerset.required_landmarks) <= set(markerset.landmarks)
        assert set(markerset.landmarks) <= set(LANDMARKS)
        assert markerset.hip[0] == "harrington"


def test_builtin_models_and_rules():
    full = load_markerset("plugin-gait-fullbody")
    assert full.model == "full" and full.knee == full.ankle == "chord" and full.hat is None
    assert len(full.segments) == 15 and "head_neck" in full.segments and "foot_l" in full.segments
    assert "RBAK" not in full.required_landmarks  # it only tells left from right
    lower = load_markerset("plugin-gait-lowerbody")
    assert lower.model == "lower+hat" and lower.rules["hat"] == ("shoulders", "thorax", "pelvis")
    assert lower.segments[:2] == ("hat", "pelvis") and len(lower.segments) == 8
    helen = load_markerset("helen-hayes")
    assert (helen.knee, helen.ankle, helen.hat) == ("midpoint", "midpoint", "shoulders")


def test_markerset_instance_passes_through():
    markerset = load_markerset("helen-hayes")
    assert load_markerset(markerset) is markerset


def test_load_from_path_and_unknown_names(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(MINIMAL, encoding="utf-8")
    tiny = load_markerset(path)
    assert tiny.name == "tiny" and tiny.source == str(path)
    assert tiny.landmarks["SACR"] == (("SA",), ("LP", "RP"))
    assert tiny.hip == ("davis",)
    with pytest.raises(ComfusionError, match="unknown marker set 'vicon-something'"):
        load_markerset("vicon-something")
    with pytest.raises(ComfusionError, match="does not exist"):
        load_markerset(tmp_path / "absent.toml")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace('name = "tiny"', 'name = ""'), "'name' must be"),
        (lambda t: t.replace('"lower+hat"', '"upper"'), "'model' must be one of"),
        (lambda t: t.replace('knee = "midpoint"', 'knee = "kad"'), "rules.knee must be"),
        (lambda t: t.replace('hip = "davis"', 'hip = ["bell"]'), "rules.hip must be one of"),
        (lambda t: t.replace('LASI = "LA"', 'LASIS = "LA"'), "unknown landmark 'LASIS'"),
        (lambda t: t.replace('LASI = "LA"', ""), "not mapped: LASI"),
        (lambda t: t.replace('LTOE = "LT"', "LTOE = []"), "LTOE: needs at least one label"),
        (lambda t: t.replace('LTOE = "LT"', "LTOE = [[]]"), "LTOE: each alternative"),
        (lambda t: "colour = 1\n" + t, "unknown keys colour"),
        (lambda t: t.replace("[rules]", "[rules]\nspine = 1"), "unknown rules spine"),
        (lambda t: t.replace('"lower+hat"', '"full"'), "rules.hat applies to model 'lower+hat'"),
        (lambda t: t.replace("[landmarks]", "[landmarks\n"), "not valid TOML"),
    ],
)
def test_invalid_definitions_name_the_source_and_cause(edit, message):
    with pytest.raises(ComfusionError, match=re.escape(message)) as caught:
        parse_markerset(edit(MINIMAL), source="lab.toml")
    assert "lab.toml" in str(caught.value)


def test_label_matching_exact_prefix_case_and_occurrence():
    labels = ("Subj:LKNE", "lkne", "RKNE", "RKNE", "LKNE")
    assert label_candidates(labels, "LKNE") == (4,)  # exact wins over loose matches
    assert label_candidates(labels, "rkne") == (2, 3)  # loose: case-insensitive
    assert label_candidates(labels, "RKNE#2") == (3,)
    assert label_candidates(labels, "RKNE#3") == ()
    assert label_candidates(("Subj:LKNE", "lkne"), "LKNE") == (0, 1)  # prefix and case
    assert label_candidates(labels, "LTOE") == ()


def test_alternatives_and_centroids_resolve_in_order():
    tiny = parse_markerset(MINIMAL)
    labels = ["LA", "RA", "LP", "RP", "LK", "LK", "RK", "RK", "LN", "RN", "LM", "RM"]
    labels += ["LH", "RH", "LT", "RT"]
    resolved = tiny.resolve(labels)
    assert resolved["SACR"] == ("LP", "RP")  # SA absent: the centroid alternative
    assert resolved["LKNM"] == ("LK#2",)
    assert tiny.missing(labels) == ()
    assert tiny.resolve([*labels, "SA"])["SACR"] == ("SA",)
    assert tiny.missing([x for x in labels if x != "RP"]) == (
        "sacrum, midway between the posterior superior iliac spines (SA|LP+RP)",
    )


def test_detects_full_body_with_sacrum_psis_and_prefixes():
    assert detect_markerset(PIG_FULL).name == "plugin-gait-fullbody"
    with_sacrum = [x for x in PIG_FULL if x not in ("LPSI", "RPSI")] + ["SACR"]
    assert detect_markerset(with_sacrum).name == "plugin-gait-fullbody"
    prefixed = [f"Jane Doe:{x}" for x in PIG_FULL]
    assert detect_markerset(prefixed).name == "plugin-gait-fullbody"
    assert detect_markerset(PIG_LOWER).name == "plugin-gait-lowerbody"
    assert detect_markerset(MAC_JUMP).name == "helen-hayes"


def test_no_set_served_names_the_closest_and_its_missing_labels():
    labels = [x for x in PIG_LOWER if x not in ("LTHI", "RTIB")] + ["LFHD"]
    with pytest.raises(ComfusionError) as caught:
        detect_markerset(labels)
    message = str(caught.value)
    assert "'plugin-gait-lowerbody'" in message
    assert "LTHI" in message and "RTIB" in message and "LTOE" not in message


@settings(max_examples=40, deadline=None)
@given(st.sets(st.sampled_from(PIG_FULL), max_size=8))
def test_coverage_reports_exactly_the_removed_required_labels(removed):
    labels = [x for x in PIG_FULL if x not in removed]
    coverage = {c.name: c for c in markerset_coverage(labels)}
    full = coverage["plugin-gait-fullbody"]
    # RBAK carries no landmark; without a heel or finger marker the "toe" foot and "forearm"
    # hand rules serve; without the PSIS (and SACR) the sacral landmark is missing.
    served_anyway = {"RBAK", "LPSI", "RPSI", "LHEE", "RHEE", "LFIN", "RFIN"}
    served_anyway -= {side + "HEE" for side in "LR" if side + "TOE" in removed}  # foot unserved
    markerset = load_markerset("plugin-gait-fullbody")
    expected = {
        f"{LANDMARKS[x]} ({markerset.describe(x)})" for x in removed if x not in served_anyway
    }
    reported = set(full.missing)
    if removed & {"LPSI", "RPSI"}:
        expected.add(f"{LANDMARKS['SACR']} (SACR|LPSI+RPSI)")
    assert reported == expected
    assert full.complete == (not expected)


def test_missing_landmark_description_lists_alternatives():
    full = load_markerset("plugin-gait-fullbody")
    assert full.describe("SACR") == "SACR|LPSI+RPSI"
    assert full.describe("LTHI") == "LTHI"


def test_markerset_is_hashable_value():
    full = load_markerset("plugin-gait-fullbody")
    assert isinstance(full, MarkerSet)
    assert hash(full) == hash(load_markerset("plugin-gait-fullbody"))


@pytest.mark.shared
def test_real_trials_are_served_by_the_expected_sets():
    if not DATA.is_dir():
        pytest.skip(f"shared data not available at {DATA}")
    from comfusion.errors import DataWarning
    from comfusion.io import read_trial

    def labels(name):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            return read_trial(DATA / name, read_plates=False).labels

    assert detect_markerset(labels("bzoo_HC030A05_walk.c3d")).name == "plugin-gait-fullbody"
    assert detect_markerset(labels("qtm_cgm2_gait_type5_raw.c3d")).name == "cgm2"
    assert detect_markerset(labels("c3dorg_mac_sample_jump2.c3d")).name == "helen-hayes"
    example = load_markerset("example-qualisys-running")
    assert example.missing(labels("pyorerun_running_0002.c3d")) == ()
    assert detect_markerset(labels("opensim_walking2.c3d")).name == "anatomical-landmarks"
    assert detect_markerset(labels("ezc3dtest_FP_Type1.c3d")).name == "davis-bts"
    assert detect_markerset(labels("ezc3dtest_Qualisys.c3d")).name == "ior-fullbody"
    assert detect_markerset(labels("ezc3dtest_FP_Type3.c3d")).name == "clusters"
    with pytest.raises(ComfusionError, match="lacks the left anterior superior iliac spine"):
        detect_markerset(labels("c3dorg_type4.c3d"))
