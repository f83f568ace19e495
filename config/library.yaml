# The default gait library (README "Gait library", docs/library.md):
#   spejbl-gait library config/library.yaml --out DIR [--scheduler ADDRESS] [--resume]
# Each axis is [first, last, step] of the commanded velocity of the robot's frame (REP 103):
# vx along the path [m/s] (>= 0), vy across it (left > 0) [m/s], wz the turn rate [rad/s].
name: default
vx: [0.0, 0.6, 0.1]
vy: [-0.1, 0.1, 0.05]
wz: [-0.6, 0.6, 0.2]
# Ts free in [min, max] s (a number fixes it).
step_duration: [0.3, 0.8]
# The gait file (margins, grid, solver); null: the packaged config/gait.yaml.
gait_config: null
# Wall-clock budget of one gait's solve [s] (a transition gets a tenth of it).
max_solve_time: 60.0
