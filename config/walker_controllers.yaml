# ros2_control controllers for walking from cmd_vel with the gait_walker node (ROS 2 Jazzy,
# ros2_controllers 4.x), to load as it is (docs/walker.md, "Walking from cmd_vel"):
#   ros2 run controller_manager ros2_control_node --ros-args \
#     --params-file config/walker_controllers.yaml
#   ros2 run controller_manager spawner joint_state_broadcaster leg_controller
#   ros2 run spejbl_gait_planner gait_walker_node --ros-args \
#     -r joint_trajectory:=/leg_controller/joint_trajectory
# The walker streams rolling windows (stream_rate, default 20 Hz): each is the planned walk
# from the grid time at or before its send time to horizon ahead, so it ends mid-stride at
# full speed; only the walk's last window ends at rest.
controller_manager:
  ros__parameters:
    update_rate: 100  # [Hz]
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    leg_controller:
      type: joint_trajectory_controller/JointTrajectoryController

leg_controller:
  ros__parameters:
    joints:
      - r_ankle_roll
      - r_ankle_pitch
      - r_knee
      - r_hip_pitch
      - r_hip_roll
      - r_hip_yaw
      - l_hip_yaw
      - l_hip_roll
      - l_hip_pitch
      - l_knee
      - l_ankle_pitch
      - l_ankle_roll
    command_interfaces:
      - position
    state_interfaces:
      - position
      - velocity
    allow_partial_joints_goal: false
    allow_integration_in_goal_trajectories: false
    # Rolling windows end at full speed: with false the controller rejects every window but
    # the last one ("Velocity of last trajectory point ... is not zero").
    allow_nonzero_velocity_at_trajectory_end: true
    # Open loop: a new window's spline starts from the state the controller last commanded,
    # not from the measured joints, so replacing a window keeps the commanded path continuous.
    open_loop_control: true
    interpolation_method: splines
