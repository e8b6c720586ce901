"""The notebook API: ``comfusion.estimate`` returns a :class:`Result`, an ``Estimate`` that
converts itself to a pandas DataFrame (pandas imported only inside :meth:`Result.to_dataframe`:
the default ``comfusion run`` path never imports it).

The DataFrame is indexed by time on the file's clock (s, index name ``time_s``: frame ``f`` at
``(f - 1) / rate``, the clock of the gait events) and holds the output contract's columns in
the CSV's order (:func:`.csv_writer.estimate_columns`), unrounded; ``contact`` and
``wrench_complete`` as booleans. ``df.attrs["units"]`` maps every column to its unit,
``df.attrs["provenance"]`` is the provenance record, ``df.attrs["events"]`` the gait events as
dicts. xarray is not a dependency: ``df.to_xarray()`` (pandas, with xarray installed) gives a
Dataset indexed by ``time_s`` with the same columns.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..events import capture_time
from ..io import Trial
from ..options import Options
from ..pipeline import Estimate
from ..pipeline import estimate as estimate_trial_or_path
from .contract import DERIVED, RECONSTRUCTED_COLUMN, UNITS

__all__ = ["Result", "column_units", "estimate"]

_FLAGS = ("contact", "wrench_complete", RECONSTRUCTED_COLUMN)


def column_units(names) -> dict[str, str]:
    """The unit of every output column name (``com_x`` m, ``vel_x`` m/s, ``mos_ap`` m, ...)."""
    derived = {column: UNITS[field] for field, columns in DERIVED.items() for column in columns}
    units = {}
    for name in names:
        family = name.rsplit("_", 1)[0]
        if name in UNITS:
            units[name] = UNITS[name]
        elif name in _FLAGS:
            units[name] = "1"
        elif name in derived:
            units[name] = derived[name]
        elif family in UNITS:
            units[name] = UNITS[family]
        else:  # filtered contributions (kin_part_x...) and segment CoMs (seg_pelvis_x...)
            units[name] = "m"
    return units


@dataclasses.dataclass(frozen=True)
class Result(Estimate):
    """An :class:`~comfusion.pipeline.Estimate` (every field and property) that converts
    itself to a pandas DataFrame."""

    @classmethod
    def of(cls, estimate: Estimate) -> Result:
        """The same estimate (its arrays shared, not copied) as a Result."""
        fields = dataclasses.fields(Estimate)
        return cls(**{f.name: getattr(estimate, f.name) for f in fields})

    def to_dataframe(self):
        """A pandas DataFrame indexed by ``time_s`` (s, the file's clock) with the contract's
        columns (frame, time, com_*, kin_*, cp_*, acc_*, grf_*, cop_*, contact,
        wrench_complete, then the derived and optional columns the estimate carries); units in
        ``df.attrs["units"]``, the provenance record in ``df.attrs["provenance"]``, the
        events in ``df.attrs["events"]``."""
        import pandas as pd

        from .csv_writer import estimate_columns
        from .provenance import provenance

        data = {}
        for name, values, _ in estimate_columns(self):
            data[name] = values.astype(bool) if name in _FLAGS else values
        index = pd.Index(capture_time(self.frame, self.point_rate_hz), name="time_s")
        frame = pd.DataFrame(data, index=index)
        frame.attrs["units"] = {"time_s": UNITS["time"], **column_units(frame.columns)}
        frame.attrs["provenance"] = provenance(self)
        frame.attrs["events"] = [dataclasses.asdict(e) for e in self.events]
        return frame


def estimate(source: str | Path | Trial, options: Options | None = None) -> Result:
    """``comfusion.estimate``: the CoM of a trial given as a C3D path or an already-read
    ``Trial`` (``comfusion.pipeline.estimate``), as a :class:`Result`; ComfusionError naming
    the file on failure."""
    return Result.of(estimate_trial_or_path(source, options))
