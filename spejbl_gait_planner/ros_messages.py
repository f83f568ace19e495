"""Transitional: the message API that :mod:`spejbl_gait_planner.plan_recording` still uses.

The conversions live in :mod:`spejbl_gait_planner.ros.messages` and the walks in
:mod:`spejbl_gait_planner.walk`; this module only adapts their signatures to the ones the
recorder of ``spejbl-gait plan`` calls (one solution and a rate per call). It goes away when
that recorder moves to ``spejbl_gait_planner/ros/recording.py``.
"""

from __future__ import annotations

from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GroundReaction, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from trajectory_msgs.msg import JointTrajectory

from .planning import PlanRequest
from .ros import messages
from .ros.messages import (duration_message, duration_seconds, gait_metrics,  # noqa: F401
                           stamp_nanoseconds, time_message, transform_matrix,
                           transform_message)
from .solver import GaitSolution
from .walk import sample_half_step, sample_times, Walk, walk_samples  # noqa: F401


def transform_stamped_dict(message: TransformStamped) -> dict:
    """Plain mapping of a TransformStamped (for recording ``tf2_msgs/msg/TFMessage``)."""
    t, r = message.transform.translation, message.transform.rotation
    return {'header': {'stamp': {'sec': message.header.stamp.sec,
                                 'nanosec': message.header.stamp.nanosec},
                       'frame_id': message.header.frame_id},
            'child_frame_id': message.child_frame_id,
            'transform': {'translation': {'x': t.x, 'y': t.y, 'z': t.z},
                          'rotation': {'x': r.x, 'y': r.y, 'z': r.z, 'w': r.w}}}


def plan_request_message(request: PlanRequest) -> PlanGait.Request:
    """Return the PlanGait request (holding the GaitRequest) of a :class:`PlanRequest`."""
    return PlanGait.Request(request=messages.gait_request_message(request))


def _half_step(solution: GaitSolution, sample_rate: float) -> Walk:
    return walk_samples(solution, 1, sample_rate)


def joint_trajectory(solution: GaitSolution, frame_id: str, stamp: int,
                     sample_rate: float = 100.0) -> JointTrajectory:
    """Return the planned half step as a trajectory with efforts, stamped ``stamp``."""
    return messages.joint_trajectory(_half_step(solution, sample_rate), frame_id, stamp)


def ground_reactions(solution: GaitSolution, frame_id: str = 'r_sole',
                     sample_rate: float = 100.0) -> list[GroundReaction]:
    """Ground reaction samples of the planned half step."""
    return messages.ground_reactions(_half_step(solution, sample_rate).half_step, frame_id)


def ground_reaction_profile(solution: GaitSolution, stamp: int, frame_id: str = 'r_sole',
                            sample_rate: float = 100.0) -> GroundReactionProfile:
    """Ground reaction profile of the planned half step."""
    return messages.ground_reaction_profile(_half_step(solution, sample_rate).half_step,
                                            stamp, frame_id)


def playback_samples(solution: GaitSolution, steps: int, rate: float) -> Walk:
    """Return the walk of ``steps`` half steps at ``rate``."""
    return walk_samples(solution, steps, rate)


def joint_states_for_playback(solution: GaitSolution, steps: int, rate: float,
                              start_ns: int = 0, samples: Walk | None = None
                              ) -> list[tuple[int, JointState]]:
    """(stamp, joint state) pairs of the walk from ``start_ns`` on."""
    walk = samples if samples is not None else walk_samples(solution, steps, rate)
    return [(stamp, messages.joint_state(walk, i, stamp))
            for i, stamp in enumerate(messages.walk_stamps(walk, start_ns))]


def pelvis_poses_for_playback(solution: GaitSolution, steps: int, rate: float,
                              start_ns: int = 0, odom_frame_id: str = 'odom',
                              base_frame_id: str = 'pelvis', samples: Walk | None = None
                              ) -> list[tuple[int, TransformStamped]]:
    """(stamp, odom -> pelvis) pairs of the walk from ``start_ns`` on."""
    walk = samples if samples is not None else walk_samples(solution, steps, rate)
    return [(stamp, messages.pelvis_pose(walk, i, stamp, odom_frame_id, base_frame_id))
            for i, stamp in enumerate(messages.walk_stamps(walk, start_ns))]
