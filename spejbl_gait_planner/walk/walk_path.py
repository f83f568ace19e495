"""The planned path of a walk file: its heading change and the length its feet travel.

The path is the polyline through the midpoints of the two soles (horizontal, odom) at the
first row, at every impact (a pair of rows with one t: both soles on the ground) and at the
last row; unlike the pelvis path it holds no lateral sway. The heading change is the
unwrapped pelvis yaw of the last row less that of the first (counter-clockwise > 0).
Units: m, rad.
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.walk_csv import WalkTable


def double_support_rows(table: WalkTable) -> np.ndarray:
    """Return the first row, the pre-impact row of every impact pair and the last row."""
    impacts = np.flatnonzero(np.diff(table.t) == 0.0)
    return np.unique(np.concatenate([[0], impacts, [len(table) - 1]]))


def sole_midpoints(robot: RobotModel, table: WalkTable, rows: np.ndarray) -> np.ndarray:
    """Return (K, 2) the midpoint [m] of the two soles in odom at ``rows``."""
    poses = table.pelvis_poses()
    data = robot.new_data()
    points = []
    for row in rows:
        frames = frame_placements(robot, table.q[row], ["pelvis", "r_sole", "l_sole"], data)
        base = poses[row] @ np.linalg.inv(frames["pelvis"])
        soles = [(base @ frames[name])[:2, 3] for name in ("r_sole", "l_sole")]
        points.append(0.5 * (soles[0] + soles[1]))
    return np.array(points)


def planned_path_length(robot: RobotModel, table: WalkTable) -> float:
    """Return the length [m] of the sole-midpoint polyline (module docstring)."""
    points = sole_midpoints(robot, table, double_support_rows(table))
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def heading_change(yaw: np.ndarray) -> float:
    """Return the unwrapped change [rad] of a yaw series (last less first)."""
    unwrapped = np.unwrap(np.asarray(yaw, dtype=float))
    return float(unwrapped[-1] - unwrapped[0])


__all__ = ["double_support_rows", "heading_change", "planned_path_length", "sole_midpoints"]
