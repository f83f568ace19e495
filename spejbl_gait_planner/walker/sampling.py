"""A planned phase's exact state at any times: joints from its splines, pelvis in odom.

A single-support phase samples its half step (``sample(times)``), a double-support phase
its pelvis spline through the closed-chain IK (``sample_double_support``), a still phase
holds its pose. The values are those of the planned (right-stance) phase; a mirrored
placement exchanges the legs (``robot.exchange``) and mirrors the pelvis about the
sagittal plane, as ``walk.phase_chain`` draws it. Times are local: [0, duration] [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spejbl_gait_planner.gait.double_support_phase import (DoubleSupportSamples,
                                                           sample_double_support)
from spejbl_gait_planner.robot.frames import mirror_transform
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.phase_chain import Phase, Placement, SingleSupportPhase, StillPhase


@dataclass(frozen=True)
class PhaseSamples:
    """States of one placed phase at N local times.

    Attributes:
        times: (N,) local [s]; q, dq, ddq: (N, 12) [rad, rad/s, rad/s^2] URDF joint order.
        pelvis: (N, 4, 4) pelvis poses in odom, or None when not asked for.
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    pelvis: np.ndarray | None


def _planned(robot: RobotModel, phase: Phase, times: np.ndarray, pelvis: bool):
    if isinstance(phase, SingleSupportPhase):
        q, dq, ddq = (np.asarray(v, dtype=float) for v in phase.half_step.sample(times))
        poses = None
        if pelvis:
            data = robot.new_data()
            poses = np.array([frame_placements(robot, row, ["pelvis"], data)["pelvis"]
                              for row in q])
        return q, dq, ddq, poses
    if isinstance(phase, StillPhase):
        count = times.size
        q = np.tile(np.asarray(phase.q, dtype=float), (count, 1))
        poses = None
        if pelvis:
            pose = frame_placements(robot, np.asarray(phase.q, dtype=float), ["pelvis"])
            poses = np.tile(pose["pelvis"], (count, 1, 1))
        return q, np.zeros_like(q), np.zeros_like(q), poses
    if isinstance(phase, DoubleSupportSamples):
        samples = sample_double_support(robot, phase.phase, phase.rule, times)
        return samples.q, samples.dq, samples.ddq, samples.pelvis
    raise TypeError(f"not a walk phase: {type(phase).__name__}")


def sample_phase(robot: RobotModel, phase: Phase, placement: Placement, times: np.ndarray,
                 pelvis: bool = False) -> PhaseSamples:
    """Return the states of ``phase`` placed at ``placement`` at local ``times`` [s]."""
    times = np.clip(np.asarray(times, dtype=float), 0.0, placement.duration)
    q, dq, ddq, poses = _planned(robot, phase, times, pelvis)
    if placement.mirrored:
        exchange = robot.exchange
        q, dq, ddq = (v @ exchange.T for v in (q, dq, ddq))
        if poses is not None:
            poses = np.array([mirror_transform(p) for p in poses])
    if poses is not None:
        poses = placement.sole @ poses
    return PhaseSamples(times, q, dq, ddq, poses)


__all__ = ["PhaseSamples", "sample_phase"]
