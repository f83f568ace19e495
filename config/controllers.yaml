# ros2_control controllers for SPEJBL's 12 leg joints (ROS 2 Jazzy), to load as it is:
#   ros2 run controller_manager ros2_control_node --ros-args --params-file config/controllers.yaml
#   ros2 run controller_manager spawner joint_state_broadcaster leg_controller
# and feed the planner's walk to the controller (see the README, "Driving a
# joint_trajectory_controller"):
#   ros2 run spejbl_gait_planner gait_planner_node --ros-args \
#     -r /gait_planner/joint_trajectory:=/leg_controller/joint_trajectory
# Position-commanded joints (hobby servos): the planner's ~/joint_trajectory carries positions,
# velocities and accelerations, no efforts (trajectory_effort: false, its default).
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
    # The planner's walks start and end at rest by default (walk: rest_to_rest): the last
    # point is the standing pose with every joint velocity zero, so the controller may
    # require it. A bare cyclic walk (walk: cyclic) ends at full speed, at an impact, and is
    # rejected by this setting; set it true to send those.
    allow_nonzero_velocity_at_trajectory_end: false
    interpolation_method: splines
