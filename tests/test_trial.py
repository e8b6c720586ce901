"""The C3D reader: units, gaps, labels, metadata, and every kind of bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from c3d_factory import patch_parameter, write_c3d
from conftest import shared_file, shared_trials, unstated_outcome

from comfusion.errors import ComfusionError
from comfusion.io import read_trial


def test_points_are_converted_to_metres_with_point_units(tmp_path):
    points = np.tile([1500.0, -20.0, 950.0], (5, 1, 1))
    for unit, factor in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
        path = write_c3d(tmp_path / f"{unit}.c3d", points=points, point_units=unit)
        trial = read_trial(path)
        np.testing.assert_allclose(trial.points[0, 0], points[0, 0] * factor, rtol=1e-6)


def test_gaps_are_nan_whatever_the_exporter_wrote(tmp_path):
    # three markers of a person: foot, hip, head (mm)
    points = np.tile(
        [[100.0, 200.0, 80.0], [150.0, 250.0, 900.0], [120.0, 230.0, 1650.0]], (6, 1, 1)
    )
    points[1, 0] = np.nan  # NaN
    points[2, 1] = 0.0  # all-zero sample
    residuals = np.zeros((1, 3, 6))
    residuals[0, 2, 3] = -1.0  # negative residual, coordinates still written
    path = write_c3d(
        tmp_path / "gaps.c3d", labels=["A", "B", "C"], points=points, residuals=residuals
    )
    trial = read_trial(path)
    assert np.isnan(trial.points[1, 0]).all()
    assert np.isnan(trial.points[2, 1]).all()
    assert np.isnan(trial.points[3, 2]).all()
    assert np.isfinite(trial.points).all(axis=2).sum() == 18 - 3
    np.testing.assert_allclose(trial.gap_fraction(), [1 / 6, 1 / 6, 1 / 6])


def test_labels_prefixes_and_duplicates(tmp_path):
    points = np.tile([1.0, 2.0, 3.0], (4, 3, 1))
    points[:, 1] = np.nan  # the first RKNE is empty: the duplicate with data wins
    path = write_c3d(tmp_path / "labels.c3d", labels=["Subj:LASI", "RKNE", "RKNE"], points=points)
    trial = read_trial(path)
    assert trial.find("LASI") == 0 and trial.find("lasi") == 0
    assert trial.find("RKNE") == 2
    assert trial.find("NOPE") is None
    with pytest.raises(ComfusionError, match="NOPE"):
        trial.point("NOPE")


def test_subject_metadata_and_measurements_in_si(tmp_path):
    path = write_c3d(
        tmp_path / "subject.c3d",
        processing={"Bodymass": 71.5, "Height": 1780.0, "LKneeWidth": 104.0, "MarkerDiameter": 14},
    )
    subject = read_trial(path).subject
    assert subject.body_mass_kg == pytest.approx(71.5)
    assert subject.body_mass_source == "PROCESSING:Bodymass"
    assert subject.height_m == pytest.approx(1.78)
    assert subject.measurements["LKneeWidth"] == pytest.approx(0.104)
    assert subject.measurements["MarkerDiameter"] == pytest.approx(0.014)
    assert read_trial(write_c3d(tmp_path / "none.c3d")).subject.body_mass_kg is None


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (
            {
                ("PROCESSING", "Creation date"): ["2020-05-13"],
                ("PROCESSING", "Creation time"): ["11:57:07"],
            },
            ("2020-05-13 11:57:07", "PROCESSING:Creation date"),
        ),
        ({("TRIAL", "DATE"): ["2021/7/4"]}, ("2021-07-04", "TRIAL:DATE")),
        (
            {("TRIAL", "DATE"): ["25.12.2019"], ("TRIAL", "TIME"): ["9:05"]},
            ("2019-12-25 09:05:00", "TRIAL:DATE"),
        ),
        ({("TRIAL", "DATE"): ["03/04/2021"]}, (None, None)),  # March or April: not taken
        ({("TRIAL", "DATE"): ["2021-02-30"]}, (None, None)),  # no such day
        ({("TRIAL", "DATE"): ["yesterday"]}, (None, None)),
        ({}, (None, None)),
    ],
)
def test_the_session_date_is_the_files_when_unambiguous(tmp_path, extra, expected):
    trial = read_trial(write_c3d(tmp_path / "dated.c3d", extra=extra))
    assert (trial.session_date, trial.session_date_source) == expected


def test_model_outputs_that_are_not_positions_are_left_out(tmp_path):
    points = np.tile([1.0, 2.0, 3.0], (4, 2, 1))
    path = write_c3d(
        tmp_path / "angles.c3d",
        labels=["LASI", "LKneeAngles"],
        points=points,
        extra={("POINT", "ANGLES"): ["LKneeAngles"]},
    )
    assert read_trial(path).labels == ("LASI",)


def test_first_frame_and_time(tmp_path):
    trial = read_trial(write_c3d(tmp_path / "t.c3d", n_frames=7, point_rate=50.0))
    assert trial.first_frame == 1 and trial.n_frames == 7
    np.testing.assert_allclose(trial.time_s, np.arange(7) / 50.0)
    assert trial.duration_s == pytest.approx(7 / 50)


def test_nonexistent_path_and_directory(tmp_path):
    with pytest.raises(ComfusionError, match=r"nothere\.c3d: no such file"):
        read_trial(tmp_path / "nothere.c3d")
    with pytest.raises(ComfusionError, match="directory"):
        read_trial(tmp_path)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "empty file"),
        (b"hello, not a motion capture file\n" * 40, "not a C3D file"),
    ],
)
def test_not_a_c3d(tmp_path, content, message):
    path = tmp_path / "bad.c3d"
    path.write_bytes(content)
    with pytest.raises(ComfusionError, match=message) as info:
        read_trial(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("keep_fraction", [0.02, 0.3, 0.8, 0.97])
def test_truncated_files_are_reported_not_crashed_on(tmp_path, keep_fraction):
    full = write_c3d(tmp_path / "full.c3d", n_frames=400, labels=[f"M{i}" for i in range(20)])
    data = full.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: max(600, int(len(data) * keep_fraction))])
    with pytest.raises(ComfusionError, match=r"truncated|not a C3D"):
        read_trial(cut)


def _body_points(n_frames: int = 50, n_markers: int = 12) -> np.ndarray:
    """A standing person's markers in mm, swaying slowly: feet to head, 0.4 m wide."""
    rng = np.random.default_rng(3)
    base = np.column_stack(
        [rng.uniform(-200, 200, n_markers), rng.uniform(-150, 150, n_markers)]
        + [np.linspace(60.0, 1700.0, n_markers)]
    )
    sway = 5.0 * np.sin(np.linspace(0, 2, n_frames))[:, None, None] * np.array([1.0, 0.5, 0])
    return base[None] + sway


def _labels(n: int = 12) -> list[str]:
    return [f"M{i}" for i in range(n)]


def _set_byte(path, offset: int, value: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] = value
    path.write_bytes(bytes(data))


def test_a_parameter_block_count_past_the_data_start_is_read_as_ezc3d_does(tmp_path):
    # ezc3dtest_read_NOTworking2's layout: the section's block count runs past the header's
    # data start, the records end before it. ezc3d and the c3d package read the data from the
    # header's block; so does comfusion.
    path = write_c3d(tmp_path / "good.c3d", labels=_labels(), points=_body_points())
    reference = read_trial(path)
    start = (path.read_bytes()[0] - 1) * 512
    for blocks in (40, 1):
        _set_byte(path, start + 2, blocks)
        trial = read_trial(path)
        np.testing.assert_array_equal(trial.points, reference.points)


def test_parameter_records_that_run_into_the_data_are_refused(tmp_path):
    path = write_c3d(tmp_path / "good.c3d", labels=_labels(), points=_body_points())
    data = bytearray(path.read_bytes())
    data[16:18] = (2).to_bytes(2, "little")  # header: data at block 2, where the parameters are
    path.write_bytes(bytes(data))
    with pytest.raises(ComfusionError, match="parameter records run to byte"):
        read_trial(path)


def test_an_analog_only_file_is_read_without_points(tmp_path):
    path = write_c3d(
        tmp_path / "analog.c3d", labels=[], points=np.zeros((20, 0, 3)), analogs=np.ones((6, 200))
    )
    trial = read_trial(path)
    assert trial.points.shape == (20, 0, 3) and trial.labels == ()
    assert trial.n_analog_samples == 200


@pytest.mark.parametrize("unit", ["m", "cm", "dm", "in", "ft"])
def test_a_point_unit_the_data_are_not_in_is_refused(tmp_path, unit):
    path = write_c3d(tmp_path / "u.c3d", labels=_labels(), points=_body_points(), point_units=unit)
    with pytest.raises(ComfusionError, match=r"not a human body in POINT:UNITS.*in mm they would"):
        read_trial(path)


def test_points_in_any_length_unit_read_the_same_body(tmp_path):
    millimetres = _body_points()
    reference = read_trial(write_c3d(tmp_path / "mm.c3d", labels=_labels(), points=millimetres))
    for unit, per_mm in (("cm", 0.1), ("m", 1e-3), ("dm", 0.01), ("in", 1 / 25.4)):
        path = write_c3d(
            tmp_path / f"{unit}.c3d",
            labels=_labels(),
            points=millimetres * per_mm,
            point_units=unit,
        )
        np.testing.assert_allclose(read_trial(path).points, reference.points, rtol=1e-6)


def test_missing_point_units_on_metre_data_are_read_as_metres(tmp_path):
    path = write_c3d(tmp_path / "m.c3d", labels=_labels(), points=_body_points() / 1000)
    patch = bytearray(path.read_bytes())
    at = patch.index(b"mm", (patch[0] - 1) * 512)  # POINT:UNITS "mm" -> "??"
    patch[at : at + 2] = b"??"
    path.write_bytes(bytes(patch))
    with pytest.warns(UserWarning, match="read as m"):
        trial = read_trial(path)
    np.testing.assert_allclose(trial.points, _body_points() / 1000, rtol=1e-6)


def test_markers_that_jump_metres_between_frames_are_refused(tmp_path):
    points = _body_points(60)
    points[::2] += 3000.0  # every other frame 3 m away: a misread data section
    path = write_c3d(tmp_path / "jump.c3d", labels=_labels(), points=points)
    with pytest.raises(ComfusionError, match=r"marker samples jump .* the data section is misread"):
        read_trial(path)


def test_a_header_scale_of_minus_zero_on_float_data_is_refused(tmp_path):
    path = write_c3d(tmp_path / "f.c3d", labels=_labels(), points=_body_points())
    data = bytearray(path.read_bytes())
    data[12:16] = bytes.fromhex("00000080")  # -0.0: "integer data", the file holds floats
    path.write_bytes(bytes(data))
    with pytest.raises(ComfusionError, match="declares integer data but the data section holds"):
        read_trial(path)


def test_analog_used_doubled_is_refused_before_ezc3d_reads_the_wrong_stride(tmp_path):
    path = write_c3d(
        tmp_path / "a.c3d", labels=_labels(), points=_body_points(), analogs=np.zeros((6, 500))
    )
    patch_parameter(path, "ANALOG", "USED", [12])
    with pytest.raises(ComfusionError, match=r"ANALOG:USED is 12|wrong stride"):
        read_trial(path)


def test_an_absurd_analog_rate_is_refused_at_once(tmp_path):
    import time

    path = write_c3d(
        tmp_path / "a.c3d", labels=_labels(), points=_body_points(), analogs=np.zeros((6, 500))
    )
    patch_parameter(path, "ANALOG", "RATE", [1e9])
    started = time.perf_counter()
    with pytest.raises(ComfusionError, match="wrong stride"):
        read_trial(path)
    assert time.perf_counter() - started < 1.0


def test_what_the_c3d_library_writes_to_stderr_is_folded_into_the_error(tmp_path):
    """ezc3d writes to file descriptor 2 directly (C++): captured around the call, and left for
    the batch to report when the library kills the process (``terminate called ...``)."""
    import subprocess
    import sys

    from comfusion.io.reader import _native_stderr, native_crash_report

    trial = tmp_path / "crash.c3d"
    code = (
        "import os, sys\n"
        "from pathlib import Path\n"
        "from comfusion.io.reader import _native_stderr\n"
        f"with _native_stderr(Path({str(trial)!r})):\n"
        '    os.write(2, b"terminate called after throwing an instance of "\n'
        "             b\"'std::out_of_range'\\n\")\n"
        "    os.abort()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode != 0 and "terminate" not in done.stderr
    report = native_crash_report(trial)
    assert report == "terminate called after throwing an instance of 'std::out_of_range'"
    assert native_crash_report(trial) is None  # consumed
    with _native_stderr(trial) as said:
        import os

        os.write(2, b"a library message\n")
    assert said == ["a library message"]


def test_zero_frames(tmp_path):
    path = write_c3d(tmp_path / "one.c3d", n_frames=1)
    data = bytearray(path.read_bytes())
    data[8:10] = (0).to_bytes(2, "little")  # header: last frame 0 < first frame 1
    patch = tmp_path / "empty.c3d"
    patch.write_bytes(bytes(data))
    with pytest.raises(ComfusionError, match="zero frames"):
        read_trial(patch)


def _plate_params(plate_type=2, channels=range(1, 7)):
    return {
        "USED": [1],
        "TYPE": [plate_type],
        "CORNERS": np.array([[464.0, 0, 0], [0, 0, 0], [0, 508, 0], [464, 508, 0]]).T[:, :, None],
        "ORIGIN": np.array([[0.0], [0.0], [40.0]]),
        "CHANNEL": np.array(list(channels))[:, None],
    }


def test_no_force_plates_is_not_an_error_for_the_reader(tmp_path):
    trial = read_trial(write_c3d(tmp_path / "markers.c3d"))
    assert trial.plates == () and trial.plate_error is None


def test_unsupported_plate_type_is_named(tmp_path):
    path = write_c3d(
        tmp_path / "type7.c3d",
        analogs=np.zeros((6, 200)),
        force_platform=_plate_params(plate_type=7),
    )
    trial = read_trial(path)
    assert trial.plates == ()
    assert "type 7 is not supported" in trial.plate_error


def test_channel_beyond_the_analog_channels_is_named(tmp_path):
    path = write_c3d(
        tmp_path / "channels.c3d",
        analogs=np.zeros((6, 200)),
        force_platform=_plate_params(channels=[1, 2, 3, 4, 5, 9]),
    )
    trial = read_trial(path)
    assert "channel 9" in trial.plate_error and "6 analog channels" in trial.plate_error


def test_analog_rate_that_is_not_a_multiple_of_the_point_rate(tmp_path):
    path = write_c3d(
        tmp_path / "rate.c3d", analogs=np.zeros((6, 200)), force_platform=_plate_params()
    )
    patch_parameter(path, "ANALOG", "RATE", [1037.5])
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        trial = read_trial(path)
    assert trial.plates == ()
    assert "ANALOG:RATE 1037.5 Hz" in trial.plate_error


# What reading each real trial of ../shared/data gives: "read", or the cause it is refused for.
# A file added to the folder gets only the general law (read, or a one-line error) until its
# outcome is stated here.
READ_OUTCOMES = {
    "bzoo_HC030A01_static.c3d": "read",
    "bzoo_HC030A05_walk.c3d": "read",
    # ANALOG:RATE (1000 Hz) disagrees with the header's 17 samples per 60 Hz frame: ezc3d reads
    # every frame after the first with the wrong stride
    "c3dorg_evart_badfp.c3d": "inconsistent analog layout",
    "c3dorg_mac_sample_jump2.c3d": "read",
    "c3dorg_type4.c3d": "read",
    "ezc3dtest_FP_Type1.c3d": "read",
    "ezc3dtest_FP_Type3.c3d": "read",
    "ezc3dtest_Kistler.c3d": "read",  # analog only: no points, 2 type-3 plates
    "ezc3dtest_Qualisys.c3d": "read",
    # the parameter section's block count (8) runs past the header's data start (block 5); the
    # records end before it, and ezc3d and the c3d package read the data from the header's block
    "ezc3dtest_read_NOTworking2.c3d": "read",
    "opensim_walking2.c3d": "read",
    "pyorerun_running_0002.c3d": "read",
    "qtm_cgm2_gait_type5_raw.c3d": "read",
}


def _real_names() -> list[str]:
    return sorted(set(READ_OUTCOMES) | {p.name for p in shared_trials()})


@pytest.mark.parametrize("name", _real_names())
def test_real_trials_read(name):
    path = shared_file(name)
    if name not in READ_OUTCOMES:  # a new file: the general law until its outcome is stated
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            unstated_outcome(path, read_trial)
        return
    expected = READ_OUTCOMES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if expected != "read":
            with pytest.raises(ComfusionError, match=expected) as info:
                read_trial(path)
            assert name in str(info.value) and "\n" not in str(info.value)
            return
        trial = read_trial(path)
    assert trial.n_frames > 0 and trial.points.shape[2] == 3
    finite = trial.points[np.isfinite(trial.points)]
    if name == "ezc3dtest_Kistler.c3d":  # analog channels only
        assert finite.size == 0 and len(trial.plates) == 2
        return
    assert np.abs(finite).max() < 20.0, "positions are in metres"


def test_real_vicon_metadata():
    trial = read_trial(shared_file("bzoo_HC030A05_walk.c3d"))
    assert trial.subject.body_mass_kg == pytest.approx(45.8, abs=1e-3)
    assert trial.subject.height_m == pytest.approx(1.48)
    assert trial.subject.name == "HC030A"
    assert trial.first_frame == 286 and trial.n_frames == 197
    assert "CentreOfMass" in trial.labels and "LKneeAngles" not in trial.labels
    assert trial.subject.measurements["LKneeWidth"] == pytest.approx(0.102)
    assert trial.session_date is None  # this Nexus export records no creation date


def test_a_real_trial_s_creation_date_reaches_the_provenance():
    from comfusion import Options, estimate
    from comfusion.results.provenance import provenance

    path = shared_file("qtm_cgm2_gait_type5_raw.c3d")
    trial = read_trial(path)
    assert (trial.session_date, trial.session_date_source) == (
        "2020-05-13 11:57:07",
        "PROCESSING:Creation date",
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        record = provenance(estimate(trial, Options(method="kinematic")))
    assert record["session_date"] == "2020-05-13 11:57:07"
    assert record["session_date_source"] == "PROCESSING:Creation date"


def test_a_marker_sample_that_jumps_away_and_back_is_a_gap(tmp_path):
    points = _body_points(30)
    points[12, 3] = [0.0, 0.0, 0.0001]  # a corrupted sample: the marker "at" the origin
    points[20, 5, 0] += 2500.0  # 2.5 m away for one frame
    path = write_c3d(tmp_path / "spike.c3d", labels=_labels(), points=points)
    with pytest.warns(UserWarning, match="2 marker sample"):
        trial = read_trial(path)
    assert np.isnan(trial.points[12, 3]).all() and np.isnan(trial.points[20, 5]).all()
    assert np.isfinite(trial.points).all(axis=2).sum() == 30 * 12 - 2


def test_analog_scales_missing_for_some_channels_are_refused_before_ezc3d(tmp_path):
    """ezc3d indexes ANALOG:SCALE for every channel without a bounds check (a crash, or garbage
    scales): a renamed or short table is refused first."""
    path = write_c3d(
        tmp_path / "a.c3d", labels=_labels(), points=_body_points(), analogs=np.zeros((6, 500))
    )
    from c3d_mutations import _find

    data = bytearray(path.read_bytes())
    record = _find(bytes(data), "ANALOG", "SCALE")
    # name, offset to the next record (2), type (1), dimension count (1), dimensions, values
    at = record.data_offset - len(record.dimensions) - 4 - len(record.name)
    assert data[at : at + 5] == b"SCALE"
    data[at : at + 5] = b"SCALX"
    path.write_bytes(bytes(data))
    with pytest.raises(ComfusionError, match="ANALOG:SCALE holds 0 values for 6 channels"):
        read_trial(path)
