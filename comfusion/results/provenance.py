"""How a result was made: the provenance record written beside (or into) every output.

The keys and their order are :data:`.contract.PROVENANCE_KEYS`; the settings come from
``Options.recorded()``, so a new setting is recorded without touching this module.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._shared.files import atomic_path, file_sha256
from ..pipeline import Estimate
from .contract import PROVENANCE_KEYS, UNITS, sidecar_path
from .sidecars import events_source

__all__ = ["provenance", "write_calibration", "write_sidecar"]


def _per_axis(crossovers: np.ndarray | None) -> dict | None:
    if crossovers is None:
        return None
    return {
        axis: [None if not np.isfinite(v) else round(float(v), 4) for v in row]
        for axis, row in zip("xyz", crossovers, strict=True)
    }


def _segment_masses(estimate: Estimate) -> dict | None:
    if estimate.segment_mass_kg is None:
        return None
    return {
        name: round(float(m), 4)
        for name, m in zip(estimate.segment_names, estimate.segment_mass_kg, strict=True)
    }


def provenance(estimate: Estimate, fingerprint: str | None = None) -> dict:
    """The record of one result: comfusion version, settings fingerprint, source file and its
    SHA-256, the run's settings, what the run decided (mass and its source, marker set,
    crossovers, rates, vertical axis), units and notes. JSON-ready."""
    from .. import __version__

    values = {
        "comfusion_version": __version__,
        "fingerprint": fingerprint,
        "source": str(estimate.path),
        "source_sha256": file_sha256(estimate.path) if Path(estimate.path).exists() else None,
        "frames": estimate.n_frames,
        **estimate.options.recorded(),
        "mass_kg": estimate.mass_kg,
        "mass_source": estimate.mass_source,
        "markerset": estimate.markerset,
        "crossovers_hz": _per_axis(estimate.crossovers_hz),
        "point_rate_hz": estimate.point_rate_hz,
        "analog_rate_hz": estimate.analog_rate_hz,
        "vertical_axis": estimate.vertical_axis.label,
        "segment_mass_kg": _segment_masses(estimate),
        "kin_correction": None
        if estimate.kin_correction is None
        else estimate.kin_correction.summary(),
        "reconstruction": estimate.reconstruction,
        "events": len(estimate.events),
        "events_source": events_source(estimate.events),
        "velocity_source": estimate.velocity_source,
        "balance_leg_length_m": estimate.leg_length_m,
        "balance_leg_length_source": estimate.leg_length_source,
        "subject": estimate.subject,
        "session_date": estimate.session_date,
        "session_date_source": estimate.session_date_source,
        "units": {
            "position": UNITS["com"],
            "acceleration": UNITS["acc"],
            "force": UNITS["grf"],
            "time": UNITS["time"],
            **{
                name: UNITS[name]
                for name in ("velocity", "xcom", "mos", "inclination")
                if getattr(estimate, name) is not None
            },
        },
        "notes": list(estimate.notes),
    }
    return {key: values[key] for key in PROVENANCE_KEYS}


def write_sidecar(output: str | Path, record: dict) -> Path:
    """Write ``record`` as the JSON sidecar of ``output`` (atomically); returns its path."""
    sidecar = sidecar_path(output)
    with atomic_path(sidecar) as temporary:
        temporary.write_text(json.dumps(record, indent=2, default=str, allow_nan=False) + "\n")
    return sidecar


def write_calibration(estimate: Estimate, destination: str | Path) -> Path:
    """Write the calibration learnt on ``estimate``'s trial (``run --save-calibration``): the
    heading-frame offset of its kinematic CoM and its standard error, the subject and model it
    is of, the source trial and its SHA-256, the comfusion version (JSON, atomically).
    ComfusionError when the trial's plates gave no offset to keep."""
    from .. import __version__
    from ..pipeline import kept_calibration

    source = {
        "source": str(estimate.path),
        "source_sha256": file_sha256(estimate.path) if Path(estimate.path).exists() else None,
        "comfusion_version": __version__,
        "frames": estimate.n_frames,
    }
    record = kept_calibration(estimate, source)
    destination = Path(destination)
    with atomic_path(destination) as temporary:
        temporary.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n")
    return destination
