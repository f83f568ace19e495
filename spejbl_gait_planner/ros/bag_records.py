"""What a plan's bag holds: its topics, their QoS names and the records in log-time order.

The records are built from the very messages of a plan
(:class:`~spejbl_gait_planner.ros.messages.PlanMessages`), which the node also answers and
publishes; :mod:`spejbl_gait_planner.ros.recording` writes them.
"""

from __future__ import annotations

from typing import Any, Callable

from geometry_msgs.msg import TransformStamped
from std_msgs.msg import String

from spejbl_gait_planner.ros.messages import (duration_nanoseconds, joint_state,
                                              MessageSettings, pelvis_pose, PlanMessages,
                                              walk_stamps)

LATCHED = 'reliable_transient_local'
"""Bag QoS name of the latched topics (reliable, transient local, depth 1)."""
VOLATILE = 'reliable_volatile'
"""Bag QoS name of the streamed topics (reliable, volatile)."""

#: Topic names of a plan (as the node publishes and records them).
TOPIC_ROBOT_DESCRIPTION = '/robot_description'
TOPIC_REQUEST = '/gait_planner/plan_gait/request'
TOPIC_STATUS = '/gait_planner/status'
TOPIC_METRICS = '/gait_planner/gait_metrics'
TOPIC_TRAJECTORY = '/gait_planner/joint_trajectory'
TOPIC_GROUND_REACTION = '/gait_planner/ground_reaction'
TOPIC_GROUND_REACTION_SAMPLES = '/gait_planner/ground_reaction_samples'
TOPIC_JOINT_STATES = '/joint_states'
TOPIC_TF = '/tf'


Record = tuple[int, str, Any, str]
"""A bag record: (log time [ns since the epoch], topic, message, :data:`LATCHED` or
:data:`VOLATILE`)."""


def bag_records(messages: PlanMessages, robot_description: String,
                settings: MessageSettings,
                tf_message: Callable[[list[TransformStamped]], Any]) -> list[Record]:
    """Return the records of a plan bag in log-time order (ties in topic order below).

    ``/robot_description``, the request, the status and the metrics at the plan time; with
    a solution also the published trajectory and the ground-reaction profile at the plan
    time, each ground-reaction sample at ``plan time + time_from_start``, and the joint
    states (with efforts) and ``/tf`` poses of the recorded walk from the plan time on.
    ``tf_message`` makes the recorder's ``tf2_msgs/msg/TFMessage`` of transforms.
    """
    stamp = messages.stamp_ns
    ordered: list[tuple[int, int, str, Any, str]] = [
        (stamp, 0, TOPIC_ROBOT_DESCRIPTION, robot_description, LATCHED),
        (stamp, 1, TOPIC_REQUEST, messages.request, VOLATILE),
        (stamp, 2, TOPIC_STATUS, messages.status, LATCHED),
        (stamp, 3, TOPIC_METRICS, messages.metrics, LATCHED),
    ]
    walk = messages.recorded_walk
    if messages.published_trajectory is not None and messages.ground_reaction is not None:
        ordered += [(stamp, 4, TOPIC_TRAJECTORY, messages.published_trajectory, LATCHED),
                    (stamp, 5, TOPIC_GROUND_REACTION, messages.ground_reaction, LATCHED)]
        for sample in messages.ground_reaction.samples:
            ordered.append((stamp + duration_nanoseconds(sample.time_from_start), 6,
                            TOPIC_GROUND_REACTION_SAMPLES, sample, VOLATILE))
    if walk is not None:
        for i, sample_stamp in enumerate(walk_stamps(walk, stamp)):
            ordered.append((sample_stamp, 7, TOPIC_JOINT_STATES,
                            joint_state(walk, i, sample_stamp), VOLATILE))
            ordered.append((sample_stamp, 8, TOPIC_TF, tf_message([pelvis_pose(
                walk, i, sample_stamp, settings.odom_frame_id, settings.base_frame_id)]),
                VOLATILE))
    ordered.sort(key=lambda record: (record[0], record[1]))
    return [(when, topic, message, qos) for when, _, topic, message, qos in ordered]
