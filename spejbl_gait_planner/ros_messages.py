"""Conversion of planned gaits (the ROS-free core) to ROS 2 messages.

Everything here follows REP 103 (x forward, y left, z up), SI units and radians. The core
plans one half step with the right foot in stance; its world frame is the stance sole frame
``r_sole``. Joint values are the paper's q1..q12 under the URDF joint names
:data:`~spejbl_gait_planner.model.JOINT_NAMES`, so messages carry q unchanged.

Playback over several half steps: half step k (k = 0, 1, ...) has the right foot in stance
when k is even and the left foot when k is odd. A left-stance half step is the mirror image
of the planned one: the physical joint values are ``E q(t)``, velocities ``E dq(t)``, torques
``E tau(t)`` (E the leg exchange, eq. 14). The stance sole of half step k + 1 is placed by
composing the step transform: ``S_(k+1) = S_k @ T_k`` with ``T_k`` the pose of the new
stance sole in the old one at the impact (the planned ``step`` for even k, its sagittal
mirror for odd k) and ``S_0`` the identity (the ``odom`` frame is the initial right sole
frame). The pelvis pose in ``odom`` is ``S_k @ P_k(t)`` with ``P_k`` the pelvis pose in the
stance sole frame from forward kinematics (mirrored for odd k).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import (Point, Quaternion, Transform, TransformStamped, Vector3,
                               Wrench)
import numpy as np
import pinocchio as pin
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GroundReaction, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .dynamics import center_of_pressure
from .evaluation import GridEvaluation, GridEvaluator
from .frames import mirror_transform
from .kinematics import frame_placements
from .model import JOINT_NAMES
from .planning import PlanOutcome, PlanRequest
from .results import summary
from .solver import GaitSolution

#: Largest accepted sampling rate of trajectories and playback [Hz].
MAX_SAMPLE_RATE = 10000.0
#: A sample closer than this to the end of a half step is replaced by the end itself [s]
#: (keeps time_from_start strictly increasing after rounding to nanoseconds).
END_MERGE_TOLERANCE = 1e-6

_NS_PER_S = 1_000_000_000
_FLOAT_METRICS = (
    'step_duration', 'step_length', 'velocity', 'cost', 'mean_normal_force', 'max_abs_torque',
    'max_abs_joint_velocity', 'min_torque_margin', 'min_velocity_margin',
    'min_joint_limit_margin', 'min_cop_margin', 'min_friction_margin',
    'min_impact_friction_margin', 'min_clearance', 'cyclic_residual', 'solve_time_s')


# -- small conversions ------------------------------------------------------------------------


def time_message(stamp: int | Time) -> Time:
    """Return a ``builtin_interfaces/Time`` for ``stamp`` (ns since the epoch, or a Time).

    Raises:
        ValueError: a negative or non-integer number of nanoseconds.
    """
    if isinstance(stamp, Time):
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    if isinstance(stamp, bool) or not isinstance(stamp, (int, np.integer)) or stamp < 0:
        raise ValueError(f'stamp must be a Time or an int >= 0 [ns], got {stamp!r}')
    seconds, nanoseconds = divmod(int(stamp), _NS_PER_S)
    return Time(sec=seconds, nanosec=nanoseconds)


def stamp_nanoseconds(stamp: int | Time) -> int:
    """Nanoseconds since the epoch of ``stamp`` (a Time or already an int)."""
    message = time_message(stamp)
    return message.sec * _NS_PER_S + message.nanosec


def duration_message(seconds: float) -> Duration:
    """``builtin_interfaces/Duration`` of ``seconds`` >= 0, rounded to the nanosecond."""
    nanoseconds = int(round(float(seconds) * _NS_PER_S))
    if nanoseconds < 0:
        raise ValueError(f'duration must be >= 0 s, got {seconds!r}')
    whole, rest = divmod(nanoseconds, _NS_PER_S)
    return Duration(sec=whole, nanosec=rest)


def duration_seconds(duration: Duration) -> float:
    """Seconds of a ``builtin_interfaces/Duration``."""
    return duration.sec + duration.nanosec * 1e-9


def _check_rate(name: str, rate: float) -> float:
    rate = float(rate)
    if not math.isfinite(rate) or not 0.0 < rate <= MAX_SAMPLE_RATE:
        raise ValueError(f'{name} must be in (0, {MAX_SAMPLE_RATE:g}] Hz, got {rate!r}')
    return rate


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Return the times 0, 1/rate, 2/rate, ... and the end ``duration`` [s], increasing.

    Args:
        duration: length of the interval [s], > 0.
        rate: sampling rate [Hz].
    """
    rate = _check_rate('sample rate', rate)
    count = int(math.floor(duration * rate + 1e-9))
    times = np.arange(count + 1, dtype=float) / rate
    if duration - times[-1] < END_MERGE_TOLERANCE and count > 0:
        times[-1] = duration
    else:
        times = np.append(times, duration)
    return times


def transform_message(pose: np.ndarray) -> Transform:
    """``geometry_msgs/Transform`` of a 4x4 rigid transform (translation [m], unit quaternion)."""
    quaternion = pin.Quaternion(np.asarray(pose[:3, :3], dtype=float))
    quaternion.normalize()
    x, y, z, w = (float(v) for v in quaternion.coeffs())
    if w < 0.0:  # one canonical sign
        x, y, z, w = -x, -y, -z, -w
    return Transform(translation=Vector3(x=float(pose[0, 3]), y=float(pose[1, 3]),
                                         z=float(pose[2, 3])),
                     rotation=Quaternion(x=x, y=y, z=z, w=w))


def transform_matrix(transform: Transform) -> np.ndarray:
    """4x4 rigid transform of a ``geometry_msgs/Transform``."""
    rotation = transform.rotation
    quaternion = pin.Quaternion(rotation.w, rotation.x, rotation.y, rotation.z)
    matrix = np.eye(4)
    matrix[:3, :3] = quaternion.normalized().toRotationMatrix()
    matrix[:3, 3] = [transform.translation.x, transform.translation.y, transform.translation.z]
    return matrix


def transform_stamped_dict(message: TransformStamped) -> dict:
    """Plain mapping of a TransformStamped (for recording ``tf2_msgs/msg/TFMessage``)."""
    t, r = message.transform.translation, message.transform.rotation
    return {'header': {'stamp': {'sec': message.header.stamp.sec,
                                 'nanosec': message.header.stamp.nanosec},
                       'frame_id': message.header.frame_id},
            'child_frame_id': message.child_frame_id,
            'transform': {'translation': {'x': t.x, 'y': t.y, 'z': t.z},
                          'rotation': {'x': r.x, 'y': r.y, 'z': r.z, 'w': r.w}}}


# -- requests ---------------------------------------------------------------------------------


def plan_request_from_message(message: PlanGait.Request) -> PlanRequest:
    """ROS-free :class:`PlanRequest` holding the fields of a PlanGait request unchanged."""
    return PlanRequest(step_duration=message.step_duration,
                       constrain_velocity=bool(message.constrain_velocity),
                       target_velocity=message.target_velocity,
                       friction_coefficient=message.friction_coefficient,
                       max_iterations=message.max_iterations,
                       max_solve_time=message.max_solve_time,
                       publish=bool(message.publish), record=bool(message.record))


def plan_request_message(request: PlanRequest) -> PlanGait.Request:
    """Build the PlanGait request message of a :class:`PlanRequest` (inverse of the above).

    Raises:
        ValueError: ``max_iterations`` is not an integer that fits an int32 (the message
            cannot carry it).
    """
    iterations = request.max_iterations
    if isinstance(iterations, float):
        if not iterations.is_integer():
            raise ValueError(f'max_iterations must be an integer, got {iterations!r}')
        iterations = int(iterations)
    if not -2**31 <= int(iterations) < 2**31:
        raise ValueError(f'max_iterations does not fit an int32: {iterations!r}')
    return PlanGait.Request(step_duration=float(request.step_duration),
                            constrain_velocity=bool(request.constrain_velocity),
                            target_velocity=float(request.target_velocity),
                            friction_coefficient=float(request.friction_coefficient),
                            max_iterations=int(iterations),
                            max_solve_time=float(request.max_solve_time),
                            publish=bool(request.publish), record=bool(request.record))


# -- one half step ----------------------------------------------------------------------------


def sample_half_step(solution: GaitSolution, times: np.ndarray) -> GridEvaluation:
    """Sample the solution's half step at ``times`` in [0, Ts] (splines and RNEA).

    The evaluator has its own Pinocchio data, so it never disturbs a solve running in
    another thread.
    """
    times = np.asarray(times, dtype=float)
    half_step = solution.half_step
    if times.ndim != 1 or times.size == 0 or times.min() < 0.0 or (
            times.max() > half_step.duration + 1e-12):
        raise ValueError(f'times must be a non-empty (N,) array in [0, {half_step.duration}]'
                         f' s, got {times.shape=}')
    return GridEvaluator(solution.robot, half_step.duration, times).evaluate(half_step)


def joint_trajectory(solution: GaitSolution, frame_id: str, stamp: int | Time,
                     sample_rate: float = 100.0) -> JointTrajectory:
    """Convert the planned half step to a ``trajectory_msgs/JointTrajectory``.

    Points are sampled at ``sample_rate`` from time_from_start 0 (the first point has
    time_from_start 0, which ros2_controllers' joint_trajectory_controller accepts: it only
    requires the following points to be strictly increasing) up to and including Ts. Every
    point holds positions [rad], velocities [rad/s], accelerations [rad/s^2] and the planned
    efforts (Newton-Euler torques [N m]) of the 12 joints, under the URDF joint names.

    Args:
        solution: the solved half step (right foot in stance).
        frame_id: header frame, the stance sole frame (e.g. ``r_sole``).
        stamp: header stamp, when the plan was made [ns since the epoch] or a Time. A
            joint_trajectory_controller starts a trajectory with a zero stamp at once and
            rejects one whose stamped end lies in the past; zero the stamp to execute it
            later.
        sample_rate: [Hz], in (0, 10000].
    """
    samples = sample_half_step(solution, sample_times(solution.half_step.duration,
                                                      sample_rate))
    message = JointTrajectory(header=Header(stamp=time_message(stamp), frame_id=frame_id),
                              joint_names=list(JOINT_NAMES))
    for i, t in enumerate(samples.times):
        message.points.append(JointTrajectoryPoint(
            positions=samples.q[i].tolist(), velocities=samples.dq[i].tolist(),
            accelerations=samples.ddq[i].tolist(), effort=samples.torque[i].tolist(),
            time_from_start=duration_message(t)))
    return message


def ground_reactions(solution: GaitSolution, frame_id: str = 'r_sole',
                     sample_rate: float = 100.0) -> list[GroundReaction]:
    """Ground reaction samples on the stance foot along the half step (0 and Ts included).

    Each holds time_from_start, the wrench of the ground on the foot at the sole-frame
    origin in sole axes [N, N m] and the centre of pressure on the sole plane [m] (z = 0;
    NaN where the normal force vanishes).
    """
    samples = sample_half_step(solution, sample_times(solution.half_step.duration,
                                                      sample_rate))
    force, moment = samples.wrench[:, :3], samples.wrench[:, 3:]
    with np.errstate(divide='ignore', invalid='ignore'):
        cop = center_of_pressure(force, moment)
    cop = np.where(np.isfinite(cop), cop, np.nan)
    reactions = []
    for i, t in enumerate(samples.times):
        reactions.append(GroundReaction(
            time_from_start=duration_message(t), stance_frame_id=frame_id,
            wrench=Wrench(force=Vector3(x=float(force[i, 0]), y=float(force[i, 1]),
                                        z=float(force[i, 2])),
                          torque=Vector3(x=float(moment[i, 0]), y=float(moment[i, 1]),
                                         z=float(moment[i, 2]))),
            center_of_pressure=Point(x=float(cop[i, 0]), y=float(cop[i, 1]), z=0.0)))
    return reactions


def ground_reaction_profile(solution: GaitSolution, stamp: int | Time,
                            frame_id: str = 'r_sole',
                            sample_rate: float = 100.0) -> GroundReactionProfile:
    """``spejbl_gait_msgs/GroundReactionProfile`` of the half step (see :func:`ground_reactions`).

    Args:
        solution: the solved half step.
        stamp: header stamp (when the plan was made) [ns since the epoch] or a Time.
        frame_id: the stance sole frame the samples are expressed in.
        sample_rate: [Hz].
    """
    return GroundReactionProfile(header=Header(stamp=time_message(stamp), frame_id=frame_id),
                                 samples=ground_reactions(solution, frame_id, sample_rate))


def gait_metrics(source: GaitSolution | PlanOutcome, stamp: int | Time,
                 frame_id: str = 'r_sole') -> GaitMetrics:
    """``spejbl_gait_msgs/GaitMetrics`` of a solution, or of an outcome.

    Every field comes from :func:`spejbl_gait_planner.results.summary`. An outcome without a
    solution (a rejected request, or a solve that could not start) gives ``feasible`` false,
    NaN in every float field (except ``step_duration`` when the request resolved to
    options) and 0 iterations.

    Args:
        source: a :class:`GaitSolution` or a :class:`PlanOutcome`.
        stamp: header stamp [ns since the epoch] or a Time.
        frame_id: header frame (the stance sole frame).
    """
    message = GaitMetrics(header=Header(stamp=time_message(stamp), frame_id=frame_id))
    solution = source.solution if isinstance(source, PlanOutcome) else source
    if solution is None:
        for name in _FLOAT_METRICS:
            setattr(message, name, math.nan)
        options = source.options if isinstance(source, PlanOutcome) else None
        if options is not None:
            message.step_duration = float(options.step_duration)
        message.feasible = False
        message.iterations = 0
        return message
    data = summary(solution)
    for name in _FLOAT_METRICS:
        setattr(message, name, float(data[name]))
    message.feasible = bool(data['success']) and (
        not isinstance(source, PlanOutcome) or bool(source.success))
    message.iterations = int(data['iterations'])
    return message


# -- several half steps -----------------------------------------------------------------------


@dataclass(frozen=True)
class PlaybackSamples:
    """Consecutive half steps (right, left, right, ... stance) sampled in time.

    Attributes:
        times: (N,) time since the start of the first half step [s], strictly increasing,
            0 and ``steps * Ts`` included.
        half_step_index: (N,) index k of the half step each sample belongs to (a boundary
            time k Ts belongs to half step k, the very end to the last one).
        position, velocity, effort: (N, 12) physical joint values [rad], [rad/s], [N m]
            (URDF joint order; ``E q``, ``E dq``, ``E tau`` for left-stance half steps).
        pelvis: (N, 4, 4) pose of the pelvis frame in the odom frame [m].
        stance_sole: (N, 4, 4) pose of the stance sole in the odom frame [m].
    """

    times: np.ndarray
    half_step_index: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    pelvis: np.ndarray
    stance_sole: np.ndarray


def _check_steps(steps: int) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not (
            1 <= steps <= 10000):
        raise ValueError(f'steps must be an int in [1, 10000], got {steps!r}')
    return int(steps)


def playback_samples(solution: GaitSolution, steps: int, rate: float) -> PlaybackSamples:
    """Sample ``steps`` consecutive half steps at ``rate`` (see the module docstring).

    Args:
        solution: the solved (right-stance) half step.
        steps: number of half steps, >= 1.
        rate: sampling rate [Hz].
    """
    steps = _check_steps(steps)
    rate = _check_rate('playback rate', rate)
    duration = solution.half_step.duration
    times = sample_times(steps * duration, rate)
    index = np.minimum(np.floor(times / duration + 1e-12).astype(int), steps - 1)
    local = np.clip(times - index * duration, 0.0, duration)
    samples = sample_half_step(solution, local)
    robot = solution.robot
    exchange = robot.exchange
    mirrored = (index % 2 == 1)[:, None]
    position = np.where(mirrored, samples.q @ exchange.T, samples.q)
    velocity = np.where(mirrored, samples.dq @ exchange.T, samples.dq)
    effort = np.where(mirrored, samples.torque @ exchange.T, samples.torque)

    step = solution.half_step.step
    soles = [np.eye(4)]
    for k in range(steps - 1):
        soles.append(soles[-1] @ (step if k % 2 == 0 else mirror_transform(step)))
    data = robot.new_data()
    pelvis = np.empty((times.size, 4, 4))
    stance = np.empty((times.size, 4, 4))
    for i, q in enumerate(samples.q):
        in_sole = frame_placements(robot, q, ['pelvis'], data=data)['pelvis']
        if index[i] % 2 == 1:
            in_sole = mirror_transform(in_sole)
        stance[i] = soles[index[i]]
        pelvis[i] = stance[i] @ in_sole
    return PlaybackSamples(times=times, half_step_index=index, position=position,
                           velocity=velocity, effort=effort, pelvis=pelvis,
                           stance_sole=stance)


def _stamps(times: np.ndarray, start_ns: int) -> list[int]:
    start_ns = stamp_nanoseconds(start_ns)
    return [start_ns + int(round(t * _NS_PER_S)) for t in times]


def joint_states_for_playback(solution: GaitSolution, steps: int, rate: float,
                              start_ns: int = 0,
                              samples: PlaybackSamples | None = None
                              ) -> list[tuple[int, JointState]]:
    """Joint states along ``steps`` half steps, alternating right and left stance.

    Args:
        solution: the solved half step.
        steps: number of half steps, >= 1.
        rate: sampling rate [Hz].
        start_ns: stamp of the first state [ns since the epoch].
        samples: precomputed :func:`playback_samples` of the same arguments (optional).

    Returns:
        (stamp [ns], ``sensor_msgs/JointState``) pairs in strictly increasing stamp order,
        each with the 12 URDF joint names, positions [rad], velocities [rad/s] and efforts
        (planned torques) [N m]. The header stamp equals the pair's stamp.
    """
    samples = samples if samples is not None else playback_samples(solution, steps, rate)
    states = []
    for i, stamp in enumerate(_stamps(samples.times, start_ns)):
        states.append((stamp, JointState(
            header=Header(stamp=time_message(stamp), frame_id=''), name=list(JOINT_NAMES),
            position=samples.position[i].tolist(), velocity=samples.velocity[i].tolist(),
            effort=samples.effort[i].tolist())))
    return states


def pelvis_poses_for_playback(solution: GaitSolution, steps: int, rate: float,
                              start_ns: int = 0, odom_frame_id: str = 'odom',
                              base_frame_id: str = 'pelvis',
                              samples: PlaybackSamples | None = None
                              ) -> list[tuple[int, TransformStamped]]:
    """Pelvis poses in the odom frame along ``steps`` half steps (same stamps as the states).

    The odom frame is the right sole frame at the start of the first half step; the robot
    walks along its +x axis.

    Args:
        solution: the solved half step.
        steps: number of half steps, >= 1.
        rate: sampling rate [Hz].
        start_ns: stamp of the first pose [ns since the epoch].
        odom_frame_id: parent frame of the transforms.
        base_frame_id: child frame (the URDF root link, ``pelvis``).
        samples: precomputed :func:`playback_samples` of the same arguments (optional).

    Returns:
        (stamp [ns], ``geometry_msgs/TransformStamped`` odom -> pelvis) pairs.
    """
    samples = samples if samples is not None else playback_samples(solution, steps, rate)
    poses = []
    for i, stamp in enumerate(_stamps(samples.times, start_ns)):
        poses.append((stamp, TransformStamped(
            header=Header(stamp=time_message(stamp), frame_id=odom_frame_id),
            child_frame_id=base_frame_id, transform=transform_message(samples.pelvis[i]))))
    return poses


__all__ = [
    'PlaybackSamples', 'duration_message', 'duration_seconds',
    'gait_metrics', 'ground_reaction_profile', 'ground_reactions',
    'joint_states_for_playback', 'joint_trajectory', 'pelvis_poses_for_playback',
    'plan_request_from_message', 'plan_request_message', 'playback_samples',
    'sample_half_step', 'sample_times', 'stamp_nanoseconds', 'time_message',
    'transform_matrix', 'transform_message', 'transform_stamped_dict',
]
