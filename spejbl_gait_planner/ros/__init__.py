"""The ROS 2 adapters of the planner: the node, its messages and its recording.

Nothing outside this subpackage imports rclpy (``test/system/test_layout.py`` checks it).
"""
