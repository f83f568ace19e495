"""ROS 2 node ``gait_planner``: plans walks (by default from rest to rest) on request.

``~/plan_gait`` (``spejbl_gait_msgs/srv/PlanGait``; own callback group, requests served in
arrival order) takes one snapshot of the parameters, calls the ROS-free ``serving.serve``
(with the node's ``TransitionCache``), builds the plan's messages once, answers with them,
latches them (``~/joint_trajectory``, ``~/ground_reaction``, ``~/gait_metrics``) and records
them to a new bag ``<bag_directory>/plan_<YYYYmmdd_HHMMSS>_<seq>``; ``playback`` plays them.
"""

from __future__ import annotations

import threading
import time
import traceback
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from spejbl_gait_msgs.msg import GaitMetrics, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from spejbl_gait_planner.errors import GaitPlannerError, RecordingError
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.planning import plan, PlanOutcome
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.ros.bag_directory import BagNamer, remove_stale_partials
from spejbl_gait_planner.ros.bag_records import bag_records
from spejbl_gait_planner.ros.messages import gait_metrics, plan_messages, plan_request_from_message
from spejbl_gait_planner.ros.parameters import (descriptor, parameter_specs, Settings,
                                                settings_from_values, validate_parameter)
from spejbl_gait_planner.ros.playback import NodePlayback
from spejbl_gait_planner.ros.qos import LATCHED_QOS, SERVICE_QOS
from spejbl_gait_planner.ros.recording import (bag_metadata, Recorder, tf_message,
                                               write_plan_bag)
from spejbl_gait_planner.ros.spin import flag_answers, spin_until_signal
from spejbl_gait_planner.serving import Planner, serve
from spejbl_gait_planner.walk.transition_cache import TransitionCache

NODE_NAME = 'gait_planner'
SHUTDOWN_TIMEOUT = 1.2  #: longest wait for a running request to stop at shutdown [s]
RESPONSE_GRACE = 0.3  #: pause for a cancelled request's answer to go out [s]
STALE_PARTIAL_AGE = 600.0  #: partial bag directories older than this are removed [s]


class GaitPlannerNode(Node):
    """The ``gait_planner`` node (see the module docstring).

    ``planner`` solves one request (default ``plan``), ``recorder`` writes a plan's records to
    a new bag (``write_plan_bag``), ``transitions`` keeps the transitions of the current cyclic
    gait (default: a new cache); ``**kwargs`` go to :class:`rclpy.node.Node`.

    Raises:
        GaitPlannerError: a configuration file is invalid (ParameterException: a parameter).
    """

    def __init__(self, planner: Planner = plan, recorder: Recorder = write_plan_bag,
                 transitions: TransitionCache | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._planner, self._recorder = planner, recorder
        self._transitions = transitions if transitions is not None else TransitionCache()
        self.add_on_set_parameters_callback(lambda parameters: next(
            (SetParametersResult(successful=False, reason=reason) for reason in (
                validate_parameter(p.name, p.value) for p in parameters) if reason),
            SetParametersResult(successful=True)))
        for name, spec in parameter_specs().items():
            self.declare_parameter(name, spec.default, descriptor(name, spec))
        gait_config = self.get_parameter('gait_config').value
        self._robot = build_robot_model(load_robot_config(
            self.get_parameter('robot_config').value or None))
        self._gait_options = load_gait_options(gait_config or None)
        self._description = String(data=robot_to_urdf(self._robot))
        self._stopping, self._idle, self._bags = threading.Event(), threading.Event(), BagNamer()
        self._idle.set()
        try:
            for path in remove_stale_partials(self.get_parameter('bag_directory').value,
                                              STALE_PARTIAL_AGE):
                self.get_logger().info(f'removed {path}, left by an interrupted recording')
        except RecordingError as error:
            self.get_logger().warning(f'cannot clean up the bag directory: {error}')
        self._latched = [self.create_publisher(kind, topic, LATCHED_QOS) for kind, topic in (
            (JointTrajectory, '~/joint_trajectory'), (GroundReactionProfile, '~/ground_reaction'),
            (GaitMetrics, '~/gait_metrics'), (String, '/robot_description'))]
        self._latched[3].publish(self._description)
        self._playback: NodePlayback | None = None
        if self.get_parameter('playback').value:
            self._playback = NodePlayback(self, float(self.get_parameter('playback_rate').value))
            self.add_post_set_parameters_callback(lambda parameters: [
                self._playback.loop_set(bool(p.value)) for p in parameters
                if p.name == 'playback_loop'])
        service = self.create_service(PlanGait, '~/plan_gait', self._on_plan_gait,
                                      qos_profile=SERVICE_QOS,
                                      callback_group=MutuallyExclusiveCallbackGroup())
        self._answered = flag_answers(service)  # set when an answer went to the middleware
        self.get_logger().info(
            f'ready: service {self.resolve_service_name(service.srv_name)}; robot '
            f'{self._robot.config.name} ({self._robot.total_mass:.4f} kg); gait config '
            f'{gait_config or "packaged"}; pose on '
            f'{self._playback.pose_topic if self._playback else "none (playback off)"}')

    def settings(self) -> Settings:
        """Take one snapshot of the parameters (what a request is served with)."""
        values = {p.name: p.value for p in self.get_parameters(list(parameter_specs()))}
        return settings_from_values(values, self._gait_options)

    def default_options(self) -> GaitOptions:
        """Return the options of a request whose fields are all 0 (gait config + parameters).

        Raises:
            GaitPlannerError: the combination is invalid.
        """
        settings = self.settings().serve
        if settings.options is None:
            raise GaitPlannerError(settings.options_error)
        return settings.options

    def _on_plan_gait(self, request: PlanGait.Request, response: PlanGait.Response
                      ) -> PlanGait.Response:
        self._answered.clear()
        self._idle.clear()
        try:
            return self._answer(request, response)
        except Exception as error:  # noqa: BLE001 - the service must always answer
            self.get_logger().error(f'plan_gait failed:\n{traceback.format_exc()}')
            message = f'internal error: {type(error).__name__}: {error}'
            return PlanGait.Response(success=False, message=message, metrics=gait_metrics(
                PlanOutcome(False, message, None, None), self.get_clock().now().nanoseconds))
        finally:
            self._idle.set()

    def _answer(self, request: PlanGait.Request, response: PlanGait.Response
                ) -> PlanGait.Response:
        settings, logger = self.settings(), self.get_logger()
        plan_request = plan_request_from_message(request.request)
        logger.info(f'plan_gait: {plan_request}')
        served = serve(plan_request, settings.serve, self._robot, planner=self._planner,
                       transitions=self._transitions, cancel=self._stopping, log=logger.info,
                       progress=lambda p: p.iteration % 25 or logger.debug(
                           f'iteration {p.iteration}: J = {p.cost:.5g}, max violation '
                           f'{p.max_violation:.2e}, {p.elapsed:.1f} s'))
        if served.cancelled:
            logger.warning(f'plan_gait: {served.cancelled} cancelled, the node is shutting down')
        outcome = served.outcome
        messages = plan_messages(request.request, outcome, self.get_clock().now().nanoseconds,
                                 settings.messages, served.walk, served.recorded_walk)
        response.success, response.message = bool(outcome.success), outcome.message
        response.metrics, response.bag_path = messages.metrics, ''
        if outcome.success and messages.trajectory is not None:
            response.trajectory, response.ground_reaction = (messages.trajectory,
                                                             messages.ground_reaction)
            if served.publish:
                for publisher, message in zip(self._latched, (
                        messages.published_trajectory, messages.ground_reaction,
                        messages.metrics)):
                    publisher.publish(message)
                if self._playback is not None:
                    self._playback.play(served.recorded_walk, served.following, served.half_steps)
        if served.record:
            try:
                response.bag_path = str(self._recorder(
                    self._bags.next_path(settings.bag_directory),
                    bag_records(messages, self._description, settings.messages, tf_message),
                    bag_metadata(outcome)))
            except Exception as error:  # noqa: BLE001 - recording never fails the plan
                logger.error(f'recording failed: {error}')
                response.message += f'; recording failed: {error}'
        summary = f'plan_gait: {response.message}' + (
            f'; recorded {response.bag_path}' if response.bag_path else '')
        if outcome.success:
            logger.info(summary)
        else:
            logger.warning(summary)  # rclpy fixes each call site's severity: two calls
        return response

    def stop(self, timeout: float = SHUTDOWN_TIMEOUT) -> bool:
        """Cancel a running request and the playback; True once no request is running."""
        self._stopping.set()
        if self._playback is not None:
            self._playback.stop()
        busy = not self._idle.is_set()
        idle = self._idle.wait(timeout)
        if idle and busy:  # the answer goes out after the callback, then DDS delivers it
            self._answered.wait(timeout)
            time.sleep(RESPONSE_GRACE)
        return idle


def main(args: list[str] | None = None, planner: Planner = plan,
         recorder: Recorder = write_plan_bag, exit_process: bool = True) -> int:
    """Run the node until SIGINT or SIGTERM (``spin_until_signal``); return the exit code."""
    return spin_until_signal(lambda: GaitPlannerNode(planner=planner, recorder=recorder),
                             NODE_NAME, args, exit_process)


if __name__ == '__main__':
    raise SystemExit(main())
