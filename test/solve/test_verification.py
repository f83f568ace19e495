"""The dense verification's verdict has one stated tolerance, reported everywhere.

Issue 19 section 4: a gait whose friction margin was -3.45e-7 N (mu = 0.4) was reported
"verified feasible" with nothing saying that a negative margin passes. The verdict is on
the scaled rows (within ``terms.INEQUALITY_TOLERANCE`` of their bounds); the report, its
verdict text and summary.json state the tolerance in each family's unit.
"""

import numpy as np
import pytest

from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.nlp.constraints.contact import StanceFriction
from spejbl_gait_planner.nlp.evaluation import dense_grid, GridEvaluator
from spejbl_gait_planner.nlp.terms import EQUALITY_TOLERANCE, INEQUALITY_TOLERANCE
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.solve.verification import verify
from spejbl_gait_planner.walk.results import summary

from helpers import spejbl

#: The friction margin of issue 19 [N].
ISSUE_MARGIN = -3.45e-7


@pytest.fixture(scope="module")
def step():
    robot = spejbl()
    options = GaitOptions()
    parameters = initial_parameters(robot, options)
    return robot, options, build_half_step(robot, parameters, options.step_duration)


def _friction_for_margin(robot, options, half_step, margin):
    """Return mu whose smallest stance friction margin on the dense grid is ``margin`` [N]."""
    times = dense_grid(half_step.duration, options.verification_rate)
    wrench = GridEvaluator(robot, half_step.duration, times).evaluate(half_step).wrench
    tangential = np.hypot(wrench[:, 0], wrench[:, 1])
    low, high = 0.0, 10.0   # min(mu f_z - f_t) grows with mu (f_z > 0 here)
    for _ in range(200):
        mu = 0.5 * (low + high)
        if (mu * wrench[:, 2] - tangential).min() < margin:
            low = mu
        else:
            high = mu
    return high


def test_a_negative_margin_within_the_tolerance_passes_and_says_so(step):
    robot, options, half_step = step
    mu = _friction_for_margin(robot, options, half_step, ISSUE_MARGIN)
    report = verify(robot, half_step, options, mu, [StanceFriction()])
    margin = report.margins["friction"]
    assert margin == pytest.approx(ISSUE_MARGIN, abs=1e-9) and margin < 0.0
    assert report.tolerances["friction"] == pytest.approx(INEQUALITY_TOLERANCE * robot.weight)
    assert report.feasible and margin >= -report.tolerances["friction"]
    assert report.within_tolerance() == {"friction": margin}
    assert "within the verification tolerance" in report.verdict()
    assert "friction" in report.verdict()


def test_a_margin_beyond_the_tolerance_fails(step):
    robot, options, half_step = step
    beyond = -1.5 * INEQUALITY_TOLERANCE * robot.weight
    mu = _friction_for_margin(robot, options, half_step, beyond)
    report = verify(robot, half_step, options, mu, [StanceFriction()])
    assert report.margins["friction"] < -report.tolerances["friction"]
    assert not report.feasible and report.violations[0][0] == "friction"
    assert report.verdict().startswith("VIOLATED")


def test_summary_states_the_verification_tolerance(step):
    robot, options, half_step = step
    parameters = initial_parameters(robot, options)
    report = verify(robot, half_step, options, robot.config.friction_coefficient)
    solution = GaitSolution(robot=robot, options=options,
                            friction=robot.config.friction_coefficient,
                            x=parameters.to_vector(), half_step=half_step, report=report,
                            iterations=0, solve_time=0.0, converged=False,
                            solver_message="initial guess, not solved")
    block = summary(solution)["verification"]
    assert block["rate_hz"] == options.verification_rate
    assert block["row_tolerance"] == {"inequality": INEQUALITY_TOLERANCE,
                                      "equality": EQUALITY_TOLERANCE}
    assert set(block["margin_tolerances"]) == set(report.margins)
    assert block["margin_tolerances"]["friction"] == pytest.approx(
        INEQUALITY_TOLERANCE * robot.weight)
    assert block["verdict"] == report.verdict()
    for name, margin in block["negative_margins_within_tolerance"].items():
        assert -block["margin_tolerances"][name] <= margin < 0.0
