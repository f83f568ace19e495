# Gait profile for hardware: the paper's problem (config/gait.yaml) plus the constraints of
# module hardware_constraints and a larger swing-sole clearance. SI units. Plan with:
#   spejbl-gait plan --gait-config config/gait_robot.yaml --out out/plan_robot
step_duration: 0.58          # Ts, duration of the half step [s] (paper section 5)
grid_intervals: 40           # optimiser time grid: intervals per half step
verification_rate: 1000.0    # dense re-verification grid [Hz] (independent of the above)

constraints:
  cop_margin: 0.005          # CoP kept this far inside the sole edges [m] (eq. 25)
  clearance_height: 0.015    # swing-sole corners above h sin^3(pi t / Ts) [m] (1.5 x gait.yaml)
  double_support_foot_gap: 0.060  # "a" of eq. (20): inner edge of the left sole at y >= a [m]
  swing_foot_gap: 0.060      # the same for the swing sole during single support [m]
  leg_gap: 0.050             # lateral distance between the knees and between the ankles [m]
  max_hip_ankle_distance: 0.232   # l_hip of eq. (19), hip centre to ankle centre [m]
  min_normal_force: 0.5      # unilateral contact (23) with a small margin [N]
  min_normal_impulse: 0.0    # unilateral impact (24) [N s]
  min_forward_step: 0.02     # the new stance foot lands at least this far ahead [m]
  lift_off_velocity: 0.0     # after impact the old stance sole corners rise at >= this [m/s]
                             # (kept at 0: with 0.001 to 0.02 m/s SLSQP found no feasible
                             # gait, see README "Simulation")
  # hardware constraints (null = off, as in gait.yaml)
  max_landing_angular_velocity: 1.0  # swing sole |omega_x,y,z| just before impact [rad/s]
  max_landing_speed: 0.15    # a swing-sole corner descends at most this fast at impact [m/s]
  max_torso_roll: 0.15       # |pelvis roll| along the half step [rad] (8.6 deg)
  max_torso_pitch: 0.15      # |pelvis pitch| along the half step [rad] (8.6 deg)
  max_post_impact_joint_speed: 5.0   # |q_dot^+| of every joint [rad/s]

solver:
  method: sqp                # sqp (ours, DAQP on screened rows) | slsqp (scipy, the reference)
  max_iterations: 400
  tolerance: 1.0e-8          # convergence: change of the scaled cost (SLSQP: ftol)
  max_solve_time: 120.0      # wall-clock limit [s]
  gradient: exact              # exact | finite-difference
  feasibility_tolerance: 1.0e-6   # scaled constraint violation accepted as feasible
  hessian: gauss-newton      # sqp: BFGS starts/resets from J's Gauss-Newton Hessian | identity

initial_guess:
  step_length: 0.16          # distance between the two ankles along the walk [m]
  pelvis_height: 0.215       # middle of the hips above the ground [m]
  foot_lift: 0.035           # swing-sole lift at the intermediate knots [m]
  pelvis_pitch: 0.05         # [rad]
  pelvis_sway: 0.5           # fraction of the lateral offset removed at the knots (lean over the stance foot)
