"""One streamed window of a walk as a ``trajectory_msgs/JointTrajectory`` (no ROS node).

A joint_trajectory_controller (Jazzy) replaces its trajectory by each message it receives
and samples it at its own clock (``docs/jtc_merging.md``): a window stamped with the time of
its first point, at or before the controller's next tick, is followed as planned.
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
import numpy as np
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from spejbl_gait_planner.ros.messages import duration_message, time_message


def joint_trajectory_window(stamp_ns: int, times: np.ndarray, positions: np.ndarray,
                            velocities: np.ndarray, accelerations: np.ndarray,
                            joint_names: Sequence[str], frame_id: str = '') -> JointTrajectory:
    """Return the message of one window: header stamp ``stamp_ns``, one point per row.

    Args:
        stamp_ns: header stamp [ns of ROS time] > 0, the time of the first point (0 would
            mean "now" to the controller). Integer nanoseconds: a float of seconds since
            1970 resolves only about 0.2 us.
        times: (N,) time_from_start of the points [s], from 0, strictly increasing.
        positions, velocities, accelerations: (N, J) joint values [rad], [rad/s], [rad/s^2].
        joint_names: the J joint names, in the columns' order.
        frame_id: header frame (optional).

    Raises:
        ValueError: ``t0`` <= 0 or the shapes disagree.
    """
    times = np.asarray(times, dtype=float)
    shape = (len(times), len(joint_names))
    arrays = [np.asarray(a, dtype=float) for a in (positions, velocities, accelerations)]
    if not int(stamp_ns) > 0 or any(a.shape != shape for a in arrays):
        raise ValueError(f'window needs stamp_ns > 0 and (N, J) = {shape} arrays, got '
                         f'stamp_ns={stamp_ns!r} and shapes {[a.shape for a in arrays]}')
    stamp: Time = time_message(int(stamp_ns))
    return JointTrajectory(
        header=Header(stamp=stamp, frame_id=frame_id), joint_names=list(joint_names),
        points=[JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                     accelerations=a.tolist(), time_from_start=duration_message(t))
                for t, q, v, a in zip(times, *arrays)])
