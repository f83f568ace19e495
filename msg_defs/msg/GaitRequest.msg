# A gait planning request: the request part of spejbl_gait_msgs/srv/PlanGait as a message
# (recorded in bags, which carry message types only).
# Zero in a numeric field means "use the node's default" unless stated otherwise.

# Duration of the half step [s]; 0 = the node's default step duration.
float64 step_duration
# Target average forward velocity [m/s], used only when constrain_velocity is true;
# otherwise the velocity is free and results from the optimisation.
bool constrain_velocity
float64 target_velocity
# Coulomb friction coefficient between soles and ground [1]; 0 = the robot config's value.
float64 friction_coefficient
# Solver limits: maximum SQP iterations (0 = default) and wall-clock time [s] (0 = default).
int32 max_iterations
float64 max_solve_time
# Publish the plan on the node's topics (trajectory, ground reaction, metrics).
bool publish
# Record the request and the plan to a rosbag2 (MCAP) bag in the node's bag directory.
bool record
