"""Node-level latency of the gait_walker node: a new cmd_vel -> the first window of its gait.

:func:`measure_walker_latency` runs the real ``gait_walker`` node (``ros/walker_node.py``) and
a client node in this process, in a private rclpy context on their own DDS domain. The
client walks at one library gait's command, then switches between it and a grid neighbour
``changes`` times, and times each switch from the first ``cmd_vel`` of the new command to:

* ``walker_command_to_window_s``: the arrival of the first ``~/decisions`` message that
  plans the change (a ``gait_transition``). The node publishes it in the same stream tick as
  the first ``joint_trajectory`` window whose points include the transition;
* ``walker_command_to_motion_s``: the planned start of that transition on the ROS clock (the
  decision's stamp): when the robot's motion starts to follow the new command.

Both are dominated by design, not computation: a phase is decided when the plan's end
comes within ``horizon`` of now and gaits change at stride boundaries only
(``docs/walker.md``). Figures: median and max over the switches [s].
"""

from __future__ import annotations

from pathlib import Path
import threading
import time
from typing import Any

from geometry_msgs.msg import Twist, Vector3
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from spejbl_gait_msgs.msg import WalkDecision

from spejbl_gait_planner.library.lookup import GaitLibrary
from spejbl_gait_planner.ros.walker_node import GaitWalkerNode

#: DDS domain of the measurement (not the tests' ids).
DOMAIN_ID = 99
#: Rate [Hz] of the client's cmd_vel, and the longest wait for one switch [s].
COMMAND_RATE, SWITCH_TIMEOUT = 20.0, 30.0


def _twist(command: np.ndarray) -> Twist:
    return Twist(linear=Vector3(x=float(command[0]), y=float(command[1]), z=0.0),
                 angular=Vector3(x=0.0, y=0.0, z=float(command[2])))


def _stamp_ns(message: Any) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _neighbours(directory: Path, start_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the start gait's command and that of a successor (one transition apart)."""
    library = GaitLibrary.load(directory)
    first = library.nearest((start_speed, 0.0, 0.0)).entry.row["name"]
    successors = library.successors[first]
    if not successors:
        raise ValueError(f"gait {first} of {directory} has no feasible transition")
    commands = dict(zip(library.names, library.commands))
    return commands[first], commands[successors[0]]


def measure_walker_latency(directory: str | Path, changes: int = 4,
                           start_speed: float = 0.2) -> dict[str, Any]:
    """Return the latency figures of the module docstring on the library ``directory``."""
    directory = Path(directory)
    first, second = _neighbours(directory, start_speed)
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    walker = GaitWalkerNode(context=context, parameter_overrides=[
        Parameter("library", value=str(directory)), Parameter("start_speed", value=start_speed),
        Parameter("cmd_vel_timeout", value=2.0)])
    client = rclpy.create_node("walker_latency_client", context=context)
    decisions: list[tuple[int, Any]] = []
    lock = threading.Lock()
    clock = client.get_clock()

    def keep(message: Any) -> None:
        with lock:
            decisions.append((clock.now().nanoseconds, message))
    client.create_subscription(WalkDecision, "/gait_walker/decisions", keep, 100)
    publisher = client.create_publisher(Twist, "/cmd_vel", 10)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(walker)
    executor.add_node(client)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    to_window, to_motion = [], []
    try:
        while publisher.get_subscription_count() == 0:
            time.sleep(0.05)
        command = first
        for change in range(changes + 1):
            sent = clock.now().nanoseconds
            with lock:
                seen = len(decisions)
            deadline = time.monotonic() + SWITCH_TIMEOUT
            found = None
            while found is None:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"no decision for the command {command} within "
                                       f"{SWITCH_TIMEOUT:g} s")
                publisher.publish(_twist(command))
                time.sleep(1.0 / COMMAND_RATE)
                with lock:
                    new = decisions[seen:]
                wanted = "initiation" if change == 0 else "gait_transition"
                found = next(((arrival, m) for arrival, m in new if m.phase == wanted), None)
            if change > 0:
                to_window.append((found[0] - sent) * 1e-9)
                to_motion.append((_stamp_ns(found[1]) - sent) * 1e-9)
            for _ in range(int(2.0 * COMMAND_RATE)):  # walk the new gait a little
                publisher.publish(_twist(command))
                time.sleep(1.0 / COMMAND_RATE)
            command = second if command is first else first
    finally:
        executor.shutdown(timeout_sec=1.0)
        walker.destroy_node()
        client.destroy_node()
        rclpy.try_shutdown(context=context)
    return {"walker_command_to_window_s": float(np.median(to_window)),
            "walker_command_to_window_max_s": float(np.max(to_window)),
            "walker_command_to_motion_s": float(np.median(to_motion)),
            "walker_command_to_motion_max_s": float(np.max(to_motion)),
            "walker_latency_switches": len(to_window)}


__all__ = ["measure_walker_latency"]
