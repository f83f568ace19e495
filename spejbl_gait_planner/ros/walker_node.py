"""ROS 2 node ``gait_walker``: walks the gait library's steps towards the latest ``cmd_vel``.

Subscribes ``cmd_vel`` (``geometry_msgs/Twist``: linear.x, linear.y, angular.z; relative, so
it remaps). The callback only checks and stores the latest valid command (NaN/inf or
|value| > ``command_limit`` is ignored with a throttled warning; the last valid one holds);
every decision happens in the stream timer (its own mutually exclusive callback group, at
``stream_rate``): it hands the command to the ROS-free walker, ends the walk after
``cmd_vel_timeout`` without a command, lets the walker decide the next phases from the library
(``advance``) and publishes ``joint_trajectory`` (the planned walk from the grid time at or
before now to now + ``horizon``, stamped at its first point), ``~/walk_state`` (latched, on
change), ``~/decisions``, ``odom`` and ``/tf`` (odom -> base frame, the planned pelvis: open
loop; ``~/base_pose``, a ``geometry_msgs/TransformStamped``, without the tf2_msgs package)
and ``/joint_states`` (the planned joints). ``~/stop`` (``std_srvs/Trigger``) ends the walk
with the termination phases. With ``record``, each walk is one bag (:mod:`.walk_bag`).
"""

from __future__ import annotations

import os
from pathlib import Path
import threading
import time
from typing import Any, Callable

from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import WalkDecision, WalkState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.ros.parameters import DEFAULT_BAG_DIRECTORY
from spejbl_gait_planner.ros.messages import TFMessage
from spejbl_gait_planner.ros.qos import LATCHED_QOS, SERVICE_QOS
from spejbl_gait_planner.ros.recording import tf_message
from spejbl_gait_planner.ros.spin import spin_until_signal
from spejbl_gait_planner.ros.walk_bag import WalkBag
from spejbl_gait_planner.ros.walker_messages import (decision_message, joint_state_message,
                                                     odometry_messages, sample_window,
                                                     state_key, walk_state_message,
                                                     walker_stamp, window_message)
from spejbl_gait_planner.walker.commands import check_command, CommandError


NODE_NAME = 'gait_walker'
#: Parameters: name -> (default, description).
PARAMETERS = {
    'library': ('out/library', 'gait library directory (relative: to the working directory)'),
    'cmd_vel_timeout': (0.5, 'end the walk after this long without a valid command [s]'),
    'stream_rate': (20.0, 'rate of the trajectory windows and states [Hz]'),
    'horizon': (1.0, 'planned time ahead in each window [s]'),
    'start_speed': (0.2, 'forward speed of the start gait [m/s]'),
    'command_limit': (10.0, 'larger |cmd_vel| components are absurd and ignored'),
    'record': (False, 'record each walk as one bag in bag_directory'),
    'bag_directory': (DEFAULT_BAG_DIRECTORY, 'where the walk bags go'),
    'odom_frame_id': ('odom', 'frame of the odometry'),
    'base_frame_id': ('pelvis', 'child frame of the odometry'),
}
WalkerFactory = Callable[..., Any]
"""``factory(directory, start_command=..., horizon=...) -> Walker`` (``Walker.from_library``)."""
STREAM_QOS = QoSProfile(depth=10)


def library_walker(directory: Path, **options: Any) -> Any:
    """``Walker.from_library`` of the ROS-free walker (imported on first use)."""
    from spejbl_gait_planner.walker.walker import Walker
    return Walker.from_library(directory, **options)


class GaitWalkerNode(Node):
    """The ``gait_walker`` node (module docstring); ``factory`` builds the walker."""

    def __init__(self, factory: WalkerFactory = library_walker, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._p = p
        for name in ('cmd_vel_timeout', 'stream_rate', 'horizon', 'command_limit'):
            if not 0.0 < float(p[name]) < float('inf'):
                raise GaitPlannerError(f'parameter {name} must be finite and > 0, got {p[name]!r}')
        if not 0.0 <= float(p['start_speed']) < float('inf'):
            raise GaitPlannerError(f'parameter start_speed must be finite and >= 0 m/s, got '
                                   f'{p["start_speed"]!r}')
        library = Path(os.path.expanduser(str(p['library']))).resolve()
        try:
            self._walker = factory(library, start_command=(float(p['start_speed']), 0.0, 0.0),
                                   horizon=float(p['horizon']))
        except GaitPlannerError as error:
            raise GaitPlannerError(f'cannot load the gait library {library}: {error}') from error
        except (OSError, ValueError, KeyError) as error:
            raise GaitPlannerError(f'cannot load the gait library {library}: '
                                   f'{type(error).__name__}: {error}') from error
        self._epoch = self.get_clock().now().nanoseconds
        self._lock, self._walker_lock = threading.Lock(), threading.Lock()
        self._latest: Any = None          # latest valid command not yet handed to the walker
        self._last_command = None         # walker time of the latest valid command [s]
        self._stop_sent = True            # the walk was told to stop since the last command
        self._last_state: WalkState | None = None
        self._decided, self._clamped = 0, ''
        self._final_sent: int | None = None  # plan version of the last final window sent
        self._bag = WalkBag(p['bag_directory'], self.get_logger().info) if p['record'] else None
        if self._bag is not None:
            tf_message([])  # loads the bag typestore now, not in the first tick of a walk
        stream = MutuallyExclusiveCallbackGroup()
        self._trajectory = self.create_publisher(JointTrajectory, 'joint_trajectory', STREAM_QOS)
        self._state = self.create_publisher(WalkState, '~/walk_state', LATCHED_QOS)
        self._decisions = self.create_publisher(WalkDecision, '~/decisions', STREAM_QOS)
        self._odom = self.create_publisher(Odometry, 'odom', STREAM_QOS)
        self._joints = self.create_publisher(JointState, '/joint_states', STREAM_QOS)
        self._tf = (self.create_publisher(TFMessage, '/tf', STREAM_QOS) if TFMessage is not None
                    else self.create_publisher(TransformStamped, '~/base_pose', STREAM_QOS))
        self._cmd_topic = self.resolve_topic_name('cmd_vel')
        self._names = {topic: self.resolve_topic_name(topic) for topic in (
            'joint_trajectory', '~/walk_state', '~/decisions', 'odom')}
        self.create_subscription(Twist, 'cmd_vel', self._on_command, 100,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(Trigger, '~/stop', self._on_stop, qos_profile=SERVICE_QOS,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._timer = self.create_timer(1.0 / float(p['stream_rate']), self._tick,
                                        callback_group=stream)
        self._publish_state(self._now())
        self.get_logger().info(
            f'ready: library {library}; cmd_vel on {self._cmd_topic}; windows on '
            f'{self._names["joint_trajectory"]} at {p["stream_rate"]:g} Hz, horizon '
            f'{p["horizon"]:g} s; /tf '
            f'{"published" if TFMessage else "not installed: the pose goes on ~/base_pose"}')

    def _now(self) -> float:
        return (self.get_clock().now().nanoseconds - self._epoch) * 1e-9

    def _on_command(self, message: Twist) -> None:
        """Check and store the latest command; the timer decides (so a flood costs nothing)."""
        now = self._now()
        try:
            command = check_command(message.linear.x, message.linear.y, message.angular.z,
                                    float(self._p['command_limit']))
        except CommandError as error:
            self.get_logger().warning(f'cmd_vel ignored, the last valid command holds: {error}',
                                      throttle_duration_sec=1.0)
            return
        with self._lock:
            self._latest, self._last_command = command, now
        if self._bag is not None:
            self._bag.add(self.get_clock().now().nanoseconds, self._cmd_topic, message)

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        now = self._now()
        with self._walker_lock:
            state = self._state_name(now)
            if state != 'standing':
                self._walker.request_stop(now)
        with self._lock:
            self._latest, self._stop_sent = None, True
        response.success = True
        response.message = ('stopping: the walk ends with its termination phases'
                            if state != 'standing' else 'already standing')
        return response

    def _state_name(self, now: float) -> str:
        state = self._walker.status(now).state
        return str(getattr(state, 'value', state))

    def _tick(self) -> None:
        """One stream period; warns (throttled) when it overran its period."""
        started = time.perf_counter()
        self._stream()
        took = time.perf_counter() - started
        if took > 1.0 / float(self._p['stream_rate']):
            self.get_logger().warning(f'stream tick took {took:.3f} s, longer than its period',
                                      throttle_duration_sec=1.0)

    def _stream(self) -> None:
        """Decide, publish the window, the state and the odometry."""
        now = self._now()
        with self._lock:
            command, self._latest = self._latest, None
            stale = (not self._stop_sent and self._last_command is not None
                     and now - self._last_command > float(self._p['cmd_vel_timeout']))
            if command is not None:
                self._stop_sent = command.is_zero()
            elif stale:
                self._stop_sent = True
        with self._walker_lock:
            if command is not None:
                self._walker.set_command(command, now)
                if command.is_zero():
                    self._walker.request_stop(now)
            elif stale and self._state_name(now) != 'standing':
                self.get_logger().info(f'no cmd_vel for {self._p["cmd_vel_timeout"]:g} s: '
                                       f'stopping the walk')
                self._walker.request_stop(now)
            self._walker.advance(now)
            window = self._walker.window(now)
            decisions = list(self._walker.decisions[self._decided:])
            self._decided += len(decisions)
            odometry = self._walker.odometry(now)
            standing = None if window is not None else self._walker.standing_positions()
        stamp = walker_stamp(self._epoch, now)
        if self._bag is not None and (decisions or window is not None):
            self._bag.start()
        for decision in decisions:
            self._emit(self._decisions, '~/decisions', decision_message(
                decision, walker_stamp(self._epoch, decision.start)), stamp)
        if window is not None and not self._ends_too_soon(window, now):
            self._emit(self._trajectory, 'joint_trajectory', window_message(window, self._epoch),
                       stamp)
            self._final_sent = window.plan_version if window.final else None
        if window is not None:
            positions, velocities = sample_window(window, now)
            names = window.joint_names
        else:
            positions, velocities, names = standing, None, self._joint_names()
        if names:
            joints = joint_state_message(names, positions, velocities, stamp)
            self._joints.publish(joints)
            self._record('/joint_states', joints, stamp)
        odom, transform = odometry_messages(odometry, stamp, self._p['odom_frame_id'],
                                            self._p['base_frame_id'])
        self._emit(self._odom, 'odom', odom, stamp)
        self._tf.publish(transform if TFMessage is None else TFMessage(transforms=[transform]))
        if self._bag is not None and self._bag.active:
            self._bag.add(stamp, '/tf', tf_message([transform]))
        self._publish_state(now)

    def _ends_too_soon(self, window: Any, now: float) -> bool:
        """Whether a final window would end within a period, its plan's final already sent.

        The controller keeps the last window it got, which ends at rest; a later, shorter
        one could arrive after its own end (a JTC rejects a trajectory ending in the past).
        """
        end = float(window.t0) + float(window.times[-1])
        return (window.final and self._final_sent == window.plan_version
                and end - now < 1.0 / float(self._p['stream_rate']))

    def _joint_names(self) -> list[str]:
        names = getattr(self._walker, 'joint_names', None)
        return list(names) if names else []

    def _emit(self, publisher: Any, topic: str, message: Any, stamp: int) -> None:
        publisher.publish(message)
        self._record(self._names[topic], message, stamp)

    def _record(self, topic: str, message: Any, stamp: int) -> None:
        if self._bag is not None:
            self._bag.add(stamp, topic, message)

    def _publish_state(self, now: float) -> None:
        with self._walker_lock:
            status = self._walker.status(now)
        stamp = walker_stamp(self._epoch, now)
        message = walk_state_message(status, stamp, self._p['base_frame_id'])
        if status.clamped and status.clamped != self._clamped:
            self.get_logger().warning(f'cmd_vel clamped: {status.clamped}',
                                      throttle_duration_sec=2.0)
        self._clamped = status.clamped
        if self._last_state is not None and state_key(message) == state_key(self._last_state):
            return
        ended = (self._last_state is not None and message.state == 'standing'
                 and self._last_state.state != 'standing')
        self._last_state = message
        self._emit(self._state, '~/walk_state', message, stamp)
        if ended and self._bag is not None:
            self._bag.finish('ended standing')

    def stop(self, timeout: float = 0.8) -> bool:
        """At shutdown: say where the robot was left and finish the walk's bag."""
        self._timer.cancel()
        state = self._last_state.state if self._last_state is not None else 'standing'
        if state != 'standing':
            self.get_logger().warning(
                f'shutting down mid-walk: the robot was left mid-walk ({state}, phase '
                f'{self._last_state.phase}); the controller holds the last window it received')
        if self._bag is not None:
            self._bag.finish(f'shut down while {state}')
            return self._bag.wait(timeout)
        return True


def main(args: list[str] | None = None, factory: WalkerFactory = library_walker,
         exit_process: bool = True) -> int:
    """Run the node until SIGINT or SIGTERM (``spin_until_signal``); return the exit code."""
    return spin_until_signal(lambda: GaitWalkerNode(factory), NODE_NAME, args, exit_process)


if __name__ == '__main__':
    raise SystemExit(main())
