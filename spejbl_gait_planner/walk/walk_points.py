"""A planned walk from rest at the points a controller, the playback and a bag get (ROS-free).

:func:`walk_rows` picks rows of the walk's 1 kHz table (the walk.csv rows of a
:class:`~spejbl_gait_planner.walk.plan_walk.PlannedWalk`): for every time k / rate from the
first row on, the row nearest to it (every row when rate >= 1 kHz; at a rate that divides
1 kHz, the rows on the grid exactly), and the first and last row of every phase. An impact
instant (two rows with one t) gives one point, the pre-impact state, as the trajectory of a
cyclic walk has (:mod:`~spejbl_gait_planner.walk.chain`): the next point already moves with
the post-impact velocities. The times of the points then increase strictly.

:class:`WalkPoints` holds those rows with what walk.csv does not hold: the joint
accelerations, both feet's ground wrenches, and the poses of the right sole at the first and
the last point (a repetition of the walk, :func:`repeated_walk`, starts where it ended).
Frames: odom (the right sole of the standing robot at the start; REP 103, z up, ground
z = 0). Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.chain import check_rate
from spejbl_gait_planner.walk.plan_walk import PhaseSummary, PlannedWalk, reported_phases
from spejbl_gait_planner.walk.walk_csv import WALK_RATE, WalkTable


def walk_rows(table: WalkTable, rate: float) -> np.ndarray:
    """Return the indices of the rows kept at ``rate`` [Hz] (module docstring), increasing.

    Raises:
        ValueError: ``rate`` is not in (0, 10 kHz].
    """
    rate = check_rate('trajectory rate', rate)
    t = table.t - table.t[0]
    count = len(table)
    keep = np.zeros(count, dtype=bool)
    if rate >= WALK_RATE:
        keep[:] = True
    else:
        targets = np.arange(int(np.floor(t[-1] * rate + 1e-9)) + 1) / rate
        after = np.clip(np.searchsorted(t, targets), 0, count - 1)
        before = np.clip(after - 1, 0, count - 1)
        nearer = np.abs(t[before] - targets) < np.abs(t[after] - targets)
        keep[np.where(nearer, before, after)] = True
    changes = np.flatnonzero(np.array(table.phase[1:]) != np.array(table.phase[:-1]))
    keep[[0, count - 1]] = True
    keep[changes] = True
    keep[changes + 1] = True
    pre = np.flatnonzero(np.diff(table.t) == 0.0)  # pre-impact rows; pre + 1 is post-impact
    keep[pre[keep[pre + 1]]] = True  # one point per impact instant: the pre-impact state
    keep[pre + 1] = False
    return np.flatnonzero(keep)


@dataclass(frozen=True)
class WalkPoints:
    """A planned walk at the rows :func:`walk_rows` keeps, in odom (module docstring).

    The attribute names are those of :class:`~spejbl_gait_planner.walk.chain.Walk` where
    they mean the same, so that one conversion serves both.

    Attributes:
        times: (N,) [s] from the first point (0), strictly increasing.
        phase: (N,) phase names (walk.csv); stance: (N,) ``r``, ``l`` or ``both``.
        position, velocity, acceleration, effort: (N, 12) joint values [rad], [rad/s],
            [rad/s^2] and planned torques [N m] in URDF joint order.
        pelvis: (N, 4, 4) pelvis poses in odom [m].
        right_wrench, left_wrench: (N, 6) the ground's force [N] and moment [N m] on each
            foot at its sole origin, in its sole axes; zero for a foot in the air.
        start_sole, end_sole: (4, 4) poses in odom of the right sole at the first and the
            last point.
        half_steps: single-support half steps of the walk.
        phases: the walk's phases with their verified margins, the landing impact included
            (:func:`~spejbl_gait_planner.walk.plan_walk.reported_phases`).
    """

    times: np.ndarray
    phase: tuple[str, ...]
    stance: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray
    pelvis: np.ndarray
    right_wrench: np.ndarray
    left_wrench: np.ndarray
    start_sole: np.ndarray
    end_sole: np.ndarray
    half_steps: int
    phases: tuple[PhaseSummary, ...] = ()

    @property
    def duration(self) -> float:
        """Return the duration of the walk [s]."""
        return float(self.times[-1])


def _right_sole(robot: RobotModel, q: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """Pose in odom of the right sole, given the joints ``q`` and the pelvis pose in odom."""
    in_right_sole = frame_placements(robot, q, ['pelvis'])['pelvis']
    return pelvis @ np.linalg.inv(in_right_sole)


def walk_points(walk: PlannedWalk, rate: float) -> WalkPoints:
    """Return the points of ``walk`` at ``rate`` [Hz] (module docstring).

    Raises:
        ValueError: ``rate`` is not in (0, 10 kHz].
    """
    table = walk.table
    rows = walk_rows(table, rate)
    pelvis = table.pelvis_poses()[rows]
    robot = walk.cyclic.robot
    return WalkPoints(
        times=table.t[rows] - table.t[0], phase=tuple(table.phase[i] for i in rows),
        stance=tuple(table.stance[i] for i in rows), position=table.q[rows].copy(),
        velocity=table.dq[rows].copy(), acceleration=walk.ddq[rows].copy(),
        effort=table.tau[rows].copy(), pelvis=pelvis,
        right_wrench=walk.right_wrench[rows].copy(), left_wrench=walk.left_wrench[rows].copy(),
        start_sole=_right_sole(robot, table.q[rows[0]], pelvis[0]),
        end_sole=_right_sole(robot, table.q[rows[-1]], pelvis[-1]),
        half_steps=int(walk.half_steps), phases=reported_phases(walk))


def repeated_walk(points: WalkPoints) -> WalkPoints:
    """Return the same walk again, placed where ``points`` ends (times again from 0).

    The repetition's right sole at its first point is ``points.end_sole``: every pose is
    moved by ``end_sole @ inv(start_sole)``. A walk from rest to rest ends standing in the
    standing pose (its own mirror image), so the repetition starts in the very state the
    walk ended in.
    """
    move = points.end_sole @ np.linalg.inv(points.start_sole)
    return replace(points, pelvis=move @ points.pelvis, start_sole=points.end_sole,
                   end_sole=move @ points.end_sole)


__all__ = ['WalkPoints', 'repeated_walk', 'walk_points', 'walk_rows']
