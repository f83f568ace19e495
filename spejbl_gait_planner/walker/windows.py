"""Trajectory windows of the planned walk: what one JointTrajectory message holds.

A window at walker time ``now`` [s] starts at the last point at or before ``now``
(``timeline.point_times``: the absolute grid plus the phase boundaries) and ends at the
first point at or after ``now + horizon``, or at the end of what is planned. It holds only
points of the walk ``now`` lies in. ``final``: the window ends where the walk ends at rest
(the stop is planned to its last phase). Two windows take their points from the same
cached phase points, so they agree exactly where they overlap while the plan is the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spejbl_gait_planner.walker.timeline import Timeline

#: Slack [s] of the comparisons of point times with now.
TIME_SLACK = 1e-9


@dataclass(frozen=True)
class Window:
    """One JointTrajectory message's content (module docstring).

    Attributes:
        t0: walker time [s] of the first point (on the point grid, <= the send time).
        times: (N,) [s] from t0, strictly increasing, times[0] == 0.
        positions, velocities, accelerations: (N, 12) [rad, rad/s, rad/s^2].
        joint_names: the joints of the columns (URDF order).
        final: ends the walk at rest (zero velocity at the last point).
        plan_version: increments whenever a decision changed the planned future.
    """

    t0: float
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    joint_names: tuple[str, ...]
    final: bool
    plan_version: int


def build_window(timeline: Timeline, now: float, horizon: float,
                 joint_names: tuple[str, ...], plan_version: int) -> Window | None:
    """Return the window at ``now`` (module docstring), or None when no phase holds ``now``."""
    current = timeline.at(now)
    if current is None:
        return None
    phases = timeline.phases
    first = current.index
    if not current.first and first > 0:
        first -= 1  # its last point is the current phase's start
    parts, index, reach = [], first, now + horizon
    while index < len(phases) and phases[index].walk == current.walk:
        points = timeline.points(index)
        parts.append(points)
        index += 1
        if points.times[-1] >= reach - TIME_SLACK:
            break
    times = np.concatenate([p.times for p in parts])
    begin = int(np.searchsorted(times, now + TIME_SLACK, side="right")) - 1
    begin = max(begin, 0)
    after = np.flatnonzero(times >= reach - TIME_SLACK)
    stop = int(after[0]) if after.size else times.size - 1
    last = phases[index - 1]
    final = bool(last.last and stop == times.size - 1)
    rows = slice(begin, stop + 1)
    t0 = float(times[begin])
    return Window(t0=t0, times=times[rows] - t0,
                  positions=np.concatenate([p.q for p in parts])[rows],
                  velocities=np.concatenate([p.dq for p in parts])[rows],
                  accelerations=np.concatenate([p.ddq for p in parts])[rows],
                  joint_names=joint_names, final=final, plan_version=plan_version)


__all__ = ["TIME_SLACK", "Window", "build_window"]
