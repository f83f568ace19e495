"""Two neighbouring strides, solved once per test session (gait transitions, the library)."""

from __future__ import annotations

import functools

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.stride_solver import solve_stride, StrideSolution

from helpers import spejbl

#: Gait A (straight, vx = 0.3 m/s) and gait B (the same vx, turning at 0.2 rad/s).
COMMANDS = (TurningCommand(forward_velocity=0.3), TurningCommand(forward_velocity=0.3,
                                                                 turn_rate=0.2))


@functools.lru_cache(maxsize=1)
def neighbour_strides() -> tuple[StrideSolution, StrideSolution]:
    """Return the verified strides of A and B (B warm-started from A; Ts = 0.58 s)."""
    options = GaitOptions()
    first = solve_stride(spejbl(), options, COMMANDS[0])
    second = solve_stride(spejbl(), options, COMMANDS[1], x0=first.x)
    return first, second
