"""A copy of the source C3D trial with the fused and kinematic CoM added as points, for any C3D
viewer (Vicon Nexus, Mokka...). Positions are converted back to the file's POINT:UNITS here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._shared.files import atomic_path
from ..pipeline import Estimate

__all__ = ["write_c3d_copy"]


def write_c3d_copy(estimate: Estimate, destination: str | Path) -> None:
    """A copy of the source trial with the fused and kinematic CoM added as points
    ``COM_FUSED`` and ``COM_KIN`` (in the file's POINT:UNITS), written atomically."""
    import ezc3d

    c3d = ezc3d.c3d(str(estimate.path))
    params = c3d["parameters"]["POINT"]
    unit = str(params["UNITS"]["value"][0]).strip().lower() if "UNITS" in params else "mm"
    scale = {"mm": 1000.0, "cm": 100.0, "m": 1.0}.get(unit, 1000.0)
    points = c3d["data"]["points"]
    n_frames = points.shape[2]
    extra = np.ones((4, 2, n_frames))
    residuals = np.zeros((1, 2, n_frames))
    for k, values in enumerate((estimate.com, estimate.kin)):
        xyz = values[:n_frames].T * scale
        missing = ~np.all(np.isfinite(xyz), axis=0)
        extra[:3, k] = np.where(missing, 0.0, xyz)
        residuals[0, k] = np.where(missing, -1.0, 0.0)
    c3d["data"]["points"] = np.concatenate([points, extra], axis=1)
    meta = c3d["data"]["meta_points"]
    meta["residuals"] = np.concatenate([meta["residuals"], residuals], axis=1)
    if "camera_masks" in meta:
        masks = np.zeros((7, 2, n_frames), dtype=bool)
        meta["camera_masks"] = np.concatenate([meta["camera_masks"], masks], axis=1)
    key = "LABELS"
    suffix = 2
    while f"LABELS{suffix}" in params:
        key, suffix = f"LABELS{suffix}", suffix + 1
    params[key]["value"] = list(params[key]["value"]) + ["COM_FUSED", "COM_KIN"]
    descriptions = key.replace("LABELS", "DESCRIPTIONS")
    if descriptions in params:
        values = list(params[descriptions]["value"])
        values += ["comfusion: fused centre of mass", "comfusion: kinematic centre of mass"]
        params[descriptions]["value"] = values
    params["USED"]["value"] = [int(c3d["data"]["points"].shape[1])]
    with atomic_path(Path(destination), suffix=".tmp.c3d") as temporary:
        c3d.write(str(temporary))
