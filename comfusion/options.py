"""The settings of one estimate: the ``Options`` dataclass, the one home of every ``run`` setting.

Each field carries, in its metadata, what the other layers need to know about it, so that nothing
is kept by hand in a second place: the command line option of ``comfusion run`` (its flag, choices,
unit and help text; ``comfusion.app.cli`` builds the options from these fields), and the key under
which the setting is recorded in every output's provenance (``comfusion.results.contract``). Units
are in the field names (``_hz``, ``_n``, ``_kg``) and are SI.

Imports nothing heavy: the command line reads these fields before any science is imported.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .errors import ComfusionError

__all__ = [
    "C3D_COM_LABELS",
    "CROSSOVERS",
    "FLIGHT_THRESHOLD_N",
    "HIPS",
    "KIN_CALIBRATIONS",
    "METHODS",
    "MODES",
    "SEXES",
    "TABLES",
    "Options",
    "SettingInfo",
    "setting_info",
]

METHODS = ("complementary", "kalman", "masuya", "kinematic")
MODES = ("zero-phase", "causal")
# auto: paper with >= 3 s of usable wrench, else prior (see comfusion.fusion.auto.fuse_auto)
CROSSOVERS = ("auto", "fixed", "paper", "prior", "optimal")
TABLES = ("dumas", "deleva")
SEXES = ("male", "female")
HIPS = ("harrington", "davis")
# offset: the kinematic CoM is calibrated on the plates (a body-fixed horizontal offset) wherever
# it stands in for them; off: raw kin stands in (comfusion.fusion.calibration).
KIN_CALIBRATIONS = ("offset", "off")
# The points the C3D copy adds (fused, kinematic): Plug-in Gait's name for the CoM, and ours.
C3D_COM_LABELS = "CentreOfMass,CentreOfMassKin"
# |f| below this (N) is flight: the central axis is undefined (paper, section VI-B).
FLIGHT_THRESHOLD_N = 100.0


@dataclass(frozen=True)
class SettingInfo:
    """What the command line and the provenance record need to know about one setting."""

    flag: str  # e.g. "--f1"
    help: str
    choices: tuple[str, ...] | None = None
    unit: str | None = None
    record: str | None = None  # provenance key; None: not recorded under the setting's name
    label: str | None = None  # how a person reads the setting (report, inspect)


def _setting(default: Any, flag: str, help: str, **info: Any) -> Any:
    return dataclasses.field(default=default, metadata={"setting": SettingInfo(flag, help, **info)})


@dataclass(frozen=True)
class Options:
    """Settings of one estimate (the options of ``comfusion run``); SI units.

    ``crossover`` None means ``auto`` in zero-phase mode and ``fixed`` (the paper's filter at
    ``f1_hz``, ``f2_hz``) in causal mode; ``hip`` None the marker set's default (the Estimate's
    options carry the rule used). Invalid values raise ComfusionError.
    """

    method: str = _setting(
        "complementary",
        "--method",
        "Estimator: complementary filter, classical Kalman, Masuya & Sugihara Kalman, or the "
        "kinematic CoM alone.",
        choices=METHODS,
        record="method",
        label="method",
    )
    mode: str = _setting(
        "zero-phase",
        "--mode",
        "zero-phase (files) or causal (the paper's online filter).",
        choices=MODES,
        record="mode",
        label="filter mode",
    )
    f1_hz: float = _setting(
        4.0, "--f1", "Upper crossover (fixed crossovers).", unit="Hz", record="f1_hz", label="f1"
    )
    f2_hz: float = _setting(
        0.4, "--f2", "Lower crossover (fixed crossovers).", unit="Hz", record="f2_hz", label="f2"
    )
    crossover: str | None = _setting(
        None,
        "--crossover",
        "auto: crossovers chosen from the trial's error spectra (paper with >= 3 s of usable "
        "wrench, else the gait-lab prior 1 / 0.4 Hz); fixed: the paper's filter at --f1/--f2; "
        "paper, prior, optimal (per-frequency weights, zero-phase only): the auto fusion's "
        "strategies. [default: auto in zero-phase mode, fixed in causal mode]",
        choices=CROSSOVERS,
        record="crossover",
        label="crossover choice",
    )
    vertical_bias: bool = _setting(
        False,
        "--vertical-bias",
        "Estimate and remove a constant vertical bias of the fused CoM (experimental: not "
        "reliable on gait, see the README).",
        record="vertical_bias",
        label="vertical bias removal",
    )
    flight_threshold_n: float = _setting(
        FLIGHT_THRESHOLD_N,
        "--flight-threshold",
        "Below this |force| there is no contact.",
        unit="N",
        record="flight_threshold_n",
        label="flight threshold",
    )
    mass_kg: float | None = _setting(
        None, "--mass", "Body mass (overrides every other source).", unit="kg"
    )
    static: str | None = _setting(
        None,
        "--static",
        "Standing trial to weigh the subject on.",
        record="static",
        label="static (weighing) trial",
    )
    table: str = _setting(
        "dumas", "--table", "Segment table.", choices=TABLES, record="table", label="table"
    )
    sex: str = _setting("male", "--sex", "Table rows.", choices=SEXES, record="sex", label="sex")
    markerset: str | None = _setting(
        None,
        "--markerset",
        "Built-in marker set name or a marker-set TOML file [default: detected].",
    )
    hip: str | None = _setting(
        None,
        "--hip",
        "Hip joint centre regression [default: the marker set's default, its first hip rule; "
        "the rule used is recorded].",
        choices=HIPS,
        record="hip",
        label="hip joint centres",
    )
    zero: str = _setting(
        "auto",
        "--zero",
        "Plate zeroing: auto (detected unloaded periods), off, or START:END seconds.",
        record="zero",
        label="plate zeroing",
    )
    max_gap_frames: int = _setting(
        10,
        "--max-gap",
        "Marker gaps up to this many frames are filled.",
        unit="frames",
        record="max_gap_frames",
        label="gaps filled up to",
    )
    kin_calibration: str = _setting(
        "offset",
        "--kin-calibration",
        "offset: where the kinematic CoM stands in for the plates (flight, hand-over edges, "
        "frames off the plates) it is corrected by its horizontal error measured on the "
        "wrench-complete frames, a body-fixed offset in the heading frame; off: raw kin.",
        choices=KIN_CALIBRATIONS,
        record="kin_calibration",
        label="kinematic calibration",
    )
    calibration: str | None = _setting(
        None,
        "--calibration",
        "A calibration kept with --save-calibration from another trial of the same subject, "
        "combined with this trial's own evidence (inverse-variance weighting).",
        record="calibration_file",
        label="calibration file",
    )
    save_calibration: str | None = _setting(
        None,
        "--save-calibration",
        "Write the calibration learnt on this trial (JSON: offset, its uncertainty, the "
        "subject and model) to FILE, for --calibration on other trials of the subject.",
    )
    components: bool = _setting(
        False, "--components", "Also output the three filtered contributions."
    )
    segments: bool = _setting(
        False, "--segments", "Also output each segment's CoM (its mass goes in the record)."
    )
    require_plates: bool = _setting(
        False,
        "--require-plates",
        "Refuse a trial whose force plates are absent or unusable (no load, not in the markers' "
        "frame, impossible readings) instead of writing its kinematic CoM with a warning.",
    )

    c3d_com_labels: str = _setting(
        C3D_COM_LABELS,
        "--c3d-com-labels",
        "Labels of the fused and kinematic CoM points of --format c3d, as FUSED,KIN (the file's "
        "subject prefix is added where its labels use one).",
        record="c3d_com_labels",
        label="C3D point labels",
    )

    velocity: bool = _setting(
        False,
        "--velocity",
        "Also output the CoM velocity from the fusion (vel_x, vel_y, vel_z in m/s).",
    )
    balance: bool = _setting(
        False,
        "--balance",
        "Also output the velocity, the extrapolated CoM, the margins of stability and the "
        "CoM-CoP inclination (needs foot markers; see the README's Output).",
    )

    def __post_init__(self) -> None:
        for spec in dataclasses.fields(self):
            choices = setting_info(spec.name).choices
            value = getattr(self, spec.name)
            if choices and value is not None and value not in choices:
                flag = setting_info(spec.name).flag
                raise ComfusionError(
                    f"unknown {flag[2:]} {value!r} (choose from {', '.join(choices)})"
                )
        if self.crossover is None:
            object.__setattr__(self, "crossover", "auto" if self.mode == "zero-phase" else "fixed")
        if self.crossover == "optimal" and self.mode == "causal":
            raise ComfusionError("--crossover optimal needs --mode zero-phase")
        if self.mass_kg is not None and not (0 < self.mass_kg < 500):
            raise ComfusionError(f"--mass {self.mass_kg:g} kg is not a body mass")
        if not self.flight_threshold_n > 0:
            raise ComfusionError("--flight-threshold must be positive")
        for name in ("f1_hz", "f2_hz"):
            if not getattr(self, name) > 0:
                raise ComfusionError(f"{setting_info(name).flag} must be positive")
        if self.max_gap_frames < 0:
            raise ComfusionError("--max-gap must not be negative")
        self.c3d_com_label_pair()

    @property
    def wants_velocity(self) -> bool:
        """Whether the estimate carries a velocity (``--velocity``, or ``--balance`` that uses
        it)."""
        return self.velocity or self.balance

    def c3d_com_label_pair(self) -> tuple[str, str]:
        """The two labels of ``c3d_com_labels`` (fused, kinematic); ComfusionError when the
        setting is not two distinct C3D labels (1-32 characters, no comma, colon or blank)."""
        names = [name.strip() for name in self.c3d_com_labels.split(",")]
        valid = len(names) == 2 and names[0] != names[1]
        valid = valid and all(0 < len(n) <= 32 and not set(n) & set(":, \t") for n in names)
        if not valid:
            raise ComfusionError(
                f"--c3d-com-labels {self.c3d_com_labels!r} is not two distinct labels FUSED,KIN "
                "(1-32 characters each, no colon or blank)"
            )
        return names[0], names[1]

    def recorded(self) -> dict[str, Any]:
        """The settings recorded in the provenance, by their provenance key."""
        return {
            info.record: getattr(self, spec.name)
            for spec in dataclasses.fields(self)
            if (info := setting_info(spec.name)).record
        }


def setting_info(name: str) -> SettingInfo:
    """The command-line and provenance description of the ``Options`` field ``name``."""
    return _FIELDS[name].metadata["setting"]


_FIELDS = {spec.name: spec for spec in dataclasses.fields(Options)}
