"""Optimal walking gaits for the SPEJBL 3D biped (Newton-Euler dynamics, SQP).

The core (model, kinematics, dynamics, splines, gait, constraints, optimiser) imports no
rclpy; the ROS node and the recorder are thin adapters over it (docs/architecture.md).

The planner's matrices are small (at most a few thousand rows by 44 columns), where
OpenBLAS threads only add synchronisation: on a loaded 2-core machine one 564 x 43
product took 5 ms threaded and 0.05 ms on one thread. One thread also makes results
bit-identical between processes. So, unless the caller chose a thread count
(``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS`` or ``MKL_NUM_THREADS`` set), importing the
package limits BLAS to one thread through threadpoolctl, whether numpy was imported first
or not.
"""

import os as _os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _one_blas_thread() -> None:
    """Limit the BLAS that numpy loads (importing it here) to one thread."""
    import numpy
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    del numpy  # imported only to load its BLAS


if not any(_os.environ.get(name) for name in BLAS_THREAD_VARIABLES):
    _one_blas_thread()

__version__ = "0.1.0"
