"""ROS 2 node ``gait_planner``: plans optimal cyclic half steps on request.

Service ``~/plan_gait`` (``spejbl_gait_msgs/srv/PlanGait``, its request a
``spejbl_gait_msgs/GaitRequest``) runs the planner (by default
:func:`spejbl_gait_planner.planning.plan`) with the node's defaults. It sits in its own
mutually exclusive callback group on a multi-threaded executor, so requests are served one
at a time in arrival order: a request that arrives during a solve waits in the service queue
(:data:`SERVICE_QOS` keeps every waiting request) and is served afterwards.

Per request the node takes one snapshot of its parameters, builds the plan's messages once
(:func:`~spejbl_gait_planner.ros.messages.plan_messages`) and uses those objects for the
response, the latched topics and the bag. Latched topics (reliable, transient local, depth
1) hold the last successful published plan: ``~/joint_trajectory`` (the walk of
``half_steps`` half steps for a joint_trajectory_controller), ``~/ground_reaction``,
``~/gait_metrics``, and ``/robot_description`` (the URDF, published at start-up). With
``playback`` true (and only then) the node also has ``/joint_states``, the pelvis pose (on
``/tf`` as ``tf2_msgs/TFMessage`` when tf2_msgs is available, else ``~/base_pose``), the
service ``~/replay`` (``std_srvs/Trigger``) and a timer that plays each published walk back
(again and again with ``playback_loop``).

Every plan with ``record`` true in the request and the parameter, failed ones included, is
given to the recorder (by default a new bag ``<bag_directory>/plan_<YYYYmmdd_HHMMSS>_<seq>``).
A recording failure does not fail the plan: the response's message says so and its
``bag_path`` is empty. SIGINT and SIGTERM cancel a running solve (its request is answered as
a failure) and end the node with exit code 0.
"""

from __future__ import annotations

from dataclasses import replace
import os
from pathlib import Path
import signal
import sys
import threading
import time
import traceback
from typing import Any, Callable, Sequence

from geometry_msgs.msg import TransformStamped
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GaitRequest, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.errors import GaitPlannerError, RecordingError, RequestError
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.planning import plan, PlanOutcome, PlanRequest, resolve_half_steps
from spejbl_gait_planner.solve.solver import GaitSolution, Progress
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.walk.chain import walk_samples
from spejbl_gait_planner.ros.messages import (bag_records, gait_metrics, joint_state, LATCHED_QOS, pelvis_pose,
                       plan_messages, plan_request_from_message, PlanMessages, Record,
                       STREAM_QOS, TFMessage)
from spejbl_gait_planner.ros.parameters import (descriptor, parameter_specs, Settings, settings_from_values,
                         validate_parameter)
from spejbl_gait_planner.ros.playback import WalkPlayer
from spejbl_gait_planner.ros.recording import (bag_path_in, plan_bag_name, remove_stale_partials,
                        resolve_bag_directory, tf_message, write_plan_bag)

NODE_NAME = 'gait_planner'
#: Longest wait for a running solve to stop when the node shuts down [s].
SHUTDOWN_TIMEOUT = 1.2
#: Pause after the response of a service callback that the shutdown cancelled was handed to
#: the middleware, so that it is delivered before the node is destroyed [s].
RESPONSE_GRACE = 0.3
#: Hidden partial bag directories older than this are removed at start-up [s].
STALE_PARTIAL_AGE = 600.0
#: Depth hint of the service queue; with KEEP_ALL history only the middleware's resource
#: limits bound it, and a reliable client waits rather than loses a request.
SERVICE_QUEUE_DEPTH = 1000
SERVICE_QOS = QoSProfile(depth=SERVICE_QUEUE_DEPTH, history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""QoS of the plan_gait service: keep every waiting request (rclpy's default keeps the last
10, so that the 11th request waiting behind a solve would silently drop the oldest one)."""
CANCELLED_MESSAGE = 'cancelled: the node is shutting down'

Planner = Callable[..., PlanOutcome]
"""``planner(robot, request, defaults, progress=...) -> PlanOutcome`` (like ``plan``)."""
Recorder = Callable[[Path, list[Record], dict[str, str]], Path]
"""``recorder(bag_dir, records, custom_metadata) -> bag path`` (like ``write_plan_bag``)."""


class PlanCancelled(Exception):
    """Raised from the solver's progress callback when the node shuts down."""


class GaitPlannerNode(Node):
    """The ``gait_planner`` node (see the module docstring).

    Args:
        planner: plans one request (default :func:`~spejbl_gait_planner.planning.plan`).
        recorder: writes a plan's records to a new bag (default: ``write_plan_bag``).
        **kwargs: passed to :class:`rclpy.node.Node` (e.g. ``context``,
            ``parameter_overrides``, ``cli_args``).

    Raises:
        GaitPlannerError: a configuration file is invalid.
        rclpy.exceptions.ParameterException: a parameter override is invalid.
    """

    def __init__(self, planner: Planner = plan, recorder: Recorder = write_plan_bag,
                 **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._planner = planner
        self._recorder = recorder
        self.add_on_set_parameters_callback(self._check_parameters)
        for name, spec in parameter_specs().items():
            self.declare_parameter(name, spec.default, descriptor(name, spec))
        robot_config = self._param('robot_config')
        gait_config = self._param('gait_config')
        self._robot = build_robot_model(load_robot_config(robot_config or None))
        self._gait_options = load_gait_options(gait_config or None)
        self._description = String(data=robot_to_urdf(self._robot))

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
        self._description_pub.publish(self._description)

        self._playback_lock = threading.Lock()
        self._player: WalkPlayer | None = None
        self._last_walk: tuple[GaitSolution, int] | None = None
        self._playback_enabled = bool(self._param('playback'))
        pose_topic = 'none (playback off)'
        if self._playback_enabled:
            pose_topic = self._create_playback()

        self._service_group = MutuallyExclusiveCallbackGroup()
        self._service = self.create_service(PlanGait, '~/plan_gait', self._on_plan_gait,
                                            qos_profile=SERVICE_QOS,
                                            callback_group=self._service_group)
        self._answered = threading.Event()  # the last plan_gait answer went to the middleware
        send_response = self._service.send_response

        def send_and_flag(response: PlanGait.Response, header: object) -> None:
            send_response(response, header)
            self._answered.set()
        self._service.send_response = send_and_flag  # the executor sends after the callback
        service_name = self.resolve_service_name(self._service.srv_name)
        self.get_logger().info(
            f'ready: service {service_name}; robot {self._robot.config.name} '
            f'({self._robot.total_mass:.4f} kg); gait config {gait_config or "packaged"}; '
            f'pose on {pose_topic}')

    def _create_playback(self) -> str:
        """Create the playback publishers, timer and ``~/replay``; return the pose topic."""
        self._joint_state_pub = self.create_publisher(JointState, '/joint_states', STREAM_QOS)
        if TFMessage is not None:
            self._pose_pub = self.create_publisher(TFMessage, '/tf', STREAM_QOS)
        else:
            self._pose_pub = self.create_publisher(TransformStamped, '~/base_pose', STREAM_QOS)
        playback_group = MutuallyExclusiveCallbackGroup()
        self._playback_timer = self.create_timer(1.0 / self._param('playback_rate'),
                                                 self._on_playback_tick,
                                                 callback_group=playback_group)
        self._playback_timer.cancel()
        self._replay = self.create_service(Trigger, '~/replay', self._on_replay,
                                           callback_group=playback_group)
        return self._pose_pub.topic_name

    # -- parameters ---------------------------------------------------------------------------

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _check_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            reason = validate_parameter(parameter.name, parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def settings(self) -> Settings:
        """Take one snapshot of the parameters (what a request is served with)."""
        names = list(parameter_specs())
        values = {p.name: p.value for p in self.get_parameters(names)}
        return settings_from_values(values, self._gait_options)

    def default_options(self) -> GaitOptions:
        """Return the options of a request whose fields are all 0 (gait config + parameters).

        Raises:
            GaitPlannerError: the combination is invalid.
        """
        settings = self.settings()
        if settings.options is None:
            raise GaitPlannerError(settings.options_error)
        return settings.options

    @property
    def robot(self) -> RobotModel:
        """Return the robot model plans are made for."""
        return self._robot

    # -- service ------------------------------------------------------------------------------

    def _on_plan_gait(self, request: PlanGait.Request, response: PlanGait.Response
                      ) -> PlanGait.Response:
        self._answered.clear()
        self._idle.clear()
        try:
            return self._serve(request.request, response)
        except Exception as error:  # noqa: BLE001 - the service must always answer
            self.get_logger().error(f'plan_gait failed:\n{traceback.format_exc()}')
            message = f'internal error: {type(error).__name__}: {error}'
            return PlanGait.Response(success=False, message=message, metrics=gait_metrics(
                PlanOutcome(False, message, None, None), self.get_clock().now().nanoseconds))
        finally:
            self._idle.set()

    def _progress(self, progress: Progress) -> None:
        if self._stopping.is_set():
            raise PlanCancelled()
        if progress.iteration % 25 == 0:
            self.get_logger().debug(
                f'iteration {progress.iteration}: J = {progress.cost:.5g}, max violation '
                f'{progress.max_violation:.2e}, {progress.elapsed:.1f} s')

    def _plan(self, request: PlanRequest, settings: Settings) -> tuple[PlanOutcome, int]:
        """Run the planner; (outcome, half steps of the walk; 0 without a solution)."""
        if settings.options is None:
            return PlanOutcome(False, f'invalid node parameters: {settings.options_error}',
                               None, None), 0
        try:
            outcome = self._planner(self._robot, request, settings.options,
                                    progress=self._progress)
        except PlanCancelled:
            self.get_logger().warning('plan_gait: solve cancelled, the node is shutting down')
            return PlanOutcome(False, CANCELLED_MESSAGE, None, settings.options), 0
        if outcome.solution is None:
            return outcome, 0
        try:
            return outcome, resolve_half_steps(request, settings.default_half_steps)
        except RequestError as error:
            return PlanOutcome(False, f'invalid request: {error}', None, None), 0

    def _serve(self, message: GaitRequest, response: PlanGait.Response) -> PlanGait.Response:
        settings = self.settings()
        request = plan_request_from_message(message)
        if settings.validate_in_simulation:
            request = replace(request, validate_in_simulation=True)
        self.get_logger().info(f'plan_gait: {request}')
        outcome, half_steps = self._plan(request, settings)
        stamp_ns = self.get_clock().now().nanoseconds
        walk = recorded = None
        recording = request.record and settings.record and outcome.message != CANCELLED_MESSAGE
        if half_steps and (outcome.success or recording):  # someone will use the walk
            walk = walk_samples(outcome.solution, half_steps, settings.trajectory_sample_rate)
            recorded = walk if settings.playback_rate == settings.trajectory_sample_rate \
                else walk_samples(outcome.solution, half_steps, settings.playback_rate)
        messages = plan_messages(message, outcome, stamp_ns, settings.messages, walk, recorded)
        response.success = bool(outcome.success)
        response.message = outcome.message
        response.metrics = messages.metrics
        if outcome.success and messages.trajectory is not None:
            response.trajectory = messages.trajectory
            response.ground_reaction = messages.ground_reaction
            if request.publish:
                self._publish(messages, outcome.solution, half_steps)
        response.bag_path = ''
        if recording:
            response.bag_path, note = self._record(messages, outcome, settings)
            if note:
                response.message += f'; {note}'
        summary = f'plan_gait: {response.message}' + (
            f'; recorded {response.bag_path}' if response.bag_path else '')
        if outcome.success:
            self.get_logger().info(summary)
        else:  # rclpy fixes the severity of each logging call site: two calls
            self.get_logger().warning(summary)
        return response

    def _publish(self, messages: PlanMessages, solution: GaitSolution, half_steps: int) -> None:
        """Latch the plan's messages and start its playback (when enabled)."""
        self._trajectory_pub.publish(messages.published_trajectory)
        self._ground_reaction_pub.publish(messages.ground_reaction)
        self._metrics_pub.publish(messages.metrics)
        if self._playback_enabled:
            with self._playback_lock:
                self._last_walk = (solution, half_steps)
            self._start_playback()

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

    def _next_bag_dir(self, bag_directory: str) -> Path:
        """Return a new bag path: a generated name directly inside the resolved directory.

        Raises:
            RecordingError: the directory parameter is invalid or the counter overflowed.
        """
        directory = resolve_bag_directory(bag_directory)
        when = time.time()
        with self._bag_lock:
            while True:
                self._bag_sequence += 1
                candidate = bag_path_in(directory, plan_bag_name(self._bag_sequence, when))
                if not (candidate.exists() or candidate.is_symlink()):
                    return candidate

    def _record(self, messages: PlanMessages, outcome: PlanOutcome, settings: Settings
                ) -> tuple[str, str]:
        """Record the plan's messages; (bag path, '') or ('', what went wrong)."""
        custom = {'spejbl_gait_planner.success': str(bool(outcome.success)).lower(),
                  'spejbl_gait_planner.message': outcome.message}
        try:
            path = self._recorder(self._next_bag_dir(settings.bag_directory),
                                  bag_records(messages, self._description, settings.messages,
                                              tf_message),
                                  custom)
        except Exception as error:  # noqa: BLE001 - recording never fails the plan
            self.get_logger().error(f'recording failed: {error}')
            return '', f'recording failed: {error}'
        return str(path), ''

    # -- playback -----------------------------------------------------------------------------

    def _start_playback(self) -> bool:
        """(Re)start the playback of the last published walk from now; False if none."""
        with self._playback_lock:
            if self._last_walk is None:
                return False
            solution, half_steps = self._last_walk
            self._player = WalkPlayer(solution, half_steps, float(self._param('playback_rate')),
                                      self.get_clock().now().nanoseconds)
        self._playback_timer.reset()
        return True

    def _on_playback_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        odom, base = self._param('odom_frame_id'), self._param('base_frame_id')
        with self._playback_lock:
            player = self._player
            if player is None:
                self._playback_timer.cancel()
                return
            due = player.due(now_ns, loop=bool(self._param('playback_loop')))
            for stamp, walk, index in due:
                self._joint_state_pub.publish(joint_state(walk, index, stamp))
                pose = pelvis_pose(walk, index, stamp, odom, base)
                self._pose_pub.publish(TFMessage(transforms=[pose]) if TFMessage is not None
                                       else pose)
            if player.finished:
                self._player = None
                self._playback_timer.cancel()

    def _on_replay(self, request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        response.success = self._start_playback()
        if response.success:
            _, half_steps = self._last_walk
            response.message = f'playing the last published walk ({half_steps} half steps)'
        else:
            response.message = 'no published plan to play back yet'
        return response

    # -- shutdown -----------------------------------------------------------------------------

    def stop(self, timeout: float = SHUTDOWN_TIMEOUT) -> bool:
        """Cancel a running solve and the playback; wait for the service to become idle.

        Returns:
            True when no service callback is running any more.
        """
        self._stopping.set()
        if self._playback_enabled:
            self._playback_timer.cancel()
        busy = not self._idle.is_set()
        idle = self._idle.wait(timeout)
        if idle and busy:  # the executor sends the cancelled request's answer after the
            self._answered.wait(timeout)  # callback (late on a busy machine); then DDS
            time.sleep(RESPONSE_GRACE)    # delivers it
        return idle


def main(args: list[str] | None = None, planner: Planner = plan,
         recorder: Recorder = write_plan_bag, exit_process: bool = True) -> int:
    """Run the node until SIGINT (Ctrl-C) or SIGTERM; returns the exit code (0 = clean).

    The signals only set a flag (rclpy's own handlers are off): the main thread waits for
    it while the executor spins in another thread, then cancels a running solve, lets its
    answer go out and shuts down, all while the context is still valid (so nothing logs to
    an invalid rosout). With ``exit_process`` the process then ends at once with the exit
    code: everything is closed and the ROS logging finalised by then, and the interpreter's
    own teardown (the DDS participant and the imported libraries) would take about a second.
    """
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: BLE001 - e.g. malformed --ros-args
        print(f'{NODE_NAME}: error: {error}', file=sys.stderr)
        return 1
    node = executor = spinner = None
    code = 0
    try:
        node = GaitPlannerNode(planner=planner, recorder=recorder)
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, name='executor', daemon=True)
        spinner.start()
        while not stop.wait(0.1) and spinner.is_alive():
            pass
    except (GaitPlannerError, ParameterException, OSError) as error:
        print(f'{NODE_NAME}: error: {error}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.stop()
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if spinner is not None:
            spinner.join(timeout=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if exit_process:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())
