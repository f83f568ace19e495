"""ROS 2 adapters of the planner: the only modules of the package that import rclpy."""
