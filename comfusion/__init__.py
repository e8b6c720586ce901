"""comfusion: whole-body centre-of-mass estimation from C3D trials.

Fuses the geometric CoM of marker kinematics with force-plate dynamics (the complementary filter of
Carpentier et al. 2015, and Kalman alternatives). Everything inside is SI (m, s, N, kg) in the lab
frame of the C3D file; units are converted only by the readers and writers.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("comfusion")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
