"""ROS 2 messages of a planned gait (the QoS profiles of the node's topics: ``qos.py``).

Everything here follows REP 103 (x forward, y left, z up), SI units and radians. Joint values
are the paper's q1..q12 under the URDF joint names
:data:`~spejbl_gait_planner.robot.model.JOINT_NAMES`, so messages carry q unchanged. The walks
come from the core: the bare cyclic half steps from :mod:`spejbl_gait_planner.walk.chain`
(:class:`Walk`), a walk from rest to rest from :mod:`spejbl_gait_planner.walk.walk_points`
(:class:`WalkPoints`); this module only converts them.

:func:`plan_messages` builds the messages of one plan once; the node answers, publishes and
records those very objects (:func:`~spejbl_gait_planner.ros.bag_records.bag_records`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import (Point, Quaternion, Transform, TransformStamped, Vector3,
                               Wrench)
import numpy as np
import pinocchio as pin
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import (GaitMetrics, GaitRequest, GroundReaction,
                                  GroundReactionProfile, PhaseMetrics)
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.nlp.evaluation import GridEvaluation
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.planning import CYCLIC, PlanOutcome, PlanRequest, REST_TO_REST
from spejbl_gait_planner.walk.results import summary
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.walk.chain import Walk
from spejbl_gait_planner.walk.plan_walk import cyclic_walk_phases, PhaseSummary
from spejbl_gait_planner.walk.walk_points import WalkPoints

try:  # tf2_msgs is not available as a wheel; use it when a ROS installation provides it
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the environment
    TFMessage = None

_NS_PER_S = 1_000_000_000
#: A foot whose normal force is at most this [N] has no centre of pressure (NaN): a foot
#: lifting off or touching down in a double-support phase carries 0 N up to round-off.
COP_MIN_FORCE = 1e-9
FLOAT_METRICS = (
    'step_duration', 'step_length', 'velocity', 'cost', 'mean_normal_force', 'max_abs_torque',
    'max_abs_joint_velocity', 'min_torque_margin', 'min_velocity_margin',
    'min_joint_limit_margin', 'min_cop_margin', 'min_friction_margin',
    'min_impact_friction_margin', 'min_clearance', 'cyclic_residual', 'solve_time_s')
"""The float fields of GaitMetrics (from :func:`~spejbl_gait_planner.walk.results.summary`)."""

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


def duration_nanoseconds(duration: Duration) -> int:
    """Nanoseconds of a ``builtin_interfaces/Duration``."""
    return duration.sec * _NS_PER_S + duration.nanosec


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


# -- requests ---------------------------------------------------------------------------------


def plan_request_from_message(message: GaitRequest) -> PlanRequest:
    """ROS-free :class:`PlanRequest` holding the fields of a GaitRequest unchanged."""
    return PlanRequest(step_duration=message.step_duration,
                       constrain_velocity=bool(message.constrain_velocity),
                       target_velocity=message.target_velocity,
                       friction_coefficient=message.friction_coefficient,
                       max_iterations=message.max_iterations,
                       max_solve_time=message.max_solve_time,
                       publish=bool(message.publish), record=bool(message.record),
                       half_steps=message.half_steps,
                       step_duration_min=message.step_duration_min,
                       step_duration_max=message.step_duration_max,
                       validate_in_simulation=bool(message.validate_in_simulation),
                       walk=message.walk)


def _int32(name: str, value: Any) -> int:
    if isinstance(value, float):
        if not value.is_integer():
            raise ValueError(f'{name} must be an integer, got {value!r}')
        value = int(value)
    if not -2**31 <= int(value) < 2**31:
        raise ValueError(f'{name} does not fit an int32: {value!r}')
    return int(value)


def gait_request_message(request: PlanRequest) -> GaitRequest:
    """Build the GaitRequest message of a :class:`PlanRequest` (inverse of the above).

    Raises:
        ValueError: ``max_iterations`` or ``half_steps`` is not an integer that fits an
            int32 (the message cannot carry it).
    """
    return GaitRequest(step_duration=float(request.step_duration),
                       step_duration_min=float(request.step_duration_min),
                       step_duration_max=float(request.step_duration_max),
                       constrain_velocity=bool(request.constrain_velocity),
                       target_velocity=float(request.target_velocity),
                       friction_coefficient=float(request.friction_coefficient),
                       max_iterations=_int32('max_iterations', request.max_iterations),
                       max_solve_time=float(request.max_solve_time),
                       half_steps=_int32('half_steps', request.half_steps),
                       validate_in_simulation=bool(request.validate_in_simulation),
                       publish=bool(request.publish), record=bool(request.record),
                       walk=str(request.walk))


# -- a walk -----------------------------------------------------------------------------------


def joint_trajectory(walk: Walk | WalkPoints, frame_id: str, stamp: int | Time = 0,
                     effort: bool = True) -> JointTrajectory:
    """Convert a walk to a ``trajectory_msgs/JointTrajectory``.

    One point per walk sample, from time_from_start 0 (the first point; a
    joint_trajectory_controller only requires the following ones to be strictly increasing)
    to the walk's end (``half_steps * Ts`` for a cyclic walk). Every point holds positions
    [rad], velocities [rad/s] and accelerations [rad/s^2] of the 12 joints under the URDF
    joint names; an impact instant is one point with the pre-impact state.

    Args:
        walk: the sampled walk (cyclic, or from rest to rest).
        frame_id: header frame, the first stance sole frame (e.g. ``r_sole``).
        stamp: header stamp [ns since the epoch] or a Time. 0 (the default) means "start
            now" to a joint_trajectory_controller, which rejects a stamped trajectory whose
            end lies in the past.
        effort: also fill ``effort`` with the planned torques [N m]. A
            joint_trajectory_controller accepts efforts only with an effort command
            interface.
    """
    message = JointTrajectory(header=Header(stamp=time_message(stamp), frame_id=frame_id),
                              joint_names=list(JOINT_NAMES))
    for i, t in enumerate(walk.times):
        message.points.append(JointTrajectoryPoint(
            positions=walk.position[i].tolist(), velocities=walk.velocity[i].tolist(),
            accelerations=walk.acceleration[i].tolist(),
            effort=walk.effort[i].tolist() if effort else [],
            time_from_start=duration_message(t)))
    return message


def without_effort(trajectory: JointTrajectory) -> JointTrajectory:
    """Copy of a trajectory with empty ``effort`` fields (the other fields shared)."""
    return JointTrajectory(header=trajectory.header, joint_names=trajectory.joint_names,
                           points=[JointTrajectoryPoint(
                               positions=p.positions, velocities=p.velocities,
                               accelerations=p.accelerations,
                               time_from_start=p.time_from_start)
                               for p in trajectory.points])


def joint_state(walk: Walk | WalkPoints, index: int, stamp_ns: int) -> JointState:
    """``sensor_msgs/JointState`` of walk sample ``index`` with efforts (planned torques)."""
    return JointState(header=Header(stamp=time_message(stamp_ns), frame_id=''),
                      name=list(JOINT_NAMES), position=walk.position[index].tolist(),
                      velocity=walk.velocity[index].tolist(),
                      effort=walk.effort[index].tolist())


def pelvis_pose(walk: Walk | WalkPoints, index: int, stamp_ns: int,
                odom_frame_id: str = 'odom', base_frame_id: str = 'pelvis') -> TransformStamped:
    """``geometry_msgs/TransformStamped`` odom -> pelvis of walk sample ``index``.

    The odom frame is the right sole frame at the start of the walk; the robot walks along
    its +x axis.
    """
    return TransformStamped(header=Header(stamp=time_message(stamp_ns), frame_id=odom_frame_id),
                            child_frame_id=base_frame_id,
                            transform=transform_message(walk.pelvis[index]))


def walk_stamps(walk: Walk | WalkPoints, start_ns: int) -> list[int]:
    """Stamps [ns since the epoch] of the walk samples when the walk starts at ``start_ns``."""
    start_ns = stamp_nanoseconds(start_ns)
    return [start_ns + int(round(t * _NS_PER_S)) for t in walk.times]


# -- ground reactions -------------------------------------------------------------------------


def _reactions(times: np.ndarray, wrench: np.ndarray, frame_id: str) -> list[GroundReaction]:
    """One GroundReaction per row of ``wrench`` (N, 6) at ``times`` [s], in ``frame_id``."""
    force, moment = wrench[:, :3], wrench[:, 3:]
    with np.errstate(divide='ignore', invalid='ignore'):
        cop = center_of_pressure(force, moment)
    cop = np.where(np.isfinite(cop) & (np.abs(force[:, 2:3]) > COP_MIN_FORCE), cop, np.nan)
    return [GroundReaction(
        time_from_start=duration_message(t), stance_frame_id=frame_id,
        wrench=Wrench(force=Vector3(x=float(f[0]), y=float(f[1]), z=float(f[2])),
                      torque=Vector3(x=float(m[0]), y=float(m[1]), z=float(m[2]))),
        center_of_pressure=Point(x=float(c[0]), y=float(c[1]), z=0.0))
        for t, f, m, c in zip(times, force, moment, cop)]


def ground_reactions(samples: GridEvaluation, frame_id: str = 'r_sole'
                     ) -> list[GroundReaction]:
    """Ground reaction samples on the stance foot along the sampled half step.

    Each holds time_from_start, the wrench of the ground on the foot at the sole-frame
    origin in sole axes [N, N m] and the centre of pressure on the sole plane [m] (z = 0;
    NaN where the normal force vanishes: at most :data:`COP_MIN_FORCE`).
    """
    return _reactions(samples.times, samples.wrench, frame_id)


def walk_ground_reactions(walk: WalkPoints, frame_ids: tuple[str, str] = ('r_sole', 'l_sole')
                          ) -> list[GroundReaction]:
    """Ground reaction samples on the feet in contact along a walk from rest.

    At every point, one sample per foot whose sole is on the ground (``stance`` r, l or
    both), the right foot first, in that foot's sole frame (``frame_ids``: right, left).
    """
    feet = [_reactions(walk.times, wrench, frame)
            for wrench, frame in zip((walk.right_wrench, walk.left_wrench), frame_ids)]
    return [feet[side][i] for i, stance in enumerate(walk.stance)
            for side in (0, 1) if stance in ('both', 'rl'[side])]


def ground_reaction_profile(samples: GridEvaluation | WalkPoints, stamp: int | Time,
                            frame_id: str = 'r_sole') -> GroundReactionProfile:
    """``spejbl_gait_msgs/GroundReactionProfile`` of a sampled half step or a walk from rest.

    Args:
        samples: the half step sampled in time (e.g. ``walk.half_step``; every sample in
            ``frame_id``), or a walk from rest (:func:`walk_ground_reactions`).
        stamp: header stamp (when the plan was made) [ns since the epoch] or a Time.
        frame_id: the (first) stance sole frame: the header's frame.
    """
    reactions = (walk_ground_reactions(samples) if isinstance(samples, WalkPoints)
                 else ground_reactions(samples, frame_id))
    return GroundReactionProfile(header=Header(stamp=time_message(stamp), frame_id=frame_id),
                                 samples=reactions)


def phase_metrics(phase: PhaseSummary) -> PhaseMetrics:
    """``spejbl_gait_msgs/PhaseMetrics`` of one phase of a walk (its verified margins)."""
    report = phase.margins or {}
    margins = report.get('margins', {})
    units = report.get('margin_units', {})
    return PhaseMetrics(
        name=phase.name, stance=phase.stance, start_time=float(phase.start_time),
        duration=float(phase.duration), feasible=bool(report.get('feasible', True)),
        cost=math.nan if phase.cost is None else float(phase.cost),
        constraints=list(margins), margins=[float(v) for v in margins.values()],
        margin_units=[str(units.get(name, '')) for name in margins])


def gait_metrics(source: GaitSolution | PlanOutcome, stamp: int | Time,
                 frame_id: str = 'r_sole', walk: str = '', half_steps: int = 0,
                 phases: tuple[PhaseSummary, ...] = ()) -> GaitMetrics:
    """``spejbl_gait_msgs/GaitMetrics`` of a solution, or of an outcome.

    Every field comes from :func:`spejbl_gait_planner.walk.results.summary`. An outcome without a
    solution (a rejected or cancelled request, or a solve that could not start) gives
    ``feasible`` false, NaN in every float field (except ``step_duration`` when the request
    resolved to options) and 0 iterations. ``simulated``, ``simulation_walked`` and
    ``simulation_message`` carry the outcome's simulation verdict, when it has one.

    Args:
        source: a :class:`GaitSolution` or a :class:`PlanOutcome`.
        stamp: header stamp, when the plan was made [ns since the epoch] or a Time.
        frame_id: header frame (the stance sole frame).
        walk: the walk the plan's trajectory holds (``rest_to_rest`` or ``cyclic``; ''
            without one).
        half_steps: its single-support half steps (0 without a walk).
        phases: its phases in order (:func:`phase_metrics`; () without a walk).
    """
    verdict = source.simulation if isinstance(source, PlanOutcome) else None
    message = GaitMetrics(header=Header(stamp=time_message(stamp), frame_id=frame_id),
                          simulated=verdict is not None,
                          simulation_walked=verdict is not None and verdict.walked,
                          simulation_message=verdict.message if verdict is not None else '',
                          walk=walk, half_steps=int(half_steps),
                          phases=[phase_metrics(phase) for phase in phases])
    solution = source.solution if isinstance(source, PlanOutcome) else source
    if solution is None:
        for name in FLOAT_METRICS:
            setattr(message, name, math.nan)
        options = source.options if isinstance(source, PlanOutcome) else None
        if options is not None:
            message.step_duration = float(options.step_duration)
        message.feasible = False
        message.iterations = 0
        return message
    data = summary(solution)
    for name in FLOAT_METRICS:
        setattr(message, name, float(data[name]))
    message.feasible = bool(data['success']) and (
        not isinstance(source, PlanOutcome) or bool(source.success))
    message.iterations = int(data['iterations'])
    return message


# -- the messages of one plan -----------------------------------------------------------------


@dataclass(frozen=True)
class MessageSettings:
    """How the messages of a plan are made (a snapshot of the node's parameters)."""

    stance_frame_id: str = 'r_sole'
    odom_frame_id: str = 'odom'
    base_frame_id: str = 'pelvis'
    trajectory_effort: bool = False
    trajectory_plan_stamp: bool = False


@dataclass
class PlanMessages:
    """The messages of one plan, built once (see :func:`plan_messages`).

    Attributes:
        request: the request as received.
        status: the outcome's message.
        metrics: stamped with the plan time.
        trajectory: the walk with efforts (the response's); None without a solution.
        published_trajectory: what ``~/joint_trajectory`` carries: ``trajectory`` itself
            with ``trajectory_effort``, else a copy without efforts; stamped 0 unless
            ``trajectory_plan_stamp``.
        ground_reaction: the ground reaction along the walk from rest (a cyclic walk: along
            the planned half step); None without a solution.
        recorded_walk: the walk of the bag's ``/joint_states`` and ``/tf``; None without a
            solution.
    """

    stamp_ns: int
    request: GaitRequest
    status: String
    metrics: GaitMetrics
    trajectory: JointTrajectory | None = None
    published_trajectory: JointTrajectory | None = None
    ground_reaction: GroundReactionProfile | None = None
    recorded_walk: Walk | WalkPoints | None = field(default=None, repr=False)


def plan_messages(request: GaitRequest, outcome: PlanOutcome, stamp_ns: int,
                  settings: MessageSettings, trajectory_walk: Walk | WalkPoints | None = None,
                  recorded_walk: Walk | WalkPoints | None = None) -> PlanMessages:
    """Build the messages of a plan once.

    The metrics' ``walk``, ``half_steps`` and ``phases`` describe ``trajectory_walk``: a
    :class:`WalkPoints` is a walk from rest to rest (its phases), a :class:`Walk` the bare
    cyclic half steps (one ``cyclic`` phase each).

    Args:
        request: the request message as received.
        outcome: what the planner returned.
        stamp_ns: the plan time [ns since the epoch].
        settings: frames and trajectory options.
        trajectory_walk: the walk at the trajectory rate (needed when there is a solution).
        recorded_walk: the walk at the playback rate (default: ``trajectory_walk``).
    """
    walk = trajectory_walk if outcome.solution is not None else None
    kind, phases = '', ()
    if isinstance(walk, WalkPoints):
        kind, phases = REST_TO_REST, walk.phases
    elif walk is not None:
        kind, phases = CYCLIC, cyclic_walk_phases(outcome.solution, walk.half_steps)
    messages = PlanMessages(
        stamp_ns=stamp_ns, request=request, status=String(data=outcome.message),
        metrics=gait_metrics(outcome, stamp_ns, settings.stance_frame_id, kind,
                             walk.half_steps if walk is not None else 0, phases))
    if walk is None:
        return messages
    stamp = stamp_ns if settings.trajectory_plan_stamp else 0
    full = joint_trajectory(walk, settings.stance_frame_id, stamp, effort=True)
    messages.trajectory = full
    messages.published_trajectory = full if settings.trajectory_effort else without_effort(full)
    messages.ground_reaction = ground_reaction_profile(
        walk if kind == REST_TO_REST else walk.half_step, stamp_ns, settings.stance_frame_id)
    messages.recorded_walk = recorded_walk if recorded_walk is not None else walk
    return messages
