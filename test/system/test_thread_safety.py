"""The core is thread-safe: one RobotModel serves concurrent plans with identical results."""

import sys
import threading

import numpy as np
import pytest

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.dynamics import mass_matrix_newton_euler
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import plan, PlanRequest

#: Two different requests, short solves (the identity of the results is what is tested).
REQUESTS = (PlanRequest(step_duration=0.58, max_iterations=12),
            PlanRequest(step_duration=0.5, max_iterations=12))


def _run_concurrently(target, arguments) -> None:
    """Run ``target(argument)`` for each argument in its own thread, switching often."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible
    try:
        threads = [threading.Thread(target=target, args=(argument,))
                   for argument in arguments]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)


@pytest.fixture(scope="module")
def robot():
    return build_robot_model(load_robot_config())


def _signature(outcome):
    solution = outcome.solution
    assert solution is not None, outcome.message
    return (solution.x.copy(), solution.report.cost, solution.iterations,
            solution.report.evaluation.torque.copy())


def test_two_threads_plan_like_serial(robot):
    """Two plan() calls in two threads of one process equal the serial calls bit for bit."""
    options = load_gait_options()
    serial = [_signature(plan(robot, request, options)) for request in REQUESTS]
    results: dict[int, tuple] = {}
    errors: list[BaseException] = []

    def run(index: int) -> None:
        try:
            results[index] = _signature(plan(robot, REQUESTS[index], options))
        except BaseException as error:  # reported by the main thread
            errors.append(error)

    _run_concurrently(run, range(len(REQUESTS)))
    assert not errors, errors
    assert not np.array_equal(serial[0][0], serial[1][0])  # the two requests differ
    for index, expected in enumerate(serial):
        got = results[index]
        assert np.array_equal(got[0], expected[0])
        assert got[1] == expected[1] and got[2] == expected[2]
        assert np.array_equal(got[3], expected[3])


def test_mass_matrix_leaves_the_model_unchanged(robot):
    """D_s is computed without switching the shared model's gravity off."""
    gravity = robot.model.gravity.vector.copy()
    rng = np.random.default_rng(3)
    inertia, gravity_torque = mass_matrix_newton_euler(robot, rng.uniform(-0.5, 0.5, 12))
    assert np.array_equal(robot.model.gravity.vector, gravity)
    assert np.allclose(inertia, inertia.T, atol=1e-12)
    assert np.abs(gravity_torque).max() > 0.1
    assert not hasattr(robot, "data")


def test_impact_and_kinematics_under_thread_contention(robot):
    """Four threads share the model; each call equals its serial result (no shared Data)."""
    from spejbl_gait_planner.robot.dynamics import impact
    from spejbl_gait_planner.robot.kinematics import frame_placements

    rng = np.random.default_rng(1)
    cases = [(rng.uniform(-0.4, 0.4, 12), rng.uniform(-3.0, 3.0, 12)) for _ in range(1000)]

    def work(index):
        q, dq = cases[index]
        result = impact(robot, q, dq)
        return (result.dq_after, result.impulse,
                frame_placements(robot, q, ["l_sole", "pelvis"])["l_sole"])

    serial = [work(index) for index in range(len(cases))]
    mismatches = []

    def run(first):
        for index in range(first, len(cases), 4):
            if not all(np.array_equal(a, b) for a, b in zip(work(index), serial[index])):
                mismatches.append(index)

    _run_concurrently(run, range(4))
    assert mismatches == []
