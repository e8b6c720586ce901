"""estimate(trial, options) -> Estimate: the whole chain from a read trial to the fused CoM.

Order (design.md): markers -> kin; plates -> wrench at the lab origin (point rate); mass; acc, cp,
contact and wrench-complete masks; fusion by the chosen method; hand-over to kin where the
wrench does not describe the body. Plain functions over arrays and dataclasses; no file I/O
except through ``read_trial``.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import ComfusionError, DataWarning
from .io.trial import Trial, read_trial
from .plates.central_axis import (
    FLIGHT_THRESHOLD_N,
    central_axis_at_height,
    contact_mask,
    feet_off_plates,
    force_deficit,
)
from .plates.forceplates import (
    PlateWrench,
    VerticalAxis,
    cop_on_loaded_plates,
    plate_wrench,
    resample_to_points,
    saturated_samples,
    vertical_axis,
    zero_plate,
)

__all__ = [
    "GRAVITY",
    "METHODS",
    "MODES",
    "Estimate",
    "Options",
    "PlateSignals",
    "estimate",
    "estimate_trial",
    "kinematic_com",
    "plate_signals",
    "resolve_mass",
]

GRAVITY = 9.80665  # m/s², standard gravity
METHODS = ("complementary", "kalman", "masuya", "kinematic")
MODES = ("zero-phase", "causal")
# Hand-over between fused and kinematic CoM at the edges of wrench-complete windows, s.
HANDOVER_S = 0.25
# Frames next to an incomplete frame are also treated as incomplete (a foot lands or leaves).
INCOMPLETE_DILATION_S = 0.03
# Agreement expected between mass sources before a warning, fraction.
MASS_TOLERANCE = 0.02


@dataclass(frozen=True)
class Options:
    """Settings of one estimate (the CLI options of ``comfusion run``)."""

    method: str = "complementary"
    mode: str = "zero-phase"
    f1_hz: float = 4.0
    f2_hz: float = 0.4
    crossover: str | None = None  # None: "auto" in zero-phase mode, "fixed" (the paper's) causal
    flight_threshold_n: float = FLIGHT_THRESHOLD_N
    mass_kg: float | None = None
    static: str | None = None
    table: str = "dumas"
    sex: str = "male"
    markerset: str | None = None
    hip: str = "harrington"
    zero: str = "auto"  # "auto", "off" or "START:END" seconds
    max_gap_frames: int = 10
    components: bool = False
    segments: bool = False  # also output each segment's CoM and mass

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ComfusionError(f"unknown method {self.method!r} (choose from {METHODS})")
        if self.mode not in MODES:
            raise ComfusionError(f"unknown mode {self.mode!r} (choose from {MODES})")
        if self.crossover is None:
            object.__setattr__(self, "crossover", "auto" if self.mode == "zero-phase" else "fixed")
        if self.crossover not in ("fixed", "auto"):
            raise ComfusionError(f"unknown crossover {self.crossover!r} (choose fixed or auto)")
        if self.mass_kg is not None and not (0 < self.mass_kg < 500):
            raise ComfusionError(f"--mass {self.mass_kg:g} kg is not a body mass")
        if self.flight_threshold_n <= 0:
            raise ComfusionError("--flight-threshold must be positive")


@dataclass(frozen=True)
class PlateSignals:
    """The contact wrench at the point rate, lab frame."""

    force: np.ndarray  # (n, 3) N on the subject
    moment: np.ndarray  # (n, 3) N·m about the lab origin
    cop: np.ndarray  # (n, 3) m, NaN without load
    up: VerticalAxis
    zeroing: tuple[str, ...]  # how each plate was zeroed
    plate_corners: tuple[np.ndarray, ...]
    valid: np.ndarray  # (n,) bool: finite, unsaturated analog data


@dataclass(frozen=True)
class Estimate:
    """The result for one trial (arrays at the point rate, SI, lab frame)."""

    path: Path
    frame: np.ndarray  # (n,) C3D frame numbers
    time: np.ndarray  # (n,) s since the first frame
    com: np.ndarray  # (n, 3) m, fused
    kin: np.ndarray  # (n, 3) m, geometric
    cp: np.ndarray  # (n, 3) m, central-axis projection after the flight fallback
    acc: np.ndarray  # (n, 3) m/s², f/m - g
    grf: np.ndarray  # (n, 3) N
    cop: np.ndarray  # (n, 3) m
    contact: np.ndarray  # (n,) bool
    wrench_complete: np.ndarray  # (n,) bool
    mass_kg: float | None
    mass_source: str | None
    options: Options
    markerset: str | None
    point_rate_hz: float
    analog_rate_hz: float
    vertical_axis: str
    components: dict[str, np.ndarray] | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    crossovers_hz: np.ndarray | None = None  # (3, 2) per lab axis: f1, f2 actually used
    segment_names: tuple[str, ...] = ()
    segment_com: np.ndarray | None = None  # (n, S, 3) m, with Options(segments=True)
    segment_mass_kg: np.ndarray | None = None  # (S,) kg, from the mass used

    @property
    def n_frames(self) -> int:
        return len(self.frame)


def _zero_window(zero: str) -> tuple[float, float] | None:
    try:
        start, end = (float(v) for v in zero.split(":"))
    except ValueError:
        raise ComfusionError(
            f"--zero {zero!r}: expected auto, off or START:END in seconds"
        ) from None
    if not end > start:
        raise ComfusionError(f"--zero {zero!r}: END must be after START")
    return start, end


def plate_signals(trial: Trial, zero: str = "auto") -> PlateSignals:
    """Zero the plates (``auto``: from detected unloaded periods; ``off``; or ``START:END`` s),
    compute each plate's wrench, sum at the lab origin and resample to the point rate."""
    if trial.plate_error:
        raise ComfusionError(f"the force plates cannot be used: {trial.plate_error}")
    if not trial.plates:
        raise ComfusionError("the trial has no force plates (use --method kinematic)")
    window = None if zero in ("auto", "off") else _zero_window(zero)
    wrenches: list[PlateWrench] = []
    how = []
    saturated = np.zeros(trial.n_analog_samples, dtype=bool)
    for plate in trial.plates:
        offsets = None
        if zero != "off":
            offsets, reason = zero_plate(plate, trial.analog_rate_hz, window)
            how.append(f"plate {plate.index}: {reason}")
        saturated |= saturated_samples(plate.signals, trial.analog_rate_hz)
        wrenches.append(plate_wrench(plate, offsets=offsets))
    force_a = sum(w.force for w in wrenches)
    moment_a = sum(w.moment_at_origin for w in wrenches)
    up = vertical_axis(force_a)
    loads_a = np.stack([w.force @ up.unit for w in wrenches], axis=1)
    n = trial.n_frames
    rate_a, rate_p = trial.analog_rate_hz, trial.point_rate_hz
    stacked = np.concatenate([force_a, moment_a, loads_a], axis=1)
    stacked[saturated] = np.nan
    resampled = resample_to_points(stacked, rate_a, rate_p, n)
    force, moment, loads = resampled[:, :3], resampled[:, 3:6], resampled[:, 6:]
    heights = np.array([w.centre @ up.unit for w in wrenches])
    cop = cop_on_loaded_plates(force, moment, loads, heights, up.unit)
    valid = np.all(np.isfinite(force), axis=1) & np.all(np.isfinite(moment), axis=1)
    return PlateSignals(
        force=force,
        moment=moment,
        cop=cop,
        up=up,
        zeroing=tuple(how),
        plate_corners=tuple(p.corners for p in trial.plates),
        valid=valid,
    )


def _lowpass(x: np.ndarray, fs: float, cutoff: float = 6.0) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0 (NaN bridged, then restored)."""
    from scipy.signal import butter, sosfiltfilt

    filled, missing = _fill_nan(x)
    cutoff = min(cutoff, 0.45 * fs)
    sos = butter(2, cutoff, fs=fs, output="sos")
    if len(filled) <= 3 * (2 * len(sos) + 1):
        return filled
    out = sosfiltfilt(sos, filled, axis=0)
    out[missing] = np.nan
    return out


def _fill_nan(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation across NaN rows (nearest value beyond the ends); also the mask."""
    x = np.asarray(x, dtype=float)
    missing = ~np.all(np.isfinite(x.reshape(len(x), -1)), axis=1)
    if not missing.any():
        return x.copy(), missing
    if missing.all():
        raise ComfusionError("no frame has a usable value (the markers the CoM needs are missing)")
    filled = x.copy()
    t = np.arange(len(x))
    flat = filled.reshape(len(x), -1)
    for k in range(flat.shape[1]):
        flat[missing, k] = np.interp(t[missing], t[~missing], flat[~missing, k])
    return flat.reshape(x.shape), missing


def _mass_from_wrench(
    signals: PlateSignals, kin: np.ndarray, complete: np.ndarray, fs: float, min_s: float = 0.3
):
    """Body mass from the trial's own complete-wrench window:
    m = integral(F_up dt) / (g T + v_up(end) - v_up(start)), exact over any window (impulse-
    momentum), so whole gait cycles are not needed; v_up from the low-passed kinematic CoM.
    Returns None when no complete window of at least ``min_s`` exists: g T must dwarf the
    kinematic velocity error (a few cm/s) for a 1 % estimate."""
    up = signals.up.unit
    usable = complete & signals.valid & np.all(np.isfinite(kin), axis=1)
    best = None
    padded = np.concatenate([[False], usable, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for start, stop in zip(edges[0::2], edges[1::2], strict=True):
        if best is None or stop - start > best[1] - best[0]:
            best = (start, stop)
    if best is None or (best[1] - best[0]) / fs < min_s:
        return None
    start, stop = best
    margin = round(0.05 * fs)  # the edges of a window are where a missed foot contact hides
    if (stop - start - 2 * margin) / fs >= min_s:
        start, stop = start + margin, stop - margin
    height = _lowpass(kin @ up, fs)  # filtered over the whole trial: no edge effects inside
    velocity = np.gradient(height, 1 / fs)[start:stop]
    force = signals.force[start:stop] @ up
    impulse = np.trapezoid(force, dx=1 / fs)
    duration = (stop - start - 1) / fs
    return float(impulse / (GRAVITY * duration + velocity[-1] - velocity[0]))


def _force_offset_from_impulse(
    signals: PlateSignals,
    kin: np.ndarray,
    complete: np.ndarray,
    mass: float,
    fs: float,
    min_s: float = 3.0,
) -> tuple[np.ndarray, float] | None:
    """Constant offset (3,) N of the total force, from the impulse-momentum balance over the
    longest complete window: mean(F) = m (g up + (v_end - v_start) / T) + offset.

    For plates that are never unloaded (treadmills, standing) zeroing cannot see the offset; this
    balance can, using only the kinematic CoM's velocity at the window's two ends (its bias and
    its noise average out). With a kinematic velocity error of a few cm/s, T >= 3 s bounds the
    estimate's error to about 1 N. Returns (offset, T) or None without such a window.
    """
    up = signals.up.unit
    usable = complete & signals.valid & np.all(np.isfinite(kin), axis=1)
    padded = np.concatenate([[False], usable, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    runs = list(zip(edges[0::2], edges[1::2], strict=True))
    if not runs:
        return None
    start, stop = max(runs, key=lambda r: r[1] - r[0])
    margin = round(0.05 * fs)
    start, stop = start + margin, stop - margin
    duration = (stop - start - 1) / fs
    if duration < min_s:
        return None
    velocity = np.gradient(_lowpass(kin, fs), 1 / fs, axis=0)
    mean_force = np.trapezoid(signals.force[start:stop], dx=1 / fs, axis=0) / duration
    expected = mass * (GRAVITY * up + (velocity[stop - 1] - velocity[start]) / duration)
    return mean_force - expected, duration


def _remove_force_offset(signals, kin, complete, mass, fs, mass_source):
    """Subtract the impulse-momentum force offset (applied at the CoP, so the moment changes
    consistently). The vertical part is kept when the mass itself came from that balance (it
    is then zero by construction) — and a vertical offset above 5 % of the body weight is more
    likely a wrong mass than a plate offset: it is reported, not removed."""
    found = _force_offset_from_impulse(signals, kin, complete, mass, fs)
    if found is None:
        return signals, None
    offset, duration = found
    up = signals.up.unit
    vertical = offset @ up
    note = ""
    if mass_source == "trial vertical impulse" or abs(vertical) > 0.05 * mass * GRAVITY:
        if abs(vertical) > 0.05 * mass * GRAVITY:
            note = (
                f"; the vertical balance is off by {vertical:.0f} N "
                f"({100 * vertical / (mass * GRAVITY):.0f} % of body weight): check the body mass"
            )
        offset = offset - vertical * up
    cop = signals.cop.copy()
    missing = ~np.all(np.isfinite(cop), axis=1)
    if missing.all():
        return signals, None
    cop[missing] = np.nanmean(cop[~missing], axis=0)
    corrected = replace(
        signals, force=signals.force - offset, moment=signals.moment - np.cross(cop, offset)
    )
    text = ", ".join(f"{v:+.1f}" for v in offset)
    return corrected, (
        f"plates never unloaded: total force offset ({text}) N estimated from the "
        f"impulse-momentum balance over {duration:.1f} s and removed{note}"
    )


@functools.lru_cache(maxsize=16)
def _mass_from_static(path: str, zero: str) -> float:
    """Mean vertical reaction over the loaded part of a standing trial, divided by g."""
    static = read_trial(path)
    try:
        signals = plate_signals(static, zero)
    except ComfusionError as error:
        raise error.with_path(path) from None
    vertical = signals.force @ signals.up.unit
    loaded = vertical > FLIGHT_THRESHOLD_N
    if loaded.sum() < 0.5 * static.point_rate_hz:
        raise ComfusionError("the static trial has less than 0.5 s of load on the plates", path)
    return float(np.nanmean(vertical[loaded]) / GRAVITY)


def resolve_mass(
    options: Options,
    trial: Trial,
    from_trial: float | None,
    *,
    quiet: bool = False,
) -> tuple[float | None, str | None, list[str]]:
    """Choose the body mass: --mass, then --static, then the file's metadata, then the trial's
    own complete-wrench impulse. Warn when any two available sources disagree by more than 2 %."""
    sources: list[tuple[str, float]] = []
    if options.mass_kg is not None:
        sources.append(("--mass", options.mass_kg))
    if options.static:
        sources.append(
            (
                f"static trial {Path(options.static).name}",
                _mass_from_static(options.static, options.zero),
            )
        )
    if trial.subject.body_mass_kg is not None:
        sources.append((f"file {trial.subject.body_mass_source}", trial.subject.body_mass_kg))
    if from_trial is not None and 10 < from_trial < 500:
        sources.append(("trial vertical impulse", from_trial))
    notes = []
    if not sources:
        return None, None, notes
    chosen_name, chosen = sources[0]
    for name, value in sources[1:]:
        if abs(value - chosen) > MASS_TOLERANCE * chosen:
            message = (
                f"body mass sources disagree: {chosen:.1f} kg ({chosen_name}) vs {value:.1f} kg "
                f"({name}); using {chosen_name}"
            )
            notes.append(message)
            if not quiet:
                warnings.warn(f"{trial.path}: {message}", DataWarning, stacklevel=3)
    return float(chosen), chosen_name, notes


# Foot marker names (after the side letter) used to tell when a foot is on the floor: heel,
# toe, ankle and the forefoot markers of Plug-in Gait, Oxford foot, CGM2 and common custom sets.
_FOOT_MARKERS = (
    "HEE",
    "HEEL",
    "CAL",
    "TOE",
    "ANK",
    "MT1",
    "MT2",
    "MT5",
    "FMH",
    "SMH",
    "VMH",
    "MH1",
    "MH5",
    "P1M",
    "P5M",
    "D1M",
    "D5M",
    "HLX",
    ".TO",
    "TOE1",
    "MTH1",
    "MTH5",
    "PHAL1",
    "PHAL5",
)


def _foot_markers(trial: Trial) -> list[np.ndarray]:
    """Marker trajectories of each foot, (n, k, 3), from the usual heel/toe/forefoot labels."""
    feet = []
    for side in ("L", "R"):
        indices = {trial.find(side + name) for name in _FOOT_MARKERS} - {None}
        if indices:
            feet.append(trial.points[:, sorted(indices), :])
    return feet


def _dilate(mask: np.ndarray, frames: int) -> np.ndarray:
    if frames <= 0 or not mask.any():
        return mask
    kernel = np.ones(2 * frames + 1)
    return np.convolve(mask.astype(float), kernel, mode="same") > 0


def _handover_weight(complete: np.ndarray, fs: float, causal: bool) -> np.ndarray:
    """Weight of the fused estimate: 0 on incomplete frames, rising to 1 over ``HANDOVER_S``
    inside complete windows (raised cosine of the distance to the nearest incomplete frame; in
    causal mode only the distance since the last incomplete frame, which needs no future)."""
    n = len(complete)
    if complete.all():
        return np.ones(n)
    index = np.arange(n)
    last_bad = np.maximum.accumulate(np.where(~complete, index, -(10**9)))
    distance = index - last_bad
    if not causal:
        next_bad = np.minimum.accumulate(np.where(~complete, index, 10**9)[::-1])[::-1]
        distance = np.minimum(distance, next_bad - index)
    ramp = np.clip(distance / (HANDOVER_S * fs), 0.0, 1.0)
    return np.where(complete, 0.5 - 0.5 * np.cos(np.pi * ramp), 0.0)


def _second_difference(x: np.ndarray, fs: float) -> np.ndarray:
    """Central second difference (ends repeated), m/s² from m."""
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * fs**2
    out[0], out[-1] = out[1], out[-2]
    return out


def _fuse(method, options, kin, kin_raw, acc, cp, signals, contact, complete, fs):
    """Run the chosen estimator on gap-filled inputs.

    Returns (com, components or None, crossovers (3, 2) Hz or None, notes)."""
    if method == "complementary":
        if options.crossover == "auto":
            from .fusion import fuse_auto

            auto = fuse_auto(
                kin,
                acc,
                cp,
                fs,
                complete,
                signals.up.unit,
                mode=options.mode,
                f1=options.f1_hz,
                f2=options.f2_hz,
                contact=contact,
            )
            parts = {"kin_part": auto.kin_part, "acc_part": auto.acc_part, "cp_part": auto.cp_part}
            return auto.com, parts, _lab_axes_crossovers(auto, signals.up.unit), list(auto.notes)
        from .fusion import fuse_causal, fuse_zero_phase

        fuse = fuse_causal if options.mode == "causal" else fuse_zero_phase
        result = fuse(kin, acc, cp, fs, f1=options.f1_hz, f2=options.f2_hz)
        parts = {
            "kin_part": result.kin_part,
            "acc_part": result.acc_part,
            "cp_part": result.cp_part,
        }
        fixed = np.tile([options.f1_hz, options.f2_hz], (3, 1))
        return result.com, parts, fixed, []
    from .fusion import classical_kalman, masuya_kalman

    smooth = options.mode == "zero-phase"
    kin = kin_raw  # the Kalman filters bridge gaps themselves
    if method == "kalman":
        result = classical_kalman(kin, acc, cp, fs, contact, complete, smooth=smooth)
    else:
        result = masuya_kalman(
            kin, acc, signals.force, signals.moment, fs, contact, complete, smooth=smooth
        )
    return result.com, None, None, []


def _lab_axes_crossovers(auto, up: np.ndarray) -> np.ndarray:
    """The auto fusion's crossovers (given per fusion axis h1, h2, up) per lab axis x, y, z."""
    out = np.full((3, 2), np.nan)
    for k, name in enumerate(auto.axes):
        if name in ("x", "y", "z"):
            out["xyz".index(name)] = auto.crossovers_hz[k]
    if np.isnan(out).all():  # axes not named after lab axes: the up axis is the last
        out[int(np.argmax(np.abs(up)))] = auto.crossovers_hz[2]
    return out


def kinematic_com(trial: Trial, options: Options, signals: PlateSignals | None):
    """The body model's CoM with the run's settings (``comfusion.body.model.KinematicCoM``); the
    vertical detected from the plates orients the upright HAT of lower-body marker sets."""
    from .body.model import compute_kinematic_com

    return compute_kinematic_com(
        trial,
        markerset=options.markerset,
        table=options.table,
        sex=options.sex,
        mass_kg=options.mass_kg or trial.subject.body_mass_kg,
        hip=options.hip,
        max_gap_frames=options.max_gap_frames,
        segments=options.segments,
        vertical=signals.up.unit if signals is not None and signals.up.detected else None,
    )


def estimate_trial(trial: Trial, options: Options) -> Estimate:
    """Fused CoM of a read trial (see the module docstring for the chain)."""
    fs = trial.point_rate_hz
    notes: list[str] = list(trial.notes)
    n = trial.n_frames
    use_plates = options.method != "kinematic" or bool(trial.plates)
    signals = plate_signals(trial, options.zero) if use_plates else None
    body = kinematic_com(trial, options, signals)
    notes += list(body.notes)
    kin = body.com
    if signals is None:  # kinematics only, and the file has no plates
        mass, source, mass_notes = resolve_mass(options, trial, None)
        nan3 = np.full((n, 3), np.nan)
        no = np.zeros(n, dtype=bool)
        return _estimate(
            trial,
            options,
            body,
            com=kin.copy(),
            cp=kin.copy(),
            acc=nan3,
            grf=nan3,
            cop=nan3,
            contact=no,
            wrench_complete=no,
            mass_kg=mass,
            mass_source=source,
            vertical_axis="+z",
            notes=tuple(notes + mass_notes),
        )
    notes += list(signals.zeroing)
    up = signals.up.unit
    contact = contact_mask(signals.force, options.flight_threshold_n)
    feet = _foot_markers(trial)
    off_plates = (
        feet_off_plates(feet, list(signals.plate_corners), up, fs) if feet else np.zeros(n, bool)
    )
    complete = signals.valid & ~off_plates
    # The mass (when no other source has it) and the wrench-complete mask depend on each other:
    # a foot off the plates that the markers missed shows as missing vertical force, which needs
    # the mass to see. Two rounds settle it.
    kin_up_acc = _second_difference(_lowpass(kin, fs), fs) @ up
    measured = _lowpass(signals.force @ up, fs)
    unreliable = _dilate(~np.all(np.isfinite(kin), axis=1), round(0.1 * fs))
    unreliable[: round(0.1 * fs)] = True
    unreliable[len(unreliable) - round(0.1 * fs) :] = True
    candidate = complete.copy()
    for _ in range(2):
        mass_guess = _mass_from_wrench(signals, kin, candidate, fs)
        mass, source, mass_notes = resolve_mass(options, trial, mass_guess, quiet=True)
        if mass is None:
            break
        expected = _lowpass(mass * (kin_up_acc + GRAVITY), fs)
        deficit = force_deficit(measured, expected, mass * GRAVITY) & ~unreliable
        candidate = complete & ~deficit
        candidate &= ~_dilate(~candidate, round(INCOMPLETE_DILATION_S * fs))
    mass, source, mass_notes = resolve_mass(options, trial, mass_guess)
    notes += mass_notes
    if mass is None:
        raise ComfusionError(
            "body mass unknown: the file carries none and the wrench is never complete for "
            "0.3 s; give --mass KG or --static FILE"
        )
    complete = candidate
    never_zeroed = options.zero == "auto" and any("never unloaded" in z for z in signals.zeroing)
    if never_zeroed:
        signals, offset_note = _remove_force_offset(signals, kin, complete, mass, fs, source)
        if offset_note:
            notes.append(offset_note)
    gravity = GRAVITY * up
    acc = signals.force / mass - gravity
    with np.errstate(invalid="ignore"):
        cp = np.where(
            contact[:, None], central_axis_at_height(kin, signals.force, signals.moment, up), kin
        )
    cp = np.where(np.isfinite(cp), cp, kin)

    crossovers = None
    if options.method == "kinematic":
        com, components = kin.copy(), None
    else:
        kin_filled, kin_missing = _fill_nan(kin)
        # Where the wrench is not the body's, hand the estimator signals consistent with kin so
        # that nothing of the bad wrench is integrated; the output there is kin itself.
        # frames where the wrench is the body's and kin exists (it anchors the fusion)
        usable = complete & ~kin_missing
        acc_in = np.where(usable[:, None], acc, _second_difference(kin_filled, fs))
        cp_in = np.where(usable[:, None] & np.isfinite(cp), cp, kin_filled)
        acc_in = np.where(np.isfinite(acc_in), acc_in, 0.0)
        fused, components, crossovers, fuse_notes = _fuse(
            options.method, options, kin_filled, kin, acc_in, cp_in, signals, contact, usable, fs
        )
        notes += fuse_notes
        weight = _handover_weight(usable, fs, options.mode == "causal")[:, None]
        com = kin_filled + weight * (fused - kin_filled)
        com[kin_missing] = np.nan
        if components is not None:
            components = {
                k: np.where(kin_missing[:, None], np.nan, v) for k, v in components.items()
            }
        if not usable.any():
            notes.append("the wrench is never complete: the estimate is the kinematic CoM")
    if not options.components:
        components = None
    return _estimate(
        trial,
        options,
        body,
        com=com,
        cp=cp,
        acc=acc,
        grf=signals.force,
        cop=signals.cop,
        contact=contact,
        wrench_complete=complete,
        mass_kg=mass,
        mass_source=source,
        vertical_axis=signals.up.label,
        components=components,
        notes=tuple(notes),
        crossovers_hz=crossovers,
    )


def _estimate(trial: Trial, options: Options, body, **fields) -> Estimate:
    """An Estimate with the fields every branch shares filled in."""
    if options.segments:
        mass = fields.get("mass_kg")
        fields["segment_names"] = tuple(body.segment_names)
        fields["segment_com"] = body.segment_com
        fields["segment_mass_kg"] = (
            None if mass is None else np.asarray(body.segment_mass_fraction) * mass
        )
    return Estimate(
        path=trial.path,
        frame=trial.frame_numbers,
        time=trial.time_s,
        kin=body.com,
        options=options,
        markerset=body.markerset,
        point_rate_hz=trial.point_rate_hz,
        analog_rate_hz=trial.analog_rate_hz,
        **fields,
    )


def estimate(path: str | Path, options: Options | None = None) -> Estimate:
    """Read a C3D trial and estimate its CoM; ComfusionError (naming the file) on failure."""
    options = options or Options()
    try:
        return estimate_trial(read_trial(path), options)
    except ComfusionError as error:
        raise error.with_path(path) from None
