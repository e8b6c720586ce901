"""The C3D reader: units, gaps, labels, metadata, and every kind of bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from c3d_factory import patch_parameter, write_c3d
from conftest import shared_file, shared_trials

from comfusion.errors import ComfusionError
from comfusion.io import read_trial


def test_points_are_converted_to_metres_with_point_units(tmp_path):
    points = np.tile([1500.0, -20.0, 950.0], (5, 1, 1))
    for unit, factor in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
        path = write_c3d(tmp_path / f"{unit}.c3d", points=points, point_units=unit)
        trial = read_trial(path)
        np.testing.assert_allclose(trial.points[0, 0], points[0, 0] * factor, rtol=1e-6)


def test_gaps_are_nan_whatever_the_exporter_wrote(tmp_path):
    points = np.tile([100.0, 200.0, 300.0], (6, 3, 1))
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
# A file added to the folder fails test_real_trials_read until its outcome is stated here.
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
    "ezc3dtest_Kistler.c3d": "data section overlaps the parameter section",
    "ezc3dtest_Qualisys.c3d": "read",
    "ezc3dtest_read_NOTworking2.c3d": "data section overlaps the parameter section",
    "opensim_walking2.c3d": "read",
    "pyorerun_running_0002.c3d": "read",
    "qtm_cgm2_gait_type5_raw.c3d": "read",
}


def _real_names() -> list[str]:
    return sorted(set(READ_OUTCOMES) | {p.name for p in shared_trials()})


@pytest.mark.parametrize("name", _real_names())
def test_real_trials_read(name):
    path = shared_file(name)
    assert name in READ_OUTCOMES, f"state what reading {name} gives in READ_OUTCOMES"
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
    assert np.abs(finite).max() < 20.0, "positions are in metres"


def test_real_vicon_metadata():
    trial = read_trial(shared_file("bzoo_HC030A05_walk.c3d"))
    assert trial.subject.body_mass_kg == pytest.approx(45.8, abs=1e-3)
    assert trial.subject.height_m == pytest.approx(1.48)
    assert trial.subject.name == "HC030A"
    assert trial.first_frame == 286 and trial.n_frames == 197
    assert "CentreOfMass" in trial.labels and "LKneeAngles" not in trial.labels
    assert trial.subject.measurements["LKneeWidth"] == pytest.approx(0.102)
