"""The output contract and its writers (CSV, HDF5, C3D copy, provenance sidecars), and readers of
result files for reports.

Modules: ``contract`` (columns, datasets, units, provenance keys, naming — the one place they are
defined), ``provenance`` (the record), ``csv_writer``, ``hdf5_writer``, ``c3d_writer``,
``writers`` (``write_estimate``: format dispatch), ``readers`` (result files back into arrays).
Imports the ``Estimate`` type of ``comfusion.pipeline``, ``comfusion._shared`` and (the readers)
``comfusion.plates.vertical``; never the pipeline's steps. The names below are imported on first
use (``contract`` is light; the writers pull in numpy and the pipeline types, h5py/pandas/ezc3d
only inside the functions that need them).
"""

from .._shared.lazy import lazy_exports

_EXPORTS = {
    "CSV_COLUMNS": ".contract",
    "FORMATS": ".contract",
    "OUTPUT_SUFFIXES": ".contract",
    "PROVENANCE_KEYS": ".contract",
    "sidecar_path": ".contract",
    "csv_text": ".csv_writer",
    "estimate_table": ".csv_writer",
    "write_csv": ".csv_writer",
    "write_hdf5": ".hdf5_writer",
    "write_c3d_copy": ".c3d_writer",
    "provenance": ".provenance",
    "write_sidecar": ".provenance",
    "write_estimate": ".writers",
    "TrialResult": ".readers",
    "load_results": ".readers",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
