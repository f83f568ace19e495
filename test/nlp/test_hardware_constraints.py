"""Hardware constraint families: physics of their values, exact Jacobians, and that they bind."""

from __future__ import annotations

from dataclasses import replace

from helpers import spejbl
import numpy as np
import pinocchio as pin
import pytest
from spejbl_gait_planner.nlp.terms import ConstraintContext
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.nlp.evaluation import GridEvaluator, uniform_grid
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.nlp.constraints.hardware import (
    hardware_families, LandingAngularVelocity, LandingVerticalSpeed, PostImpactJointSpeed,
    TorsoAttitude)
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.options import ConstraintOptions, GaitOptions, load_gait_options
from spejbl_gait_planner.gait.parameters import GaitParameters, PARAMETER_COUNT
from spejbl_gait_planner.nlp.problem import build_problem
from spejbl_gait_planner.solve.solver import solve

SEEDS = (11, 12, 13)
STEP = 1e-6
HARDWARE = dict(max_landing_angular_velocity=2.0, max_landing_speed=0.3, max_torso_roll=0.2,
                max_torso_pitch=0.2, max_post_impact_joint_speed=5.0)
NAMES = ("landing_angular_velocity", "landing_vertical_speed", "torso_attitude",
         "post_impact_joint_speed")


def _options(**changes) -> GaitOptions:
    return GaitOptions(constraints=ConstraintOptions(**changes)).with_solver(gradient="exact")


def _candidate(seed: int) -> np.ndarray:
    x = initial_parameters(spejbl(), GaitOptions()).to_vector()
    x[:36] += np.random.default_rng(seed).normal(scale=0.03, size=36)
    return x


@pytest.mark.parametrize("seed", SEEDS)
def test_jacobians_match_central_differences(seed):
    """Each family's exact Jacobian equals central differences of its rows."""
    problem = build_problem(spejbl(), _options(**HARDWARE))
    x = _candidate(seed)
    problem.evaluate(x)
    _, jacobian, _ = problem.jacobians(x)
    slices = problem.family_slices()
    assert set(NAMES) <= set(slices)
    for name in NAMES:
        rows = slices[name]
        reference = np.empty((rows.stop - rows.start, PARAMETER_COUNT))
        for k in range(PARAMETER_COUNT):
            plus, minus = x.copy(), x.copy()
            plus[k] += STEP
            minus[k] -= STEP
            reference[:, k] = (problem.inequalities(plus)[rows]
                               - problem.inequalities(minus)[rows]) / (2 * STEP)
        error = np.linalg.norm(jacobian[rows] - reference) / np.linalg.norm(reference)
        assert error < 1e-6, (name, error)


@pytest.fixture(scope="module")
def candidate():
    """Evaluate a perturbed initial walk on a grid, in the verification's context."""
    robot = spejbl()
    step = build_half_step(robot, GaitParameters.from_vector(_candidate(12)), 0.58)
    ev = GridEvaluator(robot, 0.58, uniform_grid(0.58, 40)).evaluate(step)
    ctx = ConstraintContext(robot, ConstraintOptions(**HARDWARE), 0.7)
    return robot, step, ev, ctx


def test_landing_rows_are_the_sole_velocity_before_impact(candidate):
    """Corner descent speeds are the time derivative of the planned corner heights at Ts."""
    robot, step, ev, ctx = candidate
    times = np.array([0.58 - 2e-6, 0.58 - 1e-6, 0.58])
    dense = GridEvaluator(robot, 0.58, times).evaluate(step)
    # backward difference of second order of the corner heights at Ts
    rate = (3 * dense.swing_corners[2, :, 2] - 4 * dense.swing_corners[1, :, 2]
            + dense.swing_corners[0, :, 2]) / 2e-6
    family = LandingVerticalSpeed()
    assert family.values(ev, ctx) * 0.3 - 0.3 == pytest.approx(rate, abs=1e-5)
    sole = [frame_placements(robot, q, ["l_sole"])["l_sole"][:3, :3] for q in dense.q[1:]]
    omega_z = np.arctan2(sole[1][1, 0], sole[1][0, 0]) - np.arctan2(sole[0][1, 0],
                                                                    sole[0][0, 0])
    rows = LandingAngularVelocity().values(ev, ctx) * 2.0  # limit - omega, limit + omega
    assert 0.5 * (rows[5] - rows[2]) == pytest.approx(omega_z / 1e-6, abs=1e-3)


def test_torso_rows_are_the_pelvis_roll_and_pitch(candidate):
    """Roll and pitch from the batched kinematics equal the pelvis frame's angles."""
    robot, _, ev, ctx = candidate
    rows = TorsoAttitude().values(ev, ctx).reshape(4, -1) * 0.1
    roll, pitch = 0.5 * (rows[1] - rows[0]), 0.5 * (rows[3] - rows[2])
    for i in (0, 10, 25, 40):
        pelvis = frame_placements(robot, ev.q[i], ["pelvis"])["pelvis"]
        angles = pin.rpy.matrixToRpy(pelvis[:3, :3])
        assert (roll[i], pitch[i]) == pytest.approx(tuple(angles[:2]), abs=1e-12)
    # the initial pose fixes the pelvis roll to zero and its pitch to the pose's pitch
    assert roll[0] == pytest.approx(0.0, abs=1e-12)
    assert pitch[0] == pytest.approx(step_pitch(ev), abs=1e-12)


def step_pitch(ev) -> float:
    """Return the pose's pelvis pitch [rad]."""
    return ev.half_step.parameters.pose.pelvis_pitch


def test_post_impact_rows_and_margins(candidate):
    """|q_dot^+| rows, margins in rad/s, and the families enabled by their options."""
    _, step, ev, ctx = candidate
    family = PostImpactJointSpeed()
    assert family.margin(ev, ctx) == pytest.approx(5.0 - np.abs(step.impact.dq_after).max())
    assert [f.name for f in hardware_families(ConstraintOptions(**HARDWARE))] == list(NAMES)
    assert hardware_families(ConstraintOptions()) == []
    tight = replace(ctx, limit_scale=0.5)
    assert family.margin(ev, tight) == pytest.approx(2.5 - np.abs(step.impact.dq_after).max())


def test_options_reject_bad_hardware_bounds():
    """Bounds must be > 0 (or null), and roll and pitch go together."""
    with pytest.raises(ConfigError, match="max_landing_speed"):
        _options(max_landing_speed=0.0)
    with pytest.raises(ConfigError, match="max_torso"):
        _options(max_torso_roll=0.2)


@pytest.fixture(scope="module")
def nominal():
    """Solve the paper's problem (no hardware constraints)."""
    solution = solve(spejbl(), load_gait_options())
    assert solution.success
    return solution


@pytest.mark.slow
@pytest.mark.parametrize("changes, family", [
    (dict(max_torso_roll=0.3, max_torso_pitch=0.3), "torso_attitude"),
    (dict(max_landing_speed=0.5), "landing_vertical_speed"),
    (dict(max_landing_angular_velocity=3.0), "landing_angular_velocity"),
    (dict(max_post_impact_joint_speed=6.5), "post_impact_joint_speed"),
])
def test_each_family_binds_where_the_paper_gait_violates_it(nominal, changes, family):
    """The paper's optimum violates the bound; the constrained optimum meets it exactly."""
    base = load_gait_options()
    options = replace(base, constraints=replace(base.constraints, **changes))
    robot = spejbl()
    check = build_problem(robot, options)
    check.evaluate(nominal.x)
    assert dict(check.violations(nominal.x)).get(family, 0.0) > 0.05
    solution = solve(robot, options, x0=nominal.x)
    assert solution.success
    margin = solution.report.margins[family]
    assert 0.0 <= margin < 0.03 * max(changes.values())  # active (up to the 0.99 tightening)
    assert solution.report.cost > nominal.report.cost


def test_profiles():
    """gait.yaml is the paper's problem; gait_robot.yaml only adds hardware terms to it."""
    from spejbl_gait_planner.resources import config_file

    paper = load_gait_options()
    robot = load_gait_options(config_file("gait_robot.yaml"))
    assert hardware_families(paper.constraints) == []
    assert [f.name for f in hardware_families(robot.constraints)] == list(NAMES)
    assert robot.constraints.max_torso_roll <= np.radians(10.0)
    assert robot.constraints.max_torso_pitch <= np.radians(10.0)
    hardware_free = replace(robot.constraints, clearance_height=paper.constraints.clearance_height,
                            **{name: None for name in HARDWARE})
    assert replace(robot, constraints=hardware_free) == paper


def test_local_world_aligned_velocity_derivatives_of_pinocchio():
    """Why the landing families differentiate LOCAL velocities and rotate them (pin 4.1).

    ``getFrameVelocityDerivatives(..., LOCAL_WORLD_ALIGNED)`` is not the derivative of
    ``getFrameVelocity(..., LOCAL_WORLD_ALIGNED)`` in its linear part: it leaves out the
    turning of the frame, w_k x v_world. R d v_local / dq_k + w_k x v_world (the families'
    formula) is that derivative. Should this test fail on the linear part, Pinocchio's LWA
    derivatives have become usable and the workaround in ``_velocity_jacobians`` can go.
    """
    import pinocchio as pin

    robot = spejbl()
    model, data = robot.model, robot.model.createData()
    frame = robot.frame_ids["l_sole"]
    rng = np.random.default_rng(1)
    configuration = robot.pin_configuration(rng.normal(scale=0.3, size=12))
    velocity = np.concatenate([np.zeros(6), rng.normal(size=12)])

    def world_velocity(q):
        pin.forwardKinematics(model, data, q, velocity)
        pin.updateFramePlacements(model, data)
        return pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).vector.copy()

    reference = np.empty((6, 12))
    for k in range(12):
        shift = np.zeros(model.nv)
        shift[6 + k] = STEP
        reference[:, k] = (world_velocity(pin.integrate(model, configuration, shift))
                           - world_velocity(pin.integrate(model, configuration, -shift))
                           ) / (2 * STEP)
    world = world_velocity(configuration)
    pin.computeForwardKinematicsDerivatives(model, data, configuration, velocity,
                                            np.zeros(model.nv))
    pin.computeJointJacobians(model, data, configuration)
    pin.updateFramePlacements(model, data)
    aligned = pin.getFrameVelocityDerivatives(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[0]
    local = pin.getFrameVelocityDerivatives(model, data, frame, pin.LOCAL)[0][:, 6:]
    rotation = data.oMf[frame].rotation
    omega = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[3:, 6:]
    ours = np.vstack([rotation @ local[:3] + np.cross(omega.T, world[:3]).T,
                      rotation @ local[3:] + np.cross(omega.T, world[3:]).T])
    scale = np.abs(reference).max()
    assert np.abs(ours - reference).max() < 1e-7 * scale
    assert np.abs(aligned[3:, 6:] - reference[3:]).max() < 1e-7 * scale   # angular: fine
    assert np.abs(aligned[:3, 6:] - reference[:3]).max() > 1e-2 * scale   # linear: not
