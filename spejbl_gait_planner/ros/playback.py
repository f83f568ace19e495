"""The node's playback of published walks: a schedule, and the ROS side that streams it.

:class:`WalkPlayer` (no ROS in it) says which samples of a walk are due when; a looping
player continues with the walk its ``following`` function gives: for cyclic half steps the
same chaining code (:func:`~spejbl_gait_planner.walk.chain.next_walk`, from the next half step
and the next stance sole on), for a walk from rest to rest the walk again from the standing
pose where it stopped (:func:`~spejbl_gait_planner.walk.walk_points.repeated_walk`), so the
robot keeps walking forward instead of jumping back.

:class:`NodePlayback` gives a node ``/joint_states``, the pelvis pose (on ``/tf`` as
``tf2_msgs/TFMessage`` when tf2_msgs is available, else ``~/base_pose``), the service
``~/replay`` (``std_srvs/Trigger``) and a timer that publishes the due samples of the last
published walk (again and again while the ``playback_loop`` parameter is true; setting it
true restarts a walk that has ended).
"""

from __future__ import annotations

import threading
from typing import Any, Callable

from geometry_msgs.msg import TransformStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spejbl_gait_planner.ros.messages import joint_state, pelvis_pose, TFMessage
from spejbl_gait_planner.ros.qos import STREAM_QOS
from spejbl_gait_planner.walk.chain import Walk
from spejbl_gait_planner.walk.walk_points import WalkPoints

_NS_PER_S = 1_000_000_000


PlayedWalk = Walk | WalkPoints
"""A walk to play: cyclic half steps or a walk from rest (``times``, joint values, pelvis)."""


class WalkPlayer:
    """The samples of ``walk`` from ``start_ns`` on, then (looping) of the walks after it.

    Args:
        walk: the first repetition (times from 0 [s]).
        start_ns: time of its first sample [ns since the epoch].
        following: ``following(walk)`` is the repetition after ``walk``; its first sample
            is the same instant as ``walk``'s last one.
    """

    def __init__(self, walk: PlayedWalk, start_ns: int,
                 following: Callable[[Any], Any]) -> None:
        self._following = following
        self.repetitions = 1
        self._start(walk, start_ns, 0)

    def _start(self, walk: PlayedWalk, start_ns: int, first: int) -> None:
        self.walk = walk
        self._stamps = [start_ns + int(round(t * _NS_PER_S)) for t in walk.times]
        self._next = first

    @property
    def finished(self) -> bool:
        """Return True when every sample of the current repetition has been returned."""
        return self._next >= len(self._stamps)

    def due(self, now_ns: int, loop: bool) -> list[tuple[int, PlayedWalk, int]]:
        """Return the samples due by ``now_ns`` as (stamp [ns], walk, sample index).

        With ``loop`` a finished repetition is followed by the next one: it starts at the
        last one's end (its first sample, the same instant as that end, is skipped).
        """
        out: list[tuple[int, PlayedWalk, int]] = []
        while True:
            while not self.finished and self._stamps[self._next] <= now_ns:
                out.append((self._stamps[self._next], self.walk, self._next))
                self._next += 1
            if not self.finished or not loop:
                return out
            self._start(self._following(self.walk), self._stamps[-1], 1)
            self.repetitions += 1


class NodePlayback:
    """The playback interfaces of ``node`` (see the module docstring).

    Args:
        node: the node; its parameters ``playback_loop``, ``odom_frame_id`` and
            ``base_frame_id`` are read at every tick.
        rate: playback rate [Hz].
    """

    def __init__(self, node: Node, rate: float) -> None:
        self._node = node
        self._lock = threading.Lock()
        self._player: WalkPlayer | None = None
        self._last_walk: tuple[PlayedWalk, Callable[[Any], Any], int] | None = None
        self._joint_states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
        pose_type, topic = (TFMessage, '/tf') if TFMessage is not None else (
            TransformStamped, '~/base_pose')
        self._poses = node.create_publisher(pose_type, topic, STREAM_QOS)
        group = MutuallyExclusiveCallbackGroup()
        self._timer = node.create_timer(1.0 / rate, self._on_tick, callback_group=group)
        self._timer.cancel()
        self._replay = node.create_service(Trigger, '~/replay', self._on_replay,
                                           callback_group=group)

    @property
    def pose_topic(self) -> str:
        """Return the topic of the pelvis pose."""
        return self._poses.topic_name

    def play(self, walk: PlayedWalk, following: Callable[[Any], Any], half_steps: int) -> None:
        """Make this walk the last published one and play it from now.

        Args:
            walk: the walk at the playback rate.
            following: what a loop plays after it (as :class:`WalkPlayer` takes it).
            half_steps: its single-support half steps (for the replay's answer).
        """
        with self._lock:
            self._last_walk = (walk, following, half_steps)
        self.restart()

    def restart(self) -> bool:
        """(Re)start the playback of the last published walk from now; False if none."""
        with self._lock:
            if self._last_walk is None:
                return False
            walk, following, _ = self._last_walk
            self._player = WalkPlayer(walk, self._node.get_clock().now().nanoseconds,
                                      following)
        self._timer.reset()
        return True

    def loop_set(self, loop: bool) -> None:
        """React to ``playback_loop`` set to ``loop``: true restarts a walk that has ended."""
        with self._lock:
            ended = self._player is None
        if loop and ended:
            self.restart()

    def stop(self) -> None:
        """Stop playing (the node shuts down)."""
        self._timer.cancel()

    def _on_tick(self) -> None:
        now_ns = self._node.get_clock().now().nanoseconds
        value = self._node.get_parameter
        odom, base = value('odom_frame_id').value, value('base_frame_id').value
        with self._lock:
            player = self._player
            if player is None:
                self._timer.cancel()
                return
            for stamp, walk, index in player.due(now_ns, loop=bool(
                    value('playback_loop').value)):
                self._joint_states.publish(joint_state(walk, index, stamp))
                pose = pelvis_pose(walk, index, stamp, odom, base)
                self._poses.publish(TFMessage(transforms=[pose]) if TFMessage is not None
                                    else pose)
            if player.finished:
                self._player = None
                self._timer.cancel()

    def _on_replay(self, request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        response.success = self.restart()
        if response.success:
            _, _, half_steps = self._last_walk
            response.message = f'playing the last published walk ({half_steps} half steps)'
        else:
            response.message = 'no published plan to play back yet'
        return response
