# Why our optimum differs from the paper's: one-at-a-time study of every value the paper does
# not give (config/spejbl.yaml) and every margin of config/gait.yaml, over plausible ranges.
# Run: make study (spejbl-gait study config/studies/paper_gap.yaml --out out/study).
# Per variant: the free optimum at Ts = 0.58 s (the paper's headline: 0.366 m, 0.632 m/s),
# then the prescribed speeds 0.5 m/s (our nominal finds no gait there) and 0.63 m/s (the
# paper's optimum), warm-started from the free optimum. About 3-4 min on two cores (our SQP).
name: paper_gap
design: one_at_a_time
robot_file: spejbl.yaml      # looked up beside this file, then in config/
gait_file: gait.yaml
speeds: [0.5, 0.63]
step_durations: [0.58]
solver:                      # iteration budgets, so that the rows do not depend on the machine
  max_iterations: 400        # SQP iterations of one solve (warm-started: 150 at most)
  point_iteration_budget: 1000   # SQP iterations of one prescribed speed, continuation included
  max_solve_time: 600.0      # one solve [s]: a safety net only (a row it ends: time_limit)

parameters:
  # geometry and foot (the paper gives neither l1 nor where the ankle sits on the sole)
  - robot: geometry.l1                 # toe tip to ankle; nominal -0.095 m
    values: [-0.115, -0.075]
  - robot: foot.length                 # 0.17 m (text) or 0.178 m (Table 2)
    values: [0.178]
  # centres of mass (REP 103 axes at the zero pose, relative to each segment's origin)
  - robot: segments.foot.com[0]        # along the sole; nominal -0.085 m (middle)
    values: [-0.105, -0.065]
  - robot: segments.foot.com[2]        # height above the sole; nominal 0.015 m
    values: [0.005, 0.030]
  - robot: segments.ankle.com[2]       # nominal at the ankle centre
    values: [-0.015, 0.015]
  - robot: segments.shin.com[2]        # nominal mid-shin 0.06 m
    values: [0.03, 0.09]
  - robot: segments.thigh.com[2]       # nominal mid-thigh 0.06 m
    values: [0.03, 0.09]
  - robot: segments.hip_pitch_roll.com[2]
    values: [-0.02, 0.02]
  - robot: segments.hip_roll_yaw.com[2]   # nominal 0.015 m
    values: [0.0, 0.03]
  - robot: segments.pelvis.com[2]      # torso height above the hips; nominal 0.06 m
    values: [0.02, 0.12]
  - robot: segments.pelvis.com[0]      # torso forward/backward; nominal 0
    values: [-0.02, 0.02]
  # inertias (all three principal moments scaled together)
  - robot: "segments.foot.inertia[*]"
    scale: [0.5, 2.0]
  - label: leg segments inertia
    robot: ["segments.ankle.inertia[*]", "segments.shin.inertia[*]",
            "segments.thigh.inertia[*]", "segments.hip_pitch_roll.inertia[*]",
            "segments.hip_roll_yaw.inertia[*]"]
    scale: [0.5, 2.0]
  - robot: segments.pelvis.inertia[*]
    scale: [0.5, 2.0]
  # actuators (every joint together)
  - robot: "joints.*.torque_limit"      # nominal 2.5 N m
    values: [1.5, 5.0]
  - robot: "joints.*.velocity_limit"    # nominal 7 rad/s
    values: [5.0, 10.5]
  # joint ranges
  - robot: joints.knee.lower           # nominal -2.0 rad
    values: [-1.5, -2.5]
  - label: hip pitch range
    robot: [joints.hip_pitch.lower, joints.hip_pitch.upper]   # nominal +-1.2 rad
    scale: [0.75, 1.3]
  - label: ankle pitch range
    robot: [joints.ankle_pitch.lower, joints.ankle_pitch.upper]   # nominal +-0.9 rad
    scale: [0.75, 1.5]
  - label: roll and yaw ranges
    robot: [joints.ankle_roll.lower, joints.ankle_roll.upper, joints.hip_roll.lower,
            joints.hip_roll.upper, joints.hip_yaw.lower, joints.hip_yaw.upper]
    scale: [0.5, 1.5]
  # margins of gait.yaml
  - gait: constraints.cop_margin       # 5 mm
    values: [0.0, 0.010]
  - gait: constraints.clearance_height # 1 cm swing-sole clearance profile
    values: [0.0, 0.020]
  - gait: constraints.double_support_foot_gap   # 6 cm
    values: [0.03, 0.075]
  - gait: constraints.swing_foot_gap   # 6 cm
    values: [0.03, 0.075]
  - gait: constraints.leg_gap          # 5 cm between the knees and between the ankles
    values: [0.02, 0.07]
  - gait: constraints.max_hip_ankle_distance   # 0.232 m; the straight leg is 0.24 m
    values: [0.215, 0.2399]
  - gait: constraints.min_normal_force # 0.5 N
    values: [0.0, 2.0]
  - gait: constraints.min_normal_impulse       # 0 N s
    values: [0.02]
  - gait: constraints.min_forward_step # 2 cm
    values: [0.0, 0.05]
  - gait: constraints.lift_off_velocity        # 0 m/s (it cannot be negative)
    values: [0.02]
