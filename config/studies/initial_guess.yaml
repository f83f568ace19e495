# Is the paper's 0.366 m half step another local optimum of our problem? The SQP is local and
# starts from a deterministic walk with 0.16 m steps and the pelvis 0.215 m high
# (config/gait.yaml, initial_guess); here it starts from longer steps and a lower pelvis,
# robot and constraints unchanged, free velocity at Ts = 0.58 s.
# Run: spejbl-gait study config/studies/initial_guess.yaml --out out/study_guess
name: initial_guess
design: grid
step_durations: [0.58]
solver:
  max_iterations: 400
  max_solve_time: 600.0      # safety net only: iterations end every solve
parameters:
  - gait: initial_guess.step_length      # nominal 0.16 m
    values: [0.16, 0.25, 0.30, 0.366]
  - gait: initial_guess.pelvis_height    # nominal 0.215 m
    values: [0.215, 0.19, 0.17]
