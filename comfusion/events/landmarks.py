"""The markers events and balance measures need: foot landmarks per side, the pelvis, and the
direction of progression.

Foot landmarks by role (``L``/``R``, optionally followed by ``_``, then one of the names; the
first name the trial has wins; a ``Subject:`` prefix and letter case are ignored):

========= ==================================================================== ===============
role      names (Plug-in Gait, CGM2, Oxford foot, Helen Hayes, Qualisys, OpenSim) used for
========= ==================================================================== ===============
heel      HEE, HEEL, CAL, FCC, CALC                                            foot strike
toe       TOE, .TO, FM2, MT2, SMH, TOE1, PHAL2, HLX, FMH, FM1, MT1, FOREFOOT   foot off, AP BoS
ankle     ANK, FAL, LMAL, ANKLELAT, LMA (lateral malleolus)                    ML BoS
met5      MT5, FM5, VMH, MH5, D5M, P5M, MTH5, PHAL5 (5th metatarsal head)      ML BoS
========= ==================================================================== ===============

The pelvis is the centroid of the ASIS and PSIS (or sacrum) markers; its anterior direction
(from the PSIS midpoint or sacrum to the ASIS midpoint, horizontal, low-passed) is the direction
of progression, on a treadmill as overground. Lab frame, m.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._shared.arrays import interpolate_nan
from .._shared.filtering import lowpass
from ..io.trial import Trial

__all__ = [
    "FOOT_LANDMARKS",
    "PELVIS_LANDMARKS",
    "FootMarkers",
    "foot_landmarks",
    "horizontal",
    "pelvis_frame",
    "progression_direction",
]

FOOT_LANDMARKS: dict[str, tuple[str, ...]] = {
    "heel": ("HEE", "HEEL", "CAL", "FCC", "CALC"),
    "toe": (
        "TOE",
        ".TO",
        "FM2",
        "MT2",
        "SMH",
        "TOE1",
        "PHAL2",
        "HLX",
        "FMH",
        "FM1",
        "MT1",
        "FOREFOOT",
    ),
    "ankle": ("ANK", "FAL", "LMAL", "ANKLELAT", "LMA"),
    "met5": ("MT5", "FM5", "VMH", "MH5", "D5M", "P5M", "MTH5", "PHAL5"),
}
# Pelvis markers by role, with the side letter where they have one.
PELVIS_LANDMARKS: dict[str, tuple[str, ...]] = {
    "asis": ("ASI", "ASIS", "IAS"),
    "psis": ("PSI", "PSIS", "IPS", "BACKASIS"),
    "sacrum": ("SACR", "VSAC", "SACRUM", "S2"),
}
_SIDE_LETTER = {"left": "L", "right": "R"}
# The heading is smoothed below the stride frequency: the pelvis rotates by ±5-10° every stride.
_HEADING_CUTOFF_HZ = 0.3


@dataclass(frozen=True)
class FootMarkers:
    """One foot's landmark trajectories (n, 3) m, lab frame; None where the trial has none."""

    side: str
    heel: np.ndarray | None
    toe: np.ndarray | None
    ankle: np.ndarray | None
    met5: np.ndarray | None
    labels: dict[str, str]  # role -> the label used

    def all_points(self) -> np.ndarray:
        """(n, k, 3): every landmark this foot has (k may be 0)."""
        found = [p for p in (self.heel, self.toe, self.ankle, self.met5) if p is not None]
        if not found:
            return np.empty((0, 0, 3))
        return np.stack(found, axis=1)


def _find_sided(trial: Trial, letter: str, names: tuple[str, ...]) -> int | None:
    for name in names:
        for label in (letter + name, letter + "_" + name):
            index = trial.find(label)
            if index is not None:
                return index
    return None


def foot_landmarks(trial: Trial, side: str) -> FootMarkers:
    """The heel, toe, lateral malleolus and 5th metatarsal head of one side (``"left"`` or
    ``"right"``), found by the names of ``FOOT_LANDMARKS``."""
    letter = _SIDE_LETTER[side]
    points: dict[str, np.ndarray | None] = {}
    labels: dict[str, str] = {}
    for role, names in FOOT_LANDMARKS.items():
        index = _find_sided(trial, letter, names)
        points[role] = None if index is None else trial.points[:, index, :]
        if index is not None:
            labels[role] = trial.labels[index]
    return FootMarkers(side=side, labels=labels, **points)


def horizontal(vectors: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``vectors`` (..., 3) without their component along the unit vector ``up``."""
    return vectors - (vectors @ up)[..., None] * up


def _mean_points(points: list[np.ndarray]) -> np.ndarray | None:
    if not points:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames where every marker is missing
        return np.nanmean(np.stack(points, axis=0), axis=0)


def pelvis_frame(trial: Trial) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(centre, anterior): the pelvis centre (n, 3) m (centroid of its markers) and the vector
    (n, 3) from the back of the pelvis (PSIS midpoint, else sacrum) to the ASIS midpoint; either
    is None when the markers are missing."""
    asis = [
        trial.points[:, i, :]
        for letter in "LR"
        if (i := _find_sided(trial, letter, PELVIS_LANDMARKS["asis"])) is not None
    ]
    back = [
        trial.points[:, i, :]
        for letter in "LR"
        if (i := _find_sided(trial, letter, PELVIS_LANDMARKS["psis"])) is not None
    ]
    if not back:
        index = next(
            (j for name in PELVIS_LANDMARKS["sacrum"] if (j := trial.find(name)) is not None), None
        )
        back = [] if index is None else [trial.points[:, index, :]]
    centre = _mean_points(asis + back)
    front_mid, back_mid = _mean_points(asis), _mean_points(back)
    anterior = None if front_mid is None or back_mid is None else front_mid - back_mid
    return centre, anterior


def progression_direction(
    anterior: np.ndarray, up: np.ndarray, rate_hz: float
) -> np.ndarray | None:
    """(n, 3) unit horizontal direction of progression from the pelvis's anterior vector
    (n, 3): projected on the horizontal plane, low-passed below the stride frequency (it turns
    with the subject overground, stays put on a treadmill), normalised. None when the pelvis is
    never seen."""
    flat = horizontal(anterior, up)
    if not np.isfinite(flat).all(axis=1).any():
        return None
    with np.errstate(invalid="ignore"):
        flat = flat / np.linalg.norm(flat, axis=1, keepdims=True)
    # gaps in the pelvis: the nearest heading is held
    smooth = interpolate_nan(lowpass(flat, rate_hz, _HEADING_CUTOFF_HZ))
    return smooth / np.linalg.norm(smooth, axis=1, keepdims=True)
