"""Marker gaps longer than ``--max-gap``, reconstructed from the markers that move with the marker.

Owns :func:`reconstruct_landmarks` and :class:`Reconstruction` (one reconstructed, or refused,
stretch of a landmark). Two ways, tried in order on each missing frame, both learnt over the
frames where the landmark and its partners are seen (robustly: medians), never from other
reconstructed values (no chained errors):

1. **rigid** — the landmark's own segment (:data:`~comfusion.body.markersets.LANDMARK_SEGMENT`)
   has at least three other markers seen: the best-fit rigid transform (Kabsch/Horn, SVD) of
   that cluster from its mean shape carries the landmark's median position in the cluster's
   frame. The fit's residual (RMS distance of the cluster's markers from the fitted shape) is
   checked on every frame.
2. **distances** — fewer than three: markers of the segment and its neighbours
   (:data:`~comfusion.body.markersets.SEGMENT_NEIGHBOURS`) whose distance to the landmark is
   constant in the trial (robust spread <= :data:`RIGID_SPREAD_M`: the other markers of its bone,
   and markers near the joint axis the bone turns about, such as the epicondyle for the shank)
   place it by least squares on those distances (trilateration; three or more partners, the side
   of their plane as in the learning frames). The distance misfit is checked on every frame.

Every way's error is also measured where the answer is known: the learnt reconstruction applied
to the frames where the landmark is seen (its median distance from the seen marker). A frame whose
residual, or a way whose measured error, exceeds :data:`MAX_RESIDUAL_M` (soft tissue moves
markers by about 5-15 mm; more is no rigid cluster) is refused and stays NaN.

Units: m, lab frame (any frame: everything here is rotation- and translation-invariant). Frames
are 0-based sample indices in the arrays and C3D frame numbers in :class:`Reconstruction`.
May import: numpy, ``comfusion._shared``, :mod:`.markersets`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._shared.arrays import missing_rows, runs
from .markersets import LANDMARK_SEGMENT, SEGMENT_NEIGHBOURS

__all__ = [
    "MAX_RESIDUAL_M",
    "RIGID_SPREAD_M",
    "Reconstruction",
    "kabsch",
    "reconstruct_landmarks",
    "segment_stand_ins",
]

#: A reconstruction whose fit residual or measured error exceeds this is refused, m.
MAX_RESIDUAL_M = 0.02
#: A partner of the distance way keeps its distance to the landmark within this (1.4826 MAD), m.
RIGID_SPREAD_M = 0.008
#: Frames where the landmark and its partners are seen together, at least, to learn from.
MIN_LEARNING_FRAMES = 10
# At most this many partners (the most rigid) per way.
_MAX_PARTNERS = 5
# Frames on which a way's error is measured (evenly spaced among the learning frames).
_CHECK_FRAMES = 400


@dataclass(frozen=True)
class Reconstruction:
    """One run of frames of a landmark filled (or refused) by :func:`reconstruct_landmarks`.

    ``first_frame``/``last_frame`` C3D frame numbers (inclusive); ``method`` "rigid" or
    "distances"; ``partners`` the landmarks used; ``residual_mm`` the median and ``max_residual_mm``
    the largest per-frame residual over the run; ``error_mm`` the way's median error where the
    landmark is seen. ``refused``: left NaN, ``reason`` says why."""

    landmark: str
    first_frame: int
    last_frame: int
    method: str
    partners: tuple[str, ...]
    residual_mm: float
    max_residual_mm: float
    error_mm: float
    refused: bool = False
    reason: str = ""

    @property
    def frames(self) -> int:
        return self.last_frame - self.first_frame + 1


def kabsch(reference: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best-fit rigid transforms (least squares, proper rotations): ``observed`` (m, k, 3) ≈
    R ``reference`` (k, 3) + d. Returns R (m, 3, 3) and d (m, 3); units those of the inputs."""
    q_mean = reference.mean(axis=0)
    p_mean = observed.mean(axis=1)
    cross = np.einsum("ki,mkj->mij", reference - q_mean, observed - p_mean[:, None])
    u, _, vt = np.linalg.svd(cross)
    sign = np.sign(np.linalg.det(np.einsum("mji,mkj->mik", vt, u)))  # det(V Uᵀ)
    sign[sign == 0] = 1.0
    correction = np.ones((len(observed), 3))
    correction[:, 2] = sign
    rotation = np.einsum("mji,mj,mkj->mik", vt, correction, u)  # V diag(1, 1, s) Uᵀ
    return rotation, p_mean - np.einsum("mij,j->mi", rotation, q_mean)


def reconstruct_landmarks(
    landmarks: Mapping[str, np.ndarray],
    first_frame: int = 1,
    membership: Mapping[str, str] = LANDMARK_SEGMENT,
    neighbours: Mapping[str, tuple[str, ...]] = SEGMENT_NEIGHBOURS,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[Reconstruction]]:
    """Fill the missing frames of each landmark (n, 3) m from its segment's cluster or from the
    markers that keep their distance to it (see the module docstring).

    Landmarks not in ``membership`` are left as they are. Returns the filled copies, a mask
    (n,) bool per landmark of the frames filled here, and the runs filled or refused, in
    landmark order (C3D frame numbers from ``first_frame``)."""
    seen = {name: ~missing_rows(x) for name, x in landmarks.items()}
    out = {name: np.array(x, dtype=float) for name, x in landmarks.items()}
    filled = {name: np.zeros(len(x), dtype=bool) for name, x in landmarks.items()}
    records: list[Reconstruction] = []
    for name, x in landmarks.items():
        segment = membership.get(name)
        if segment is None or seen[name].all() or seen[name].sum() < MIN_LEARNING_FRAMES:
            continue
        own = [p for p in landmarks if p != name and membership.get(p) == segment]
        near = [p for p in landmarks if membership.get(p) in neighbours.get(segment, ())]
        values = np.full_like(out[name], np.nan)
        residual = np.full(len(x), np.nan)
        error = np.full(len(x), np.nan)
        method = np.full(len(x), "", dtype=object)
        used = np.full(len(x), None, dtype=object)
        refused = np.zeros(len(x), dtype=bool)
        steady = _steady(name, own + near, landmarks)
        for way, partners in (("rigid", own), ("hinge", steady)):
            todo = ~seen[name] & np.isnan(values[:, 0])
            fewest = 3 if way == "rigid" else 2
            for group, frames in _patterns(partners, seen, todo, minimum=fewest):
                if way == "rigid":
                    got = _rigid(landmarks, name, group, seen, frames)
                else:
                    got = _hinge(landmarks, name, group, seen, frames, own + near)
                if got is None:
                    continue
                position, frame_residual, way_error = got
                ok = (frame_residual <= MAX_RESIDUAL_M) & (way_error <= MAX_RESIDUAL_M)
                values[frames[ok]] = position[ok]
                refused[frames] = ~ok
                refused[frames[ok]] = False
                residual[frames] = frame_residual
                error[frames] = way_error
                method[frames] = way
                for f in frames:
                    used[f] = group
        done = np.isfinite(values[:, 0])
        out[name][done] = values[done]
        filled[name] = done
        records += _runs(name, done, refused & ~done, method, used, residual, error, first_frame)
    return out, filled, records


def _steady(name: str, candidates: list[str], landmarks: Mapping[str, np.ndarray]) -> list[str]:
    """The candidates whose distance to ``name`` stays within :data:`RIGID_SPREAD_M`, most steady
    first (at most :data:`_MAX_PARTNERS`)."""
    spread = {}
    for other in dict.fromkeys(candidates):
        distance = np.linalg.norm(landmarks[other] - landmarks[name], axis=1)
        distance = distance[np.isfinite(distance)]
        if len(distance) >= MIN_LEARNING_FRAMES:
            spread[other] = 1.4826 * np.median(np.abs(distance - np.median(distance)))
    steady = sorted((s, p) for p, s in spread.items() if s <= RIGID_SPREAD_M)
    return [p for _, p in steady[:_MAX_PARTNERS]]


def _patterns(partners: list[str], seen: Mapping[str, np.ndarray], todo: np.ndarray, minimum: int):
    """(partners seen, frames) for each combination of seen partners among the ``todo`` frames
    that has at least ``minimum`` of them (at most :data:`_MAX_PARTNERS`, in order)."""
    if len(partners) < minimum or not todo.any():
        return []
    visible = np.stack([seen[p] for p in partners], axis=1)[todo]
    frames = np.flatnonzero(todo)
    keys, inverse = np.unique(visible, axis=0, return_inverse=True)
    groups = []
    for k, key in enumerate(keys):
        group = tuple(p for p, v in zip(partners, key, strict=True) if v)[:_MAX_PARTNERS]
        if len(group) >= minimum:
            groups.append((group, frames[inverse.ravel() == k]))
    return groups


def _learning(seen: Mapping[str, np.ndarray], name: str, group: tuple[str, ...]) -> np.ndarray:
    """Frames where ``name`` and every partner of ``group`` are seen (indices)."""
    both = seen[name].copy()
    for p in group:
        both &= seen[p]
    return np.flatnonzero(both)


def _check_frames(frames: np.ndarray) -> np.ndarray:
    step = max(1, len(frames) // _CHECK_FRAMES)
    return frames[::step]


def _rigid(landmarks, name, group, seen, frames):
    """Kabsch way: (positions (m, 3), residual (m,), measured error) or None (too few frames)."""
    learn = _learning(seen, name, group)
    if len(learn) < MIN_LEARNING_FRAMES:
        return None
    cluster = np.stack([landmarks[p] for p in group], axis=1)  # (n, k, 3)
    shape = cluster[learn[0]]
    for _ in range(2):  # the cluster's mean shape, then the landmark in its frame
        rotation, shift = kabsch(shape, cluster[learn])
        local = np.einsum("mji,mkj->mki", rotation, cluster[learn] - shift[:, None])
        shape = np.median(local, axis=0)
    rotation, shift = kabsch(shape, cluster[learn])
    own = np.einsum("mji,mj->mi", rotation, landmarks[name][learn] - shift)
    point = np.median(own, axis=0)

    def place(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rot, d = kabsch(shape, cluster[at])
        fitted = np.einsum("mij,kj->mki", rot, shape) + d[:, None]
        rms = np.sqrt(np.mean(np.sum((fitted - cluster[at]) ** 2, axis=2), axis=1))
        return np.einsum("mij,j->mi", rot, point) + d, rms

    check = _check_frames(learn)
    known, _ = place(check)
    error = float(np.median(np.linalg.norm(known - landmarks[name][check], axis=1)))
    position, residual = place(frames)
    return position, residual, error


def _hinge(landmarks, name, group, seen, frames, references):
    """Hinge way: (positions (m, 3), distance misfit RMS (m,), measured error) or None.

    The two steadiest partners put the landmark on a circle about the line through them, at its
    median distance along and from that line (a thigh's knee marker about its hip centre and
    thigh marker: exact for a rigid thigh); its
    angle on that circle, measured from the direction of a reference marker (of the segment or a
    neighbour: the one that keeps that angle steadiest where the landmark is seen), is
    interpolated across the gap from the frames that bound it. The other steady partners' distances
    check each frame (their RMS misfit is the residual); the measured error hides the landmark
    for as long as the longest gap the way fills."""
    learn = _learning(seen, name, group[:2])
    if len(learn) < MIN_LEARNING_FRAMES:
        return None
    target = landmarks[name]
    p0, p1 = landmarks[group[0]], landmarks[group[1]]
    radius = _hinge_shape(p0[learn], p1[learn], target[learn])
    longest = max((b - a for a, b in runs(np.isin(np.arange(len(target)), frames))), default=1)
    ranked = []
    for ref in dict.fromkeys(r for r in references if r not in group[:2] and r != name):
        both = learn[seen[ref][learn]]
        if len(both) >= MIN_LEARNING_FRAMES and seen[ref][frames].any():
            angle = _angle(p0[both], p1[both], landmarks[ref][both], radius, target[both])
            centred = np.angle(np.exp(1j * (angle - np.angle(np.mean(np.exp(1j * angle))))))
            ranked.append((float(np.median(np.abs(centred))), ref, both, np.unwrap(angle)))
    if not ranked:
        return None
    position = np.full((len(frames), 3), np.nan)
    errors = []
    for _, ref, both, angle in sorted(ranked, key=lambda r: r[0]):
        todo = np.isnan(position[:, 0]) & seen[ref][frames]
        if not todo.any():
            continue
        at = frames[todo]
        position[todo] = _circle_point(
            p0[at], p1[at], landmarks[ref][at], radius, np.interp(at, both, angle)
        )
        hide = (longest + 1) // 2
        check = _check_frames(both)
        guess = 0.5 * (np.interp(check - hide, both, angle) + np.interp(check + hide, both, angle))
        known = _circle_point(p0[check], p1[check], landmarks[ref][check], radius, guess)
        errors.append(float(np.median(np.linalg.norm(known - target[check], axis=1))))
    residual = np.zeros(len(frames))
    if len(group) > 2:
        others = np.stack([landmarks[p] for p in group[2:]], axis=1)
        known = _learning(seen, name, group)
        if len(known) >= MIN_LEARNING_FRAMES:
            reach = np.median(np.linalg.norm(target[known, None] - others[known], axis=2), axis=0)
            misfit = np.linalg.norm(position[:, None] - others[frames], axis=2) - reach
            residual = np.sqrt(np.mean(misfit**2, axis=1))
    return position, residual, max(errors) if errors else np.inf


def _circle_frame(p0, p1, ref, shape):
    """The hinge's frame: centre (m, 3) on the p0-p1 line at ``shape[0]`` m from p0, radius
    ``shape[1]`` m, in-plane axes v (towards the reference marker's projection) and w (m, 3)."""
    axis = p1 - p0
    u = axis / np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
    centre = p0 + shape[0] * u
    v = ref - centre
    v -= np.einsum("mi,mi->m", v, u)[:, None] * u
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    return centre, np.full(len(p0), shape[1]), v, np.cross(u, v)


def _hinge_shape(p0, p1, x) -> np.ndarray:
    """Median distance of x along the p0-p1 line from p0, and from that line (m)."""
    axis = p1 - p0
    u = axis / np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
    along = np.einsum("mi,mi->m", x - p0, u)
    away = np.linalg.norm(x - p0 - along[:, None] * u, axis=1)
    return np.array([np.median(along), np.median(away)])


def _angle(p0, p1, ref, shape, x):
    """The angle (rad) of x about the p0-p1 line, from the reference marker's direction."""
    centre, _, v, w = _circle_frame(p0, p1, ref, shape)
    rel = x - centre
    return np.arctan2(np.einsum("mi,mi->m", rel, w), np.einsum("mi,mi->m", rel, v))


def _circle_point(p0, p1, ref, shape, angle):
    """The point of the hinge's circle at ``angle`` (rad) from the reference's direction."""
    centre, rho, v, w = _circle_frame(p0, p1, ref, shape)
    return centre + rho[:, None] * (np.cos(angle)[:, None] * v + np.sin(angle)[:, None] * w)


def _runs(
    name: str,
    done: np.ndarray,
    refused: np.ndarray,
    method: np.ndarray,
    used: np.ndarray,
    residual: np.ndarray,
    error: np.ndarray,
    first_frame: int,
) -> list[Reconstruction]:
    """One record per run of filled (or refused) frames of ``name``."""
    records = []
    for mask, is_refused in ((done, False), (refused, True)):
        for a, b in runs(mask):
            stretch = slice(a, b)
            partners = tuple(dict.fromkeys(p for g in used[stretch] if g for p in g))
            ways = [m for m in dict.fromkeys(method[stretch]) if m]
            worst = float(np.nanmax(residual[stretch])) * 1e3
            records.append(
                Reconstruction(
                    landmark=name,
                    first_frame=first_frame + a,
                    last_frame=first_frame + b - 1,
                    method="+".join(ways),
                    partners=partners,
                    residual_mm=float(np.nanmedian(residual[stretch])) * 1e3,
                    max_residual_mm=worst,
                    error_mm=float(np.nanmedian(error[stretch])) * 1e3,
                    refused=is_refused,
                    reason=_reason(worst, float(np.nanmax(error[stretch])) * 1e3)
                    if is_refused
                    else "",
                )
            )
    return sorted(records, key=lambda r: r.first_frame)


def _reason(residual_mm: float, error_mm: float) -> str:
    limit = MAX_RESIDUAL_M * 1e3
    if error_mm > limit:
        return (
            f"the reconstruction misses the seen marker by {error_mm:.0f} mm (more than "
            f"{limit:.0f} mm: no rigid cluster)"
        )
    return (
        f"the fit residual reaches {residual_mm:.0f} mm (more than {limit:.0f} mm: soft tissue "
        "moves markers by 5-15 mm)"
    )


#: Each segment's neighbour towards the pelvis (de Leva's full model: the trunk holds both).
_TOWARDS_PELVIS = {
    "head_neck": "torso", "torso": "pelvis", "hat": "pelvis",
    **{f"{limb}_{s}": f"{parent}_{s}" if parent != "torso" else parent
       for limb, parent in (("arm", "torso"), ("forearm", "arm"), ("hand", "forearm"))
       for s in "lr"},
    **{f"{limb}_{s}": f"{parent}_{s}" if parent != "pelvis" else parent
       for limb, parent in (("thigh", "pelvis"), ("leg", "thigh"), ("foot", "leg"))
       for s in "lr"},
}  # fmt: skip
_MERGED = {"torso": "trunk", "pelvis": "trunk"}


def _ancestors(name: str, names: tuple[str, ...]) -> list[str]:
    """The segments between ``name`` and the pelvis (or trunk), nearest first."""
    chain, current = [], name
    while current in _TOWARDS_PELVIS:
        current = _TOWARDS_PELVIS[current]
        if current not in names:
            current = _MERGED.get(current, current)
        if current in names and current not in chain and current != name:
            chain.append(current)
    return chain


def segment_stand_ins(
    segment_com: np.ndarray,
    names: tuple[str, ...],
    origins: np.ndarray,
    axes: np.ndarray,
    anchors: Mapping[str, list[np.ndarray]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Segment CoMs (n, S, 3) m on the frames where a segment cannot be built, from its nearest
    built neighbour towards the pelvis (``origins`` (n, S, 3) m, ``axes`` (n, S, 3, 3), columns
    the unit axes), at the median position it has over the frames where both exist: relative to
    one of the segment's own markers still seen (``anchors``: per segment name, its markers'
    trajectories (n, 3) m), turned by the neighbour's axes — a foot whose ankle centre is lost
    keeps to its heel — else relative to the neighbour's origin. The pelvis (trunk) itself
    never stands in: without it the body is undetermined. Returns the completed copy and the
    mask (n, S) of the stand-ins."""
    out = np.array(segment_com, dtype=float)
    built = np.isfinite(out).all(axis=2)  # (n, S)
    frame_ok = np.isfinite(origins).all(axis=2) & np.isfinite(axes).all(axis=(2, 3))
    stand_in = np.zeros_like(built)
    if built.all():
        return out, stand_in
    anchors = anchors or {}
    for s, name in enumerate(names):
        todo = ~built[:, s]
        for parent in _ancestors(name, names):
            p = names.index(parent)
            own = sorted(anchors.get(name, []), key=lambda x: -np.isfinite(x[todo, 0]).sum())
            for anchor in [*own, origins[:, p]]:
                both = built[:, s] & frame_ok[:, p] & np.isfinite(anchor).all(axis=1)
                at = todo & frame_ok[:, p] & np.isfinite(anchor).all(axis=1)
                if both.sum() < MIN_LEARNING_FRAMES or not at.any():
                    continue
                rel = out[both, s] - anchor[both]
                local = np.median(np.einsum("nij,ni->nj", axes[both, p], rel), axis=0)
                out[at, s] = anchor[at] + np.einsum("nij,j->ni", axes[at, p], local)
                stand_in[at, s] = True
                todo &= ~at
    return out, stand_in
