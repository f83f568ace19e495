"""Recording of plans to rosbag2 bags (MCAP storage), without a ROS graph.

Public API:
    :class:`BagWriter`: context manager writing one bag atomically.
    :class:`TopicQos`, :data:`QOS_PRESETS`: QoS profiles recorded with each topic.
    :func:`read_bag_summary`: what a bag holds, checked against its MCAP statistics.
    :func:`message_definition`, :func:`register_definition`, :class:`DefinitionLibrary`:
        full ``ros2msg`` definitions of recorded types.
"""

from .bag_writer import BagWriter, QOS_PRESETS, ros_type_name, TopicQos
from .definitions import DefinitionLibrary, message_definition, register_definition
from .summary import BagSummary, read_bag_summary, TopicSummary

__all__ = [
    'BagSummary',
    'BagWriter',
    'DefinitionLibrary',
    'QOS_PRESETS',
    'TopicQos',
    'TopicSummary',
    'message_definition',
    'read_bag_summary',
    'register_definition',
    'ros_type_name',
]
