"""The ``spejbl-gait`` command-line tool (plans without a ROS graph)."""
