"""comfusion: whole-body centre-of-mass estimation from C3D trials.

Fuses the geometric CoM of marker kinematics with force-plate dynamics (the complementary filter of
Carpentier et al. 2015, and Kalman alternatives). Everything inside is SI (m, s, N, kg) in the lab
frame of the C3D file; units are converted only by the readers and writers.

The library API (the names below; each is imported on first use, so ``import comfusion`` is
instant)::

    import comfusion
    trial = comfusion.read_trial("walk.c3d")              # a Trial: markers in m, plates in SI
    result = comfusion.estimate(trial, comfusion.Options(method="complementary"))
    comfusion.write_csv(result, "walk.com.csv")           # the output contract
    df = result.to_dataframe()                            # indexed by time_s, units in df.attrs

Lower layers live in the subpackages, left to right along the data flow: ``io``, ``body``,
``plates``, ``fusion``, ``pipeline``, ``results``, ``sim``, ``study``, ``app``.
"""

from ._shared.lazy import lazy_exports

# The one home of the version (pyproject.toml reads it from here): importlib.metadata would cost
# every process, the command line's and each worker's, ~50 ms of imports.
__version__ = "0.1.0"

_EXPORTS = {
    "ComfusionError": ".errors",
    "DataWarning": ".errors",
    "Options": ".options",
    "Trial": ".io",
    "read_trial": ".io",
    "Estimate": ".pipeline",
    "estimate": ".results.frames",
    "Result": ".results.frames",
    "estimate_trial": ".pipeline",
    "write_csv": ".results",
    "write_hdf5": ".results",
    "write_c3d_copy": ".results",
    "write_estimate": ".results",
    "estimate_table": ".results",
    "provenance": ".results",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = ["__version__", *sorted(_EXPORTS)]
