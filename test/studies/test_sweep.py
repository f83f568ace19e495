"""Speed sweep: chains walk outwards from the free optimum; points meet their targets."""

import csv

import numpy as np
import pytest

from spejbl_gait_planner.walk.figures import plot_sweep
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.solve.solver import MAX_GRID_REFINEMENTS, solve
from spejbl_gait_planner.studies.sweep import (
    _chains, highest_feasible_velocity, POINT_MAX_ITERATIONS, run_sweep, solve_point,
    SweepPoint, write_sweep_csv)


def test_chains_start_near_the_pivot_and_cover_every_velocity():
    velocities = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    chains = _chains(velocities, 0.35, workers=2)
    assert chains == [[0.3, 0.2, 0.1], [0.4, 0.5, 0.6]]
    chains = _chains(velocities, 0.35, workers=4)
    assert sorted(v for chain in chains for v in chain) == velocities
    assert len(chains) == 4
    assert _chains([0.2], 0.35, workers=8) == [[0.2]]


@pytest.mark.slow
def test_sweep_points_meet_their_prescribed_velocity(tmp_path):
    options = load_gait_options()
    points, workers = run_sweep(None, options, [0.3, 0.4], workers=2)
    assert workers == 2
    assert [p.target_velocity for p in points] == [0.3, 0.4]
    for point in points:
        assert point.feasible, point.message
        assert point.velocity == pytest.approx(point.target_velocity, rel=1e-4)
        assert point.step_length == pytest.approx(point.velocity * point.step_duration)
        assert np.isfinite(point.cost) and point.cost > 0
    assert highest_feasible_velocity(points) == 0.4
    write_sweep_csv(points, tmp_path / "sweep.csv")
    with open(tmp_path / "sweep.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [float(row["target_velocity"]) for row in rows] == [0.3, 0.4]
    assert all(row["feasible"] == "True" for row in rows)
    figure = plot_sweep([p.target_velocity for p in points], [p.cost for p in points],
                        [p.feasible for p in points], tmp_path / "sweep.png")
    assert figure.stat().st_size > 1000


def test_highest_feasible_velocity_ignores_infeasible_points():
    def point(velocity, feasible):
        return SweepPoint(velocity, 0.58, feasible, 1.0, 0.1, velocity, 1.0, 1, 0.1, "")

    assert highest_feasible_velocity([point(0.2, True), point(0.5, False)]) == 0.2
    assert highest_feasible_velocity([point(0.5, False)]) is None


def test_sweep_rejects_bad_velocities():
    with pytest.raises(ValueError, match="velocities"):
        run_sweep(None, load_gait_options(), [0.3, float("nan")])


@pytest.mark.slow
def test_sweep_with_free_step_duration_optimises_ts_per_velocity():
    options = load_gait_options().with_step_duration_bounds((0.3, 0.8))
    points, _ = run_sweep(None, options, [0.3, 0.6], workers=1)
    for point in points:
        assert point.feasible, point.message
        assert 0.3 <= point.step_duration <= 0.8
        assert point.velocity == pytest.approx(point.target_velocity, rel=1e-4)
    assert points[0].step_duration != points[1].step_duration  # each point has its own Ts


def test_a_point_stops_on_its_iteration_budget_and_its_outcome_repeats():
    robot = build_robot_model(load_robot_config())
    options = load_gait_options()
    free = solve(robot, options)
    warm = (free.half_step.velocity, free.x)
    # 0.5 m/s has no gait at Ts = 0.58 s: its solves (the warm-started jump, then the
    # continuation's, as long as the budget lasts) fail. Where each one stops (a stall or the
    # budget) depends on the CPU's round-off, so only what must hold is asserted.
    point = solve_point(robot, options, 0.5, 0.58, warm, iteration_budget=60)
    assert point.solution is None and not point.stopped_at_time_limit
    # no solve starts once the budget is used up; each gets what is left (a grid refinement
    # of a converged intermediate solve may take it up to MAX_GRID_REFINEMENTS times past it)
    assert point.solves >= 1 and point.iterations <= 60 * (1 + MAX_GRID_REFINEMENTS)
    if point.last_attempt is not None:  # where the attempt ended, and why
        assert not point.last_attempt.success and point.last_attempt.report.violations
    assert point.message
    # in this process, the same point gives the same outcome, bit for bit
    again = solve_point(robot, options, 0.5, 0.58, warm, iteration_budget=60)
    assert (again.message, again.iterations, again.solves) == (
        point.message, point.iterations, point.solves)
    # a reachable speed converges within the budget (one warm-started solve, its own cap)
    near = solve_point(robot, options, 0.3, 0.58, warm, iteration_budget=400)
    assert near.solution is not None and near.solution.success
    assert near.last_attempt is near.solution
    assert near.solves == 1 and near.iterations == near.solution.iterations
    assert near.iterations <= POINT_MAX_ITERATIONS
    assert near.solution.half_step.velocity == pytest.approx(0.3, rel=1e-6)


def test_sweep_points_do_not_depend_on_the_wall_clock(monkeypatch):
    """A sweep point ends on its iteration budget, not on the wall clock.

    A clock racing 100 s per reading changes nothing (a wall-clock point budget would cut
    every point short). Each solve keeps its own safety net, ``max_solve_time``, here a day:
    a few hundred readings fit in it.
    """
    import spejbl_gait_planner.studies.sweep as sweep

    options = load_gait_options().with_solver(max_solve_time=86400.0)
    reference, _ = run_sweep(None, options, [0.3], workers=1)
    clock = {'now': 0.0}

    def racing() -> float:
        clock['now'] += 100.0
        return clock['now']

    monkeypatch.setattr(sweep.time, 'monotonic', racing)
    raced, _ = run_sweep(None, options, [0.3], workers=1)
    assert clock['now'] > 0.0  # the sweep did read this clock
    assert [p.feasible for p in raced] == [p.feasible for p in reference] == [True]
    assert raced[0].cost == reference[0].cost and raced[0].iterations == reference[0].iterations
