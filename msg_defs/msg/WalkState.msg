# State of the cmd_vel walker (gait_walker_node), published on ~/walk_state whenever it
# changes (latched: transient_local, reliable, depth 1). SI units; velocities in the robot
# frame (REP 103: x forward, y left, z up).
# header.stamp: ROS time at which the node saw this state; header.frame_id: the base frame.
std_msgs/Header header

# One of 'standing', 'starting' (weight shift and initiation), 'walking' (cyclic half
# steps and the transitions between gaits) or 'stopping' (termination and settle).
string state

# command: the latest valid cmd_vel received (zeros before any); only linear.x, linear.y
# and angular.z are used [m/s, m/s, rad/s], the other components are 0.
geometry_msgs/Twist command
# applied: the library command of the gait walked now (zeros while standing), i.e. the
# command after clamping to the library's feasible region [m/s, m/s, rad/s].
geometry_msgs/Twist applied

# Library gait id walked now ('' while standing).
string gait_id
# Name of the walk.csv phase walked now: standing, weight_shift, initiation, a gait id,
# gait_transition, termination or settle.
string phase
# Single-support half steps begun since the walk started (0 while standing).
int32 half_step_index
# '' or the library's message saying how the latest command was clamped.
string clamped
