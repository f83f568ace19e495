"""Optimal cyclic walking gaits for the SPEJBL 3D biped (Newton-Euler dynamics, SQP).

The core (model, kinematics, dynamics, splines, gait, constraints, optimiser) imports no
rclpy; the ROS node and the recorder are thin adapters over it.

The planner's matrices are small (at most a few thousand rows by 44 columns), where
OpenBLAS threads only add synchronisation: on a loaded 2-core machine one 564 x 43
product took 5 ms threaded and 0.05 ms on one thread. So, unless the caller chose
otherwise (or imported numpy first), BLAS runs on one thread.
"""

import os as _os
import sys as _sys

if "numpy" not in _sys.modules:
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
