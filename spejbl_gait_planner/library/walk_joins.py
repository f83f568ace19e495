"""Check that the phases of a walk join in position and velocity, impacts included.

``walk.phase_chain.chain_phases`` refuses a position jump between phases but takes any
velocity change for an impact. Here every join of consecutive phases, each in its planned
(right-stance) convention, is checked before chaining:

- single support -> single support: the impact of the first (``robot.dynamics.impact``:
  the swing sole lands, the stance foot leaves) maps its pre-impact q_f, dq^- to dq^+, and
  the next half step, planned for the other stance, starts at E q_f, E dq^+ (eq. 14, 15);
- single support -> double support (the termination's landing): the phase starts at the
  double-support impact's dq_after when one is given, else at the same dq;
- every other join (still, weight shift, settle, initiation): the same q and dq.

Units: rad, rad/s.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from spejbl_gait_planner.robot.dynamics import impact
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.phase_chain import SingleSupportPhase, StillPhase
from spejbl_gait_planner.walk.walk_csv import WalkFileError

#: Largest joint position [rad] or velocity [rad/s] mismatch accepted at a join (the
#: transitions hold their boundary states to ``CYCLIC_TOLERANCE`` by their residual).
JOIN_STATE_TOLERANCE = 1e-6


def _name(phase: Any) -> str:
    return phase.phase.name if hasattr(phase, "phase") else phase.name


def _ends(phase: Any, last: bool) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(phase, SingleSupportPhase):
        time = np.array([float(phase.half_step.duration) if last else 0.0])
        q, dq, _ = phase.half_step.sample(time)
        return np.asarray(q[0], dtype=float), np.asarray(dq[0], dtype=float)
    if isinstance(phase, StillPhase):
        return np.asarray(phase.q, dtype=float), np.zeros(12)
    index = -1 if last else 0
    return np.asarray(phase.q[index], dtype=float), np.asarray(phase.dq[index], dtype=float)


def join_errors(robot: RobotModel, phases: Sequence[Any],
                landing_dq: np.ndarray | None = None) -> list[tuple[str, str, float, float]]:
    """Return (phase, next phase, position error [rad], velocity error [rad/s]) per join.

    Args:
        robot: the biped.
        phases: the walk's phases in order (``phase_chain`` phases, planned convention).
        landing_dq: dq_after [rad/s] of the double-support landing impact (the
            termination's), expected at the start of the double-support phase after a
            single-support one.
    """
    errors = []
    exchange = robot.exchange
    for before, after in zip(phases, phases[1:]):
        q_end, dq_end = _ends(before, True)
        q_start, dq_start = _ends(after, False)
        single = isinstance(before, SingleSupportPhase)
        if single and isinstance(after, SingleSupportPhase):
            dq_end = exchange @ impact(robot, q_end, dq_end).dq_after
            q_end = exchange @ q_end
        elif single and not isinstance(after, StillPhase) and landing_dq is not None:
            dq_end = np.asarray(landing_dq, dtype=float)
        errors.append((_name(before), _name(after), float(np.abs(q_start - q_end).max()),
                       float(np.abs(dq_start - dq_end).max())))
    return errors


def check_joins(robot: RobotModel, phases: Sequence[Any],
                landing_dq: np.ndarray | None = None,
                tolerance: float = JOIN_STATE_TOLERANCE) -> float:
    """Return the worst join error; raise if a join exceeds ``tolerance``.

    Raises:
        WalkFileError: naming the two phases (and their index), the errors and the limit.
    """
    worst = 0.0
    for index, (name, after, position, velocity) in enumerate(
            join_errors(robot, phases, landing_dq)):
        if max(position, velocity) > tolerance:
            raise WalkFileError(f"phase {index + 1} {after!r} does not continue phase "
                                f"{index} {name!r}: joint position error {position:.3e} rad, "
                                f"velocity error {velocity:.3e} rad/s (limit {tolerance:g})")
        worst = max(worst, position, velocity)
    return worst


__all__ = ["JOIN_STATE_TOLERANCE", "check_joins", "join_errors"]
