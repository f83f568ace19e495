"""Each constraint family accepts a satisfying case and catches a violating one."""

from dataclasses import replace

import numpy as np
import pytest

from spejbl_gait_planner.nlp.constraints.contact import (CenterOfPressure, StanceFriction,
                                                         StanceUnilateral)
from spejbl_gait_planner.nlp.constraints.geometry import (DoubleSupportFootGap, ForwardProgress,
                                                          LegCollision, SwingClearance)
from spejbl_gait_planner.nlp.constraints.hip_ankle import HipAnkleDistance
from spejbl_gait_planner.nlp.constraints.impact import ImpactFriction, ImpactUnilateral, LiftOff
from spejbl_gait_planner.nlp.constraints.limits import (JointPositionLimits, TorqueLimits,
                                                        VelocityLimits)
from spejbl_gait_planner.nlp.terms import ConstraintContext
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.nlp.costs.criterion import criterion
from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.nlp.evaluation import GridEvaluator, uniform_grid
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.options import ConstraintOptions, GaitOptions

from helpers import spejbl

LOOSE = ConstraintOptions(cop_margin=0.0, clearance_height=0.0, double_support_foot_gap=0.0,
                          swing_foot_gap=-1.0, leg_gap=-1.0, max_hip_ankle_distance=1.0,
                          min_normal_force=-1e6, min_normal_impulse=-1e6,
                          min_forward_step=-1.0, lift_off_velocity=-1e6)


@pytest.fixture(scope="module")
def evaluation():
    robot = spejbl()
    options = GaitOptions()
    step = build_half_step(robot, initial_parameters(robot, options), options.step_duration)
    return GridEvaluator(robot, step.duration, uniform_grid(step.duration, 30)).evaluate(step)


def _context(robot=None, friction=0.7, **changes):
    return ConstraintContext(robot or spejbl(), replace(LOOSE, **changes), friction)


def _violated(family, ev, ctx):
    values = family.values(ev, ctx)
    return values.min() < 0 and family.margin(ev, ctx) < 0


def _satisfied(family, ev, ctx):
    return family.values(ev, ctx).min() >= 0 and family.margin(ev, ctx) >= 0


def _robot_with(**joint_changes):
    config = load_robot_config()
    joints = {kind: replace(limits, **joint_changes) for kind, limits in config.joints.items()}
    return build_robot_model(replace(config, joints=joints))


def test_torque_limits(evaluation):
    family = TorqueLimits()
    big = _robot_with(torque_limit=1e3)
    assert _satisfied(family, evaluation, _context(big))
    assert _violated(family, evaluation, _context(_robot_with(torque_limit=1e-3)))
    # the rows are exactly (limit -/+ tau) / limit
    values = family.values(evaluation, _context(big)).reshape(2, -1, 12)
    assert np.allclose(values[0], 1 - evaluation.torque / 1e3)


def test_velocity_limits_include_the_post_impact_velocity(evaluation):
    family = VelocityLimits()
    assert _satisfied(family, evaluation, _context(_robot_with(velocity_limit=1e3)))
    peak = max(np.abs(evaluation.dq).max(), np.abs(evaluation.half_step.impact.dq_after).max())
    just_below = _robot_with(velocity_limit=0.999 * peak)
    assert _violated(family, evaluation, _context(just_below))


def test_joint_position_limits(evaluation):
    family = JointPositionLimits()
    assert _satisfied(family, evaluation, _context(_robot_with(lower=-3.0, upper=3.0)))
    narrow = _robot_with(lower=-0.01, upper=0.01)
    assert _violated(family, evaluation, _context(narrow))


@pytest.mark.parametrize("family, satisfied, violated", [
    (HipAnkleDistance(), {"max_hip_ankle_distance": 0.24},
     {"max_hip_ankle_distance": 0.15}),
    (DoubleSupportFootGap(), {"double_support_foot_gap": 0.06},
     {"double_support_foot_gap": 0.2}),
    (LegCollision(), {"swing_foot_gap": 0.0, "leg_gap": 0.0},
     {"swing_foot_gap": 0.0, "leg_gap": 0.3}),
    (SwingClearance(), {"clearance_height": 0.0}, {"clearance_height": 0.5}),
    (StanceUnilateral(), {"min_normal_force": 0.0}, {"min_normal_force": 1e3}),
    (ImpactUnilateral(), {"min_normal_impulse": -1.0}, {"min_normal_impulse": 1e3}),
    (LiftOff(), {"lift_off_velocity": -1e3}, {"lift_off_velocity": 1e3}),
    (ForwardProgress(), {"min_forward_step": 0.0}, {"min_forward_step": 1.0}),
])
def test_geometric_and_contact_families(evaluation, family, satisfied, violated):
    assert _satisfied(family, evaluation, _context(**satisfied)), family.name
    assert _violated(family, evaluation, _context(**violated)), family.name


def test_friction_cone_rows_match_the_cone(evaluation):
    family = StanceFriction()
    force = evaluation.wrench[:, :3]
    ratio = np.hypot(force[:, 0], force[:, 1]) / force[:, 2]
    values = family.values(evaluation, _context(friction=float(np.median(ratio))))
    assert np.array_equal(values >= -1e-12, ratio <= np.median(ratio) + 1e-12)
    assert _violated(family, evaluation, _context(friction=1e-4))


def test_impact_friction_uses_the_impulse_cone(evaluation):
    family = ImpactFriction()
    impulse = evaluation.half_step.impact.impulse
    ratio = np.hypot(impulse[0], impulse[1]) / impulse[2]
    assert _satisfied(family, evaluation, _context(friction=1.01 * ratio))
    assert _violated(family, evaluation, _context(friction=0.99 * ratio))


def test_cop_rows_agree_with_the_cop_position(evaluation):
    """Rows >= 0 exactly when the CoP lies in the sole shrunk by the margin."""
    family = CenterOfPressure()
    robot = spejbl()
    rng = np.random.default_rng(50)
    ev = evaluation
    original = ev.wrench.copy()
    try:
        for _ in range(20):
            wrench = original.copy()
            wrench[:, 3:5] += rng.normal(scale=1.0, size=(wrench.shape[0], 2))
            ev.wrench = wrench
            margin = 0.004
            values = family.values(ev, _context(cop_margin=margin)).reshape(4, -1)
            cop = center_of_pressure(wrench[:, :3], wrench[:, 3:])
            inside = ((cop[:, 0] >= -robot.config.foot_length + margin)
                      & (cop[:, 0] <= -margin)
                      & (np.abs(cop[:, 1]) <= 0.5 * robot.config.foot_width - margin))
            assert np.array_equal(values.min(axis=0) >= 0, inside)
    finally:
        ev.wrench = original


def test_criterion_is_torque_integral_over_step_length(evaluation):
    squared = np.sum(evaluation.torque**2, axis=1)
    expected = np.trapezoid(squared, evaluation.times) / evaluation.half_step.step_length
    assert criterion(evaluation) == pytest.approx(expected, rel=1e-12)
