"""Tests for comfusion.body.tables: packaged values against the reference transcription, and the
laws
the tables and their tensors must obey."""

from __future__ import annotations

import csv
import json
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comfusion.body.tables import (
    SEXES,
    TABLE_NAMES,
    AnthropometricTable,
    SegmentRow,
    _parse_table_csv,
    format_table,
    load_table,
    table_as_dict,
)
from comfusion.errors import ComfusionError

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"
ALL_TABLES = [(name, sex) for name in TABLE_NAMES for sex in SEXES]
ALL_ROWS = [
    (name, sex, segment) for name, sex in ALL_TABLES for segment in load_table(name, sex).rows
]
MIRROR = np.diag([1.0, 1.0, -1.0])


def fraction(text: str, divisor: int = 100) -> float:
    """Published decimal as the nearest float of the exact quotient (what the loader must give)."""
    return float(Decimal(text) / divisor)


def dumas_signed(text: str) -> float:
    """Reference notation: "9i" is the imaginary product, i.e. the negative tensor entry."""
    text = text.strip()
    if text.endswith("i"):
        return -fraction(text[:-1])
    return fraction(text)


@pytest.fixture(scope="module")
def reference() -> Path:
    if not (REFERENCE / "NOTES.md").is_file():
        pytest.skip(f"reference tables not available at {REFERENCE}")
    return REFERENCE


def read_reference(reference: Path, file_name: str) -> list[dict[str, str]]:
    with (reference / file_name).open(encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))


# -------------------------------------------------------------------------------------------------
# (a) every packaged value equals the reference transcription


@pytest.mark.shared
def test_dumas_values_equal_reference(reference: Path) -> None:
    # The reference names the original head row "head_neck"; ours keeps that name for the
    # corrigendum row (the one used) and calls the original "head_neck_original".
    rename = {"head_neck": "head_neck_original", "head_neck_corrigendum": "head_neck"}
    seen: dict[str, set[str]] = {sex: set() for sex in SEXES}
    for ref in read_reference(reference, "dumas2007.csv"):
        name = rename.get(ref["segment"], ref["segment"])
        row = load_table("dumas", ref["sex"]).row(name)
        seen[ref["sex"]].add(name)
        assert row.mass_fraction == fraction(ref["mass_pct"]), name
        assert row.com == tuple(fraction(ref[f"com_{a}_pct"]) for a in "xyz"), name
        assert row.gyration == tuple(fraction(ref[k]) for k in ("rxx", "ryy", "rzz")), name
        assert row.products == tuple(dumas_signed(ref[k]) for k in ("rxy", "rxz", "ryz")), name
        assert row.alternative == name.endswith("_alt"), name
        assert row.superseded == (name == "head_neck_original"), name
    for sex in SEXES:
        assert seen[sex] == set(load_table("dumas", sex).rows), sex


@pytest.mark.shared
def test_deleva_values_equal_reference(reference: Path) -> None:
    seen: dict[str, set[str]] = {sex: set() for sex in SEXES}
    for ref in read_reference(reference, "deleva1996.csv"):
        segment, proximal, distal = ref["segment"], ref["proximal_endpoint"], ref["distal_endpoint"]
        if "_alt" in segment:  # contract: <segment>_alt_<proximal>_<distal>, lower case
            base = segment.split("_alt", 1)[0]
            segment = f"{base}_alt_{proximal.lower()}_{distal.lower()}"
        row = load_table("deleva", ref["sex"]).row(segment)
        seen[ref["sex"]].add(segment)
        assert (row.proximal, row.distal) == (proximal, distal), segment
        assert row.mass_fraction == fraction(ref["mass_pct"]), segment
        assert row.com == (0.0, fraction(ref["com_pct_from_proximal"]), 0.0), segment
        radii = (ref["r_sag_pct"], ref["r_long_pct"], ref["r_trans_pct"])  # X, Y, Z
        assert row.gyration == tuple(fraction(r) for r in radii), segment
        assert row.products == (0.0, 0.0, 0.0), segment
        assert row.alternative == ("_alt" in segment), segment
    for sex in SEXES:
        assert seen[sex] == set(load_table("deleva", sex).rows), sex


def notes_lengths(notes: str, start: str, stop: str) -> dict[str, tuple[str, str]]:
    """The "| label | F / M |" table of mean lengths between two markers of NOTES.md."""
    block = notes.split(start, 1)[1].split(stop, 1)[0]
    pattern = re.compile(r"^\s*\|\s*([^|]+?)\s*\|\s*\**([\d.]+)\**\s*/\s*\**([\d.]+)\**", re.M)
    return {m[1]: (m[2], m[3]) for m in pattern.finditer(block)}


DELEVA_LENGTH_LABELS = {
    "head VERT–MIDG": "head_neck",
    "trunk SUPR–MIDH": "trunk",
    "UPT": "upper_trunk",
    "MPT": "middle_trunk",
    "LPT": "lower_trunk",
    "upper arm": "upper_arm",
    "forearm": "forearm",
    "hand": "hand",
    "thigh": "thigh",
    "shank KJC–LMAL": "shank",
    "foot": "foot",
    "head VERT–CERV": "head_neck_alt_vert_cerv",
    "trunk CERV–MIDH": "trunk_alt_cerv_midh",
    "trunk MIDS–MIDH": "trunk_alt_mids_midh",
    "UPT CERV–XYPH": "upper_trunk_alt_cerv_xyph",
    "forearm EJC–STYL": "forearm_alt_ejc_styl",
    "hand WJC–DAC3": "hand_alt_wjc_dac3",
    "hand STYL–DAC3": "hand_alt_styl_dac3",
    "hand STYL–MET3": "hand_alt_styl_met3",
    "shank KJC–AJC": "shank_alt_kjc_ajc",
    "shank KJC–SPHY": "shank_alt_kjc_sphy",
}
DUMAS_LENGTH_LABELS = {
    "torso": "torso",
    "arm": "arm",
    "forearm": "forearm",
    "hand": "hand",
    "pelvis": "pelvis",
    "thigh": "thigh",
    "leg": "leg",
    "foot": "foot",
    "alt torso C7–SUP": "torso_alt",
    "alt hand WJC–FT3": "hand_alt",
    "alt pelvis (ASIS width)": "pelvis_alt",
    "alt foot CAL–toe": "foot_alt",
}


@pytest.mark.shared
def test_mean_lengths_equal_notes(reference: Path) -> None:
    notes = (reference / "NOTES.md").read_text(encoding="utf-8")
    section2, section3 = notes.split("## 3.", 1)
    deleva = notes_lengths(section2, "**Mean segment lengths", "Reference subjects")
    dumas = notes_lengths(section3, "**Mean segment lengths", "**Length definitions")
    for labels, parsed, name in ((DELEVA_LENGTH_LABELS, deleva, "deleva"),
                                 (DUMAS_LENGTH_LABELS, dumas, "dumas")):  # fmt: skip
        assert set(labels) <= set(parsed), f"NOTES tables changed: {set(labels) - set(parsed)}"
        for label, segment in labels.items():
            female, male = parsed[label]
            assert load_table(name, "female").row(segment).mean_length_m == fraction(female, 1000)
            assert load_table(name, "male").row(segment).mean_length_m == fraction(male, 1000)
    # Head & neck lengths are given in prose: "221 / 244 mm ... original" and "253 / 277 mm ...
    # corrigendum" (F / M).
    original = re.search(r"(\d+) / (\d+) mm \(F/M\) in the original", section3)
    corrigendum = re.search(r"(\d+) / (\d+) mm in the corrigendum", section3)
    assert original and corrigendum
    for match, segment in ((original, "head_neck_original"), (corrigendum, "head_neck")):
        assert load_table("dumas", "female").row(segment).mean_length_m == fraction(match[1], 1000)
        assert load_table("dumas", "male").row(segment).mean_length_m == fraction(match[2], 1000)


def test_every_row_has_a_mean_length() -> None:
    for name, sex, segment in ALL_ROWS:
        length = load_table(name, sex).row(segment).mean_length_m
        assert length is not None and 0.05 < length < 0.7, (name, sex, segment)


# -------------------------------------------------------------------------------------------------
# (b) whole-body mass sums, exactly as published


@pytest.mark.parametrize(
    ("name", "sex", "published_pct"),
    [
        ("dumas", "male", "100.2"),
        ("dumas", "female", "99.9"),
        ("deleva", "male", "100.00"),
        ("deleva", "female", "99.99"),
    ],
)
def test_default_mass_sum_is_the_published_sum(name: str, sex: str, published_pct: str) -> None:
    # 1e-12 only absorbs float rounding; any single-digit slip in a mass changes the sum by >= 1e-4.
    assert load_table(name, sex).mass_fraction_total() == pytest.approx(
        fraction(published_pct), abs=1e-12
    )


@pytest.mark.parametrize("sex", SEXES)
def test_deleva_trunk_is_the_sum_of_its_three_parts(sex: str) -> None:
    table = load_table("deleva", sex)
    parts = sum(table.row(s).mass_fraction for s in ("upper_trunk", "middle_trunk", "lower_trunk"))
    assert parts == pytest.approx(table.row("trunk").mass_fraction, abs=1e-12)


@pytest.mark.parametrize(("name", "sex"), ALL_TABLES)
def test_alternative_rows_keep_the_mass_of_their_segment(name: str, sex: str) -> None:
    table = load_table(name, sex)
    for segment, row in table.rows.items():
        if row.alternative:
            base = segment.split("_alt", 1)[0]
            assert row.mass_fraction == table.row(base).mass_fraction, segment


def test_default_segments_follow_the_contract() -> None:
    dumas = load_table("dumas", "female")
    assert dumas.default_segments == (
        "head_neck", "torso", "arm", "forearm", "hand", "pelvis", "thigh", "leg", "foot",
    )  # fmt: skip
    assert dumas.row("head_neck").com != dumas.row("head_neck_original").com  # corrigendum used
    deleva = load_table("deleva", "male")
    assert deleva.default_segments == (
        "head_neck", "trunk", "upper_arm", "forearm", "hand", "thigh", "shank", "foot",
    )  # fmt: skip
    assert [(deleva.row(s).proximal, deleva.row(s).distal) for s in ("head_neck", "shank")] == [
        ("VERT", "MIDG"),
        ("KJC", "LMAL"),
    ]


# -------------------------------------------------------------------------------------------------
# (c) inertia tensors and CoM positions


@pytest.mark.parametrize(("name", "sex", "segment"), ALL_ROWS)
def test_tensor_symmetric_positive_definite_and_mirrored(name: str, sex: str, segment: str) -> None:
    table = load_table(name, sex)
    right = table.inertia_tensor(segment, 1.0, 1.0)
    assert right.shape == (3, 3)
    np.testing.assert_array_equal(right, right.T)
    assert np.linalg.eigvalsh(right).min() > 0.0
    np.testing.assert_allclose(np.diag(right), np.square(table.row(segment).gyration), rtol=1e-15)
    if segment in table.bilateral_segments:
        left = table.inertia_tensor(segment, 1.0, 1.0, side="left")
        np.testing.assert_array_equal(left, MIRROR @ right @ MIRROR)
        np.testing.assert_allclose(np.linalg.eigvalsh(left), np.linalg.eigvalsh(right), atol=1e-15)
        np.testing.assert_array_equal(
            table.com_in_scs(segment, 1.0, side="left"), MIRROR @ table.com_in_scs(segment, 1.0)
        )


def test_imaginary_products_are_negative_tensor_entries() -> None:
    # Dumas male pelvis: rxy = 25i, rxz = 12i, ryz = 8i; male torso rxy = 18 (real).
    table = load_table("dumas", "male")
    pelvis = table.inertia_tensor("pelvis", 2.0, 0.5)  # m L^2 = 0.5 kg m^2
    assert pelvis[0, 1] == pytest.approx(-0.5 * 0.25**2, rel=1e-12)
    assert pelvis[0, 2] == pytest.approx(-0.5 * 0.12**2, rel=1e-12)
    assert pelvis[1, 2] == pytest.approx(-0.5 * 0.08**2, rel=1e-12)
    assert pelvis[1, 1] == pytest.approx(0.5 * 1.06**2, rel=1e-12)
    assert table.inertia_tensor("torso", 1.0, 1.0)[0, 1] == pytest.approx(0.18**2, rel=1e-12)
    # Left thigh: xz (2i) and yz (7i) change sign, xy (7) does not.
    left = table.inertia_tensor("thigh", 1.0, 1.0, side="left")
    assert (left[0, 1], left[0, 2], left[1, 2]) == pytest.approx((0.07**2, 0.02**2, 0.07**2))


def test_com_in_scs_units_and_de_leva_axis() -> None:
    thigh = load_table("dumas", "male").com_in_scs("thigh", 0.4)
    np.testing.assert_allclose(thigh, [-0.041 * 0.4, -0.429 * 0.4, 0.033 * 0.4], rtol=1e-12)
    shank = load_table("deleva", "female").com_in_scs("shank", 0.5)
    np.testing.assert_allclose(shank, [0.0, 0.4416 * 0.5, 0.0], rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    index=st.integers(0, len(ALL_ROWS) - 1),
    mass=st.floats(0.01, 100.0),
    length=st.floats(0.01, 2.0),
)
def test_tensor_and_com_scale_with_mass_and_length(index: int, mass: float, length: float) -> None:
    name, sex, segment = ALL_ROWS[index]
    table = load_table(name, sex)
    np.testing.assert_allclose(
        table.inertia_tensor(segment, mass, length),
        mass * length**2 * table.inertia_tensor(segment, 1.0, 1.0),
        rtol=1e-12,
        atol=0.0,
    )
    np.testing.assert_allclose(
        table.com_in_scs(segment, length), length * np.asarray(table.row(segment).com), rtol=1e-12
    )


def test_arrays_broadcast_and_nan_propagates() -> None:
    table = load_table("dumas", "female")
    lengths = np.array([0.3, np.nan, 0.4])
    tensors = table.inertia_tensor("leg", 3.0, lengths)
    assert tensors.shape == (3, 3, 3)
    assert np.isnan(tensors[1]).all() and np.isfinite(tensors[[0, 2]]).all()
    np.testing.assert_allclose(tensors[2], table.inertia_tensor("leg", 3.0, 0.4))
    coms = table.com_in_scs("leg", lengths, side="left")
    assert coms.shape == (3, 3) and np.isnan(coms[1]).all()


# -------------------------------------------------------------------------------------------------
# (d) errors the user can act on


@pytest.mark.parametrize(
    ("call", "hint"),
    [
        (lambda: load_table("zatsiorsky"), "dumas, deleva"),
        (lambda: load_table("dumas", "child"), "male, female"),
        (lambda: load_table("dumas").row("shank"), "thigh"),
        (lambda: load_table("deleva").row("leg"), "shank"),
        (lambda: load_table("deleva").inertia_tensor("thigh", 1.0, 1.0, side="up"), "left"),
        (lambda: load_table("dumas").inertia_tensor("torso", 1.0, 1.0, side="left"), "limb"),
        (lambda: load_table("dumas").inertia_tensor("thigh", -1.0, 0.4), "negative"),
        (lambda: load_table("dumas").com_in_scs("thigh", -0.4), "negative"),
    ],
)
def test_unknown_names_and_bad_arguments_raise(call, hint: str) -> None:
    with pytest.raises(ComfusionError, match=re.escape(hint)):
        call()


def test_tables_are_cached_and_read_only() -> None:
    table = load_table("dumas", "female")
    assert load_table(" Dumas ", "FEMALE") is table
    with pytest.raises(TypeError):
        table.rows["thigh"] = table.rows["leg"]  # type: ignore[index]


def packaged_text(name: str) -> str:
    from importlib.resources import files

    file_name = {"dumas": "dumas2007.csv", "deleva": "deleva1996.csv"}[name]
    return files("comfusion.anthropometry").joinpath(file_name).read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("name", "corrupt", "message"),
    [
        ("dumas", lambda t: t.replace(",p_yz_pct,", ",p_zy_pct,", 1), "missing columns p_yz_pct"),
        ("deleva", lambda t: t.replace(",43.46,44.86,", ",nan,44.86,", 1), "not finite"),
        ("deleva", lambda t: t.replace(",43.46,44.86,", ",4x,44.86,", 1), "not a number"),
        ("dumas", lambda t: t.replace("\nmale,torso,", "\nmale,torsoo,", 1), "unknown segment"),
        ("dumas", lambda t: t.replace("\nfemale,foot_alt,", "\nfemale,hand_alt,"), "duplicate"),
        ("deleva", lambda t: "\n".join(t.splitlines()[:-1]), "female rows missing"),
    ],
)
def test_validation_on_load_rejects_corrupt_files(name: str, corrupt, message: str) -> None:
    text = packaged_text(name)
    assert _parse_table_csv(name, text, "x.csv")  # the genuine file passes
    broken = corrupt(text)
    assert broken != text
    with pytest.raises(ComfusionError, match=re.escape(message)):
        _parse_table_csv(name, broken, "x.csv")


# -------------------------------------------------------------------------------------------------
# (e) presentation


@pytest.mark.parametrize(("name", "sex"), ALL_TABLES)
def test_format_table_lists_default_segments_and_citation(name: str, sex: str) -> None:
    table = load_table(name, sex)
    text = format_table(table)
    assert text.rstrip().endswith(table.citation)
    lines = text.splitlines()
    first_cells = {line.split()[0].rstrip("*~") for line in lines[3:] if line.strip()}
    assert set(table.rows) <= first_cells
    assert sex in lines[0]
    thigh = next(line for line in lines if line.startswith("thigh ")).split()
    assert thigh[1] == "HJC-KJC"
    assert float(thigh[2]) == pytest.approx(table.row("thigh").mass_fraction * 100, abs=1e-9)
    assert float(thigh[-1]) == pytest.approx(table.row("thigh").mean_length_m * 1000, abs=1e-9)


def test_dumas_citation_names_the_corrigendum() -> None:
    assert "Corrigendum" in load_table("dumas").citation
    assert "1651" in format_table(load_table("dumas", "female"))


@pytest.mark.parametrize(("name", "sex"), ALL_TABLES)
def test_table_as_dict_round_trips_through_json(name: str, sex: str) -> None:
    table = load_table(name, sex)
    data = table_as_dict(table)
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert {"name", "sex", "citation", "units", "segments"} <= data.keys()
    assert (data["name"], data["sex"]) == (name, sex)
    assert [s["segment"] for s in data["segments"]] == list(table.rows)
    rebuilt = {
        s["segment"]: SegmentRow(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in s.items()}
        )
        for s in data["segments"]
    }
    assert rebuilt == dict(table.rows)
    assert data["mass_fraction_total"] == table.mass_fraction_total()


def test_public_types_are_exported() -> None:
    table = load_table("deleva", "female")
    assert isinstance(table, AnthropometricTable)
    assert all(isinstance(row, SegmentRow) for row in table.rows.values())
