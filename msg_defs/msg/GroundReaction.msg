# One sample of the ground's action on one foot in contact.
# The wrench is the force and moment the ground exerts ON the foot, reduced at the origin of
# that foot's sole frame (`stance_frame_id`, e.g. r_sole: on the sole plane at the toe tip,
# REP 103 axes: x forward, y left, z up).

# Time of this sample from the start of the walk (the first trajectory point) [s]; for a
# cyclic plan's profile, from the start of the planned half step.
builtin_interfaces/Duration time_from_start

# Name of the sole frame the wrench and centre of pressure are expressed in (the foot's).
string stance_frame_id

# Ground reaction force [N] and moment [N m] at the sole-frame origin, in sole-frame axes.
geometry_msgs/Wrench wrench

# Centre of pressure on the sole plane, in the sole frame [m] (z is always 0; NaN where the
# normal force vanishes, |force.z| <= 1e-9 N: a foot lifting off or touching down).
geometry_msgs/Point center_of_pressure
