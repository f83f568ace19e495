"""A walk from rest at a controller's rate: rows of the 1 kHz walk, impacts once, rest kept."""

from __future__ import annotations

from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.robot.frames import invert
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.walk.walk_points import repeated_walk, walk_points, walk_rows
from walk_helpers import synthetic_walk


@pytest.fixture(scope='module')
def walk():
    """Return the synthetic walk of 3 half steps from rest to rest (1 kHz rows)."""
    return synthetic_walk(3)


def test_rows_at_a_rate_that_divides_1_khz_lie_on_its_grid(walk) -> None:
    table = walk.table
    rows = walk_rows(table, 100.0)
    t = table.t[rows] - table.t[0]
    assert rows[0] == 0 and rows[-1] == len(table) - 1
    assert np.all(np.diff(t) > 0.0)  # strictly increasing: one row per impact instant
    grid = np.arange(int(np.floor(t[-1] * 100 + 1e-9)) + 1) / 100.0
    on_grid = np.isclose(t[:, None], grid[None, :], atol=1e-9).any(axis=1)
    assert np.isclose(t[on_grid][:, None], grid[None, :], atol=1e-9).any(axis=0).all()
    # the off-grid rows are phase ends and starts
    names = np.array(table.phase)
    for row in rows[~on_grid]:
        assert names[row] != names[row - 1] or names[row] != names[row + 1], row


def test_an_impact_is_one_point_the_pre_impact_state(walk) -> None:
    table = walk.table
    for rate in (100.0, 300.0, 1000.0, 5000.0):
        rows = walk_rows(table, rate)
        for pre in table.impacts:
            assert pre in rows and pre + 1 not in rows, (rate, pre)


def test_other_rates_take_the_nearest_rows_and_at_least_1_khz_every_row(walk) -> None:
    table = walk.table
    t = table.t - table.t[0]
    rows = walk_rows(table, 300.0)
    for target in np.arange(0.0, t[-1], 1 / 300.0):
        assert np.abs(t[rows] - target).min() <= 0.5e-3 + 1e-12
    every = walk_rows(table, 2000.0)
    assert every.size == len(table) - table.impacts.size
    with pytest.raises(ValueError, match='trajectory rate'):
        walk_rows(table, 0.0)


def test_points_hold_the_rows_and_the_right_sole_at_both_ends(walk) -> None:
    points = walk_points(walk, 100.0)
    rows = walk_rows(walk.table, 100.0)
    np.testing.assert_array_equal(points.position, walk.table.q[rows])
    np.testing.assert_array_equal(points.acceleration, walk.ddq[rows])
    np.testing.assert_array_equal(points.left_wrench, walk.left_wrench[rows])
    assert points.times[0] == 0.0 and points.half_steps == 3
    assert points.duration == pytest.approx(walk.duration)
    np.testing.assert_allclose(points.start_sole, np.eye(4), atol=1e-9)  # odom: the right sole
    # the end pose: the right sole where forward kinematics of the last row puts it
    robot = spejbl()
    frames = frame_placements(robot, walk.table.q[-1], ['pelvis', 'r_sole'])
    expected = points.pelvis[-1] @ invert(frames['pelvis']) @ frames['r_sole']
    np.testing.assert_allclose(points.end_sole, expected, atol=1e-12)
    assert points.end_sole[2, 3] == pytest.approx(0.0, abs=1e-9)  # on the ground, flat
    np.testing.assert_allclose(points.end_sole[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)
    assert points.end_sole[0, 3] == pytest.approx(walk.distance, rel=0.05)  # ahead by a walk


def test_a_repetition_starts_where_the_walk_stopped(walk) -> None:
    points = walk_points(walk, 100.0)
    again = repeated_walk(points)
    np.testing.assert_allclose(again.pelvis[0], points.pelvis[-1], atol=1e-9)
    np.testing.assert_allclose(again.start_sole, points.end_sole, atol=1e-12)
    np.testing.assert_array_equal(again.times, points.times)
    np.testing.assert_array_equal(again.position, points.position)
    twice = repeated_walk(again)
    np.testing.assert_allclose(twice.pelvis[0], again.pelvis[-1], atol=1e-9)
