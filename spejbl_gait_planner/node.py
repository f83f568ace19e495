"""ROS 2 node ``gait_planner``: plans optimal cyclic half steps on request.

Service ``~/plan_gait`` (``spejbl_gait_msgs/srv/PlanGait``) runs
:func:`spejbl_gait_planner.planning.plan` with the node's defaults. It sits in its own
mutually exclusive callback group on a multi-threaded executor, so requests are served one
at a time in arrival order: a request that arrives during a solve waits in the service queue
and is served afterwards (the publishers, the playback timer and the parameter services keep
running meanwhile). The queue keeps every waiting request (:data:`SERVICE_QOS`).

Latched topics (reliable, transient local, depth 1) hold the last successful published plan:
``~/joint_trajectory`` (``trajectory_msgs/JointTrajectory``), ``~/ground_reaction``
(``spejbl_gait_msgs/GroundReactionProfile``), ``~/gait_metrics``
(``spejbl_gait_msgs/GaitMetrics``) and ``/robot_description`` (``std_msgs/String``, the URDF,
published at start-up). With ``playback`` true a published plan is also played back:
``/joint_states`` (``sensor_msgs/JointState`` with efforts) at ``playback_rate`` over
``playback_steps`` half steps and the pelvis pose in the odom frame, on ``/tf`` as
``tf2_msgs/TFMessage`` when ``tf2_msgs`` is available, else as
``geometry_msgs/TransformStamped`` on ``~/base_pose``.

Every plan with ``record`` true in the request (and the ``record`` parameter true), failed
ones included, is recorded to a new bag ``<bag_directory>/plan_<YYYYmmdd_HHMMSS>_<seq>``
(UTC time; see :mod:`spejbl_gait_planner.plan_recording`). A recording failure does not fail
the plan: the response's message says so and its ``bag_path`` is empty.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import sys
import threading
import time
import traceback
from typing import Any, Sequence

from geometry_msgs.msg import TransformStamped
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from .config import load_robot_config
from .errors import GaitPlannerError, RecordingError
from .model import build_robot_model, RobotModel
from .options import GaitOptions, GRADIENT_MODES, load_gait_options
from .ros.recording import (bag_path_in, plan_bag_name, record_plan, remove_stale_partials,
                            resolve_bag_directory)
from .planning import (FRICTION_RANGE, MAX_ITERATIONS_RANGE, MAX_SOLVE_TIME_RANGE, plan,
                       PlanOutcome, STEP_DURATION_RANGE)
from .ros_messages import (gait_metrics, ground_reaction_profile, joint_states_for_playback,
                           joint_trajectory, MAX_SAMPLE_RATE, pelvis_poses_for_playback,
                           plan_request_from_message, playback_samples)
from .solver import GaitSolution, Progress
from .urdf_export import robot_to_urdf

try:  # tf2_msgs is not available as a wheel; use it when a ROS installation provides it
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the environment
    TFMessage = None

NODE_NAME = 'gait_planner'
DEFAULT_BAG_DIRECTORY = '~/.ros/spejbl_gait_planner/bags'
#: Longest wait for a running solve to stop when the node shuts down [s].
SHUTDOWN_TIMEOUT = 20.0
#: Pause after the last service callback returned, so that its response is sent before the
#: node is destroyed [s].
RESPONSE_GRACE = 0.2
#: Hidden partial bag directories older than this are removed at start-up [s].
STALE_PARTIAL_AGE = 600.0
#: Depth hint of the service queue; with KEEP_ALL history only the middleware's resource
#: limits bound it, and a reliable client waits rather than loses a request.
SERVICE_QUEUE_DEPTH = 1000

LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of the plan topics: the last plan is delivered to late subscribers."""

SERVICE_QOS = QoSProfile(depth=SERVICE_QUEUE_DEPTH, history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""QoS of the plan_gait service: keep every waiting request (rclpy's default keeps the last
10, so that the 11th request waiting behind a solve would silently drop the oldest one)."""


class PlanCancelled(Exception):
    """Raised from the solver's progress callback when the node shuts down."""


@dataclass(frozen=True)
class _Spec:
    """A declared parameter: default value, description, range and mutability."""

    default: Any
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = False
    constraints: str = ''


def _parameter_specs() -> dict[str, _Spec]:
    duration, friction = STEP_DURATION_RANGE, FRICTION_RANGE
    solve_time = MAX_SOLVE_TIME_RANGE
    return {
        'robot_config': _Spec('', "robot description YAML; '' = the packaged SPEJBL "
                                  "(config/spejbl.yaml)", read_only=True),
        'gait_config': _Spec('', "gait options YAML; '' = the packaged config/gait.yaml",
                             read_only=True),
        'default_step_duration': _Spec(
            0.0, 'Ts [s] of requests with step_duration 0; 0 = the gait config value',
            0.0, duration[1], constraints=f'0 or in [{duration[0]:g}, {duration[1]:g}] s'),
        'friction_coefficient': _Spec(
            0.0, "mu [1] of requests with friction_coefficient 0; 0 = the robot config's",
            0.0, friction[1], constraints=f'0 or in [{friction[0]:g}, {friction[1]:g}]'),
        'max_iterations': _Spec(
            0, 'SQP iteration limit of requests with max_iterations 0; 0 = the gait '
               'config value', 0, MAX_ITERATIONS_RANGE[1]),
        'max_solve_time': _Spec(
            0.0, 'wall-clock limit [s] of requests with max_solve_time 0; 0 = the gait '
                 'config value', 0.0, solve_time[1],
            constraints=f'0 or in [{solve_time[0]:g}, {solve_time[1]:g}] s'),
        'gradient': _Spec('', "derivatives of the SQP: exact | finite-difference; '' = the "
                              'gait config value',
                          constraints="'', 'exact' or 'finite-difference'"),
        'bag_directory': _Spec(DEFAULT_BAG_DIRECTORY, 'directory of the recorded bags (~ is '
                                                      'expanded; created when needed)'),
        'record': _Spec(True, 'record plans whose request asks for it (false: never record)'),
        'stance_frame_id': _Spec('r_sole', 'frame of the trajectory, ground reaction and '
                                           'metrics (the stance sole)'),
        'odom_frame_id': _Spec('odom', 'fixed frame of the playback pelvis pose'),
        'base_frame_id': _Spec('pelvis', 'child frame of the playback pelvis pose (URDF '
                                         'root link)'),
        'trajectory_sample_rate': _Spec(100.0, 'sampling rate of the trajectory and the '
                                               'ground reaction [Hz]', 1.0, MAX_SAMPLE_RATE),
        'playback': _Spec(False, 'play published plans back on /joint_states and the pelvis '
                                 'pose topic'),
        'playback_steps': _Spec(4, 'half steps played back (and recorded) per plan, '
                                   'alternating right and left stance', 1, 1000),
        'playback_rate': _Spec(100.0, 'rate of the playback and of the recorded joint states '
                                      '[Hz]', 1.0, 1000.0, read_only=True),
    }


def _descriptor(name: str, spec: _Spec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(name=name, description=spec.description,
                                     read_only=spec.read_only,
                                     additional_constraints=spec.constraints)
    if isinstance(spec.default, bool) or spec.low is None:
        return descriptor
    if isinstance(spec.default, int):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low),
                                                 to_value=int(spec.high), step=1)]
    else:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def _zero_or_in(name: str, value: float, bounds: tuple[float, float]) -> str | None:
    if value == 0 or bounds[0] <= value <= bounds[1]:
        return None
    return f'{name} must be 0 (default) or in [{bounds[0]:g}, {bounds[1]:g}], got {value!r}'


def validate_parameter(name: str, value: Any) -> str | None:
    """Check one parameter value beyond its descriptor's range; the reason if invalid."""
    if name == 'default_step_duration':
        return _zero_or_in(name, value, STEP_DURATION_RANGE)
    if name == 'friction_coefficient':
        return _zero_or_in(name, value, FRICTION_RANGE)
    if name == 'max_solve_time':
        return _zero_or_in(name, value, MAX_SOLVE_TIME_RANGE)
    if name == 'gradient' and value not in ('',) + GRADIENT_MODES:
        return f"gradient must be '', {' or '.join(repr(m) for m in GRADIENT_MODES)}, " \
               f'got {value!r}'
    if name in ('stance_frame_id', 'odom_frame_id', 'base_frame_id', 'bag_directory') and (
            not isinstance(value, str) or not value.strip()):
        return f'{name} must be a non-empty string, got {value!r}'
    if name == 'bag_directory' and '\0' in value:
        return f'{name} must not contain NUL characters, got {value!r}'
    if isinstance(value, float) and not math.isfinite(value):
        return f'{name} must be finite, got {value!r}'
    return None


class GaitPlannerNode(Node):
    """The ``gait_planner`` node (see the module docstring).

    Args:
        **kwargs: passed to :class:`rclpy.node.Node` (e.g. ``context``,
            ``parameter_overrides``, ``cli_args``).

    Raises:
        GaitPlannerError: a configuration file is invalid.
        rclpy.exceptions.ParameterException: a parameter override is invalid.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.add_on_set_parameters_callback(self._check_parameters)
        for name, spec in _parameter_specs().items():
            self.declare_parameter(name, spec.default, _descriptor(name, spec))
        robot_config = self._param('robot_config')
        gait_config = self._param('gait_config')
        self._robot = build_robot_model(load_robot_config(robot_config or None))
        self._gait_options = load_gait_options(gait_config or None)
        self._urdf = robot_to_urdf(self._robot)

        self._stopping = threading.Event()
        self._idle = threading.Event()
        self._idle.set()
        self._bag_lock = threading.Lock()
        self._bag_sequence = 0
        self._remove_stale_partials()

        self._trajectory_pub = self.create_publisher(JointTrajectory, '~/joint_trajectory',
                                                     LATCHED_QOS)
        self._ground_reaction_pub = self.create_publisher(
            GroundReactionProfile, '~/ground_reaction', LATCHED_QOS)
        self._metrics_pub = self.create_publisher(GaitMetrics, '~/gait_metrics', LATCHED_QOS)
        self._description_pub = self.create_publisher(String, '/robot_description',
                                                      LATCHED_QOS)
        self._description_pub.publish(String(data=self._urdf))

        self._joint_state_pub = self.create_publisher(JointState, '/joint_states', 10)
        if TFMessage is not None:
            self._pose_pub = self.create_publisher(TFMessage, '/tf', 100)
        else:
            self._pose_pub = self.create_publisher(TransformStamped, '~/base_pose', 10)
        self._playback_lock = threading.Lock()
        self._playback: list[tuple[int, JointState, TransformStamped]] = []
        self._playback_index = 0
        self._playback_group = MutuallyExclusiveCallbackGroup()
        self._playback_timer = self.create_timer(1.0 / self._param('playback_rate'),
                                                 self._on_playback_tick,
                                                 callback_group=self._playback_group)
        self._playback_timer.cancel()

        self._service_group = MutuallyExclusiveCallbackGroup()
        self._service = self.create_service(PlanGait, '~/plan_gait', self._on_plan_gait,
                                            qos_profile=SERVICE_QOS,
                                            callback_group=self._service_group)
        service_name = self.resolve_service_name(self._service.srv_name)
        self.get_logger().info(
            f'ready: service {service_name}; robot {self._robot.config.name} '
            f'({self._robot.total_mass:.4f} kg); gait config {gait_config or "packaged"}; '
            f'pose on {self._pose_pub.topic_name}')

    # -- parameters ---------------------------------------------------------------------------

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _check_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            reason = validate_parameter(parameter.name, parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def default_options(self) -> GaitOptions:
        """Return the options of a request whose fields are all 0 (gait config + parameters).

        Raises:
            GaitPlannerError: the combination is invalid.
        """
        options = self._gait_options
        duration = self._param('default_step_duration')
        friction = self._param('friction_coefficient')
        if duration > 0:
            options = options.with_overrides(step_duration=float(duration))
        if friction > 0:
            options = options.with_overrides(friction_coefficient=float(friction))
        solver = {}
        if self._param('max_iterations') > 0:
            solver['max_iterations'] = int(self._param('max_iterations'))
        if self._param('max_solve_time') > 0:
            solver['max_solve_time'] = float(self._param('max_solve_time'))
        if self._param('gradient'):
            solver['gradient'] = self._param('gradient')
        return options.with_solver(**solver) if solver else options

    @property
    def robot(self) -> RobotModel:
        """Return the robot model plans are made for."""
        return self._robot

    # -- service ------------------------------------------------------------------------------

    def _on_plan_gait(self, request: PlanGait.Request, response: PlanGait.Response
                      ) -> PlanGait.Response:
        self._idle.clear()
        try:
            return self._serve(request, response)
        except PlanCancelled:
            self.get_logger().warning('plan_gait: solve cancelled, the node is shutting down')
            return PlanGait.Response(success=False,
                                     message='cancelled: the node is shutting down')
        except Exception as error:  # noqa: BLE001 - the service must always answer
            self.get_logger().error(f'plan_gait failed:\n{traceback.format_exc()}')
            return PlanGait.Response(
                success=False, message=f'internal error: {type(error).__name__}: {error}')
        finally:
            self._idle.set()

    def _progress(self, progress: Progress) -> None:
        if self._stopping.is_set():
            raise PlanCancelled()
        if progress.iteration % 25 == 0:
            self.get_logger().debug(
                f'iteration {progress.iteration}: J = {progress.cost:.5g}, max violation '
                f'{progress.max_violation:.2e}, {progress.elapsed:.1f} s')

    def _serve(self, request: PlanGait.Request, response: PlanGait.Response
               ) -> PlanGait.Response:
        plan_request = plan_request_from_message(request)
        stance = self._param('stance_frame_id')
        rate = float(self._param('trajectory_sample_rate'))
        self.get_logger().info(f'plan_gait: {plan_request}')
        try:
            defaults = self.default_options()
        except GaitPlannerError as error:
            outcome = PlanOutcome(False, f'invalid node parameters: {error}', None, None)
        else:
            outcome = plan(self._robot, plan_request, defaults, progress=self._progress)
        stamp = self.get_clock().now()
        stamp_ns = stamp.nanoseconds
        response.success = bool(outcome.success)
        response.message = outcome.message
        response.metrics = gait_metrics(outcome, stamp_ns, stance)
        solution = outcome.solution
        if outcome.success and solution is not None:
            response.trajectory = joint_trajectory(solution, stance, stamp_ns, rate)
            response.ground_reaction = ground_reaction_profile(solution, stamp_ns, stance, rate)
            if plan_request.publish:
                self._trajectory_pub.publish(response.trajectory)
                self._ground_reaction_pub.publish(response.ground_reaction)
                self._metrics_pub.publish(response.metrics)
                if self._param('playback'):
                    self._start_playback(solution)
        response.bag_path = ''
        if plan_request.record and self._param('record'):
            response.bag_path, note = self._record(plan_request, outcome, stamp_ns)
            if note:
                response.message += f'; {note}'
        summary = f'plan_gait: {response.message}' + (
            f'; recorded {response.bag_path}' if response.bag_path else '')
        if outcome.success:
            self.get_logger().info(summary)
        else:  # rclpy fixes the severity of each logging call site: two calls
            self.get_logger().warning(summary)
        return response

    # -- recording ----------------------------------------------------------------------------

    def _remove_stale_partials(self) -> None:
        """Remove partial bags that an interrupted recording left (older than 10 min)."""
        try:
            removed = remove_stale_partials(self._param('bag_directory'), STALE_PARTIAL_AGE)
        except RecordingError as error:
            self.get_logger().warning(f'cannot clean up the bag directory: {error}')
            return
        for path in removed:
            self.get_logger().info(f'removed {path}, left by an interrupted recording')

    def _next_bag_dir(self) -> Path:
        """Return a new bag path: a generated name directly inside the resolved directory.

        Raises:
            RecordingError: the directory parameter is invalid or the counter overflowed.
        """
        directory = resolve_bag_directory(self._param('bag_directory'))
        when = time.time()
        with self._bag_lock:
            while True:
                self._bag_sequence += 1
                candidate = bag_path_in(directory, plan_bag_name(self._bag_sequence, when))
                if not (candidate.exists() or candidate.is_symlink()):
                    return candidate

    def _record(self, request: Any, outcome: PlanOutcome, stamp_ns: int) -> tuple[str, str]:
        """Record the plan; (bag path, '') or ('', what went wrong)."""
        try:
            bag_dir = self._next_bag_dir()
            path = record_plan(
                bag_dir, request, outcome, self._robot, stamp_ns=stamp_ns,
                playback_steps=int(self._param('playback_steps')),
                sample_rate=float(self._param('trajectory_sample_rate')),
                playback_rate=float(self._param('playback_rate')),
                stance_frame_id=self._param('stance_frame_id'),
                odom_frame_id=self._param('odom_frame_id'),
                base_frame_id=self._param('base_frame_id'))
        except Exception as error:  # noqa: BLE001 - recording never fails the plan
            self.get_logger().error(f'recording failed: {error}')
            return '', f'recording failed: {error}'
        return str(path), ''

    # -- playback -----------------------------------------------------------------------------

    def _start_playback(self, solution: GaitSolution) -> None:
        """Replace any running playback by the given plan's (published by the timer)."""
        steps = int(self._param('playback_steps'))
        rate = float(self._param('playback_rate'))
        samples = playback_samples(solution, steps, rate)
        start_ns = self.get_clock().now().nanoseconds
        states = joint_states_for_playback(solution, steps, rate, start_ns, samples=samples)
        poses = pelvis_poses_for_playback(
            solution, steps, rate, start_ns, self._param('odom_frame_id'),
            self._param('base_frame_id'), samples=samples)
        with self._playback_lock:
            self._playback = [(stamp, state, pose)
                              for (stamp, state), (_, pose) in zip(states, poses)]
            self._playback_index = 0
        self._playback_timer.reset()

    def _on_playback_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        with self._playback_lock:
            while (self._playback_index < len(self._playback)
                   and self._playback[self._playback_index][0] <= now_ns):
                _, state, pose = self._playback[self._playback_index]
                self._joint_state_pub.publish(state)
                if TFMessage is not None:
                    self._pose_pub.publish(TFMessage(transforms=[pose]))
                else:
                    self._pose_pub.publish(pose)
                self._playback_index += 1
            if self._playback_index >= len(self._playback):
                self._playback = []
                self._playback_timer.cancel()

    # -- shutdown -----------------------------------------------------------------------------

    def stop(self, timeout: float = SHUTDOWN_TIMEOUT) -> bool:
        """Cancel a running solve and the playback; wait for the service to become idle.

        Returns:
            True when no service callback is running any more.
        """
        self._stopping.set()
        self._playback_timer.cancel()
        idle = self._idle.wait(timeout)
        if idle:
            time.sleep(RESPONSE_GRACE)
        return idle


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C, SIGINT or SIGTERM; returns the exit code (0 = clean)."""
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    node = None
    executor = None
    code = 0
    try:
        node = GaitPlannerNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (GaitPlannerError, ParameterException, OSError) as error:
        print(f'{NODE_NAME}: error: {error}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            try:
                node.stop()
            except KeyboardInterrupt:
                pass
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
