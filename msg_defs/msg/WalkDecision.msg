# One phase the cmd_vel walker planned, in walk order, published on ~/decisions (reliable,
# transient_local, keep all) when it is decided. The decisions of one walk, with the same
# gait library, rebuild the planned walk (spejbl-gait walk-from-bag).
# header.stamp: ROS time at which the phase starts (the node's epoch + start), so that the
# planned walk of a log lies on the ROS clock its trajectory windows are stamped with.
std_msgs/Header header

# Position of the phase in the node's decision log (0, 1, 2, ... since the node started).
int32 index
# Start of the phase on the walker clock (seconds since the node's epoch) and its duration [s].
float64 start
float64 duration
# walk.csv phase name (weight_shift, initiation, a gait id, gait_transition, termination,
# settle), the library gait walked in it ('' if none) and, for a gait_transition, its
# source and target gait ids ('' otherwise).
string phase
string gait
string source
string target
# The command the phase was decided for (linear.x, linear.y, angular.z) [m/s, m/s, rad/s].
geometry_msgs/Twist command
# Wall-clock time the decision took [s].
float64 decision_s
