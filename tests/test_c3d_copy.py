"""The C3D copy (``--format c3d``) read back by two independent readers, ezc3d and the ``c3d``
package: every point, analog channel and parameter of the source equals the copy's (0.01 mm on
points), the added CoM points equal the estimate, gait events are read back, and the labels
follow Plug-in Gait naming, the subject prefix and POINT:LABELS (not only LABELS2)."""

from __future__ import annotations

import dataclasses
import shutil
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import c3d as c3dpkg
import ezc3d
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO, shared_trials
from sim_trials import simulated

from comfusion.app.cli import main
from comfusion.errors import ComfusionError, DataWarning
from comfusion.io.units import LENGTH_UNITS
from comfusion.options import Options
from comfusion.pipeline import estimate
from comfusion.results.c3d_writer import write_c3d_copy

# Parameters the copy changes on purpose: the point list and its count, the float format's
# negative scale, where the data start and the frame count; and ANALOG:OFFSET, which ezc3d
# writes as 0 with the offset already taken out of the samples when the source is an integer
# file (the analogs as read are equal: tested).
CHANGED = {
    ("ANALOG", "OFFSET"),
    ("POINT", "USED"),
    ("POINT", "DATA_START"),
    ("POINT", "SCALE"),
    ("POINT", "FRAMES"),
    ("ROTATION", "DATA_START"),
}
CHANGED_STEMS = {("POINT", "LABELS"), ("POINT", "DESCRIPTIONS")}
MM = 1e-3  # m


@dataclass(frozen=True)
class GaitEvent:
    """Duck-typed stand-in for comfusion.events.GaitEvent (built by another developer)."""

    time_s: float
    frame: int
    side: str
    kind: str
    source: str = "plates"


def _changed(group: str, name: str, replaced: tuple[str, ...] = ()) -> bool:
    stem = name.rstrip("0123456789")
    return group in replaced or (group, name) in CHANGED or (group, stem) in CHANGED_STEMS


def _ezc3d_all_labels(params: dict) -> list[str]:
    labels = list(params["LABELS"]["value"])
    k = 2
    while f"LABELS{k}" in params:
        labels += list(params[f"LABELS{k}"]["value"])
        k += 1
    return labels


def _source_index(old: list[str], new: list[str]) -> list[int]:
    """Where each source point is in the copy: the copy's labels are the source's, in order,
    with two consecutive ones inserted (labels may repeat, as in Cortex files)."""
    assert len(new) == len(old) + 2
    for at in range(len(old) + 1):
        if new[:at] == old[:at] and new[at + 2 :] == old[at:]:
            return [*range(at), *range(at + 2, len(new))]
    raise AssertionError("the copy lost or reordered source points")


def _c3d_read(path: Path):
    """(reader, points (frames, n, 5), analogs (frames, channels, samples), all labels)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with open(path, "rb") as handle:
            reader = c3dpkg.Reader(handle)
            frames = [(p.copy(), a.copy()) for _, p, a in reader.read_frames()]
    labels = [s.strip() for s in reader.get("POINT:LABELS").string_array]
    k = 2
    while reader.get(f"POINT:LABELS{k}") is not None:
        labels += [s.strip() for s in reader.get(f"POINT:LABELS{k}").string_array]
        k += 1
    points = np.array([p for p, _ in frames])
    analogs = np.array([a for _, a in frames])
    return reader, points, analogs, labels


def _texts(values) -> list[str]:
    """String parameter values stripped; a list of only empty strings reads as empty (ezc3d
    writes [''] with a zero width, which reads back as [])."""
    texts = [str(v).strip() for v in values]
    return texts if any(texts) else []


def _compare_ezc3d(source: Path, copy: Path, tolerance: float, replaced=()) -> ezc3d.c3d:
    old, new = ezc3d.c3d(str(source)), ezc3d.c3d(str(copy))
    old_labels = _ezc3d_all_labels(old["parameters"]["POINT"])
    new_labels = _ezc3d_all_labels(new["parameters"]["POINT"])
    index = _source_index(old_labels, new_labels)
    a, b = old["data"]["points"], new["data"]["points"][:, index]
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(b[:3], a[:3], atol=tolerance, equal_nan=True)
    old_meta, new_meta = old["data"]["meta_points"], new["data"]["meta_points"]
    np.testing.assert_allclose(new_meta["residuals"][:, index], old_meta["residuals"], atol=1e-9)
    if old["parameters"]["POINT"]["SCALE"]["value"][0] < 0:
        # float sources; from an integer file ezc3d does not carry the camera bits into floats
        # (the c3d package reads them equal, below)
        np.testing.assert_array_equal(new_meta["camera_masks"][:, index], old_meta["camera_masks"])
    np.testing.assert_array_equal(new["data"]["analogs"], old["data"]["analogs"])
    for group, entries in old["parameters"].items():
        if not group.strip():  # c3dorg_type4 has a nameless group, which ezc3d drops
            continue
        for name, entry in entries.items():
            if name == "__METADATA__" or _changed(group, name, replaced):
                continue
            value = new["parameters"][group][name]["value"]
            if isinstance(entry["value"], np.ndarray):
                np.testing.assert_array_equal(value, entry["value"], err_msg=f"{group}:{name}")
            else:
                assert _texts(value) == _texts(entry["value"]), f"{group}:{name}"
    return new


def _c3d_parameters(reader) -> dict[tuple[str, str], tuple]:
    found = {}
    for _, group in reader.group_items():
        for name, param in group.param_items():
            found[(group.name, name)] = (tuple(param.dimensions), param.bytes_per_element, param)
    return found


def _same_parameter(a, b) -> bool:
    (dims_a, size_a, pa), (dims_b, size_b, pb) = a, b
    if size_a == -1 and size_b == -1:  # strings: the same text (the width may differ)
        if len(dims_a) < 2 or len(dims_b) < 2:
            return pa.string_value.strip() == pb.string_value.strip()
        strip = [s.strip() for s in np.atleast_1d(pa.string_array).ravel()]
        return strip == [s.strip() for s in np.atleast_1d(pb.string_array).ravel()]
    if size_a == 4 or size_b == 4:  # floats: the same values (a DEC file's bytes differ)

        def floats(param):
            return np.asarray(param.float_array if param.dimensions else [param.float_value])

        return size_a == size_b and np.array_equal(floats(pa), floats(pb))

    # integers: the same values (ezc3d writes BYTE parameters as INT)
    def ints(param):
        if not param.dimensions:
            return np.array(
                [param.int8_value if param.bytes_per_element == 1 else param.int16_value]
            )
        return np.asarray(param.int_array)

    return np.array_equal(ints(pa), ints(pb))


def _compare_c3d(source: Path, copy: Path, tolerance: float, replaced=()):
    old, old_points, old_analogs, old_labels = _c3d_read(source)
    new, new_points, new_analogs, new_labels = _c3d_read(copy)
    assert new.point_scale == new.header.scale_factor < 0  # floats, header and POINT agree
    index = _source_index(old_labels, new_labels)
    picked = new_points[:, index]
    np.testing.assert_allclose(picked[..., :3], old_points[..., :3], atol=tolerance)
    np.testing.assert_array_equal(picked[..., 3:], old_points[..., 3:])  # residual, cameras
    np.testing.assert_array_equal(new_analogs, old_analogs)
    old_params, new_params = _c3d_parameters(old), _c3d_parameters(new)
    for key, value in old_params.items():
        if not _changed(*key, replaced):
            assert _same_parameter(value, new_params[key]), f"{key[0]}:{key[1]}"
    return new, new_points, new_labels


def _tolerance(path: Path) -> float:
    """0.01 mm in the file's POINT:UNITS."""
    units = ezc3d.c3d(str(path))["parameters"]["POINT"]["UNITS"]["value"]
    unit = str(units[0]).strip().lower() if len(units) else "mm"
    return 0.01 * MM / LENGTH_UNITS.get(unit, MM)


def _round_trip(source: Path, out: Path, options: Options, events=(), result=None) -> tuple:
    result = result or estimate(source, options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        write_c3d_copy(result, out, events=events)
    tolerance = _tolerance(source)
    replaced = ("EVENT",) if events else ()
    new = _compare_ezc3d(source, out, tolerance, replaced)
    reader, points, labels = _compare_c3d(source, out, tolerance, replaced)
    return result, new, reader, points, labels


def _assert_com_points(result, new, points, labels, names, per_metre):
    """The added points equal the estimate (both readers), invalid where the CoM is NaN."""
    ezc3d_labels = _ezc3d_all_labels(new["parameters"]["POINT"])
    for name, values in zip(names, (result.com, result.kin), strict=True):
        expected = values * per_metre
        missing = ~np.all(np.isfinite(expected), axis=1)
        from_ezc3d = new["data"]["points"][:3, ezc3d_labels.index(name)].T
        np.testing.assert_allclose(from_ezc3d[~missing], expected[~missing], atol=0.01e-3 * 1e3)
        assert np.isnan(from_ezc3d[missing]).all()
        from_c3d = points[:, labels.index(name)]
        np.testing.assert_allclose(from_c3d[~missing, :3], expected[~missing], atol=0.01)
        assert (from_c3d[missing, 3] == -1).all()


def test_simulated_round_trip_both_readers(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    result, new, reader, points, labels = _round_trip(walk, tmp_path / "w.com.c3d", Options())
    assert labels[-2:] == ["CentreOfMass", "CentreOfMassKin"]
    assert [s.strip() for s in reader.point_labels][-2:] == ["CentreOfMass", "CentreOfMassKin"]
    _assert_com_points(result, new, points, labels, ("CentreOfMass", "CentreOfMassKin"), 1000.0)
    descriptions = new["parameters"]["POINT"]["DESCRIPTIONS"]["value"]
    assert "(mm, lab frame)" in descriptions[-1]


def test_labels_are_configurable_and_checked(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    options = Options(c3d_com_labels="COM,KINCOM")
    result, new, _, points, labels = _round_trip(walk, tmp_path / "w.com.c3d", options)
    _assert_com_points(result, new, points, labels, ("COM", "KINCOM"), 1000.0)
    for bad in ("COM", "A,A", "A,B,C", "A B,C", "S:A,B", ","):
        with pytest.raises(ComfusionError, match="c3d-com-labels"):
            Options(c3d_com_labels=bad)
    out = tmp_path / "cli.com.c3d"
    run = CliRunner().invoke(
        main, ["run", str(walk), "--format", "c3d", "-o", str(out), "--c3d-com-labels", "F,K"]
    )
    assert run.exit_code == 0, run.output
    assert _ezc3d_all_labels(ezc3d.c3d(str(out))["parameters"]["POINT"])[-2:] == ["F", "K"]


def _rewrite(source: Path, out: Path, edit) -> Path:
    c3d = ezc3d.c3d(str(source))
    edit(c3d)
    c3d.write(str(out))
    return out


def test_subject_prefix_is_used_where_the_file_uses_one(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)

    def prefix(c3d):
        point = c3d["parameters"]["POINT"]
        point["LABELS"]["value"] = ["Jo:" + label for label in point["LABELS"]["value"]]
        c3d.add_parameter("SUBJECTS", "USES_PREFIXES", [1])
        c3d.add_parameter("SUBJECTS", "LABEL_PREFIXES", ["Jo:"])
        c3d.add_parameter("SUBJECTS", "NAMES", ["Jo"])

    source = _rewrite(walk, tmp_path / "prefixed.c3d", prefix)
    events = [GaitEvent(0.5, 0, "left", "foot_strike")]
    result, new, _, points, labels = _round_trip(source, tmp_path / "p.com.c3d", Options(), events)
    names = ("Jo:CentreOfMass", "Jo:CentreOfMassKin")
    _assert_com_points(result, new, points, labels, names, 1000.0)
    assert list(new["parameters"]["EVENT"]["SUBJECTS"]["value"]) == ["Jo"]


@pytest.mark.parametrize("unit", sorted(LENGTH_UNITS))
def test_every_length_unit_converts_the_com_back(tmp_path, unit):
    """A trial in cm, m, dm, in or ft: the copy's CoM points are in that unit (both readers)."""
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    factor = 1e-3 / LENGTH_UNITS[unit]  # file units per mm

    def convert(c3d):
        c3d["data"]["points"][:3] *= factor
        c3d["parameters"]["POINT"]["UNITS"]["value"] = [unit]

    source = _rewrite(walk, tmp_path / f"in_{unit}.c3d", convert)
    # the estimate of the mm trial, written over the converted copy (the writer's conversion
    # alone: the converted file's plates and subject measurements still say mm)
    result = dataclasses.replace(estimate(walk, Options()), path=source)
    out = tmp_path / f"{unit}.com.c3d"
    result, new, _, points, labels = _round_trip(source, out, Options(), result=result)
    per_metre = 1.0 / LENGTH_UNITS[unit]
    ezc3d_labels = _ezc3d_all_labels(new["parameters"]["POINT"])
    fused = new["data"]["points"][:3, ezc3d_labels.index("CentreOfMass")].T
    ok = np.all(np.isfinite(result.com), axis=1)
    np.testing.assert_allclose(fused[ok] / per_metre, result.com[ok], atol=1e-5)
    from_c3d = points[:, labels.index("CentreOfMass"), :3]
    np.testing.assert_allclose(from_c3d[ok] / per_metre, result.com[ok], atol=1e-5)
    assert f"({unit}, lab frame)" in new["parameters"]["POINT"]["DESCRIPTIONS"]["value"][-2]


def test_more_than_255_points_keep_the_com_in_labels(tmp_path):
    """Both readers list the CoM points from POINT:LABELS (the c3d package's point_labels reads
    LABELS only); the labels they displace move to LABELS2 in order."""
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)

    def widen(c3d):
        point = c3d["parameters"]["POINT"]
        n_frames = c3d["data"]["points"].shape[2]
        extra = 300 - c3d["data"]["points"].shape[1]
        filler = np.ones((4, extra, n_frames))
        filler[:3] = np.arange(extra)[:, None]
        c3d["data"]["points"] = np.concatenate([c3d["data"]["points"], filler], axis=1)
        del c3d["data"]["meta_points"]
        labels = list(point["LABELS"]["value"]) + [f"X{k:03d}" for k in range(extra)]
        point["LABELS"]["value"] = labels[:255]
        c3d.add_parameter("POINT", "LABELS2", labels[255:])
        point["DESCRIPTIONS"]["value"] = [""] * 255
        c3d.add_parameter("POINT", "DESCRIPTIONS2", [""] * (300 - 255))

    source = _rewrite(walk, tmp_path / "wide.c3d", widen)
    before = _ezc3d_all_labels(ezc3d.c3d(str(source))["parameters"]["POINT"])
    assert len(before) == 300
    result, new, reader, points, labels = _round_trip(source, tmp_path / "wide.com.c3d", Options())
    listed = [s.strip() for s in reader.point_labels]
    assert len(listed) == 255 and listed[-2:] == ["CentreOfMass", "CentreOfMassKin"]
    assert labels == before[:253] + ["CentreOfMass", "CentreOfMassKin"] + before[253:]
    _assert_com_points(result, new, points, labels, ("CentreOfMass", "CentreOfMassKin"), 1000.0)


def test_events_are_written_and_read_back_by_both_readers(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    first = int(estimate(walk, Options(method="kinematic")).frame[0])
    offset = (first - 1) / 100.0  # the events' clock counts from the capture's frame 1
    events = [
        GaitEvent(1.25 + offset, first + 125, "right", "foot_off"),
        GaitEvent(0.5 + offset, first + 50, "left", "foot_strike"),
        GaitEvent(61.5 + offset, first + 6150, "right", "foot_strike"),  # past a minute
    ]
    _, new, reader, _, _ = _round_trip(walk, tmp_path / "e.com.c3d", Options(), events)
    event = new["parameters"]["EVENT"]
    assert list(event["LABELS"]["value"]) == ["Foot Strike", "Foot Off", "Foot Strike"]
    assert list(event["CONTEXTS"]["value"]) == ["Left", "Right", "Right"]
    times = np.asarray(event["TIMES"]["value"])
    np.testing.assert_allclose(
        times[0] * 60 + times[1], [0.5 + offset, 1.25 + offset, 61.5 + offset], atol=1e-5
    )
    assert times[0][2] == 1.0
    assert [s.strip() for s in reader.get("EVENT:LABELS").string_array] == [
        "Foot Strike",
        "Foot Off",
        "Foot Strike",
    ]
    assert [s.strip() for s in reader.get("EVENT:CONTEXTS").string_array] == [
        "Left",
        "Right",
        "Right",
    ]
    c3d_times = reader.get("EVENT:TIMES").float_array
    np.testing.assert_allclose(
        c3d_times[:, 0] * 60 + c3d_times[:, 1], times[0] * 60 + times[1], atol=1e-4
    )
    header = list(reader.header.events)
    assert [label.strip() for _, label in header] == ["LFS", "RFO", "RFS"]
    np.testing.assert_allclose([t for t, _ in header], times[0] * 60 + times[1], atol=1e-4)
    assert [s.strip() for s in new["header"]["events"]["events_label"][:3]] == ["LFS", "RFO", "RFS"]


def test_the_files_own_events_are_kept_without_new_ones(tmp_path):
    source = REPO.parent / "shared" / "data" / "bzoo_HC030A05_walk.c3d"
    if not source.is_file():
        pytest.skip("../shared/data is absent")
    out = tmp_path / "b.com.c3d"
    _round_trip(source, out, Options())  # EVENT is compared as an unchanged parameter
    labels = ezc3d.c3d(str(out))["parameters"]["EVENT"]["LABELS"]["value"]
    assert labels[0] == "Foot Strike"


def test_an_existing_centre_of_mass_is_kept_and_ours_renamed(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)

    def vicon_com(c3d):
        point = c3d["parameters"]["POINT"]
        points = c3d["data"]["points"]
        c3d["data"]["points"] = np.concatenate([points, points[:, :1]], axis=1)
        del c3d["data"]["meta_points"]
        point["LABELS"]["value"] = list(point["LABELS"]["value"]) + ["CentreOfMass"]
        point["DESCRIPTIONS"]["value"] = list(point["DESCRIPTIONS"]["value"]) + ["Vicon's"]

    source = _rewrite(walk, tmp_path / "vicon.c3d", vicon_com)
    result = estimate(source, Options())
    with pytest.warns(DataWarning, match="already has a point 'CentreOfMass'"):
        write_c3d_copy(result, tmp_path / "v.com.c3d")
    labels = _ezc3d_all_labels(ezc3d.c3d(str(tmp_path / "v.com.c3d"))["parameters"]["POINT"])
    assert labels[-3:] == ["CentreOfMass", "CentreOfMass_comfusion", "CentreOfMassKin"]


# Real trials that `run` processes, and the options they need.
_REAL_OPTIONS = {
    "pyorerun_running_0002.c3d": {
        "markerset": str(REPO / "anthropometry/markersets/example-qualisys-running.toml")
    },
    "opensim_walking2.c3d": {
        "markerset": str(REPO / "anthropometry/markersets/example-opensim-walking.toml")
    },
}


def _processable(path: Path) -> dict | None:
    options = _REAL_OPTIONS.get(path.name, {})
    for method in ("complementary", "kinematic"):
        try:
            estimate(path, Options(method=method, **options))
        except ComfusionError:
            continue
        except Exception:
            return None
        return {"method": method, **options}
    return None


@pytest.mark.shared
@pytest.mark.parametrize("path", shared_trials(), ids=lambda p: p.stem)
def test_real_trials_round_trip_both_readers(tmp_path, path):
    settings = _processable(path)
    if settings is None:
        pytest.skip(f"{path.name}: comfusion run cannot process it (a one-line error)")
    result, new, reader, points, labels = _round_trip(
        path, tmp_path / "copy.com.c3d", Options(**settings)
    )
    old_labels = _ezc3d_all_labels(ezc3d.c3d(str(path))["parameters"]["POINT"])
    kept = set(_source_index(old_labels, labels))
    fused, kin = (label for k, label in enumerate(labels) if k not in kept)
    assert fused.split(":")[-1].startswith("CentreOfMass") and kin.endswith("CentreOfMassKin")
    units = str(new["parameters"]["POINT"]["UNITS"]["value"][0]).strip()
    _assert_com_points(result, new, points, labels, (fused, kin), 1.0 / LENGTH_UNITS[units])
    listed = [s.strip() for s in reader.point_labels]
    assert fused in listed and kin in listed
    header = (tmp_path / "copy.com.c3d").read_bytes()[:16]
    scale = struct.unpack("<f", header[12:16])[0]
    source_scale = float(ezc3d.c3d(str(path))["parameters"]["POINT"]["SCALE"]["value"][0])
    assert scale == pytest.approx(-abs(source_scale))


def test_copy_of_a_copy_is_still_consistent(tmp_path):
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    first = tmp_path / "first.c3d"
    shutil.copy(walk, first)
    _round_trip(first, tmp_path / "once.c3d", Options(c3d_com_labels="A1,B1"))
    _round_trip(tmp_path / "once.c3d", tmp_path / "twice.c3d", Options(c3d_com_labels="A2,B2"))


@pytest.mark.shared
@pytest.mark.parametrize("path", shared_trials(), ids=lambda p: p.stem)
def test_every_readable_real_file_copies_consistently(tmp_path, path):
    """The writer alone on every real file ezc3d reads, integer-format files included (a
    stand-in estimate of the file's length: the files `run` refuses still copy cleanly)."""
    try:
        n_frames = ezc3d.c3d(str(path))["data"]["points"].shape[2]
    except Exception:
        pytest.skip(f"{path.name}: ezc3d cannot read it")
    walk, _ = simulated("treadmill-walk", 4.0, seed=41)
    base = estimate(walk, Options())
    take = np.arange(n_frames) % base.n_frames
    stand_in = dataclasses.replace(
        base, path=path, frame=np.arange(1, n_frames + 1), com=base.com[take], kin=base.kin[take]
    )
    try:
        _round_trip(path, tmp_path / "copy.c3d", Options(), result=stand_in)
    except ComfusionError as error:
        assert "cannot write" in str(error)
        pytest.skip(str(error))
