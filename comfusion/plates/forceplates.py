"""Force plates: what each plate type measures, centre of pressure, zeroing, the total wrench.

Input: ``ForcePlate`` records from the reader (channels in SI, geometry in m). Output: per-plate
ground reaction on the subject in the lab frame, and the trial's total wrench at the lab origin
resampled to the point rate. Everything here is plain numpy over whole arrays; nothing reads files.

Plate axes follow the C3D convention (and ezc3d): x from corner 2 to corner 1, y from corner 4 to
corner 1, z = x cross y, which points into the plate for the usual corner order (z down). The
channels of real files hold the reaction on the subject in those axes, so a loaded plate reads a
negative Fz and the lab-frame force points up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..errors import ComfusionError
from ..io.trial import ForcePlate

__all__ = [
    "COP_THRESHOLD_N",
    "PlateWrench",
    "VerticalAxis",
    "Wrench",
    "combined_cop",
    "cop_on_loaded_plates",
    "detect_unloaded",
    "plate_axes",
    "plate_wrench",
    "resample_to_points",
    "saturated_samples",
    "total_wrench",
    "vertical_axis",
    "zero_plate",
]

# Below this vertical load (N) a plate's centre of pressure is noise: it is reported as NaN.
COP_THRESHOLD_N = 20.0
# A plate counts as unloaded for zeroing while its |F| stays below this (N); real offsets are a
# few tens of newtons at most, body weight is hundreds.
UNLOADED_FORCE_N = 50.0


@dataclass(frozen=True)
class PlateWrench:
    """What one plate measured, lab frame, at the analog rate (n samples)."""

    index: int
    force: np.ndarray  # (n, 3) N, ground reaction on the subject
    moment: np.ndarray  # (n, 3) N·m about ``centre``
    cop: np.ndarray  # (n, 3) m, NaN where the normal load is below the CoP threshold
    free_moment: np.ndarray  # (n,) N·m about the outward surface normal at the CoP
    centre: np.ndarray  # (3,) m, centre of the working surface
    normal: np.ndarray  # (3,) unit outward normal of the working surface (towards the subject)

    @property
    def moment_at_origin(self) -> np.ndarray:
        """(n, 3) N·m, moment of this plate's reaction about the lab origin."""
        return np.cross(self.centre, self.force) + self.moment


@dataclass(frozen=True)
class Wrench:
    """Total contact wrench on the subject, lab frame, ``n`` samples at ``rate_hz``.

    ``force`` f = sum f_i (N) and ``moment`` tau = sum (c_i x f_i + m_i) about the lab origin
    (N·m), as design.md and eq. (5) of the paper define them. ``cop`` is the combined centre of
    pressure (m, NaN without load). ``plate_force`` keeps each plate's force (n, P, 3) for reports.
    """

    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    plate_force: np.ndarray
    rate_hz: float


@dataclass(frozen=True)
class VerticalAxis:
    """The lab's vertical, detected from gravity (the mean ground reaction under load)."""

    index: int  # 0, 1, 2 for x, y, z
    sign: int  # +1 or -1
    detected: bool  # False when there was no load to detect it from (then +z is assumed)
    tilt_deg: float  # angle between the mean reaction and the chosen axis

    @property
    def unit(self) -> np.ndarray:
        """(3,) unit vector pointing up."""
        axis = np.zeros(3)
        axis[self.index] = self.sign
        return axis

    @property
    def label(self) -> str:
        """``+z``, ``-y``, ..."""
        return ("+" if self.sign > 0 else "-") + "xyz"[self.index]


def plate_axes(corners: np.ndarray) -> np.ndarray:
    """(3, 3) plate axes in lab coordinates (columns x, y, z) from (4, 3) corners in m."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    axes = np.column_stack([x, y, z])
    norms = np.linalg.norm(axes, axis=0)
    if not np.all(np.isfinite(norms)) or np.any(norms == 0):
        raise ComfusionError("FORCE_PLATFORM:CORNERS describe a plate with no area")
    return axes / norms


def _plate_frame_outputs(plate: ForcePlate, signals: np.ndarray):
    """Force (N) and moment about the surface centre (N·m), both in plate axes, (n, 3) each;
    for type 1 also the CoP (m, plate axes) its channels carry."""
    s = signals
    r = plate.origin  # sensor origin -> surface centre, plate axes
    cop_channels = None
    if plate.type == 1:
        force = s[:, 0:3]
        cop_channels = np.column_stack([s[:, 3], s[:, 4], np.zeros(len(s))])
        moment = np.cross(cop_channels, force)
        moment[:, 2] += s[:, 5]
    elif plate.type == 2:
        force = s[:, 0:3]
        moment = s[:, 3:6] + np.cross(force, r)
    elif plate.type == 3:
        # Kistler: fx12, fx34, fy14, fy23, fz1..fz4; ORIGIN = (a, b, az0), az0 the depth of the
        # sensor plane below the surface (negative in the plate's z-down axes).
        a, b = abs(r[0]), abs(r[1])
        az0 = -abs(r[2])
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = s.T
        force = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        moment = np.column_stack(
            [
                b * (fz1 + fz2 - fz3 - fz4),
                a * (fz2 + fz3 - fz1 - fz4),
                b * (fx34 - fx12) + a * (fy14 - fy23),
            ]
        )
        moment = moment + np.cross(force, np.array([0.0, 0.0, az0]))
    elif plate.type in (4, 5):
        if plate.calibration is None:
            raise ComfusionError(f"plate {plate.index}: type {plate.type} needs a CAL_MATRIX")
        out = s @ plate.calibration.T
        force = out[:, 0:3]
        moment = out[:, 3:6] + np.cross(force, r)
    else:
        raise ComfusionError(f"force plate type {plate.type} is not supported")
    return force, moment, cop_channels


def _kistler_cop_offset(cop_mm: np.ndarray, c: np.ndarray) -> np.ndarray:
    """FPCOPPOLY correction (Kistler's polynomial, as ezc3d applies it), x/y offsets in mm."""
    x, y = cop_mm[:, 0], cop_mm[:, 1]
    dx = (c[0] * y**4 + c[1] * y**2 + c[2]) * x**3 + (c[3] * y**4 + c[4] * y**2 + c[5]) * x
    dy = (c[6] * x**4 + c[7] * x**2 + c[8]) * y**3 + (c[9] * x**4 + c[10] * x**2 + c[11]) * y
    return np.column_stack([dx, dy, np.zeros_like(dx)])


def plate_wrench(
    plate: ForcePlate,
    *,
    offsets: np.ndarray | None = None,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> PlateWrench:
    """Ground reaction, moment about the surface centre and CoP of one plate, lab frame.

    ``offsets`` (n_channels,) or (n, n_channels) in the channels' SI units are subtracted from
    the channels first (see :func:`zero_plate`). The CoP is the point of the working surface where
    the moment of the reaction has no tangential part; it is NaN where the load normal to the
    surface is below ``cop_threshold_n``. For type-3 plates with ``FPCOPPOLY`` the Kistler
    correction moves the CoP, and the moment is rebuilt about the corrected point so that the
    wrench stays consistent with it.
    """
    signals = plate.signals if offsets is None else plate.signals - offsets
    axes = plate_axes(plate.corners)
    force_p, moment_p, cop_channels = _plate_frame_outputs(plate, signals)
    fz = force_p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        loaded = np.abs(fz) >= cop_threshold_n
        if cop_channels is not None:
            cop_p = cop_channels.copy()
        else:
            cop_p = np.column_stack([-moment_p[:, 1] / fz, moment_p[:, 0] / fz, np.zeros_like(fz)])
        free_p = moment_p[:, 2] - (cop_p[:, 0] * force_p[:, 1] - cop_p[:, 1] * force_p[:, 0])
    if plate.cop_polynomial is not None:
        corrected = cop_p - _kistler_cop_offset(cop_p * 1000.0, plate.cop_polynomial) / 1000.0
        rebuilt = np.cross(corrected, force_p)
        rebuilt[:, 2] += free_p
        keep = loaded[:, None]
        moment_p = np.where(keep, rebuilt, moment_p)
        cop_p = np.where(keep, corrected, cop_p)
    cop_p[~loaded] = np.nan
    centre = plate.corners.mean(axis=0)
    cop = centre + cop_p @ axes.T
    free = np.where(loaded, -free_p, np.nan)  # about the outward normal = -z of the plate
    return PlateWrench(
        index=plate.index,
        force=force_p @ axes.T,
        moment=moment_p @ axes.T,
        cop=cop,
        free_moment=free,
        centre=centre,
        normal=-axes[:, 2],
    )


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start/stop (exclusive) indices of the True runs of a boolean array."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[0::2], edges[1::2], strict=True))


def detect_unloaded(
    plate: ForcePlate,
    rate_hz: float,
    *,
    force_limit_n: float = UNLOADED_FORCE_N,
    min_duration_s: float = 0.05,
    margin_s: float = 0.02,
) -> list[tuple[int, int]]:
    """Runs of samples (start, stop) in which the plate carries no load.

    A sample is unloaded when the plate's raw |F| is below ``force_limit_n`` (offsets are far
    smaller than any foot load); each run loses ``margin_s`` at both ends (the tails of a
    foot-strike or toe-off) and is kept when at least ``min_duration_s`` long.
    """
    force_p, _, _ = _plate_frame_outputs(plate, plate.signals)
    magnitude = np.linalg.norm(force_p, axis=1)
    with np.errstate(invalid="ignore"):
        quiet = magnitude < force_limit_n
    margin = round(margin_s * rate_hz)
    shortest = max(1, round(min_duration_s * rate_hz))
    runs = []
    for start, stop in _runs(quiet):
        start, stop = start + margin, stop - margin
        if stop - start >= shortest:
            runs.append((start, stop))
    return runs


def zero_plate(
    plate: ForcePlate,
    rate_hz: float,
    window_s: tuple[float, float] | None = None,
) -> tuple[np.ndarray | None, str]:
    """Channel offsets of a plate measured while it is unloaded, and how they were found.

    With ``window_s`` = (start, end) in seconds from the first sample, the offsets are the channel
    means over that window (the user vouches it is unloaded). Otherwise unloaded runs are
    detected (:func:`detect_unloaded`): one run gives constant offsets; several runs give offsets
    interpolated linearly in time between the runs' means (long treadmill trials drift) and
    continued beyond the first and last run with the slope of a straight-line fit to all means.
    Returns (None, reason) when no unloaded period exists (a plate loaded throughout: nothing can
    be said about its offset).
    """
    n = len(plate.signals)
    if window_s is not None:
        start = max(0, round(window_s[0] * rate_hz))
        stop = min(n, round(window_s[1] * rate_hz))
        if stop - start < 1:
            raise ComfusionError(
                f"zero window {window_s[0]:g}-{window_s[1]:g} s holds no samples of plate "
                f"{plate.index}"
            )
        label = f"window {window_s[0]:g}-{window_s[1]:g} s"
        return np.nanmean(plate.signals[start:stop], axis=0), label
    runs = detect_unloaded(plate, rate_hz)
    if not runs:
        return None, "never unloaded: not zeroed"
    means = np.array([np.nanmean(plate.signals[a:b], axis=0) for a, b in runs])
    if len(runs) == 1:
        return means[0], f"unloaded {runs[0][0] / rate_hz:.2f}-{runs[0][1] / rate_hz:.2f} s"
    centres = np.array([(a + b - 1) / 2 for a, b in runs])
    samples = np.arange(n)
    # inside the span of the runs: piecewise linear through their means; outside it: continued
    # with the slope of the least-squares line through all of them (a drift does not stop).
    slope = np.polyfit(centres, means, 1)[0]
    offsets = np.column_stack(
        [np.interp(samples, centres, means[:, k]) for k in range(means.shape[1])]
    )
    before, after = samples < centres[0], samples > centres[-1]
    offsets[before] = means[0] + np.outer(samples[before] - centres[0], slope)
    offsets[after] = means[-1] + np.outer(samples[after] - centres[-1], slope)
    return offsets, f"{len(runs)} unloaded periods, drift interpolated"


def combined_cop(force: np.ndarray, moment: np.ndarray, up: np.ndarray, height: np.ndarray):
    """Centre of pressure of a total wrench on the horizontal plane at ``height`` (m along ``up``).

    ``force`` (n, 3) N and ``moment`` (n, 3) N·m about the lab origin; ``height`` scalar or (n,).
    The CoP is the point of the plane about which the moment is normal to the plane:
    p = c0 + up x (tau - c0 x f) / (up . f) with c0 = height * up. NaN where up . f is zero.
    """
    c0 = np.asarray(height, dtype=float).reshape(-1, 1) * up
    tau0 = moment - np.cross(c0, force)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c0 + np.cross(up, tau0) / (force @ up)[:, None]


def cop_on_loaded_plates(
    force: np.ndarray,
    moment: np.ndarray,
    plate_loads: np.ndarray,
    plate_heights: np.ndarray,
    up: np.ndarray,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> np.ndarray:
    """Combined CoP (n, 3) m of a total wrench (force N, moment N·m about the lab origin) on the
    horizontal plane at the load-weighted height of the loaded plates: ``plate_loads`` (n, P) N
    along ``up``, ``plate_heights`` (P,) m. NaN where the total vertical load is below
    ``cop_threshold_n``."""
    positive = np.clip(plate_loads, 0.0, None)
    total = positive.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.where(total > 0, positive @ plate_heights / total, plate_heights.mean())
        cop = combined_cop(force, moment, up, height)
        cop[~((force @ up) >= cop_threshold_n)] = np.nan
    return cop


def total_wrench(
    plates: list[PlateWrench] | tuple[PlateWrench, ...],
    rate_hz: float,
    up: np.ndarray,
    cop_threshold_n: float = COP_THRESHOLD_N,
) -> Wrench:
    """Sum plate wrenches into the total wrench about the lab origin (at the plates' rate).

    The combined CoP lies on the horizontal plane at the load-weighted height of the loaded
    plates' surfaces, and is NaN where the total vertical load is below ``cop_threshold_n``.
    """
    if not plates:
        raise ComfusionError("the trial has no force plates")
    force = sum(p.force for p in plates)
    moment = sum(p.moment_at_origin for p in plates)
    loads = np.stack([p.force @ up for p in plates], axis=1)
    heights = np.array([p.centre @ up for p in plates])
    cop = cop_on_loaded_plates(force, moment, loads, heights, up, cop_threshold_n)
    return Wrench(
        force=force,
        moment=moment,
        cop=cop,
        plate_force=np.stack([p.force for p in plates], axis=1),
        rate_hz=rate_hz,
    )


def vertical_axis(force: np.ndarray | None, min_load_n: float = 100.0) -> VerticalAxis:
    """Detect the lab's vertical from the mean ground reaction over loaded samples.

    ``force`` (n, 3) N, total reaction on the subject. The up axis is the lab axis closest to the
    mean reaction (gravity is balanced by it on average). With no load, +z is assumed.
    """
    if force is None or len(force) == 0:
        return VerticalAxis(2, 1, False, float("nan"))
    with np.errstate(invalid="ignore"):
        loaded = np.linalg.norm(force, axis=1) >= min_load_n
    if not np.any(loaded):
        return VerticalAxis(2, 1, False, float("nan"))
    mean = np.nanmean(force[loaded], axis=0)
    index = int(np.argmax(np.abs(mean)))
    sign = 1 if mean[index] > 0 else -1
    tilt = math.degrees(math.acos(min(1.0, abs(mean[index]) / np.linalg.norm(mean))))
    return VerticalAxis(index, sign, True, tilt)


def resample_to_points(
    signal: np.ndarray, analog_rate_hz: float, point_rate_hz: float, n_frames: int
) -> np.ndarray:
    """Resample an analog-rate signal (n_samples, ...) to the point frames (n_frames, ...).

    Analog sample j is at t = j / analog_rate, point frame i at t = i / point_rate. A polyphase
    FIR (scipy.signal.resample_poly, Kaiser window) low-passes below the point Nyquist frequency
    before decimating, so plate noise above it cannot alias into the CoM band; the rate ratio may
    be any rational number. NaN samples are bridged by linear interpolation for the filter and the
    point frames whose filter window touched one are returned as NaN.
    """
    signal = np.asarray(signal, dtype=float)
    if analog_rate_hz == point_rate_hz:
        out = signal[:n_frames]
    else:
        from scipy.signal import resample_poly

        ratio = Fraction(point_rate_hz / analog_rate_hz).limit_denominator(10_000)
        up, down = ratio.numerator, ratio.denominator
        flat = signal.reshape(len(signal), -1)
        bad = ~np.isfinite(flat)
        if bad.any():
            flat = flat.copy()
            samples = np.arange(len(flat))
            for k in np.flatnonzero(bad.any(axis=0)):
                good = ~bad[:, k]
                flat[:, k] = np.interp(samples, samples[good], flat[good, k]) if good.any() else 0
        out = resample_poly(flat, up, down, axis=0, padtype="line")
        if bad.any():
            # a point frame is invalid when a bad sample lies within the filter's half-length
            half = 10 * max(up, down)
            positions = (np.arange(len(out)) * down / up).round().astype(int)
            bad_any = bad.any(axis=1).astype(float)
            kernel = np.ones(2 * (half // up) + 1)
            spread = np.convolve(bad_any, kernel, mode="same") > 0
            out[spread[np.clip(positions, 0, len(spread) - 1)]] = np.nan
        out = out.reshape((len(out),) + signal.shape[1:])
    if len(out) < n_frames:
        raise ComfusionError(
            f"the analog data cover {len(out)} point frames, the trial has {n_frames}"
        )
    return out[:n_frames]


def saturated_samples(signals: np.ndarray, rate_hz: float) -> np.ndarray:
    """(n,) bool: samples where some channel is clipped at an amplifier rail, or not finite.

    Clipping shows as a run of at least 5 samples (and 5 ms) of identical values at the
    channel's extreme, where the signal next to the run moves by more than 3 converter steps per
    sample (the step: the smallest gap between the channel's distinct values). A slow peak sampled
    by a coarse converter repeats values too, but its neighbours move by a step or so; an
    unloaded plate reading exactly zero, or a channel sitting at its median, is not clipped.
    """
    flags = ~np.all(np.isfinite(signals), axis=1)
    shortest = max(5, round(0.005 * rate_hz))
    for channel in signals.T:
        finite = channel[np.isfinite(channel)]
        if finite.size < shortest:
            continue
        lo, hi = finite.min(), finite.max()
        candidates = [
            e for e in (lo, hi) if e != 0.0 and np.count_nonzero(channel == e) >= shortest
        ]
        if hi <= lo or not candidates:
            continue  # the common case: no value repeats at an extreme, nothing to sort
        median = np.median(finite)
        step = np.diff(np.unique(finite)).min()
        for extreme in candidates:
            if extreme == median:
                continue
            for start, stop in _runs(channel == extreme):
                if stop - start < shortest:
                    continue
                around = np.concatenate(
                    [channel[max(0, start - 3) : start], channel[stop : stop + 3]]
                )
                if around.size >= 2 and np.nanmax(np.abs(np.diff(around))) > 3 * step:
                    flags[start:stop] = True
    return flags
