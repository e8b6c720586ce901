"""Fusion: the complementary filter, data-driven crossovers from error spectra, Kalman filters.

Every estimator takes the three CoM signals of one trial, lab frame, SI, time on axis 0: ``kin``
(the geometric CoM, m), ``acc`` (the plates' CoM acceleration f/m - g, m/s²) and ``cp`` (kin
projected on the central axis of the contact wrench, m), at the point rate in Hz.

The map, along the data flow:

- :mod:`.design`: the complementary filter of Carpentier et al. (2015, eq. 22-25), designed in s
  and discretised with Tustin (:class:`ComplementaryDesign`, its responses and zero-phase
  weights);
- :mod:`.complementary`: applying it: initial conditions (:class:`InitialCondition`), the
  streaming causal filter (:class:`ComplementaryFilter`, :func:`fuse_causal`) and zero-phase
  fusion (:func:`fuse_zero_phase`);
- :mod:`.spectra`: the trial's error spectra of the three signals (:func:`estimate_error_spectra`);
- :mod:`.crossovers`: crossovers and minimum-variance weights chosen from them
  (:func:`choose_crossovers`, :func:`optimal_weights`, :func:`effective_crossovers`);
- :mod:`.bias`: kin's constant vertical error from the force's tilt
  (:func:`estimate_vertical_bias`);
- :mod:`.auto`: the data-driven fusion that puts these together (:func:`fuse_auto`,
  ``--crossover auto``) and applies weights per run (:func:`fuse_with_weights`);
- :mod:`.kalman`: the classical Kalman filter (Carpentier et al., section V-C) and Masuya &
  Sugihara's (:func:`classical_kalman`, :func:`masuya_kalman`), on
- :mod:`.linear_kalman` (the linear Kalman filter and RTS smoother), :mod:`.noise` (their noise
  settings estimated from the trial, :func:`estimate_noise`) and :mod:`.kalman_inputs` (input
  checks, kin's Savitzky-Golay velocity).

Imports: fusion/ uses numpy, :mod:`comfusion.errors`, :mod:`comfusion._shared` and, for the
central axis, :mod:`comfusion.plates.central_axis`; nothing to its right (pipeline, results,
app, study). scipy is imported only inside the functions that need it, so that importing
fusion stays cheap. The error metrics are :mod:`comfusion.study.metrics`'.
"""

from .auto import AutoFusionResult, fuse_auto, fuse_with_weights
from .bias import VerticalBias, estimate_vertical_bias
from .complementary import (
    ComplementaryFilter,
    FusionResult,
    InitialCondition,
    estimate_initial_condition,
    fuse_causal,
    fuse_zero_phase,
)
from .crossovers import FusionWeights, choose_crossovers, effective_crossovers, optimal_weights
from .design import ComplementaryDesign, DesignResponse, ZeroPhaseWeights
from .kalman import KalmanResult, classical_kalman, masuya_kalman
from .noise import KalmanNoise, estimate_noise
from .spectra import ErrorSpectra, estimate_error_spectra

__all__ = [
    "AutoFusionResult",
    "ComplementaryDesign",
    "ComplementaryFilter",
    "DesignResponse",
    "ErrorSpectra",
    "FusionResult",
    "FusionWeights",
    "InitialCondition",
    "KalmanNoise",
    "KalmanResult",
    "VerticalBias",
    "ZeroPhaseWeights",
    "choose_crossovers",
    "classical_kalman",
    "effective_crossovers",
    "estimate_error_spectra",
    "estimate_initial_condition",
    "estimate_noise",
    "estimate_vertical_bias",
    "fuse_auto",
    "fuse_causal",
    "fuse_with_weights",
    "fuse_zero_phase",
    "masuya_kalman",
    "optimal_weights",
]
