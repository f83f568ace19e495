"""The ROS-free cmd_vel walker: commands, the walking state machine and its windows."""
