"""A synthetic walk from rest to rest, built from phases that exist without transitions.

Its phases: the weight shift, joint-space bridge half steps, the cyclic gait, the settle.

The bridges stand in for the planned initiation and termination half steps: quintic Hermite
joint paths (right stance) from the weight shift's end at rest to the cycle's pre-impact
state, and from the cycle's post-impact state to a landing in the standing stance
(``double_support_helpers.landing``). They are kinematically exact at their ends, which is
all the chaining needs; they are not dynamically planned.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from types import SimpleNamespace

from double_support_helpers import landing, rule, standing
from helpers import spejbl
import numpy as np
from spejbl_gait_planner.gait.double_support_phase import sample_double_support
from spejbl_gait_planner.gait.standing_phases import settle_phase, weight_shift_phase
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support_impact import double_support_impact
from spejbl_gait_planner.solve.solver import GaitSolution, solve
from spejbl_gait_planner.walk.plan_walk import assemble_walk, PlannedWalk


@dataclass(frozen=True)
class HermiteHalfStep:
    """Quintic Hermite joint path from (q0, dq0, 0) to (q1, dq1, 0) over ``duration`` [s]."""

    duration: float
    q0: np.ndarray
    dq0: np.ndarray
    q1: np.ndarray
    dq1: np.ndarray

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return q, dq, ddq (N, 12) at ``times`` in [0, duration]."""
        T = self.duration
        s = np.asarray(times, dtype=float)[:, None] / T
        p = [1 - 10 * s**3 + 15 * s**4 - 6 * s**5, s - 6 * s**3 + 8 * s**4 - 3 * s**5,
             10 * s**3 - 15 * s**4 + 6 * s**5, -4 * s**3 + 7 * s**4 - 3 * s**5]
        d = [-30 * s**2 + 60 * s**3 - 30 * s**4, 1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
             30 * s**2 - 60 * s**3 + 30 * s**4, -12 * s**2 + 28 * s**3 - 15 * s**4]
        a = [-60 * s + 180 * s**2 - 120 * s**3, -36 * s + 96 * s**2 - 60 * s**3,
             60 * s - 180 * s**2 + 120 * s**3, -24 * s + 84 * s**2 - 60 * s**3]

        def combine(b, scale):
            return (b[0] * self.q0 + b[1] * T * self.dq0 + b[2] * self.q1
                    + b[3] * T * self.dq1) / scale
        return combine(p, 1.0), combine(d, T), combine(a, T * T)


@functools.lru_cache(maxsize=1)
def cyclic() -> GaitSolution:
    """Return the solved nominal cyclic gait."""
    return solve(spejbl(), load_gait_options())


def _report(name: str) -> SimpleNamespace:
    """Return a report shaped as a TransitionReport's: phases by name."""
    return SimpleNamespace(to_dict=lambda: {"feasible": True, "phases": {
        name: {"duration_s": 0.5, "margins": {"torque": 0.25}, "synthetic": True}}})


@functools.lru_cache(maxsize=1)
def transitions() -> tuple[SimpleNamespace, SimpleNamespace]:
    """Return synthetic (initiation, termination) plans with the TransitionPlan fields."""
    robot, solution = spejbl(), cyclic()
    step = solution.half_step
    shift = sample_double_support(robot, weight_shift_phase(robot, standing()), rule())
    start = HermiteHalfStep(0.5, shift.q[-1], np.zeros(12), step.q_final,
                            step.dq_before_impact)
    q_land, dq_land, _ = landing(3)
    stop = HermiteHalfStep(0.5, step.q_initial, step.dq_initial, q_land, dq_land)
    after = double_support_impact(robot, q_land, dq_land).dq_after
    settle = sample_double_support(robot, settle_phase(robot, q_land, after, standing()),
                                   rule())
    return (SimpleNamespace(half_step=start, double_support=[shift],
                            report=_report("initiation"), cost=1.5),
            SimpleNamespace(half_step=stop, double_support=[settle],
                            report=_report("termination"), cost=2.5))


@functools.lru_cache(maxsize=4)
def synthetic_walk(half_steps: int) -> PlannedWalk:
    """Return the synthetic walk of ``half_steps`` half steps from rest to rest."""
    initiation, termination = transitions()
    return assemble_walk(spejbl(), load_gait_options(), cyclic(), initiation, termination,
                         half_steps)
