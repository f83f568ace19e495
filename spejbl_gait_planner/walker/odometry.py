"""The planner's odometry: the planned pelvis pose and twist at any walker time (open loop).

The pose is the planned walk's pelvis in odom (the right sole of the robot standing at the
first start; REP 103): the phase's exact state at that time (``sampling.sample_phase``).
The twist (linear [m/s], angular [rad/s]) is in the pelvis (child) frame, the central
difference of the pose over +-:data:`TWIST_STEP` inside the phase (one-sided at its ends):
``log6(T(t - h)^-1 T(t + h)) / 2h``. Standing, the twist is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.phase_chain import StillPhase
from spejbl_gait_planner.walker.sampling import sample_phase
from spejbl_gait_planner.walker.timeline import PlannedPhase

#: Half width [s] of the pose difference that gives the twist.
TWIST_STEP = 1e-4


@dataclass(frozen=True)
class Odometry:
    """The planned pelvis pose and twist (module docstring).

    Attributes:
        pose: (4, 4) pelvis in odom [m].
        linear, angular: (3,) pelvis twist in the pelvis frame [m/s, rad/s].
    """

    pose: np.ndarray
    linear: np.ndarray
    angular: np.ndarray


def phase_odometry(robot: RobotModel, planned: PlannedPhase, time: float) -> Odometry:
    """Return the odometry at walker ``time`` [s] inside ``planned`` (module docstring)."""
    duration = planned.placement.duration
    local = min(max(time - planned.start, 0.0), duration)
    if isinstance(planned.phase, StillPhase):
        pose = sample_phase(robot, planned.phase, planned.placement, np.array([local]),
                            pelvis=True).pelvis[0]
        return Odometry(pose, np.zeros(3), np.zeros(3))
    low, high = max(local - TWIST_STEP, 0.0), min(local + TWIST_STEP, duration)
    poses = sample_phase(robot, planned.phase, planned.placement,
                         np.array([local, low, high]), pelvis=True).pelvis
    twist = np.zeros(6)
    if high > low:
        twist = np.asarray(pin.log6(np.linalg.inv(poses[1]) @ poses[2]).vector) / (high - low)
    return Odometry(poses[0], twist[:3].copy(), twist[3:].copy())


def standing_odometry(robot: RobotModel, planned: PlannedPhase | None,
                      standing: np.ndarray) -> Odometry:
    """Return the odometry standing after ``planned`` (None: before the first walk)."""
    if planned is not None:
        pose = phase_odometry(robot, planned, planned.end).pose
    else:
        pose = frame_placements(robot, np.asarray(standing, dtype=float), ["pelvis"])["pelvis"]
    return Odometry(pose, np.zeros(3), np.zeros(3))


__all__ = ["Odometry", "TWIST_STEP", "phase_odometry", "standing_odometry"]
