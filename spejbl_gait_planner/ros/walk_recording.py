"""Record a whole walk (walk.csv rows) to a rosbag2 bag (MCAP storage), as a plan's bag is.

The bag (written by :func:`~spejbl_gait_planner.ros.recording.write_plan_bag`: atomic, an
older bag replaced) holds at the walk's stamp ``/robot_description`` (URDF), the status
(``std_msgs/msg/String``: one line on the walk) and ``/gait_planner/joint_trajectory``
(latched): the whole walk from the standing pose at rest to the standing pose at rest, one
point per row that :func:`~spejbl_gait_planner.walk.walk_points.walk_rows` keeps at
:data:`TRAJECTORY_RATE` (rows on that grid, plus every phase's first and last row); an impact
instant is one point, the pre-impact state, as in a plan's trajectory.
Along the walk, at ``stamp + t``, ``/joint_states`` (with the planned torques as efforts) and
``/tf`` (odom -> pelvis) at the same points. Frames: odom = the right sole of the standing
robot at the start (REP 103); SI units.
"""

from __future__ import annotations

from pathlib import Path
import time

from geometry_msgs.msg import TransformStamped
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.ros.bag_records import (LATCHED, TOPIC_JOINT_STATES,
                                                 TOPIC_ROBOT_DESCRIPTION, TOPIC_STATUS, TOPIC_TF,
                                                 TOPIC_TRAJECTORY, VOLATILE)
from spejbl_gait_planner.ros.messages import duration_message, time_message, transform_message
from spejbl_gait_planner.ros.recording import tf_message, write_plan_bag
from spejbl_gait_planner.walk.walk_csv import WalkTable
from spejbl_gait_planner.walk.walk_points import walk_rows

#: Rate [Hz] of the recorded trajectory points, joint states and transforms.
TRAJECTORY_RATE = 100.0
_NS_PER_S = 1_000_000_000


def walk_trajectory(table: WalkTable, ddq: np.ndarray, rows: np.ndarray,
                    frame_id: str = "odom") -> JointTrajectory:
    """Return the ``trajectory_msgs/JointTrajectory`` of the given rows.

    Every point holds positions, velocities, accelerations and efforts (the planned torques);
    the header is stamped 0 ("start now" to a joint_trajectory_controller).
    """
    message = JointTrajectory(header=Header(stamp=time_message(0), frame_id=frame_id),
                              joint_names=list(JOINT_NAMES))
    start = float(table.t[0])
    for i in rows:
        message.points.append(JointTrajectoryPoint(
            positions=table.q[i].tolist(), velocities=table.dq[i].tolist(),
            accelerations=ddq[i].tolist(), effort=table.tau[i].tolist(),
            time_from_start=duration_message(float(table.t[i]) - start)))
    return message


def record_walk(bag_dir: Path, table: WalkTable, ddq: np.ndarray, robot: RobotModel,
                status: str, stamp_ns: int | None = None, odom_frame_id: str = "odom",
                base_frame_id: str = "pelvis") -> Path:
    """Write the walk's bag to ``bag_dir`` (module docstring); return its path.

    Raises:
        RecordingError: the messages cannot be built or the bag cannot be written (an older
            bag at ``bag_dir`` is then untouched).
    """
    stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
    try:
        rows = walk_rows(table, TRAJECTORY_RATE)
        records = [(stamp, TOPIC_ROBOT_DESCRIPTION, String(data=robot_to_urdf(robot)), LATCHED),
                   (stamp, TOPIC_STATUS, String(data=status), LATCHED),
                   (stamp, TOPIC_TRAJECTORY, walk_trajectory(table, ddq, rows, odom_frame_id),
                    LATCHED)]
        start, poses = float(table.t[0]), table.pelvis_poses()
        for i in rows:
            when = stamp + int(round((float(table.t[i]) - start) * _NS_PER_S))
            header = Header(stamp=time_message(when), frame_id="")
            records.append((when, TOPIC_JOINT_STATES, JointState(
                header=header, name=list(JOINT_NAMES), position=table.q[i].tolist(),
                velocity=table.dq[i].tolist(), effort=table.tau[i].tolist()), VOLATILE))
            transform = TransformStamped(
                header=Header(stamp=time_message(when), frame_id=odom_frame_id),
                child_frame_id=base_frame_id, transform=transform_message(poses[i]))
            records.append((when, TOPIC_TF, tf_message([transform]), VOLATILE))
    except (ValueError, TypeError, AssertionError) as error:
        raise RecordingError(f"cannot build the messages of bag {bag_dir}: {error}") from error
    custom = {"spejbl_gait_planner.success": "true", "spejbl_gait_planner.message": status}
    return write_plan_bag(Path(bag_dir), records, custom)


__all__ = ["TRAJECTORY_RATE", "record_walk", "walk_trajectory"]
