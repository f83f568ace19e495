# One phase of a planned walk and its verified margins. SI units.
# name is the phase's name in walk.csv: standing, weight_shift, initiation, cyclic,
# termination, settle; landing_impact is the termination's double-support impact (an
# instant: duration 0).
string name
# Feet on the ground: 'r' (right), 'l' (left) or 'both'.
string stance
# Start, from the walk's first trajectory point, and duration of the phase [s].
float64 start_time
float64 duration
# True when every margin below holds, within the verification tolerance. A standing phase
# (the joints held still) lists no margins: its load split is checked when the walk is built.
bool feasible
# Criterion J of a planned half step [N^2 m s]; NaN for the other phases.
float64 cost
# The smallest margin of each verified constraint over the phase, >= 0 when it holds, < 0
# when it is violated by that amount; margin_units[i] is the unit of margins[i], which
# belongs to constraints[i] (three arrays of equal length).
string[] constraints
float64[] margins
string[] margin_units
