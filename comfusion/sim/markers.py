"""Markers: trajectories of the protocol's markers (the 36 Plug-in Gait markers by default; see
``protocols``) and the joint centres on the bone, and the markers as a camera system reports them
(soft-tissue artefact, white noise, gaps).

The soft-tissue artefact is band-limited noise (0.3-3 Hz) in each segment's frame, half common
to the segment's markers and half each marker's own, with a vector RMS per segment of _STA_RMS
(8 mm on the thigh at ``soft_tissue_scale`` 1). Gaps are NaN runs of a random marker.

Units: m, lab frame; rates in Hz. Imports: ``config``, ``geometry``, ``signals`` and
``truebody`` of the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .config import SimulationConfig
from .geometry import rotate
from .signals import band_noise
from .truebody import JOINT_CENTRES, MARKERS, SEGMENTS, TABLE_ROW, TrueBody

__all__ = ["bone_markers", "measured_markers"]

_STA_RMS = {  # soft-tissue artefact, vector RMS (m) at soft_tissue_scale = 1, by segment
    "thigh": 0.008, "leg": 0.005, "pelvis": 0.004, "torso": 0.003, "arm": 0.005,
    "forearm": 0.003, "hand": 0.002, "head_neck": 0.001, "foot": 0.002,
}  # fmt: skip

# The segment whose origin each joint centre is (HV, the head vertex, is a site of the head).
_JOINT_CENTRE_SEGMENT = {
    "LJC": "pelvis", "CJC": "torso", "SJC_l": "arm_l", "SJC_r": "arm_r",
    "EJC_l": "forearm_l", "EJC_r": "forearm_r", "WJC_l": "hand_l", "WJC_r": "hand_r",
    "HJC_l": "thigh_l", "HJC_r": "thigh_r", "KJC_l": "leg_l", "KJC_r": "leg_r",
    "AJC_l": "foot_l", "AJC_r": "foot_r",
}  # fmt: skip


def bone_markers(
    body: TrueBody,
    rotations: np.ndarray,
    origins: np.ndarray,
    sites: Mapping[str, tuple[str, np.ndarray]] | None = None,
    placed: Sequence[str] = MARKERS,
):
    """Marker and joint-centre trajectories on the bone, (n, M, 3) and (n, J, 3), m, from the
    segment frames (n, S, 3, 3) and origins (n, S, 3). ``placed`` names each marker's site in
    ``sites`` (default: the Plug-in Gait markers of ``body.sites``)."""
    sites = body.sites if sites is None else sites

    def place(site):
        segment, local = sites[site]
        s = SEGMENTS.index(segment)
        return origins[:, s] + rotate(rotations[:, s], local)

    markers = np.stack([place(site) for site in placed], axis=1)
    joints = []
    for label in JOINT_CENTRES:
        if label == "HV":
            joints.append(place(label))
        else:
            joints.append(origins[:, SEGMENTS.index(_JOINT_CENTRE_SEGMENT[label])])
    return markers, np.stack(joints, axis=1)


def measured_markers(
    cfg: SimulationConfig,
    body: TrueBody,
    clean: np.ndarray,
    rotations: np.ndarray,
    rng_noise: np.random.Generator,
    rng_sta: np.random.Generator,
    rng_gaps: np.random.Generator,
    segments: Sequence[str] | None = None,
) -> np.ndarray:
    """Markers as a camera system reports them: soft-tissue artefact (band 0.3-3 Hz, moving with
    the segment), white noise, and gaps (NaN). ``segments``: each marker's segment (default:
    those of the Plug-in Gait markers)."""
    n = clean.shape[0]
    out = clean.copy()
    if segments is None:
        segments = [body.sites[label][0] for label in MARKERS]
    if cfg.soft_tissue and cfg.soft_tissue_scale > 0 and n > 10:
        by_segment: dict[str, list[int]] = {}
        for i, segment in enumerate(segments):
            by_segment.setdefault(segment, []).append(i)
        for segment, members in by_segment.items():
            rms = _STA_RMS[TABLE_ROW[segment]] * cfg.soft_tissue_scale / math.sqrt(3)
            common = band_noise(rng_sta, n, 3, 0.3, 3.0, cfg.point_rate_hz)
            s = SEGMENTS.index(segment)
            for i in members:
                own = band_noise(rng_sta, n, 3, 0.3, 3.0, cfg.point_rate_hz)
                local = rms * math.sqrt(0.5) * (common + own)
                out[:, i] += rotate(rotations[:, s], local)
    if cfg.marker_noise_m > 0:
        out += cfg.marker_noise_m * rng_noise.standard_normal(out.shape)
    if cfg.gap_kind == "realistic":
        out[_realistic_gaps(cfg, rng_gaps, n, segments)] = np.nan
    else:
        out[_gap_mask(cfg, rng_gaps, n, out.shape[1])] = np.nan
    return out


# Segments whose markers a camera loses in ordinary captures (arms across the body, a bent head,
# the thigh behind the other leg, a foot behind the treadmill's frame), and the gap lengths, s.
_OCCLUDED = ("head_neck", "torso", "hand", "thigh", "foot")
_REALISTIC_GAP_S = (0.2, 2.0)


def _realistic_gaps(cfg: SimulationConfig, rng, n_frames: int, segments) -> np.ndarray:
    """(n_frames, n_markers) True where a marker is missing: ``cfg.gaps`` gaps (default one per
    4 s, at least 2) of 0.2-2 s on markers of the head, trunk, hands, thighs and feet, inside
    the trial (0.5 s from either end), cycling over those segment kinds."""
    mask = np.zeros((n_frames, len(segments)), dtype=bool)
    duration = n_frames / cfg.point_rate_hz
    count = cfg.gaps or max(2, round(duration / 4))
    margin = round(0.5 * cfg.point_rate_hz)
    for k in range(count):
        kind = _OCCLUDED[k % len(_OCCLUDED)]
        members = [i for i, s in enumerate(segments) if s.startswith(kind)]
        if not members:
            continue
        marker = members[int(rng.integers(len(members)))]
        length = round(rng.uniform(*_REALISTIC_GAP_S) * cfg.point_rate_hz)
        length = min(length, n_frames - 2 * margin - 1)
        if length < 1:
            continue
        start = int(rng.integers(margin, n_frames - margin - length))
        mask[start : start + length, marker] = True
    return mask


def _gap_mask(cfg: SimulationConfig, rng, n_frames: int, n_markers: int) -> np.ndarray:
    """(n_frames, n_markers) True where a marker is missing."""
    mask = np.zeros((n_frames, n_markers), dtype=bool)
    for _ in range(cfg.gaps):
        marker = int(rng.integers(n_markers))
        length = max(1, round(rng.uniform(cfg.gap_min_s, cfg.gap_max_s) * cfg.point_rate_hz))
        start = int(rng.integers(0, max(1, n_frames - length)))
        mask[start : start + length, marker] = True
    return mask
