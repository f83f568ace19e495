# One planning request: the gait to plan and what to do with the plan.
# It is the request of the PlanGait service (embedded, as moveit_msgs/MotionPlanRequest is in
# GetMotionPlan) and the message recorded in the bags, so any bag reader knows its type.
# Zero in a numeric field means "use the node's default" unless stated otherwise; the
# accepted ranges are in the README ("0 (default) or in [low, high]").

# Duration of the half step [s]; 0 = the node's default step duration.
float64 step_duration
# Bounds of a variable step duration [s]: with both set (0 < min < max) Ts is optimised
# within them, and step_duration, when set, must lie in [min, max] (it is the initial value);
# 0 in both = not set (Ts fixed, or the gait config's bounds). Setting only one is refused.
float64 step_duration_min
float64 step_duration_max
# Target average forward velocity [m/s], required (> 0) when constrain_velocity is true;
# with constrain_velocity false the velocity is free (it results from the optimisation) and
# target_velocity must be 0: a request that sets it without constrain_velocity is refused.
bool constrain_velocity
float64 target_velocity
# Coulomb friction coefficient between soles and ground [1]; 0 = the robot config's value.
float64 friction_coefficient
# Solver limits: maximum SQP iterations (0 = default) and wall-clock time [s] (0 = default).
int32 max_iterations
float64 max_solve_time
# The walk to plan: '' = the node's default_walk parameter ('rest_to_rest' unless set);
# 'rest_to_rest': from the standing pose at rest to the standing pose at rest (standing,
# weight shift, initiation half step, cyclic half steps, termination half step, landing,
# settle, standing); 'cyclic': the bare cyclic half steps, from the cycle's post-impact
# state to a pre-impact state, at full speed at both ends. Other values are refused.
string walk
# Single-support half steps of the walk (right stance first, then left stance mirrored,
# ...); 0 = the node's default_half_steps. A walk from rest to rest counts its initiation
# and termination half steps too, so it needs at least 2; a cyclic walk at least 1.
int32 half_steps
# Check a verified plan in the MuJoCo physics simulation before it is accepted (or always,
# with the node's validate_in_simulation parameter): a walk from rest to rest is simulated
# whole from its first row, then held for 1 s, and must end standing; a cyclic gait is
# walked 6 half steps. A plan that falls there is not a success. The verdict is in the
# metrics (simulated, simulation_walked, simulation_message).
bool validate_in_simulation
# Publish the plan on the node's topics (trajectory, ground reaction, metrics).
bool publish
# Record the request and the plan to a rosbag2 (MCAP) bag in the node's bag directory.
bool record
