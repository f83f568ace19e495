"""Transitional: write a plan's records with today's recorder (``plan_recording``).

The node hands the messages it built once to a recorder callable ``write_plan_bag(bag_dir,
records, custom) -> Path`` (records: ``(stamp_ns, topic, message, qos)``) and
makes its /tf records with ``tf_message``. This module
implements that callable on :mod:`spejbl_gait_planner.plan_recording` until
``spejbl_gait_planner/ros/recording.py`` (on rosbags) replaces both; then the node imports
``write_plan_bag`` and the bag-path helpers from there instead.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from geometry_msgs.msg import TransformStamped

from .. import plan_recording
from ..plan_recording import (bag_path_in, plan_bag_name,  # noqa: F401 - re-exported
                              remove_stale_partials, resolve_bag_directory)
from .messages import LATCHED, Record

TF_TYPE = 'tf2_msgs/msg/TFMessage'


class _TFMessage(dict):
    """``tf2_msgs/msg/TFMessage`` as a mapping (tf2_msgs has no rclpy package here)."""


def tf_message(transforms: list[TransformStamped]) -> Any:
    """Return the recorder's ``tf2_msgs/msg/TFMessage`` of rclpy transforms."""
    return _TFMessage(transforms=[message_dict(t) for t in transforms])


def type_name(message: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message or of a :func:`tf_message`."""
    if isinstance(message, _TFMessage):
        return TF_TYPE
    cls = type(message)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def message_dict(message: Any) -> Any:
    """Plain mapping of an rclpy message, recursively (arrays as lists).

    Today's recorder encodes mappings with its own CDR encoder; rclpy's serialisation pads
    some messages (e.g. a JointTrajectory with empty effort fields) with 4 trailing bytes
    that rosbags' deserialiser refuses.
    """
    if hasattr(message, 'get_fields_and_field_types'):
        return {name: message_dict(getattr(message, name))
                for name in message.get_fields_and_field_types()}
    if isinstance(message, (list, tuple)) or hasattr(message, 'tolist'):
        items = message.tolist() if hasattr(message, 'tolist') else list(message)
        return [message_dict(item) for item in items]
    return message


def write_plan_bag(bag_dir: Path, records: Iterable[Record], custom: dict[str, str]) -> Path:
    """Write ``records`` to the new bag ``bag_dir`` (committed by a rename when complete).

    Raises:
        RecordingError: the bag cannot be written.
    """
    rows = []
    for order, (stamp, topic, message, qos) in enumerate(records):
        rows.append((stamp, order, topic, type_name(message), message_dict(message),
                     plan_recording.LATCHED if qos == LATCHED else plan_recording.VOLATILE))
    return plan_recording._write(Path(bag_dir), rows, custom)
