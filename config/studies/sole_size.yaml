# Follow-up of relaxed_limits.yaml: does the sole limit the speed at Ts = 0.58 s?
# The paper_gap and relaxed_limits studies end their attempts at 0.63 m/s with the CoP on the
# edge of the margin-shrunk sole. Here the sole is made longer (at the heel, or at the toe and
# the heel together) and wider, on the base of relaxed_limits.yaml (torque 10 N m and speed
# 30 rad/s on every joint, hip-ankle distance up to 0.2399 m): if the CoP were what limits the
# step, a larger sole would give longer steps and 0.63 m/s. For contrast, the joint ranges
# (the geometry of the step) are widened one at a time too, and the ankle-pitch range together
# with the longer sole.
# Run: spejbl-gait study config/studies/sole_size.yaml --out out/study_sole --workers 2
name: sole_size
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
  # the foot frame's origin is the toe tip (config/spejbl.yaml): a longer foot.length alone
  # lengthens the sole at the heel, the toe and the ankle stay where they are
  - label: sole longer at the heel
    robot: foot.length                 # nominal 0.17 m: heel 3 or 6 cm further back
    values: [0.20, 0.23]
  # l1 (toe tip to ankle), the length and the foot's centre of mass along it scaled together:
  # x 1.176 puts the toe 1.7 cm and the heel 1.3 cm further out, x 1.353 3.4 and 2.6 cm
  # (0.23 m), the centre of mass stays within 3.5 mm of where it was relative to the ankle
  - label: sole longer at toe and heel
    robot: [foot.length, geometry.l1, "segments.foot.com[0]"]
    scale: [1.176, 1.353]
  - label: sole wider
    robot: foot.width                  # nominal 0.11 m: 3 or 6 cm wider
    values: [0.14, 0.17]
  - label: sole longer and wider
    robot: [foot.length, geometry.l1, "segments.foot.com[0]", foot.width]
    scale: [1.353]
  # the step's geometry, for contrast
  - label: joint ranges
    robot: ["joints.*.lower", "joints.*.upper"]
    scale: [1.25]
  - label: ankle pitch range
    robot: [joints.ankle_pitch.lower, joints.ankle_pitch.upper]   # nominal +-0.9 rad
    scale: [1.353, 1.5]
  - label: ankle pitch range and sole longer at toe and heel
    robot: [joints.ankle_pitch.lower, joints.ankle_pitch.upper, foot.length, geometry.l1,
            "segments.foot.com[0]"]
    scale: [1.353]
  - label: knee range
    robot: joints.knee.lower           # nominal -2.0 rad
    values: [-2.5]
