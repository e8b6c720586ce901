"""Synthetic gait-lab trials with ground truth (``comfusion simulate``).

``simulate(config)`` builds a seeded, physically consistent trial: a 15-segment body (the Dumas et
al. 2007 whole body) whose TRUE inertial parameters differ from the table, a motion whose true
centre of mass (CoM) and angular momentum about it are known at every analog sample, the contact
wrench of the Newton-Euler equations (Carpentier et al. 2015, eq. 3-6), that wrench distributed
over the feet and the force plates under them, and the markers of a lab's protocol (Plug-in Gait by
default; ``SimulationConfig.protocol``) with noise, soft-tissue artefact and gaps.
``write_simulation(sim, out)`` writes ``OUT.c3d``, ``OUT.truth.csv`` and ``OUT.truth.json``.

Frames and units. Everything is SI in the lab frame: x forward (the direction of progression), y
to the left, z up, the floor (belt, walkway and plate surfaces) at z = 0, gravity (0, 0, -g)
with g = ``comfusion._shared.constants.GRAVITY``. Segment coordinate systems (SCS) follow Dumas
2007: X anterior, Y superior (distal to proximal joint centre), Z to the right, origin at the
proximal joint centre (pelvis: the lumbar joint centre LJC); the left side keeps Z pointing
right. Motions are designed in a "walkway" frame; a treadmill trial is the same gait seen from
the belt's moving frame.

How the truth is made exact: feet poses come first (planted feet roll, swing paths are C2); the
CoM is imposed (walking: the periodic ZMP solution for a heel-to-toe CoP reference; running:
designed stance forces integrated exactly, ballistic flight; standing: slow sway); the pelvis is
placed (Newton, to 1e-12 m) so that the whole-body CoM is the imposed one; L comes from all
segments by 8th-order differences (running designs it to stay small and constant in flight);
the wrench f = m (c_dd + g), tau = m c x (c_dd + g) + L_dot is split over the feet so that the
parts add up exactly.

The subpackage, in the order data flows through it (each module imports only modules above it):

=============== ================================================================================
``config``      SimulationConfig (every setting, the CLI's options), SCENARIOS, validation
``geometry``    rotations about axes, stacked rotation, cross products, the upright frame
``signals``     C2 blends and bumps, quintic joins, periodic series, 8th-order differences, noise
``truebody``    the subject: true segments, sites (joint centres, markers), measurements, sole
``feet``        foot contacts, rolling over the floor, each foot's pose over time
``motion``      the Design type, the analytic joint angles of trunk, head and arms
``standing``    the standing design
``walking``     the walking design (ZMP-consistent CoM)
``running``     the running design (designed stance forces, swing about the hips)
``pose``        segment frames at any time, legs by IK, the pelvis placed under the CoM
``dynamics``    L, L_dot and inertia about the CoM from the frames; the contact wrench
``momentum``    the running momentum design (least squares over one stride)
``calibration`` the scenario's design at the CoM height that suits the legs, refined
``plates``      plate layouts, the wrench split over feet and plates, plate channels
``protocols``   the marker protocols: each one's labels and anatomical placement on the body
``markers``     markers and joint centres on the bone, soft tissue, noise, gaps
``simulation``  the Simulation type, simulate(), the diagnostics
``write``       the C3D and truth files (imported only here)
=============== ================================================================================
"""

from .config import GAP_SCENARIOS, SCENARIOS, SimulationConfig, scenario_config
from .plates import SimulatedPlate
from .simulation import Simulation, simulate
from .truebody import JOINT_CENTRES, MARKERS, SEGMENTS, TrueBody, TrueSegment
from .write import (
    TRUTH_CSV_COLUMNS,
    output_paths,
    read_truth_csv,
    truth_vector,
    write_simulation,
)

__all__ = [
    "GAP_SCENARIOS",
    "JOINT_CENTRES",
    "MARKERS",
    "SCENARIOS",
    "SEGMENTS",
    "TRUTH_CSV_COLUMNS",
    "SimulatedPlate",
    "Simulation",
    "SimulationConfig",
    "TrueBody",
    "TrueSegment",
    "output_paths",
    "read_truth_csv",
    "scenario_config",
    "simulate",
    "truth_vector",
    "write_simulation",
]
