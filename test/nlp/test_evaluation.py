"""The grid pass (evaluation.py) against Pinocchio one sample at a time.

The batched RNEA, the signed-permutation wrench, the joint-major kinematics chain and the
tracked points must equal what ``pin.rnea`` and ``pin.forwardKinematics`` give per sample.
"""

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.nlp.evaluation import (GridEvaluator, TRACKED_POINTS,
                                                trapezoid_weights, uniform_grid)
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.gait.parameters import GaitParameters

from helpers import spejbl

DURATION = 0.58


def _half_step(robot, seed):
    base = initial_parameters(robot, GaitOptions()).to_vector()
    noise = np.random.default_rng(seed).normal(scale=0.05, size=base.size)
    noise[35:] = 0.0  # keep the double-support pose reachable
    return build_half_step(robot, GaitParameters.from_vector(base + noise), DURATION)


@pytest.mark.parametrize("seed", [3, 4])
def test_grid_pass_equals_pinocchio_sample_by_sample(seed):
    robot = spejbl()
    step = _half_step(robot, seed)
    times = uniform_grid(DURATION, 20, 2)
    ev = GridEvaluator(robot, DURATION, times).evaluate(step)
    model, data = robot.model, robot.model.createData()
    q, dq, ddq = step.sample(times)
    for n in range(times.size):
        configuration = robot.pin_configuration(q[n])
        generalized = pin.rnea(model, data, configuration, np.r_[np.zeros(6), dq[n]],
                               np.r_[np.zeros(6), ddq[n]])
        np.testing.assert_allclose(ev.torque[n], generalized[6:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(ev.wrench[n, :3], R_REP_FROM_PAPER @ generalized[:3],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(ev.wrench[n, 3:], R_REP_FROM_PAPER @ generalized[3:6],
                                   rtol=0, atol=1e-12)
        pin.forwardKinematics(model, data, configuration)
        pin.updateFramePlacements(model, data)
        for k in range(12):
            np.testing.assert_allclose(ev.joint_placements[n, k],
                                       data.oMi[k + 2].homogeneous[:3], rtol=0, atol=1e-12)
        for name in TRACKED_POINTS:
            np.testing.assert_allclose(ev.points[name][n],
                                       data.oMf[robot.frame_ids[name]].translation,
                                       rtol=0, atol=1e-12)


def test_evaluations_own_their_arrays_and_carry_the_grid_weights():
    robot = spejbl()
    times = uniform_grid(DURATION, 10)
    evaluator = GridEvaluator(robot, DURATION, times)
    first = evaluator.evaluate(_half_step(robot, 5))
    kept = {name: getattr(first, name).copy()
            for name in ("q", "torque", "wrench", "joint_placements", "all_points")}
    evaluator.evaluate(_half_step(robot, 6))
    for name, values in kept.items():
        np.testing.assert_array_equal(getattr(first, name), values, err_msg=name)
    np.testing.assert_array_equal(first.weights, trapezoid_weights(times))
    assert first.weights.sum() == pytest.approx(DURATION, rel=1e-12)
