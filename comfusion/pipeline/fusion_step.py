"""Steps 5-7: what the estimator is given (gaps bridged by the plates), the estimator, and the
hand-over to kin where the wrench is incomplete (positions and velocities)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._shared.arrays import (
    interpolate_nan,
    missing_rows,
    runs,
    second_difference,
    trapezoid_integrals,
)
from .._shared.filtering import lowpass
from ..errors import ComfusionError
from ..options import Options
from ..plates.central_axis import central_axis_at_height
from ..plates.vertical import VerticalAxis
from .record import Estimate

# Hand-over between fused and kinematic CoM at the edges of wrench-complete windows, s.
HANDOVER_S = 0.25
# The velocity's hand-over when smoothing, s: a few frames keep a step (kin's velocity error,
# 30-50 mm/s) out of the curve; the position's 0.25 s hides a cm-size offset, which the
# velocity does not have, and would give most of a 0.3-0.9 s plate strike to kin's velocity.
# A causal filter starts each window with a transient: there the velocity keeps HANDOVER_S.
VELOCITY_HANDOVER_S = 0.05


@dataclass(frozen=True)
class FusionInputs:
    """What an estimator is given (SI, lab frame, ``fs`` Hz). ``kin`` has its gaps bridged
    (``kin_raw`` keeps them, ``kin_missing`` marks them); ``acc`` and ``cp`` are the plates'
    signals where ``usable`` (wrench complete and kin present) and kin's own (its second
    difference, itself) elsewhere, so that nothing of a wrong wrench is integrated."""

    kin: np.ndarray
    kin_raw: np.ndarray
    kin_missing: np.ndarray
    acc: np.ndarray
    cp: np.ndarray
    usable: np.ndarray
    contact: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    up: VerticalAxis
    fs: float

    @classmethod
    def from_estimate(cls, estimate: Estimate) -> FusionInputs:
        """The inputs the pipeline gave (or would give) the estimator for ``estimate``'s trial:
        run a ``kinematic`` estimate to get the unfused signals, then fuse them your way."""
        if estimate.moment is None:
            raise ComfusionError("the estimate has no plate wrench to fuse")
        return fusion_inputs(
            estimate.kin,
            estimate.acc,
            estimate.cp,
            estimate.wrench_complete,
            estimate.contact,
            estimate.grf,
            estimate.moment,
            estimate.vertical_axis,
            estimate.point_rate_hz,
        )


def fusion_inputs(
    kin: np.ndarray,
    acc: np.ndarray,
    cp: np.ndarray,
    complete: np.ndarray,
    contact: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray,
    up: VerticalAxis,
    fs: float,
    kin_stand_in: np.ndarray | None = None,
) -> FusionInputs:
    """Build :class:`FusionInputs` from the pipeline's signals: ``kin``, ``cp`` (n, 3) m, ``acc``
    (n, 3) m/s², ``complete`` and ``contact`` (n,) bool, ``force`` N and ``moment`` N·m about
    the lab origin (n, 3). ``kin_stand_in`` (n,) bool: frames where kin holds a segment standing
    in for one its markers cannot build; on wrench-complete frames they are treated as missing.

    A kinematic gap does not end a wrench-complete window: inside it kin is bridged by the
    double integral of acc, anchored on kin at both ends (:func:`bridge_kin_gaps`), and cp is
    the central axis at that height, so the fused CoM there is the plates' (a Kalman filter is
    given the gap as missing measurements and predicts). A gap at a trial's end or where the
    wrench is incomplete stays unusable. Raises ComfusionError when kin is missing on every
    frame."""
    model = np.array(kin, dtype=float)
    kin = model.copy()
    if kin_stand_in is not None:
        kin[np.asarray(kin_stand_in, bool) & complete] = np.nan
    bridged, bridge = bridge_kin_gaps(kin, acc, complete, fs)
    kin = np.where(bridge[:, None], kin, model)  # a stand-in the plates cannot bridge stays
    kin_missing = missing_rows(kin)
    if kin_missing.all():
        raise ComfusionError("no frame has a usable value (the markers the CoM needs are missing)")
    kin_filled = np.where(bridge[:, None], bridged, interpolate_nan(kin))
    usable = complete & (~kin_missing | bridge)  # the wrench is the body's; kin anchors it
    if bridge.any():
        with np.errstate(invalid="ignore"):
            axis = central_axis_at_height(kin_filled, force, moment, up.unit)
        cp = np.array(cp, dtype=float)
        # the caller's cp where it has one (a stand-in's height is mm from the bridge's, and the
        # caller's cp may be stance-weighted); the axis at the bridge's height where kin was lost
        fresh = bridge & ~np.isfinite(cp).all(axis=1)
        cp[fresh] = np.where(contact[fresh, None], axis[fresh], kin_filled[fresh])
    acc_in = np.where(usable[:, None], acc, second_difference(kin_filled, fs))
    cp_in = np.where(usable[:, None] & np.isfinite(cp), cp, kin_filled)
    acc_in = np.where(np.isfinite(acc_in), acc_in, 0.0)
    return FusionInputs(
        kin_filled, kin, kin_missing, acc_in, cp_in, usable, contact, force, moment, up, fs
    )


def bridge_kin_gaps(
    kin: np.ndarray, acc: np.ndarray, complete: np.ndarray, fs: float
) -> tuple[np.ndarray, np.ndarray]:
    """kin (n, 3) m across its interior gaps where the wrench is complete throughout: the double
    integral of ``acc`` (n, 3) m/s² (trapezoidal, ``fs`` Hz) from the last frame before the gap,
    plus the straight line that makes it meet kin on the first frame after it. Returns the
    bridged copy and the mask (n,) of the bridged frames."""
    out = np.array(kin, dtype=float)
    bridge = np.zeros(len(out), dtype=bool)
    for a, b in runs(missing_rows(out)):
        if a == 0 or b == len(out) or not complete[a - 1 : b + 1].all():
            continue
        segment = acc[a - 1 : b + 1]
        if not np.isfinite(segment).all():
            continue
        position = trapezoid_integrals(segment, fs)[1]
        ramp = np.linspace(0.0, 1.0, b - a + 2)[:, None]
        line = out[a - 1] + ramp * (out[b] - out[a - 1] - position[-1])
        out[a:b] = (position + line)[1:-1]
        bridge[a:b] = True
    return out, bridge


@dataclass(frozen=True)
class Fused:
    """An estimator's output on :class:`FusionInputs` (before the hand-over)."""

    com: np.ndarray  # (n, 3) m
    components: dict[str, np.ndarray] | None  # kin_part, acc_part, cp_part (complementary)
    crossovers_hz: np.ndarray | None  # (3, 2) f1, f2 per lab axis
    notes: tuple[str, ...] = ()
    velocity: np.ndarray | None = None  # (n, 3) m/s when asked for (NaN where not estimated)


def fuse(inputs: FusionInputs, options: Options) -> Fused:
    """Run the estimator ``options.method`` (not ``kinematic``) on ``inputs``."""
    if options.method == "complementary":
        return _fuse_complementary(inputs, options)
    from ..fusion import classical_kalman, masuya_kalman

    smooth = options.mode == "zero-phase"
    # The Kalman filters bridge kin's gaps themselves; smoothing (which looks ahead anyway) is
    # also given the plate-driven bridge of fusion_inputs as kin where the wrench is complete:
    # predicting across 1-2 s from acc alone let Masuya's vertical drift by 2 mm RMS (validate).
    kin = inputs.kin_raw
    if smooth:
        kin = np.where((inputs.kin_missing & inputs.usable)[:, None], inputs.kin, kin)
    velocity = options.wants_velocity
    if options.method == "kalman":
        result = classical_kalman(
            kin,
            inputs.acc,
            inputs.cp,
            inputs.fs,
            inputs.contact,
            inputs.usable,
            smooth=smooth,
        )
    else:
        result = masuya_kalman(
            kin,
            inputs.acc,
            inputs.force,
            inputs.moment,
            inputs.fs,
            inputs.contact,
            inputs.usable,
            smooth=smooth,
        )
    return Fused(result.com, None, None, velocity=result.velocity if velocity else None)


def _fuse_complementary(inputs: FusionInputs, options: Options) -> Fused:
    kin, acc, cp, fs = inputs.kin, inputs.acc, inputs.cp, inputs.fs
    if options.crossover != "fixed":
        from ..fusion import fuse_auto

        auto = fuse_auto(
            kin,
            acc,
            cp,
            fs,
            inputs.usable,
            inputs.up.unit,
            strategy=options.crossover,
            mode=options.mode,
            f1=options.f1_hz,
            f2=options.f2_hz,
            bias=options.vertical_bias,
            contact=inputs.contact,
            velocity=options.wants_velocity,
        )
        parts = {"kin_part": auto.kin_part, "acc_part": auto.acc_part, "cp_part": auto.cp_part}
        crossovers = _lab_axes_crossovers(auto, inputs.up.unit)
        return Fused(auto.com, parts, crossovers, tuple(auto.notes), auto.velocity)
    from ..fusion import fuse_causal, fuse_zero_phase

    apply = fuse_causal if options.mode == "causal" else fuse_zero_phase
    f1, f2, velocity = options.f1_hz, options.f2_hz, options.wants_velocity
    result = apply(kin, acc, cp, fs, f1=f1, f2=f2, velocity=velocity)
    parts = {"kin_part": result.kin_part, "acc_part": result.acc_part, "cp_part": result.cp_part}
    crossovers = np.tile([f1, f2], (3, 1))
    rate = result.velocity
    if velocity and options.mode == "zero-phase":
        from ..fusion.short_runs import short_run_velocity

        rate = short_run_velocity(rate, kin, acc, fs, inputs.usable, inputs.up.unit, (f1, f1))
    return Fused(result.com, parts, crossovers, velocity=rate)


def _lab_axes_crossovers(auto, up: np.ndarray) -> np.ndarray:
    """The auto fusion's crossovers (given per fusion axis h1, h2, up) per lab axis x, y, z."""
    out = np.full((3, 2), np.nan)
    for k, name in enumerate(auto.axes):
        if name in ("x", "y", "z"):
            out["xyz".index(name)] = auto.crossovers_hz[k]
    if np.isnan(out).all():  # axes not named after lab axes: the up axis is the last
        out[int(np.argmax(np.abs(up)))] = auto.crossovers_hz[2]
    return out


def handover_weight(
    usable: np.ndarray, fs: float, causal: bool, ramp_s: float = HANDOVER_S
) -> np.ndarray:
    """Weight (n,) of the fused estimate: 0 on frames that are not ``usable``, rising to 1 over
    ``ramp_s`` inside usable windows (raised cosine of the distance to the nearest unusable
    frame; in causal mode only the distance since the last one, which needs no future)."""
    n = len(usable)
    if usable.all():
        return np.ones(n)
    index = np.arange(n)
    last_bad = np.maximum.accumulate(np.where(~usable, index, -(10**9)))
    distance = index - last_bad
    if not causal:
        next_bad = np.minimum.accumulate(np.where(~usable, index, 10**9)[::-1])[::-1]
        distance = np.minimum(distance, next_bad - index)
    ramp = np.clip(distance / (ramp_s * fs), 0.0, 1.0)
    return np.where(usable, 0.5 - 0.5 * np.cos(np.pi * ramp), 0.0)


def kinematic_velocity(kin: np.ndarray, fs: float) -> np.ndarray:
    """The velocity (n, 3) m/s of the kinematic CoM (m, ``fs`` Hz): the central difference of
    kin low-passed in the gait band (6 Hz); NaN where kin is missing."""
    missing = missing_rows(kin)
    smooth = lowpass(interpolate_nan(kin), fs)
    velocity = np.gradient(smooth, axis=0) * fs if len(kin) > 1 else np.full_like(smooth, np.nan)
    velocity[missing] = np.nan
    return velocity


def hand_over_velocity(fused: Fused, inputs: FusionInputs, causal: bool) -> np.ndarray:
    """The velocity (n, 3) m/s that goes with :func:`hand_over`'s CoM: the fusion's where the
    wrench is usable, kin's (:func:`kinematic_velocity`) where not, blended over
    ``VELOCITY_HANDOVER_S`` (causal: ``HANDOVER_S``); NaN where kin is missing. The position
    blend's own rate times (fused - kin) is left out: it is the hand-over's, not the body's (on
    simulated overground walking it doubled the lateral velocity error of the hand-over
    frames)."""
    ramp_s = HANDOVER_S if causal else VELOCITY_HANDOVER_S
    weight = handover_weight(inputs.usable, inputs.fs, causal, ramp_s)[:, None]
    kin_velocity = kinematic_velocity(inputs.kin, inputs.fs)
    fused_velocity = np.where(weight > 0, fused.velocity, 0.0)
    velocity = kin_velocity + weight * (fused_velocity - kin_velocity)
    velocity[inputs.kin_missing] = np.nan
    return velocity


def hand_over(fused: np.ndarray, inputs: FusionInputs, causal: bool) -> np.ndarray:
    """The output CoM (n, 3) m: ``fused`` where the wrench is usable, kin where not, blended by
    :func:`handover_weight`; NaN exactly where kin is missing and the wrench is not usable."""
    weight = handover_weight(inputs.usable, inputs.fs, causal)[:, None]
    com = inputs.kin + weight * (fused - inputs.kin)
    com[inputs.kin_missing & ~inputs.usable] = np.nan
    return com


# ----------------------------------------------------------------------------------------------
# the whole chain
# ----------------------------------------------------------------------------------------------
