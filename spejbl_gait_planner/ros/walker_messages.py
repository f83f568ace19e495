"""Messages of the cmd_vel walker node, built from the ROS-free walker's values.

Stamps: the node maps the walker clock (seconds since its epoch) to ROS time as
``epoch_ns + round(t * 1e9)``. Frames: odom = the right sole of the robot standing at the
first start (REP 103); the base frame (default ``pelvis``) is the odometry's child frame.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import (Point, Pose, Quaternion, TransformStamped, Twist, Vector3)
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import WalkDecision, WalkState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from spejbl_gait_planner.ros.messages import time_message, transform_message
from spejbl_gait_planner.ros.trajectory_window import joint_trajectory_window

_NS_PER_S = 1_000_000_000


def walker_stamp(epoch_ns: int, t: float) -> int:
    """ROS time [ns] of walker time ``t`` [s] (``epoch_ns`` + t, rounded to the ns)."""
    return int(epoch_ns) + int(round(float(t) * _NS_PER_S))


def twist(command: Any) -> Twist:
    """``geometry_msgs/Twist`` of a velocity command (vx, vy [m/s], wz [rad/s])."""
    return Twist(linear=Vector3(x=float(command.vx), y=float(command.vy), z=0.0),
                 angular=Vector3(x=0.0, y=0.0, z=float(command.wz)))


def window_message(window: Any, epoch_ns: int, frame_id: str = '') -> JointTrajectory:
    """Return the JointTrajectory of a walker window, stamped ``epoch + t0`` (its first point).

    Positions, velocities and accelerations; no efforts (a position-commanded controller
    refuses them). A final window's last point carries exactly zero velocities.
    """
    velocities = np.array(window.velocities, dtype=float)
    accelerations = np.array(window.accelerations, dtype=float)
    if window.final:
        velocities[-1] = 0.0
        accelerations[-1] = 0.0
    return joint_trajectory_window(walker_stamp(epoch_ns, window.t0), window.times,
                                   window.positions, velocities, accelerations,
                                   window.joint_names, frame_id)


def walk_state_message(status: Any, stamp_ns: int, frame_id: str) -> WalkState:
    """``spejbl_gait_msgs/WalkState`` of a walker status."""
    return WalkState(header=Header(stamp=time_message(stamp_ns), frame_id=frame_id),
                     state=str(getattr(status.state, 'value', status.state)),
                     command=twist(status.command), applied=twist(status.applied),
                     gait_id=status.gait, phase=status.phase,
                     half_step_index=int(status.half_step_index), clamped=status.clamped)


def state_key(message: WalkState) -> tuple:
    """Return what tells two walk states apart (everything but the stamp)."""
    return (message.state, message.gait_id, message.phase, message.half_step_index,
            message.clamped, _twist_key(message.command), _twist_key(message.applied))


def _twist_key(value: Twist) -> tuple[float, float, float]:
    return (value.linear.x, value.linear.y, value.angular.z)


def decision_message(decision: Any, stamp_ns: int) -> WalkDecision:
    """``spejbl_gait_msgs/WalkDecision`` of one walker decision."""
    return WalkDecision(header=Header(stamp=time_message(stamp_ns)), index=int(decision.index),
                        start=float(decision.start), duration=float(decision.duration),
                        phase=decision.phase, gait=decision.gait, source=decision.source,
                        target=decision.target, command=twist(decision.command),
                        decision_s=float(decision.decision_s))


def decision_values(message: Any) -> dict[str, Any]:
    """Return the fields of a WalkDecision message (rclpy or rosbags) as plain values."""
    command = message.command
    return {'index': int(message.index), 'start': float(message.start),
            'duration': float(message.duration), 'phase': str(message.phase),
            'gait': str(message.gait), 'source': str(message.source),
            'target': str(message.target),
            'command': (float(command.linear.x), float(command.linear.y),
                        float(command.angular.z)),
            'decision_s': float(message.decision_s)}


def odometry_messages(odometry: Any, stamp_ns: int, odom_frame: str, base_frame: str
                      ) -> tuple[Odometry, TransformStamped]:
    """``nav_msgs/Odometry`` and the ``odom -> base`` transform of the planned pelvis.

    The pose is the pelvis in odom; the twist is the pelvis twist in the child frame (as
    REP 105 / nav_msgs prescribe). Open loop: the planned walk, not a measurement.
    """
    header = Header(stamp=time_message(stamp_ns), frame_id=odom_frame)
    transform = transform_message(np.asarray(odometry.pose, dtype=float))
    message = Odometry(header=header, child_frame_id=base_frame)
    message.pose.pose = Pose(
        position=Point(x=transform.translation.x, y=transform.translation.y,
                       z=transform.translation.z),
        orientation=Quaternion(x=transform.rotation.x, y=transform.rotation.y,
                               z=transform.rotation.z, w=transform.rotation.w))
    linear, angular = (np.asarray(v, dtype=float) for v in (odometry.linear, odometry.angular))
    message.twist.twist = Twist(linear=Vector3(x=linear[0], y=linear[1], z=linear[2]),
                                angular=Vector3(x=angular[0], y=angular[1], z=angular[2]))
    stamped = TransformStamped(header=Header(stamp=header.stamp, frame_id=odom_frame),
                               child_frame_id=base_frame, transform=transform)
    return message, stamped


def sample_window(window: Any, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of a window at walker time ``t`` (linear interpolation)."""
    times = np.asarray(window.times, dtype=float) + float(window.t0)
    positions = np.asarray(window.positions, dtype=float)
    velocities = np.asarray(window.velocities, dtype=float)
    q = np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])
    dq = np.array([np.interp(t, times, velocities[:, j]) for j in range(positions.shape[1])])
    return q, dq


def joint_state_message(names: Any, positions: np.ndarray, velocities: np.ndarray | None,
                        stamp_ns: int) -> JointState:
    """``sensor_msgs/JointState`` of the planned joints (no efforts)."""
    return JointState(header=Header(stamp=time_message(stamp_ns)), name=list(names),
                      position=[float(v) for v in positions],
                      velocity=[] if velocities is None else [float(v) for v in velocities])
