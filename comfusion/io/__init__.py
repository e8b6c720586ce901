"""C3D in: the layout check before ezc3d, the reader, and the Trial type (SI units, lab frame).

Modules, left to right: ``layout`` (header and parameter-section walk, pure Python, before ezc3d
may crash on a damaged file), ``units`` (SI factors of unit names), ``parameters`` (defensive
accessors of ezc3d's parameter dictionary), ``trial`` (the ``Trial``, ``ForcePlate`` and
``SubjectInfo`` types), ``subject`` and ``plate_parameters`` (what the parameters say about the
subject and the plates), ``reader`` (``read_trial``). Imports only ``comfusion.errors`` and
``comfusion._shared``; ezc3d is imported inside ``read_trial``.
"""

from .reader import read_trial
from .trial import SUPPORTED_PLATE_TYPES, ForcePlate, SubjectInfo, Trial, strip_prefix

__all__ = [
    "SUPPORTED_PLATE_TYPES",
    "ForcePlate",
    "SubjectInfo",
    "Trial",
    "read_trial",
    "strip_prefix",
]
