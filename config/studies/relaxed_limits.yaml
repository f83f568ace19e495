# Follow-up of paper_gap.yaml: are the assumed limits what keeps our steps short?
# Every variant, the nominal included, has the limits of the check in issue 14 (torque 10 N m
# and speed 30 rad/s on every joint, hip-ankle distance up to 0.2399 m); around that base the
# mass distribution, the foot geometry and our extra constraints are varied one at a time.
# Run: spejbl-gait study config/studies/relaxed_limits.yaml --out out/study_relaxed
name: relaxed_limits
design: one_at_a_time
robot_file: spejbl.yaml
gait_file: gait.yaml
base:
  robot:
    "joints.*.torque_limit": 10.0
    "joints.*.velocity_limit": 30.0
  gait:
    constraints.max_hip_ankle_distance: 0.2399
speeds: [0.5, 0.63]
step_durations: [0.58]
solver:
  max_iterations: 400
  point_iteration_budget: 1000
  max_solve_time: 600.0      # safety net only

parameters:
  - robot: geometry.l1
    values: [-0.115, -0.075]
  - robot: segments.foot.com[0]
    values: [-0.105, -0.065]
  - robot: segments.foot.com[2]
    values: [0.005, 0.030]
  - robot: segments.ankle.com[2]
    values: [-0.015, 0.015]
  - robot: segments.thigh.com[2]
    values: [0.03, 0.09]
  - robot: segments.pelvis.com[2]
    values: [0.02, 0.12]
  - robot: segments.pelvis.com[0]
    values: [-0.02, 0.02]
  - label: leg segments inertia
    robot: ["segments.ankle.inertia[*]", "segments.shin.inertia[*]",
            "segments.thigh.inertia[*]", "segments.hip_pitch_roll.inertia[*]",
            "segments.hip_roll_yaw.inertia[*]"]
    scale: [0.5, 2.0]
  - label: joint ranges
    robot: ["joints.*.lower", "joints.*.upper"]
    scale: [1.25]
  - gait: constraints.cop_margin
    values: [0.0]
  - gait: constraints.clearance_height
    values: [0.0]
  - label: foot, knee and ankle gaps
    gait: [constraints.double_support_foot_gap, constraints.swing_foot_gap,
           constraints.leg_gap]
    scale: [0.5]
  - label: all margins at their least
    gait: [constraints.cop_margin, constraints.clearance_height, constraints.min_normal_force,
           constraints.min_forward_step]
    values: [0.0]
