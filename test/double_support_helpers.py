"""Shared building blocks of the double-support phase tests (seeded, deterministic)."""

from __future__ import annotations

import functools

from helpers import spejbl
import numpy as np
from spejbl_gait_planner.gait.guess import initial_pose
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import closure_jacobian, contact_rule, ContactRule
from spejbl_gait_planner.robot.dynamics import inverse_dynamics
from spejbl_gait_planner.robot.standing import standing_pose_for_gait, StandingPose


@functools.lru_cache(maxsize=1)
def standing() -> StandingPose:
    """Return the standing pose of the nominal gait file's initial double-support pose."""
    robot, options = spejbl(), load_gait_options()
    return standing_pose_for_gait(robot, initial_pose(robot, options), options.constraints)


def rule() -> ContactRule:
    """Return the nominal gait file's contact rule."""
    return contact_rule(spejbl(), load_gait_options().constraints)


def landing(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return a pre-impact state (q, dq, ddq): the left sole lands flat in the standing stance.

    The velocities are those of a random pelvis twist and a left-sole twist moving down with
    the right foot still; the accelerations the least-norm ones that put the single-support
    CoP at the right sole's centre (a balanced stance foot just before the landing).
    """
    robot, q = spejbl(), standing().q
    rng = np.random.default_rng(seed)
    pelvis = rng.uniform(-1, 1, 6) * [0.15, 0.05, 0.05, 0.2, 0.2, 0.1]
    sole = rng.uniform(-1, 1, 6) * [0.03, 0.01, 0.0, 0.3, 0.3, 0.1]  # no sliding landing
    sole[2] = -rng.uniform(0.05, 0.2)
    dq = np.linalg.solve(closure_jacobian(robot, q), np.concatenate([pelvis, sole]))
    half = 0.5 * robot.config.foot_length

    def rows(ddq: np.ndarray) -> np.ndarray:  # CoP at the centre: m_x = 0, m_y = half f_z
        result = inverse_dynamics(robot, q, dq, ddq)
        return np.array([result.moment[0], result.moment[1] - half * result.force[2]])

    base = rows(np.zeros(12))
    matrix = np.column_stack([rows(e) - base for e in np.eye(12)])
    return q, dq, -np.linalg.pinv(matrix) @ base
