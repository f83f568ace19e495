# Parameters of the gait_planner node (spejbl_gait_planner/ros/node.py). SI units.
#   ros2 run spejbl_gait_planner gait_planner_node --ros-args --params-file config/planner.yaml
# A zero (or '') in a planning default defers to the configuration files, the same way a zero
# field of a GaitRequest defers to these defaults.
gait_planner:
  ros__parameters:
    robot_config: ""                 # robot YAML; "" = packaged config/spejbl.yaml (read only)
    gait_config: ""                  # gait options YAML; "" = packaged config/gait.yaml (read only)
    default_step_duration: 0.0       # Ts [s] when a request has 0; 0 = gait config (0.58 s)
    friction_coefficient: 0.0        # mu when a request has 0; 0 = robot config (0.7)
    max_iterations: 0                # SQP iterations when a request has 0; 0 = gait config
    max_solve_time: 0.0              # solve time limit [s] when a request has 0; 0 = gait config
    gradient: ""                     # exact | finite-difference; "" = gait config
    default_walk: "rest_to_rest"     # walk when a request has walk "": rest_to_rest | cyclic
    default_half_steps: 2            # half steps when a request has 0 (rest to rest: >= 2)
    validate_in_simulation: false    # walk every verified gait in MuJoCo before publishing it
    trajectory_effort: false         # efforts in ~/joint_trajectory (effort-commanded joints only)
    trajectory_plan_stamp: false     # stamp ~/joint_trajectory with the plan time (false: 0 = now)
    record: true                     # record plans whose request has record: true
    bag_directory: "~/.ros/spejbl_gait_planner/bags"   # one bag per plan, ~ expanded
    stance_frame_id: "r_sole"        # frame of trajectory, ground reaction and metrics
    odom_frame_id: "odom"            # fixed frame of the played-back pelvis pose
    base_frame_id: "pelvis"          # URDF root link
    trajectory_sample_rate: 100.0    # trajectory and ground-reaction samples [Hz]
    playback: false                  # play published walks back on /joint_states (+ pose; read only)
    playback_loop: false             # repeat the last published walk until the next plan
    playback_rate: 100.0             # playback and recorded joint-state rate [Hz] (read only)
