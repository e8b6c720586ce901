"""Plate-calibrated kinematics: the kinematic CoM's low-band horizontal error, measured by the
plates where the wrench is complete, as a body-fixed offset in the subject's heading frame.

Where the wrench is complete, the central axis at the CoM height (``cp``) differs from the true
CoM only by the angular-momentum term: with ``d = cp - c`` horizontal and ``f_z`` the vertical
force, the horizontal moment about the CoM is ``L_dot_h = up x d f_z`` (plus the free moment's
small share), so ``∫ f_z d dt = -up x ΔL``: over any stretch the *force-weighted* mean of
``cp - c`` is ``ΔL / ∫ f_z dt``, a fraction of a mm over a few steps (flight frames carry no
weight and no moment). The force-weighted mean of ``cp - kin`` is therefore the kinematic CoM's
mean error ``c - kin`` without the stance bias that an unweighted mean keeps (~5 mm in running).

The error of a segment table is body-fixed: it turns with the subject. It is expressed in the
heading frame (forward = up x (right hip - left hip), left = up x forward, both horizontal and
low-passed so that the pelvis's yaw within a stride does not shake it), estimated as a constant
per trial, and applied as ``kin_cal = kin + forward(t) a + left(t) b`` on every frame: in flight,
at hand-over edges and wherever the wrench is incomplete (the rest of an overground walkway).

Its uncertainty is the standard error of the weighted mean with the residual's correlation in
time taken into account: per run of complete frames, from the spread of the running sum of the
weighted residual (``INTEGRAL_SPREAD``), and a floor ``SE_FLOOR_M`` for kin's error that varies
within a stride and is averaged over the complete steps only. An offset is applied per axis
only when it exceeds that standard error and enough complete frames (``MIN_COMPLETE_S``)
support it.

A calibration can be kept (:func:`calibration_record`, JSON-ready) and applied to another trial
of the same subject (:func:`check_compatible`, :func:`combine`: inverse-variance weighting with
the trial's own evidence). SI units inside; the record holds mm for people to read.

Imports: numpy and :mod:`comfusion._shared`, :mod:`comfusion.errors`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._shared.arrays import interpolate_nan, runs
from .._shared.filtering import lowpass
from ..errors import ComfusionError

__all__ = [
    "CALIBRATION_FORMAT",
    "CP_WEIGHTING_HZ",
    "HEADING_CUTOFF_HZ",
    "INTEGRAL_SPREAD",
    "MIN_COMPLETE_S",
    "SE_FLOOR_M",
    "UNZEROED_SE_M",
    "KinOffset",
    "apply_offset",
    "calibration_record",
    "check_compatible",
    "combine",
    "estimate_offset",
    "heading_axes",
    "offset_from_record",
    "stance_weighted_cp",
]

# Var(Σ residual) over a window, in units of the variance in time of its running sum. Σ f_z
# (cp - c) is ΔL, bounded: the window's error is ΔL between its ends, a fraction of the sum's
# spread (on simulated overground passes and treadmill runs, 6 seeds each, the forward error
# was 0.2x that spread, rms).
INTEGRAL_SPREAD = 0.1
# The error the complete frames cannot show: kin's error varies within a stride (soft tissue,
# the stance leg), and the frames on the plates average it only over the steps they hold. On
# the same simulations the recovered offsets were 0-4 mm (rms 1.7 mm) off the trial's mean
# kinematic error, lateral included where the spread is < 1 mm. m.
SE_FLOOR_M = 0.002
# Plates that are never unloaded (treadmills, standing) keep their moment offsets, which move the
# central axis by offset / body weight (1 N·m per channel moved the simulated standing trials'
# axis by 4-6 mm laterally): added to the uncertainty, m.
UNZEROED_SE_M = 0.004
# Fewer complete contact frames than this (s) do not support an offset (less than a stance).
MIN_COMPLETE_S = 0.3
# The heading frame follows turns, not the pelvis's yaw within a stride (~1 Hz), Hz.
HEADING_CUTOFF_HZ = 0.3
# The central axis given to the estimators is kin plus the force-weighted low band of cp - kin
# below this (a stride's scale): the stance's angular-momentum offset, which an unweighted low
# pass keeps (~5 mm in running), cancels. Hz; 0.5 and 2 Hz were tried (see the README).
CP_WEIGHTING_HZ = 1.0
# The provenance lists the first runs of complete frames the offset came from (a running trial
# has one per stance), and how many there were.
MAX_WINDOWS_RECORDED = 20
# What a kept calibration file says it is, and its version.
CALIBRATION_FORMAT = "comfusion-kin-calibration/1"
# Another trial of the same subject: body mass within 5 % (day-to-day, shoes, clothes), stature
# within 3 %, and at least 90 % of the calibration's marker labels present.
MASS_TOLERANCE = 0.05
HEIGHT_TOLERANCE = 0.03
LABEL_OVERLAP = 0.9
# The settings that change the kinematic model, hence its error: they must match.
MODEL_SETTINGS = ("table", "sex", "hip", "markerset")


@dataclass(frozen=True)
class KinOffset:
    """The kinematic CoM's horizontal error in the heading frame (forward, left), m: what is
    added to kin, its standard error (m), and what it came from.

    ``frames``: complete contact frames used (0 for a calibration read from a file alone);
    ``windows``: (first, last) frame index of each run of them; ``source``: "trial", the file's
    name, or both; ``applied``: per axis, whether the offset is applied (supported by the
    data); ``note``: one line saying what was applied and why."""

    offset_m: np.ndarray  # (2,) forward, left
    se_m: np.ndarray  # (2,)
    frames: int
    windows: tuple[tuple[int, int], ...]
    source: str
    applied: np.ndarray  # (2,) bool
    note: str = ""

    @property
    def applied_m(self) -> np.ndarray:
        """(2,) the offset actually applied (0 on an unsupported axis), m."""
        return np.where(self.applied, self.offset_m, 0.0)

    def summary(self) -> dict:
        """JSON-ready record of the correction for the provenance (mm)."""
        return {
            "applied": bool(self.applied.any()),
            "applied_axes": [
                axis for axis, on in zip(("forward", "left"), self.applied, strict=True) if on
            ],
            "offset_mm": _mm_pair(self.offset_m),
            "standard_error_mm": _mm_pair(self.se_m),
            "applied_mm": _mm_pair(self.applied_m),
            "frame": "heading (forward = up x (right hip - left hip), left = up x forward)",
            "complete_frames": self.frames,
            "windows": [list(w) for w in self.windows[:MAX_WINDOWS_RECORDED]],
            "windows_total": len(self.windows),
            "source": self.source,
            "note": self.note,
        }


def _mm_pair(values: np.ndarray) -> dict:
    return {
        axis: None if not np.isfinite(v) else round(1000 * float(v), 2)
        for axis, v in zip(("forward", "left"), values, strict=True)
    }


def heading_axes(
    left_hip: np.ndarray | None,
    right_hip: np.ndarray | None,
    up: np.ndarray,
    fs: float,
    n_frames: int | None = None,
) -> tuple[np.ndarray, str]:
    """Forward and left unit vectors (n, 2, 3), horizontal, of the subject's heading frame, from
    the hip joint centres (n, 3) m (NaN gaps bridged, low-passed at ``HEADING_CUTOFF_HZ``), and
    a name of the frame. Without hips (None or never seen) the lab's horizontal axes are used
    on each of ``n_frames`` frames (default: the hips' length, else 1), named "lab"."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    n = n_frames if n_frames is not None else 1 if left_hip is None else len(left_hip)
    lateral = None
    if left_hip is not None and right_hip is not None:
        right = np.asarray(right_hip, float) - np.asarray(left_hip, float)
        if np.isfinite(right).all(axis=1).any():
            right = lowpass(interpolate_nan(right), fs, HEADING_CUTOFF_HZ)
            right = right - (right @ up)[:, None] * up
            norm = np.linalg.norm(right, axis=1, keepdims=True)
            if np.all(norm > 1e-3):
                lateral = right / norm
    if lateral is None:  # the lab's horizontal axes: first the one most unlike up
        index = int(np.argmin(np.abs(up)))
        forward = np.zeros(3)
        forward[index] = 1.0
        forward -= (forward @ up) * up
        forward /= np.linalg.norm(forward)
        axes = np.broadcast_to(np.stack([forward, np.cross(up, forward)]), (n, 2, 3))
        return np.array(axes), "lab"
    forward = np.cross(up, lateral)
    left = np.cross(up, forward)
    return np.stack([forward, left], axis=1), "heading"


def estimate_offset(
    kin: np.ndarray,
    cp: np.ndarray,
    vertical_force: np.ndarray,
    used: np.ndarray,
    axes: np.ndarray,
    fs: float,
    zeroed: bool = True,
) -> KinOffset | None:
    """The offset (forward, left) m that takes ``kin`` (n, 3) m to the plates' low band: the
    mean of ``cp - kin`` over the ``used`` frames (n,) bool (wrench complete, in contact, kin
    present), weighted by the vertical force ``vertical_force`` (n,) N, projected on the heading
    ``axes`` (n, 2, 3); with its standard error (m). None when fewer than ``MIN_COMPLETE_S`` of
    frames can be used; ``zeroed`` False (plates never unloaded) adds ``UNZEROED_SE_M`` to the
    error. ``applied`` is left False: :func:`decide` sets it."""
    d = np.einsum("nj,nkj->nk", cp - kin, axes)
    weight = np.where(used, np.clip(vertical_force, 0.0, None), 0.0)
    weight = np.where(np.isfinite(d).all(axis=1), weight, 0.0)
    frames = int(np.count_nonzero(weight))
    if frames < max(MIN_COMPLETE_S * fs, 3) or weight.sum() <= 0:
        return None
    d = np.where(weight[:, None] > 0, d, 0.0)
    total = weight.sum()
    offset = (weight[:, None] * d).sum(axis=0) / total
    residual = weight[:, None] * (d - offset)  # zero where not used
    spans = runs(weight > 0)
    floor = SE_FLOOR_M if zeroed else np.hypot(SE_FLOOR_M, UNZEROED_SE_M)
    se = np.hypot(np.sqrt(_integral_variance(residual, spans)) / total, floor)
    windows = tuple((start, stop - 1) for start, stop in spans)
    return KinOffset(offset, se, frames, windows, "trial", np.zeros(2, bool))


def _integral_variance(y: np.ndarray, windows: list[tuple[int, int]]) -> np.ndarray:
    """Var(Σ y) per column of the weighted residual y (n, k), summed over the ``windows``
    (start, stop): within a window Σ y is the end value of the running sum S, measured by its
    spread ``INTEGRAL_SPREAD`` · var_t(S)."""
    total = np.zeros(y.shape[1])
    for start, stop in windows:
        running = np.concatenate([np.zeros((1, y.shape[1])), np.cumsum(y[start:stop], axis=0)])
        total += INTEGRAL_SPREAD * running.var(axis=0)
    return total


def decide(offset: KinOffset, what: str = "the plate calibration of kin") -> KinOffset:
    """``offset`` with ``applied`` set per axis (applied where it exceeds its standard error)
    and a one-line note saying what is applied, or why not."""
    applied = np.abs(offset.offset_m) > offset.se_m
    values = ", ".join(
        f"{axis} {1000 * v:+.1f} ± {1000 * s:.1f} mm"
        for axis, v, s in zip(("forward", "left"), offset.offset_m, offset.se_m, strict=True)
    )
    source = (
        f"{offset.frames} complete frames"
        if offset.source == "trial"
        else offset.source + (f" and {offset.frames} complete frames" if offset.frames else "")
    )
    if applied.all():
        note = f"{what}: {values} (from {source}), applied"
    elif applied.any():
        skipped = ("forward", "left")[int(np.argmin(applied))]
        note = f"{what}: {values} (from {source}), applied except {skipped} (within its error)"
    else:
        note = (
            f"{what} is not applied: {values} (from {source}), "
            "each offset within its standard error"
        )
    return KinOffset(
        offset.offset_m, offset.se_m, offset.frames, offset.windows, offset.source, applied, note
    )


def combine(own: KinOffset | None, prior: KinOffset) -> KinOffset:
    """A kept calibration ``prior`` and the trial's own evidence ``own`` (None: none) merged by
    inverse-variance weighting per axis; the result's ``source`` names both."""
    if own is None:
        return prior
    w_own = 1.0 / np.maximum(own.se_m, 1e-6) ** 2
    w_prior = 1.0 / np.maximum(prior.se_m, 1e-6) ** 2
    offset = (w_own * own.offset_m + w_prior * prior.offset_m) / (w_own + w_prior)
    se = 1.0 / np.sqrt(w_own + w_prior)
    return KinOffset(offset, se, own.frames, own.windows, prior.source, np.zeros(2, bool))


def apply_offset(kin: np.ndarray, axes: np.ndarray, offset_m: np.ndarray) -> np.ndarray:
    """``kin`` (n, 3) m plus the heading-frame ``offset_m`` (forward, left) m turned into the
    lab frame on each frame by ``axes`` (n, 2, 3); NaN where kin is NaN."""
    return kin + np.einsum("k,nkj->nj", np.asarray(offset_m, float), axes)


def stance_weighted_cp(
    cp: np.ndarray, kin: np.ndarray, vertical_force: np.ndarray, used: np.ndarray, fs: float
) -> np.ndarray:
    """``cp`` (n, 3) m with its difference from ``kin`` (n, 3) m replaced, on the ``used``
    frames (n,) bool, by that difference's low band below ``CP_WEIGHTING_HZ`` weighted by the
    vertical force (n,) N (a normalised convolution: Σ f_z (cp - kin) over Σ f_z, locally).
    The angular-momentum term of the central axis, whose force-weighted sum is ΔL (module
    docstring), then averages out within a stride instead of biasing the low band; other
    frames are returned as given."""
    weight = np.where(used, np.clip(vertical_force, 0.0, None), 0.0)
    residual = np.where(weight[:, None] > 0, cp - kin, 0.0)
    residual = np.where(np.isfinite(residual), residual, 0.0)
    if not weight.any() or len(cp) <= 9:  # too short for the low pass: as given
        return cp
    numerator = lowpass(residual * weight[:, None], fs, CP_WEIGHTING_HZ)
    denominator = lowpass(weight, fs, CP_WEIGHTING_HZ)[:, None]
    floor = 1e-3 * weight.max()
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = kin + numerator / np.maximum(denominator, floor)
    return np.where(used[:, None] & np.isfinite(smooth), smooth, cp)


# ----------------------------------------------------------------------------------------------
# kept calibrations
# ----------------------------------------------------------------------------------------------


def calibration_record(offset: KinOffset, subject: dict, source: dict) -> dict:
    """The JSON-ready record of a calibration learnt on one trial: the offset and its standard
    error in the heading frame (mm), ``subject`` (mass_kg, height_m, markerset, labels, table,
    sex, hip) and ``source`` (trial, sha256, comfusion_version, frames)."""
    return {
        "format": CALIBRATION_FORMAT,
        "frame": "heading",
        "offset_mm": _mm_pair(offset.offset_m),
        "standard_error_mm": _mm_pair(offset.se_m),
        "complete_frames": offset.frames,
        **{key: subject.get(key) for key in ("mass_kg", "height_m", *MODEL_SETTINGS)},
        "labels": sorted(subject.get("labels") or []),
        **source,
    }


def offset_from_record(record: dict, name: str) -> KinOffset:
    """The offset a kept calibration ``record`` holds (``name``: the file, for the source);
    ComfusionError when it is not a calibration record."""
    try:
        if record.get("format") != CALIBRATION_FORMAT:
            raise KeyError("format")
        offset = np.array([record["offset_mm"][a] for a in ("forward", "left")], float) / 1000
        se = np.array([record["standard_error_mm"][a] for a in ("forward", "left")], float)
        se = se / 1000
    except (KeyError, TypeError, AttributeError, ValueError):
        raise ComfusionError(f"not a comfusion calibration ({CALIBRATION_FORMAT})") from None
    if not (np.isfinite(offset).all() and np.isfinite(se).all() and (se > 0).all()):
        raise ComfusionError("the calibration holds no finite offset and standard error")
    return KinOffset(offset, se, 0, (), f"calibration {name}", np.zeros(2, bool))


def check_compatible(record: dict, subject: dict) -> None:
    """Raise ComfusionError (one line) when the kept calibration ``record`` is not of this
    subject and model: body mass beyond ``MASS_TOLERANCE``, stature beyond
    ``HEIGHT_TOLERANCE`` (when both are known), fewer than ``LABEL_OVERLAP`` of its marker
    labels in this trial, or another table, sex, hip rule or marker set."""
    mass, other_mass = subject.get("mass_kg"), record.get("mass_kg")
    if mass and other_mass and abs(mass / other_mass - 1) > MASS_TOLERANCE:
        raise ComfusionError(
            f"the calibration is from another subject: body mass {other_mass:.1f} kg against "
            f"{mass:.1f} kg (more than {100 * MASS_TOLERANCE:.0f} % apart)"
        )
    height, other_height = subject.get("height_m"), record.get("height_m")
    if height and other_height and abs(height / other_height - 1) > HEIGHT_TOLERANCE:
        raise ComfusionError(
            f"the calibration is from another subject: stature {other_height:.3f} m against "
            f"{height:.3f} m (more than {100 * HEIGHT_TOLERANCE:.0f} % apart)"
        )
    theirs = set(record.get("labels") or [])
    mine = set(subject.get("labels") or [])
    if theirs and len(theirs & mine) < LABEL_OVERLAP * len(theirs):
        raise ComfusionError(
            f"the calibration is from another marker set: {len(theirs - mine)} of its "
            f"{len(theirs)} marker labels are not in this trial"
        )
    for key in MODEL_SETTINGS:
        if record.get(key) != subject.get(key):
            raise ComfusionError(
                f"the calibration was made with {key} {record.get(key)!r}, this run uses "
                f"{subject.get(key)!r}"
            )
