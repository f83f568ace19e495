# Headline figures and verified margins of a plan: its cyclic half step (the fields from
# step_duration to cyclic_residual) and every phase of its walk (phases). SI units.
# Every margin is verified on a dense (1 kHz) time grid independent of the optimiser's grid;
# a margin is >= 0 when the constraint holds and < 0 when it is violated (by that amount).
# header.stamp: when the plan was made (always, whatever the trajectory's stamp).
std_msgs/Header header

# True when the solver converged and the dense verification found no violation (for a
# walk from rest to rest: in the cyclic half step and in every phase of the walk).
bool feasible

# Duration of the half step (single support) [s].
float64 step_duration
# Half-step length: half the distance travelled over one full cycle (two half steps) [m].
float64 step_length
# Average forward velocity, step_length / step_duration [m/s].
float64 velocity
# Criterion (27): integral of the squared torque norm divided by the step length [N^2 m s].
float64 cost
# Mean normal ground reaction on the stance foot over the half step [N].
float64 mean_normal_force
# Largest absolute joint torque over the half step [N m].
float64 max_abs_torque
# Largest absolute joint velocity over the half step [rad/s].
float64 max_abs_joint_velocity

# Smallest torque margin, min over joints and time of (limit - |torque|) / limit [1].
float64 min_torque_margin
# Smallest joint-velocity margin, min of (limit - |velocity|) / limit [1].
float64 min_velocity_margin
# Smallest joint-position margin to the joint limits [rad].
float64 min_joint_limit_margin
# Smallest distance of the centre of pressure inside the support polygon [m].
float64 min_cop_margin
# Smallest friction-cone margin, min of (mu * f_normal - |f_tangential|) [N].
float64 min_friction_margin
# Smallest margin of the impact impulse friction cone (mu * i_n - |i_t|) [N s].
float64 min_impact_friction_margin
# Smallest swing-sole corner height above its clearance profile [m].
float64 min_clearance
# Residual of the cyclic condition (positions and velocities across the impact) [1].
float64 cyclic_residual

# Solver iterations used and wall-clock time of the solve [s].
int32 iterations
float64 solve_time_s

# Check in the physics simulation (MuJoCo; requested by GaitRequest.validate_in_simulation):
# simulated: the plan was simulated (false when not requested or when the gait was not
# verified feasible); simulation_walked: the simulated robot walked the plan without falling
# (a walk from rest to rest: and ended standing); simulation_message: what the simulation
# found ('' when not simulated).
bool simulated
bool simulation_walked
string simulation_message

# The walk that the plan's trajectory and these phases describe: 'rest_to_rest' or 'cyclic'
# ('' without a walk: a refused or cancelled request, or a failed plan not recorded; a failed
# plan is recorded, for review, with the cyclic walk of its solution), its single-support
# half steps (0 without a walk) and its phases in time order (empty without a walk; a cyclic
# walk has one 'cyclic' phase per half step, each with the cyclic half step's margins).
string walk
int32 half_steps
PhaseMetrics[] phases
