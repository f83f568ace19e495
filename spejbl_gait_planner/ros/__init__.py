"""The ROS 2 adapters of the planner: the node, its messages and its recording glue.

Nothing outside this subpackage imports rclpy (``test/test_layout.py`` checks it), except
the transitional ``spejbl_gait_planner.ros_messages`` used by today's recorder.
"""
