# SPEJBL, the 13-link / 12-joint biped of Tlalolini, Aoustin & Chevallereau (paper Tables 1-2).
# Units: SI (m, kg, kg m^2, rad, N m, rad/s). Where a value is not in the paper it says why it
# was chosen. Segment data are given for the RIGHT leg; the left leg is its mirror image about
# the sagittal plane (that is what makes a cyclic gait with leg exchange possible).
#
# Segment frames: every centre of mass (com) and inertia is expressed in REP 103 axes
# (x forward, y left, z up) with the robot in its zero pose (legs straight and vertical),
# relative to the segment's origin point named in its comment.
name: spejbl

geometry:
  d1: 0.042     # ankle axis height above the sole [m] (paper Table 2, "Ankle")
  d3: 0.120     # shin length, ankle pitch axis to knee axis [m] (paper Table 2)
  d4: 0.120     # thigh length, knee axis to hip centre [m] (paper Table 2)
  d7: 0.140     # hip width, between the two hip centres [m] (paper Table 2, "Torso")
  l1: -0.095    # toe tip to ankle along the foot, negative = ankle behind the toe [m]
                # (assumed from the drawing: ankle 0.075 m in front of the heel)
  l4: 0.0       # lateral offset along the knee axis [m] (assumed 0: straight legs at q = 0)

foot:
  width: 0.11   # lp, sole width [m] (paper section 5 text)
  length: 0.17  # Lp, sole length [m] (paper section 5 text; Table 2 says 0.178)

friction_coefficient: 0.7   # mu (paper section 5)
gravity: 9.81               # [m/s^2]

segments:
  foot:          # sole plate with the ankle-roll servo; origin: toe tip on the sole (R0)
    mass: 0.3045                      # paper Table 2
    com: [-0.085, 0.0, 0.015]         # assumed: middle of the sole, 1.5 cm above it
    inertia: [0.000335, 0.000750, 0.001040]   # assumed: uniform 0.17 x 0.11 x 0.03 box
  ankle:         # ankle cross between roll and pitch servos; origin: ankle centre
    mass: 0.1278                      # paper Table 2
    com: [0.0, 0.0, 0.0]              # assumed: at the ankle centre
    inertia: [0.000045, 0.000045, 0.000040]   # assumed: 4 cm servo block
  shin:          # origin: ankle centre
    mass: 0.0558                      # paper Table 2
    com: [0.0, 0.0, 0.060]            # assumed: mid-length of d3
    inertia: [0.000075, 0.000075, 0.000010]   # assumed: 0.12 m aluminium bracket
  thigh:         # origin: knee centre
    mass: 0.1224                      # paper Table 2
    com: [0.0, 0.0, 0.060]            # assumed: mid-length of d4 (knee servo inside)
    inertia: [0.000160, 0.000160, 0.000030]   # assumed: 0.12 m bracket with a servo
  hip_pitch_roll:   # link between hip pitch and hip roll; origin: hip centre
    mass: 0.1302                      # paper Table 2 "Hip" 0.2604 split over the two links
    com: [0.0, 0.0, 0.0]              # assumed: at the hip centre
    inertia: [0.000040, 0.000040, 0.000035]   # assumed: servo block
  hip_roll_yaw:     # link between hip roll and hip yaw; origin: hip centre
    mass: 0.1302                      # paper Table 2 "Hip" 0.2604 split over the two links
    com: [0.0, 0.0, 0.015]            # assumed: yaw servo just above the hip centre
    inertia: [0.000040, 0.000040, 0.000035]   # assumed: servo block
  pelvis:           # torso and pelvis (link 6); origin: middle of the two hip centres
    mass: 0.3967                      # paper Table 2 "Torso"
    com: [0.0, 0.0, 0.060]            # assumed: electronics and battery 6 cm above the hips
    inertia: [0.0012, 0.0008, 0.0010]  # assumed: 0.16 x 0.08 x 0.12 box

# Joint data for the right leg, in the paper's sign convention for q1..q6. The left leg
# (q7..q12) is the mirror image: its limits follow from the leg exchange E.
# Torque and velocity limits: assumed, from hobby servo data sheets of SPEJBL's class
# (about 3 N m stall torque at 7.4 V, 0.10 s per 60 degrees with no load = 10 rad/s; the
# continuous ratings used here are lower).
# armature: reflected rotor inertia of the servo [kg m^2] (optional, default 0). The paper
# has none, so this file keeps 0; a high-ratio hobby servo has roughly 5e-3 kg m^2
# (rotor inertia times the square of the gear ratio).
joints:
  ankle_roll:  {lower: -0.50, upper: 0.50, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
  ankle_pitch: {lower: -0.90, upper: 0.90, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
  knee:        {lower: -2.00, upper: 0.00, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
  hip_pitch:   {lower: -1.20, upper: 1.20, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
  hip_roll:    {lower: -0.50, upper: 0.50, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
  hip_yaw:     {lower: -0.50, upper: 0.50, torque_limit: 2.5, velocity_limit: 7.0, armature: 0.0}
