"""Building blocks of the walker node tests: the node process and a client that records it.

The node runs in a child process (``test/fake_walker_node.py``: the real node with the fake
walker of ``test/fake_walker.py``; or the real module with ``real=True``) on a domain id in
88-95, in a namespace of its own; :class:`WalkClient` publishes ``cmd_vel`` and keeps every
message the node publishes, with its arrival time. Not collected by pytest.
"""

from __future__ import annotations

import math
import random
import sys
import threading
import time
from pathlib import Path
from typing import Any

from geometry_msgs.msg import TransformStamped, Twist, Vector3
from hardening_helpers import NodeProcess, RosSide
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import worker_slot
from spejbl_gait_msgs.msg import WalkDecision, WalkState
from trajectory_msgs.msg import JointTrajectory

FAKE_LAUNCHER = Path(__file__).resolve().with_name('fake_walker_node.py')
WALKER_NODE = 'gait_walker'
_USED: set[int] = set()


#: Domain ids of the walker tests: 88-95; under pytest-xdist, those of this worker's residue
#: class modulo the worker count (``ros_helpers.worker_slot``).
_DOMAINS = [d for d in range(88, 96) if d % worker_slot()[1] == worker_slot()[0]]


def walker_domain_id() -> int:
    """Return a domain id of ``_DOMAINS`` this process has not used yet."""
    free = [d for d in _DOMAINS if d not in _USED] or list(_DOMAINS)
    domain = random.SystemRandom().choice(free)
    _USED.add(domain)
    return domain


def start_walker(directory: Path, parameters: dict[str, Any], real: bool = False,
                 domain_id: int | None = None) -> NodeProcess:
    """Start the walker node (fake walker unless ``real``) and return its process."""
    command = ([sys.executable, '-m', 'spejbl_gait_planner.ros.walker_node', '--ros-args']
               if real else [sys.executable, str(FAKE_LAUNCHER), '--ros-args'])
    return NodeProcess(directory, walker_domain_id() if domain_id is None else domain_id,
                       parameters, command=command)


def twist(vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> Twist:
    """Return a cmd_vel message."""
    return Twist(linear=Vector3(x=vx, y=vy, z=0.0), angular=Vector3(x=0.0, y=0.0, z=wz))


class WalkClient:
    """Publishes ``cmd_vel`` to a walker node and records what it publishes (arrival times)."""

    def __init__(self, process: NodeProcess) -> None:
        self.process = process
        self.side = RosSide(process)
        node, base = self.side.node, f'{process.namespace}/{WALKER_NODE}'
        self.lock = threading.Lock()
        self.windows: list[tuple[int, JointTrajectory]] = []
        self.states: list[WalkState] = []
        self.decisions: list[WalkDecision] = []
        self.odometry: list[Odometry] = []
        self.poses: list[TransformStamped] = []
        # latched (reliable, transient local) with a deep queue: a client that lags behind on
        # a busy machine must not lose a state change (depth 1 keeps only the newest)
        latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        clock = node.get_clock()

        def keep(store):
            def callback(message):
                with self.lock:
                    store.append(message)
            return callback

        def keep_window(message):
            with self.lock:
                self.windows.append((clock.now().nanoseconds, message))
        node.create_subscription(JointTrajectory, f'{process.namespace}/joint_trajectory',
                                 keep_window, 100)
        node.create_subscription(WalkState, f'{base}/walk_state', keep(self.states), latched)
        node.create_subscription(WalkDecision, f'{base}/decisions', keep(self.decisions), 100)
        node.create_subscription(Odometry, f'{process.namespace}/odom', keep(self.odometry), 100)
        node.create_subscription(TransformStamped, f'{base}/base_pose', keep(self.poses), 100)
        self.cmd_vel = node.create_publisher(Twist, f'{process.namespace}/cmd_vel', 100)
        self.stop_service = f'{base}/stop'

    def wait_ready(self, timeout: float = 60.0) -> None:
        """Wait until the node's latched walk state arrived and cmd_vel is matched."""
        deadline = time.monotonic() + timeout
        while not (self.states and self.cmd_vel.get_subscription_count() > 0):
            assert self.process.alive(), self.process.stderr[-3000:]
            assert time.monotonic() < deadline, 'the walker node never came up'
            time.sleep(0.05)

    def send(self, command: Twist, seconds: float, rate: float = 20.0) -> None:
        """Publish ``command`` at ``rate`` for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.cmd_vel.publish(command)
            time.sleep(1.0 / rate)

    def state_names(self) -> list[str]:
        """Return the walk states received, consecutive repeats merged."""
        with self.lock:
            names = [s.state for s in self.states]
        return [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]

    def wait_standing(self, timeout: float = 20.0) -> None:
        """Wait until the walk ended standing (after it had started)."""
        deadline = time.monotonic() + timeout
        while True:
            names = self.state_names()
            if len(names) > 1 and names[-1] == 'standing':
                return
            assert time.monotonic() < deadline, f'no end of the walk: {names}'
            time.sleep(0.05)

    def clear(self) -> None:
        """Forget what was received so far (the next walk's records start empty)."""
        with self.lock:
            del self.windows[:], self.states[:-1], self.decisions[:]
            del self.odometry[:], self.poses[:]

    def close(self) -> None:
        """Shut the client's context down."""
        self.side.close()


def yaw(odometry: Odometry) -> float:
    """Heading of an odometry pose about z [rad]."""
    q = odometry.pose.pose.orientation
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))


def applied_wz_integral(states: list[WalkState], end_ns: int) -> float:
    """Integral of the walk states' applied wz over time, each holding until the next [rad]."""
    total = 0.0
    for current, following in zip(states, states[1:] + [None]):
        start = current.header.stamp.sec * 10 ** 9 + current.header.stamp.nanosec
        stop = end_ns if following is None else (following.header.stamp.sec * 10 ** 9
                                                 + following.header.stamp.nanosec)
        total += current.applied.angular.z * (stop - start) * 1e-9
    return total
