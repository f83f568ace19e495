"""The landing impact with both soles staying down, against Pinocchio's impulse dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from double_support_helpers import landing, standing
from helpers import pinocchio_both_soles, spejbl
from spejbl_gait_planner.robot.double_support import closure_jacobian
from spejbl_gait_planner.robot.double_support_impact import (double_support_impact,
                                                             IMPACT_DURATION, ImpactError,
                                                             impulse_margins)
from spejbl_gait_planner.robot.dynamics import inverse_dynamics


def pinocchio_impact(q: np.ndarray, dq: np.ndarray):
    """Pinocchio's impulse dynamics with 6-D constraints on both soles, the base free."""
    return pinocchio_both_soles(spejbl(), q, dq)


@pytest.mark.parametrize("seed", range(4))
def test_impulses_and_post_impact_velocity_match_pinocchio(seed: int) -> None:
    q, dq, _ = landing(seed)
    result = double_support_impact(spejbl(), q, dq)
    velocity, (right, left) = pinocchio_impact(q, dq)
    np.testing.assert_allclose(velocity[:6], 0.0, atol=1e-12)  # the right foot stays put
    np.testing.assert_allclose(result.dq_after, velocity[6:], atol=1e-10)
    np.testing.assert_allclose(result.right_impulse, right, atol=1e-10)
    np.testing.assert_allclose(result.left_impulse, left, atol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_after_the_impact_both_soles_are_at_rest_and_energy_is_lost(seed: int) -> None:
    robot = spejbl()
    q, dq, _ = landing(seed)
    result = double_support_impact(robot, q, dq)
    twists = closure_jacobian(robot, q) @ result.dq_after
    np.testing.assert_allclose(twists[6:], 0.0, atol=1e-12)  # left sole still
    assert np.abs(twists[:3]).max() > 1e-3  # the pelvis still moves
    assert result.kinetic_energy_after < result.kinetic_energy_before
    # the landing foot is pushed up, and its impulse mostly stops that foot
    assert result.left_impulse[2] > 0.0
    assert abs(result.right_impulse[2]) < 1e-2 * result.left_impulse[2]


def test_margins_are_the_cone_unilateral_and_cop_of_each_impulse() -> None:
    robot = spejbl()
    q, dq, ddq = landing(0)
    result = double_support_impact(robot, q, dq, cop_margin=0.005, ddq_before=ddq)
    stance = inverse_dynamics(robot, q, dq, ddq)
    preload = IMPACT_DURATION * np.concatenate([stance.force, stance.moment])
    np.testing.assert_allclose(result.right_preload, preload, atol=1e-15)
    mu, length, width = robot.config.friction_coefficient, 0.17, 0.11
    for foot, impulse in (("right", result.right_impulse + preload),
                          ("left", result.left_impulse)):
        assert result.margins[f"{foot} impulse friction"] == pytest.approx(
            mu * impulse[2] - math.hypot(impulse[0], impulse[1]), abs=1e-15)
        assert result.margins[f"{foot} impulse unilateral"] == pytest.approx(impulse[2])
        cop = np.array([-impulse[4], impulse[3]]) / impulse[2]
        inside = min(cop[0] + length, -cop[0], 0.5 * width - abs(cop[1])) - 0.005
        assert result.margins[f"{foot} impulse CoP"] == pytest.approx(inside, abs=1e-12)
    # with the stance foot's pre-load (balanced, CoP at the centre) the landing is admissible
    assert result.feasible and result.check() is result
    assert result.margins["right impulse CoP"] == pytest.approx(0.5 * width - 0.005, abs=2e-3)


def test_an_inadmissible_impulse_names_the_foot_and_constraint() -> None:
    q, dq, ddq = landing(2)
    slippery = double_support_impact(spejbl(), q, dq, friction=0.01, ddq_before=ddq)
    assert not slippery.feasible
    with pytest.raises(ImpactError, match=r"phase 'impact': (left|right) impulse friction "
                       r"violated by"):
        slippery.check()
    margins = impulse_margins(np.array([0.0, 0.0, -0.01, 0.0, 0.0, 0.0]), 0.7, 0.17, 0.11)
    assert margins["impulse unilateral"] == -0.01 and margins["impulse CoP"] == -math.inf


def test_a_sole_that_does_not_land_flat_is_refused() -> None:
    robot = spejbl()
    q = standing().q.copy()
    q[11] += 0.05  # left ankle roll: the sole tilts
    with pytest.raises(ValueError, match="land flat"):
        double_support_impact(robot, q, np.zeros(12))
    with pytest.raises(ValueError, match="dq_before"):
        double_support_impact(robot, standing().q, np.zeros(11))
