"""The settings of a simulated trial: :class:`SimulationConfig`, the scenarios, validation.

Owns every setting ``comfusion simulate`` has (the CLI builds its options from the fields of
``SimulationConfig`` and their ``help``/``unit`` metadata), the scenario names, the scenario
defaults that ``SimulationConfig.resolved`` fills in, and the checks of a config.

Units: lengths in m, times in s, rates in Hz, masses in kg, forces in N, moments in N·m.
Imports: ``comfusion.errors`` only (the start of the simulator's data flow).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, NoReturn

from ..errors import ComfusionError

__all__ = ["GAP_KINDS", "GAP_SCENARIOS", "SCENARIOS", "SimulationConfig", "scenario_config"]

SCENARIOS = ("treadmill-walk", "treadmill-run", "overground-walk", "standing")
GAP_KINDS = ("random", "realistic")
# The wrench-complete scenarios with realistic marker gaps (validate: "<scenario>+gaps").
GAP_SCENARIOS = tuple(f"{s}+gaps" for s in SCENARIOS if s != "overground-walk")
# The marker protocols (their labels and placement: comfusion.sim.protocols).
PROTOCOL_NAMES = (
    "plugin-gait",
    "cgm2",
    "davis",
    "ior",
    "helen-hayes",
    "codamotion",
    "clusters",
    "anatomical",
)

# Plates per scenario: the default, and the counts a layout exists for.
_DEFAULT_PLATES = {"treadmill-walk": 2, "treadmill-run": 1, "overground-walk": 3, "standing": 2}
_ALLOWED_PLATES = {
    "treadmill-walk": (1, 2),
    "treadmill-run": (1, 2),
    "overground-walk": tuple(range(1, 9)),
    "standing": (1, 2),
}


def _option(default: Any, help: str, unit: str | None = None) -> Any:
    """A config field whose metadata the CLI can turn into an option with help text."""
    return field(default=default, metadata={"help": help, "unit": unit})


@dataclass(frozen=True)
class SimulationConfig:
    """Every setting of a simulated trial. ``None`` means "the scenario's default".

    Lengths in m, times in s, rates in Hz, masses in kg, forces in N, moments in N·m. The same
    config with the same ``seed`` gives byte-identical files.
    """

    scenario: str = _option(
        "treadmill-walk", "treadmill-walk | treadmill-run | overground-walk | standing"
    )
    duration_s: float = _option(10.0, "trial duration", "s")
    seed: int = _option(0, "seed of every random choice (body, noise, gaps, plates)")
    point_rate_hz: float = _option(100.0, "marker (point) rate", "Hz")
    analog_rate_hz: float = _option(1000.0, "analog rate; a whole multiple of the point rate", "Hz")
    body_mass_kg: float = _option(75.0, "body mass", "kg")
    height_m: float = _option(1.75, "stature", "m")
    sex: str = _option("male", "male | female (selects the Dumas table the body is drawn from)")
    speed_m_s: float | None = _option(
        None, "walking/running (belt) speed; default 1.25 walk, 3.0 run", "m/s"
    )
    step_frequency_hz: float | None = _option(
        None, "steps per second; default 1.8 walk, 2.8 run", "Hz"
    )
    step_width_m: float | None = _option(
        None,
        "lateral distance of the feet; default 0.075 H walk, 0.04 H run (0.075 H on 2 belts)",
        "m",
    )
    gesticulation: float = _option(1.0, "scale of arm, trunk and head motion (0: arms hang still)")
    mass_perturbation: float = _option(
        0.2, "relative SD of true segment masses vs the table (renormalised)"
    )
    com_perturbation: float = _option(
        0.2, "SD of true segment CoM displacement, fraction of its table distance from the origin"
    )
    inertia_perturbation: float = _option(
        0.2, "relative SD of the true segments' second moments of mass per axis"
    )
    length_variation: float = _option(
        0.03, "relative SD of segment lengths about the scaled table means"
    )
    landmark_sd_m: float = _option(
        0.003, "SD of joint centres vs the rules that place markers (anatomical variation)", "m"
    )
    measurement_sd_m: float = _option(
        0.001, "SD of the written subject measurements (calipers)", "m"
    )
    marker_diameter_m: float = _option(0.014, "marker diameter", "m")
    marker_noise_m: float = _option(0.001, "SD of white marker noise per coordinate", "m")
    soft_tissue: bool = _option(
        True, "add soft-tissue artefact (0.3-3 Hz marker motion on the bone)"
    )
    soft_tissue_scale: float = _option(
        1.0, "scale of the soft-tissue artefact (thigh RMS 8 mm at 1)"
    )
    gaps: int = _option(0, "number of marker gaps")
    gap_min_s: float = _option(0.05, "shortest gap", "s")
    gap_max_s: float = _option(0.4, "longest gap", "s")
    gap_kind: str = _option(
        "random",
        "random (gap_min_s-gap_max_s on any marker) | realistic (0.2-2 s on head, hand, trunk, "
        "thigh and foot markers; `gaps` of them, default one per 4 s and at least 2)",
    )
    write_processing: bool = _option(
        True, "write PROCESSING subject measurements (Bodymass, widths...)"
    )
    plate_type: int = _option(
        2, "C3D force-platform type: 2 (forces, moments) or 4 (calibration matrix)"
    )
    n_plates: int | None = _option(
        None,
        "plates: treadmill-walk 1 or 2 (2), treadmill-run 1 or 2 (1), overground 1-8 (3), "
        "standing 1-2 (2)",
    )
    force_noise_n: float = _option(10.0, "SD of the total force noise per axis", "N")
    moment_noise_nm: float = _option(
        10.0, "SD of the total moment noise per axis (about the plate centres)", "N·m"
    )
    noise_low_hz: float = _option(5.0, "lower edge of the wrench-noise band", "Hz")
    noise_high_hz: float = _option(50.0, "upper edge of the wrench-noise band", "Hz")
    force_offset_n: float = _option(5.0, "SD of constant force-channel offsets", "N")
    moment_offset_nm: float = _option(1.0, "SD of constant moment-channel offsets", "N·m")
    subject_name: str = _option("Sim01", "subject name written to SUBJECTS:NAMES")
    protocol: str = _option(
        "plugin-gait",
        "marker protocol: plugin-gait | cgm2 | davis | ior | helen-hayes | codamotion | clusters "
        "| anatomical (labels and anatomical placement, comfusion.sim.protocols)",
    )

    def resolved(self) -> SimulationConfig:
        """The config with scenario defaults filled in, validated (ComfusionError if invalid)."""
        _validate(self)
        walk = self.scenario != "treadmill-run"
        plates = self.n_plates
        if plates is None:
            plates = _DEFAULT_PLATES[self.scenario]
        resolved = dataclasses.replace(
            self,
            speed_m_s=self.speed_m_s if self.speed_m_s is not None else (1.25 if walk else 3.0),
            step_frequency_hz=self.step_frequency_hz
            if self.step_frequency_hz is not None
            else (1.8 if walk else 2.8),
            step_width_m=self.step_width_m
            if self.step_width_m is not None
            else _default_step_width(self.scenario, plates) * self.height_m,
            n_plates=plates,
        )
        _validate(resolved)
        return resolved


def _default_step_width(scenario: str, plates: int) -> float:
    """Lateral distance of the feet / stature: narrow when running (wider on a split belt, so
    that each foot keeps to its own belt), a little apart standing."""
    if scenario == "treadmill-run":
        return 0.04 if plates == 1 else 0.075
    return 0.10 if scenario == "standing" else 0.075


def _fail(message: str) -> NoReturn:
    raise ComfusionError(message)


def _validate(cfg: SimulationConfig) -> None:
    """Raise ComfusionError for the first setting that is out of its range (checked in the
    order: choices, rates and body, noise and gaps, gait and plates)."""
    _check_choices(cfg)
    _check_rates_and_body(cfg)
    _check_noise_and_gaps(cfg)
    _check_gait_and_plates(cfg)


def _check_choices(cfg: SimulationConfig) -> None:
    if cfg.scenario not in SCENARIOS:
        _fail(f"unknown scenario {cfg.scenario!r}; choose one of {', '.join(SCENARIOS)}")
    if cfg.sex not in ("male", "female"):
        _fail(f"sex must be 'male' or 'female', got {cfg.sex!r}")
    if cfg.protocol not in PROTOCOL_NAMES:
        _fail(f"unknown protocol {cfg.protocol!r}; choose one of {', '.join(PROTOCOL_NAMES)}")


def _check_rates_and_body(cfg: SimulationConfig) -> None:
    for name in ("duration_s", "point_rate_hz", "analog_rate_hz", "body_mass_kg", "height_m"):
        value = getattr(cfg, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            _fail(f"{name} must be a positive number, got {value!r}")
    ratio = cfg.analog_rate_hz / cfg.point_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        _fail(
            f"analog rate {cfg.analog_rate_hz:g} Hz must be a whole multiple of the point rate "
            f"{cfg.point_rate_hz:g} Hz (C3D stores whole analog samples per frame)"
        )
    if cfg.duration_s * cfg.point_rate_hz < 2:
        _fail("the trial must last at least two point frames")
    if cfg.duration_s > 600:
        _fail("duration_s above 600 s is not supported")
    if cfg.point_rate_hz < 20:
        _fail("point_rate_hz must be at least 20 Hz")
    if not 1.0 <= cfg.height_m <= 2.3:
        _fail(f"height_m must be between 1.0 and 2.3 m, got {cfg.height_m:g}")
    if not 20 <= cfg.body_mass_kg <= 250:
        _fail(f"body_mass_kg must be between 20 and 250 kg, got {cfg.body_mass_kg:g}")
    if cfg.plate_type not in (2, 4):
        _fail(f"plate_type must be 2 or 4, got {cfg.plate_type!r}")


def _check_noise_and_gaps(cfg: SimulationConfig) -> None:
    nonnegative = (
        "gesticulation", "mass_perturbation", "com_perturbation", "inertia_perturbation",
        "length_variation", "landmark_sd_m", "measurement_sd_m", "marker_noise_m",
        "soft_tissue_scale", "force_noise_n", "moment_noise_nm", "force_offset_n",
        "moment_offset_nm",
    )  # fmt: skip
    for name in nonnegative:
        value = getattr(cfg, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            _fail(f"{name} must be a non-negative number, got {value!r}")
    if cfg.mass_perturbation > 0.5 or cfg.com_perturbation > 1.0 or cfg.inertia_perturbation > 0.5:
        _fail("perturbations above 0.5 (mass, inertia) or 1.0 (CoM) are not physical")
    if cfg.length_variation > 0.15:
        _fail("length_variation above 0.15 is not supported")
    if cfg.landmark_sd_m > 0.02 or cfg.measurement_sd_m > 0.02:
        _fail("landmark_sd_m and measurement_sd_m must be at most 0.02 m")
    if not 0.005 <= cfg.marker_diameter_m <= 0.03:
        _fail("marker_diameter_m must be between 0.005 and 0.03 m")
    if cfg.gesticulation > 2:
        _fail("gesticulation above 2 is not supported")
    if not (isinstance(cfg.gaps, int) and cfg.gaps >= 0):
        _fail(f"gaps must be a non-negative integer, got {cfg.gaps!r}")
    if cfg.gap_kind not in GAP_KINDS:
        _fail(f"gap_kind must be one of {', '.join(GAP_KINDS)}, got {cfg.gap_kind!r}")
    if not 0 < cfg.gap_min_s <= cfg.gap_max_s:
        _fail("gap durations must satisfy 0 < gap_min_s <= gap_max_s")
    nyquist = cfg.analog_rate_hz / 2
    if not 0 < cfg.noise_low_hz < cfg.noise_high_hz < nyquist:
        _fail(
            f"the wrench-noise band must satisfy 0 < low < high < {nyquist:g} Hz (analog Nyquist)"
        )


def _check_gait_and_plates(cfg: SimulationConfig) -> None:
    walk = cfg.scenario != "treadmill-run"
    if cfg.speed_m_s is not None:
        low, high = (0.5, 2.0) if walk else (2.0, 4.0)
        if cfg.scenario == "standing":
            low = 0.0
        if not low <= cfg.speed_m_s <= high:
            _fail(f"speed_m_s must be within {low:g}-{high:g} m/s for {cfg.scenario}")
    if cfg.step_frequency_hz is not None:
        low, high = (1.2, 2.4) if walk else (2.2, 3.6)
        if not low <= cfg.step_frequency_hz <= high:
            _fail(f"step_frequency_hz must be within {low:g}-{high:g} Hz for {cfg.scenario}")
    if cfg.step_width_m is not None and not 0.0 <= cfg.step_width_m <= 0.35:
        _fail("step_width_m must be within 0-0.35 m")
    if cfg.n_plates is not None:
        allowed = _ALLOWED_PLATES[cfg.scenario]
        if cfg.n_plates not in allowed:
            _fail(f"n_plates must be one of {allowed} for {cfg.scenario}, got {cfg.n_plates!r}")


def scenario_config(scenario: str, **settings) -> SimulationConfig:
    """The config of a scenario name of :data:`SCENARIOS` or :data:`GAP_SCENARIOS` (the latter:
    the scenario with ``gap_kind="realistic"``); ``settings`` as SimulationConfig's fields."""
    base, plus, extra = scenario.partition("+")
    if plus and extra != "gaps":
        _fail(f"unknown scenario {scenario!r}")
    if plus:
        settings.setdefault("gap_kind", "realistic")
    return SimulationConfig(scenario=base, **settings)
