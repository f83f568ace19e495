"""The ROS-free walker: follows velocity commands through a gait library (issue 23)."""
