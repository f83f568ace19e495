"""Trajectory windows: on the point grid, consistent where they overlap, at rest at the end."""

import numpy as np

from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.walker.timeline import MIN_GAP


def _windows(run):
    return [(now, window) for now, window, _ in run.ticks if window is not None]


def test_windows_start_on_the_grid_at_or_before_now_with_increasing_times(scripted):
    rate = scripted.walker.point_rate
    boundaries = np.array([p.start for p in scripted.walker.phases]
                          + [scripted.walker.phases[-1].end])
    for now, window in _windows(scripted):
        assert window.t0 <= now + 1e-12 and window.times[0] == 0.0
        assert np.all(np.diff(window.times) >= MIN_GAP - 1e-12)
        assert window.joint_names == JOINT_NAMES
        assert window.positions.shape == window.velocities.shape == (window.times.size, 12)
        absolute = window.t0 + window.times
        on_grid = np.abs(absolute * rate - np.round(absolute * rate)) <= 1e-6
        at_boundary = np.min(np.abs(absolute[:, None] - boundaries[None]), axis=1) <= 1e-9
        assert np.all(on_grid | at_boundary)


def test_consecutive_windows_agree_exactly_where_they_overlap(scripted):
    windows = _windows(scripted)
    overlaps = 0
    for (_, a), (_, b) in zip(windows, windows[1:]):
        times_a = np.round(a.t0 + a.times, 9)
        times_b = np.round(b.t0 + b.times, 9)
        common, in_a, in_b = np.intersect1d(times_a, times_b, return_indices=True)
        overlaps += common.size
        for name in ('positions', 'velocities', 'accelerations'):
            assert np.array_equal(getattr(a, name)[in_a], getattr(b, name)[in_b]), name
    assert overlaps > 100


def test_the_final_window_ends_at_rest(scripted):
    finals = [window for _, window in _windows(scripted) if window.final]
    assert finals
    for window in finals:
        assert np.abs(window.velocities[-1]).max() <= 1e-9
        assert np.abs(window.positions[-1] - scripted.walker.standing_positions()).max() <= 1e-9
    assert not any(w.final for _, w in _windows(scripted)[:10])


def test_window_points_are_the_planned_walk(scripted):
    """Points follow the 1 kHz table; at an impact the point is the pre-impact state."""
    walker = scripted.walker
    table = walker.table()
    origin = walker.phases[0].start
    pre = table.impacts
    impact_times = table.t[pre] + origin
    for _, window in _windows(scripted)[::7]:
        absolute = window.t0 + window.times
        for j in range(12):
            keep = np.ones(table.t.size, dtype=bool)
            keep[pre + 1] = False  # interpolate through the pre-impact rows
            q = np.interp(absolute - origin, table.t[keep], table.q[keep, j])
            assert np.abs(q - window.positions[:, j]).max() <= 2e-3
        for time in impact_times:
            hit = np.flatnonzero(np.abs(absolute - time) <= 1e-9)
            if hit.size:
                row = pre[np.argmin(np.abs(impact_times - time))]
                np.testing.assert_allclose(window.velocities[hit[0]], table.dq[row], atol=1e-9)
