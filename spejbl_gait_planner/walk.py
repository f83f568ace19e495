"""A walk of several half steps chained by the leg exchange E (ROS-free).

Half step k (k = 0, 1, ...) has the right foot in stance when k is even and the left foot
when k is odd. A left-stance half step is the mirror image of the planned one: the physical
joint values are ``E q(t)``, velocities ``E dq(t)``, torques ``E tau(t)`` (E the leg exchange,
eq. 14). The stance sole of half step k + 1 is ``S_(k+1) = S_k @ T_k`` with ``T_k`` the pose
of the new stance sole in the old one at the impact (the planned ``step`` for even k, its
sagittal mirror for odd k) and ``S_0`` the identity: the walk's world frame is the right
sole frame at the start (REP 103 axes, the ground is z = 0). The pelvis pose in that frame
is ``S_k @ P_k(t)`` with ``P_k`` the pelvis pose in the stance sole frame from forward
kinematics (mirrored for odd k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .evaluation import GridEvaluator
from .frames import mirror_transform
from .gait import HalfStep
from .kinematics import frame_placements
from .model import RobotModel


@dataclass(frozen=True)
class WalkSamples:
    """The planned walk sampled at given times.

    Attributes:
        times: (N,) [s] from the start of the walk.
        half_step_index: (N,) index k of the half step each sample belongs to.
        local_times: (N,) time since the start of that half step [s].
        position, velocity, effort: (N, 12) physical joint values [rad], [rad/s] and planned
            torques [N m] in q1..q12 order (mirrored by E in left-stance half steps).
        pelvis: (N, 4, 4) pelvis poses in the walk frame.
        stance_sole: (N, 4, 4) pose of the stance sole in the walk frame.
    """

    times: np.ndarray
    half_step_index: np.ndarray
    local_times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    pelvis: np.ndarray
    stance_sole: np.ndarray


def check_half_step_count(steps: int) -> int:
    """Return ``steps`` as an int in [1, 10000], else raise ValueError naming it."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not (
            1 <= steps <= 10000):
        raise ValueError(f"steps must be an int in [1, 10000], got {steps!r}")
    return int(steps)


def stance_sole_poses(step: np.ndarray, steps: int) -> np.ndarray:
    """Poses S_0 .. S_steps (steps + 1, 4, 4) of the stance soles in the walk frame.

    Args:
        step: pose (4x4) of the new stance (left) sole in r_sole at the planned impact.
        steps: number of half steps.
    """
    soles = [np.eye(4)]
    for k in range(check_half_step_count(steps)):
        soles.append(soles[-1] @ (step if k % 2 == 0 else mirror_transform(step)))
    return np.array(soles)


def walk_samples(robot: RobotModel, half_step: HalfStep, steps: int,
                 times: np.ndarray) -> WalkSamples:
    """Sample ``steps`` chained half steps at ``times`` (see the module docstring).

    Args:
        robot: the biped.
        half_step: the planned (right-stance) half step.
        steps: number of half steps, >= 1.
        times: sample times (N,) in [0, steps * Ts] [s]; a time on a boundary k Ts belongs
            to the start of half step k (after the impact), except t = steps * Ts.

    Raises:
        ValueError: bad ``steps`` or times outside the walk.
    """
    steps = check_half_step_count(steps)
    times = np.asarray(times, dtype=float)
    duration = half_step.duration
    if times.size and (times.min() < 0.0 or times.max() > steps * duration * (1 + 1e-12)):
        raise ValueError(f"times must lie in [0, {steps * duration:g}] s, got "
                         f"[{times.min():g}, {times.max():g}]")
    index = np.minimum(np.floor(times / duration + 1e-12).astype(int), steps - 1)
    local = np.clip(times - index * duration, 0.0, duration)
    unique, inverse = np.unique(np.round(local, 12), return_inverse=True)
    evaluation = GridEvaluator(robot, duration, unique).evaluate(half_step)
    exchange = robot.exchange
    mirrored = (index % 2 == 1)[:, None]

    def physical(values: np.ndarray) -> np.ndarray:
        values = values[inverse]
        return np.where(mirrored, values @ exchange.T, values)

    data = robot.new_data()
    pelvis_in_stance = np.array([frame_placements(robot, q, ["pelvis"], data=data)["pelvis"]
                                 for q in evaluation.q])[inverse]
    mirrored_pelvis = np.array([mirror_transform(pose) for pose in pelvis_in_stance])
    pelvis_in_stance = np.where(mirrored[:, :, None], mirrored_pelvis, pelvis_in_stance)
    stance = stance_sole_poses(half_step.step, steps)[index]
    return WalkSamples(times=times, half_step_index=index, local_times=local,
                       position=physical(evaluation.q), velocity=physical(evaluation.dq),
                       effort=physical(evaluation.torque),
                       pelvis=stance @ pelvis_in_stance, stance_sole=stance)
