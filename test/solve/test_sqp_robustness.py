"""Our SQP against SLSQP on a seeded set of requests (velocity, Ts or Ts bounds, mu).

Wherever SLSQP finds a verified feasible gait, the SQP does too, with J no worse than
SLSQP's by more than 1e-3 relative; every gait the SQP reports feasible (in particular any
that SLSQP does not find; on this seed there is none) passes the dense verification again,
rebuilt from its variables alone. Both run on the packaged 40-interval grid (on coarser grids
both miss the clearance between samples at the verification); the limits are iterations,
not wall time, so that the outcome does not depend on the machine's load. The 28 solves run
in two worker processes (spawned, one BLAS thread each, as the sweeps run them): about
a minute on an idle machine with two cores (SLSQP takes most of it).
"""

from concurrent.futures import ProcessPoolExecutor
import multiprocessing

import numpy as np
import pytest

from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.nlp.parametrisation import half_step_of
from spejbl_gait_planner.solve.solver import solve
from spejbl_gait_planner.solve.verification import verify

from helpers import spejbl

#: The first 14 requests of the seed (velocity free in 3, Ts bounds in 3): the 20 of
#: docs/performance.md take 40 % more of the suite's time for the same kinds of request.
REQUESTS = 14
SEED = 2026
RELATIVE_COST_SLACK = 1e-3
#: The same iteration limit for both (SLSQP needs 105-200 on these requests, our SQP 64-109).
MAX_ITERATIONS = 300
#: Worker processes of the fixture (the results do not depend on it: one BLAS thread each).
WORKERS = 2


def _requests():
    """Seeded requests: (target velocity or None, Ts [s] or Ts bounds, mu)."""
    rng = np.random.default_rng(SEED)
    requests = []
    for k in range(REQUESTS):
        velocity = None if k % 5 == 0 else round(float(rng.uniform(0.15, 0.5)), 3)
        duration = round(float(rng.uniform(0.45, 0.7)), 3)
        if k % 4 == 3:  # Ts free: bounds around the drawn value
            duration = (round(duration - 0.15, 3), round(duration + 0.1, 3))
        friction = round(float(rng.uniform(0.5, 1.0)), 3)
        requests.append((velocity, duration, friction))
    return requests


def _solve(request, method):
    velocity, duration, friction = request
    options = load_gait_options().with_overrides(
        target_velocity=velocity, friction_coefficient=friction)
    if isinstance(duration, tuple):
        options = options.with_step_duration_bounds(duration)
    else:
        options = options.with_overrides(step_duration=duration)
    options = options.with_solver(method=method, max_iterations=MAX_ITERATIONS,
                                  max_solve_time=600.0)
    return solve(spejbl(), options, raise_on_failure=False)


def _solve_both(request):
    """Return (request, our solution, SLSQP's solution): one job of a worker process."""
    return request, _solve(request, "sqp"), _solve(request, "slsqp")


@pytest.fixture(scope="module")
def outcomes():
    with ProcessPoolExecutor(max_workers=WORKERS,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_solve_both, _requests()))


@pytest.mark.slow
def test_sqp_is_feasible_wherever_slsqp_is_and_as_good(outcomes):
    worse = []
    for request, ours, reference in outcomes:
        if reference.success:
            if not ours.success or ours.report.cost > reference.report.cost * (
                    1 + RELATIVE_COST_SLACK):
                worse.append((request, ours.success, ours.report.cost, reference.report.cost,
                              ours.solver_message))
    assert not worse, worse
    assert sum(ours.success for _, ours, _ in outcomes) >= REQUESTS // 2
    assert sum(reference.success for _, _, reference in outcomes) >= REQUESTS // 2
    assert any(isinstance(request[1], tuple) and ours.success
               for request, ours, _ in outcomes)  # Ts bounds are among the requests


@pytest.mark.slow
def test_every_sqp_gait_passes_an_independent_dense_verification(outcomes):
    """The SQP's successes (those SLSQP does not find among them) are verified again here.

    The half step is rebuilt from the returned variables alone and checked with the default
    terms at the true limits, independently of the solve's own report.
    """
    robot = spejbl()
    ours_feasible = [(request, ours) for request, ours, _ in outcomes if ours.success]
    assert ours_feasible
    for request, ours in ours_feasible:
        step = half_step_of(robot, ours.options, ours.x)
        report = verify(robot, step, ours.options, ours.friction)
        assert report.feasible and not report.violations, (request, report.violations)
        if ours.options.target_velocity is not None:
            assert step.velocity == pytest.approx(ours.options.target_velocity, rel=1e-4)
