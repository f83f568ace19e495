"""Walk-file rows of the double-support phases, and a walk from standing that shifts its weight.

Rows follow :mod:`~spejbl_gait_planner.walk.walk_csv` (stance ``both``; the pelvis pose is the
URDF root ``pelvis`` in odom = the right sole frame of the standing robot; SI units). Phases
are joined end to start: where a phase starts with the state the previous one ended in (same
t, q and dq), the repeated row is dropped; where only the velocities differ (an impact, e.g.
a single-support ``pre-impact`` row followed by the ``settle`` phase's post-impact first row)
both rows stay, as the impact pair of the walk file.

:func:`weight_shift_walk` builds ``standing`` (held still) -> ``weight_shift`` -> ``hold``
(the left foot unloaded, 0 N, at rest) -> ``weight_return`` (optional), each double-support
phase verified on its 1 kHz grid.
"""

from __future__ import annotations

import math

import numpy as np

from spejbl_gait_planner.gait.double_support_phase import (DoubleSupportSamples,
                                                           sample_double_support)
from spejbl_gait_planner.gait.phase_verification import PhaseReport, verify_double_support
from spejbl_gait_planner.gait.standing_phases import (shifted_pose, WEIGHT_SHIFT_DURATION,
                                                      weight_return_phase, weight_shift_phase)
from spejbl_gait_planner.robot.double_support import ContactRule, double_support_dynamics
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.robot.standing import PHASE, StandingPose
from spejbl_gait_planner.walk.walk_csv import pose_quaternion, WalkFileError, WalkTable

#: Phase name of the still stand on the right foot after the weight shift.
HOLD = "hold"
#: Rate of the rows [Hz].
RATE = 1000.0
#: Largest state difference [rad, rad/s, m] of two joined rows taken as the same state.
JOIN_TOLERANCE = 1e-9


def _table(times: np.ndarray, phase: str, pelvis: np.ndarray, q: np.ndarray, dq: np.ndarray,
           tau: np.ndarray) -> WalkTable:
    count = times.size
    return WalkTable(t=np.asarray(times, dtype=float).copy(), phase=(phase,) * count,
                     stance=("both",) * count, pelvis_position=pelvis[:, :3, 3].copy(),
                     pelvis_orientation=np.array([pose_quaternion(p[:3, :3]) for p in pelvis]),
                     q=q.copy(), dq=dq.copy(), tau=tau.copy())


def phase_rows(samples: DoubleSupportSamples, start_time: float = 0.0) -> WalkTable:
    """Rows of a sampled double-support phase, its time shifted by ``start_time`` [s]."""
    return _table(start_time + samples.times, samples.phase.name, samples.pelvis, samples.q,
                  samples.dq, samples.torque)


def still_rows(robot: RobotModel, q: np.ndarray, phase: str, duration: float,
               rule: ContactRule, start_time: float = 0.0,
               normal_force_limits: tuple[float, float] = (math.inf, math.inf),
               rate: float = RATE) -> WalkTable:
    """Rows of the robot held still at ``q`` for ``duration`` [s] (both soles down).

    The torques are those of the double-support split at rest, each foot's normal force
    capped by ``normal_force_limits`` [N] (e.g. (inf, 0): all the weight on the right).

    Raises:
        DoubleSupportError: no admissible split at rest (names the constraint).
    """
    zero = np.zeros(12)
    held = double_support_dynamics(robot, q, zero, zero, rule,
                                   normal_force_limits=np.array([normal_force_limits]),
                                   strict=True)
    count = int(math.floor(duration * rate + 1e-9)) + 1
    times = start_time + np.arange(count) / rate
    pelvis = frame_placements(robot, q, ["pelvis"])["pelvis"]
    return _table(times, phase, np.tile(pelvis, (count, 1, 1)), np.tile(q, (count, 1)),
                  np.zeros((count, 12)), np.tile(held.torque[0], (count, 1)))


def _fields(table: WalkTable, rows: slice | np.ndarray) -> dict[str, object]:
    return {"t": table.t[rows], "phase": tuple(np.array(table.phase, dtype=object)[rows]),
            "stance": tuple(np.array(table.stance, dtype=object)[rows]),
            "pelvis_position": table.pelvis_position[rows],
            "pelvis_orientation": table.pelvis_orientation[rows], "q": table.q[rows],
            "dq": table.dq[rows], "tau": table.tau[rows]}


def join_tables(tables: list[WalkTable]) -> WalkTable:
    """Join phases end to start (module docstring).

    Raises:
        WalkFileError: a phase does not start at the time and configuration the previous
            one ended in (names both phases and the gap).
    """
    if not tables:
        raise WalkFileError("nothing to join: no phase")
    parts = [_fields(tables[0], slice(None))]
    for previous, table in zip(tables, tables[1:]):
        gap = abs(float(table.t[0] - previous.t[-1]))
        jump = max(float(np.abs(table.q[0] - previous.q[-1]).max()),
                   float(np.abs(table.pelvis_position[0] - previous.pelvis_position[-1]).max()))
        if gap > JOIN_TOLERANCE or jump > JOIN_TOLERANCE:
            raise WalkFileError(f"phase {table.phase[0]!r} does not start where "
                                f"{previous.phase[-1]!r} ends: time gap {gap:.3e} s, "
                                f"position jump {jump:.3e}")
        same = float(np.abs(table.dq[0] - previous.dq[-1]).max()) <= JOIN_TOLERANCE
        fields = _fields(table, slice(1 if same else 0, None))
        if not same:  # the impact pair shares one t exactly
            fields["t"] = fields["t"].copy()
            fields["t"][0] = previous.t[-1]
        parts.append(fields)
    joined = {key: (np.concatenate([p[key] for p in parts]) if key not in ("phase", "stance")
                    else tuple(v for p in parts for v in p[key])) for key in parts[0]}
    return WalkTable(**joined)


def weight_shift_walk(robot: RobotModel, standing: StandingPose, rule: ContactRule,
                      stand_s: float = 0.2, shift_s: float = WEIGHT_SHIFT_DURATION,
                      hold_s: float = 0.5, return_s: float | None = WEIGHT_SHIFT_DURATION
                      ) -> tuple[WalkTable, list[PhaseReport]]:
    """Stand, shift the weight onto the right foot, hold it there, and (optionally) return.

    Args:
        robot: the biped; standing: the standing pose; rule: the contact rule.
        stand_s, shift_s, hold_s: durations [s] of the still stand, the shift, the hold.
        return_s: duration of the weight return [s], or None to end in the hold.

    Returns:
        The walk table and the verification report of each double-support phase.

    Raises:
        PhaseError: a phase cannot be built or violates a constraint (names phase,
            constraint and time).
    """
    reports, tables = [], [still_rows(robot, standing.q, PHASE, stand_s, rule)]
    shift = sample_double_support(robot, weight_shift_phase(robot, standing, shift_s), rule)
    reports.append(verify_double_support(robot, shift).check())
    tables.append(phase_rows(shift, float(tables[-1].t[-1])))
    _, shifted_q = shifted_pose(robot, standing)
    tables.append(still_rows(robot, shifted_q, HOLD, hold_s, rule, float(tables[-1].t[-1]),
                             normal_force_limits=(math.inf, 0.0)))
    if return_s is not None:
        back = sample_double_support(robot, weight_return_phase(robot, standing, return_s),
                                     rule)
        reports.append(verify_double_support(robot, back).check())
        tables.append(phase_rows(back, float(tables[-1].t[-1])))
    return join_tables(tables), reports


__all__ = ["HOLD", "JOIN_TOLERANCE", "RATE", "join_tables", "phase_rows", "still_rows",
           "weight_shift_walk"]
