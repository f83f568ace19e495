"""Double support: torques and both feet's wrenches, checked against Pinocchio and physics."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest
from helpers import pinocchio_both_soles, spejbl
from scipy.optimize import linprog, minimize
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import (closed_chain_rates, closed_chain_state,
                                                      closure_jacobian,
                                                      contact_rule, ContactRule,
                                                      double_support_dynamics,
                                                      DoubleSupportError, wrench_cone_rows)
from spejbl_gait_planner.robot.dynamics import inverse_dynamics
from spejbl_gait_planner.robot.frames import homogeneous
from spejbl_gait_planner.robot.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.robot.standing import standing_pose

RULE = ContactRule(friction=0.7, cop_margin=0.005)


@functools.lru_cache(maxsize=1)
def standing():
    """Stand side by side as the nominal cycle does (feet 0.116 m apart)."""
    return standing_pose(spejbl(), 0.116, 0.238, 0.15)


def random_samples(count: int, seed: int, scale: float = 1.0):
    """Closed-chain samples (q, dq, ddq) around the standing pose: pelvis moved, soles fixed."""
    rng = np.random.default_rng(seed)
    base = standing().pose.pelvis_pose()
    samples = []
    for _ in range(count):
        yaw, pitch, roll = rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1), rng.uniform(
            -0.05, 0.05)
        rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)  # Rz(yaw) Ry(pitch) Rx(roll)
        pelvis = homogeneous(base[:3, :3] @ rotation,
                             base[:3, 3] + rng.uniform([-0.02, -0.03, -0.02], [0.02, 0.03, 0.0]))
        twist = scale * rng.uniform(-1, 1, 6) * [0.2, 0.2, 0.1, 0.5, 0.5, 0.5]
        acceleration = scale * rng.uniform(-1, 1, 6) * [1.0, 1.0, 1.0, 5.0, 5.0, 5.0]
        samples.append(closed_chain_state(spejbl(), pelvis, standing().left_sole, twist,
                                          acceleration))
    return tuple(np.array(values) for values in zip(*samples))


def _constraint_dynamics(q, dq, tau):
    """Pinocchio's forward dynamics with 6-D contacts on both soles: (ddq (18,), wrenches)."""
    return pinocchio_both_soles(spejbl(), q, dq, tau)


def test_forward_contact_dynamics_gives_back_ddq_and_both_wrenches() -> None:
    q, dq, ddq = random_samples(12, seed=3)
    result = double_support_dynamics(spejbl(), q, dq, ddq, RULE)
    assert result.feasible.all()
    for i in range(q.shape[0]):
        acceleration, (right, left) = _constraint_dynamics(q[i], dq[i], result.torque[i])
        np.testing.assert_allclose(acceleration[:6], 0.0, atol=1e-8)  # the base stays put
        np.testing.assert_allclose(acceleration[6:], ddq[i], atol=1e-8)
        np.testing.assert_allclose(right, result.right_wrench[i], atol=1e-8)
        np.testing.assert_allclose(left, result.left_wrench[i], atol=1e-8)


def _world_wrench_at(robot, q, wrenches, point):
    """Sum of sole wrenches as (force, moment about ``point``) in r_sole axes."""
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
    force, moment = np.zeros(3), np.zeros(3)
    for name, wrench in zip(('r_sole', 'l_sole'), wrenches):
        placement = data.oMf[robot.frame_ids[name]]
        f, m = placement.rotation @ wrench[:3], placement.rotation @ wrench[3:]
        force += f
        moment += m + np.cross(placement.translation - point, f)
    return force, moment


def test_both_wrenches_balance_the_momentum_rate_and_gravity() -> None:
    robot = spejbl()
    q, dq, ddq = random_samples(8, seed=5)
    result = double_support_dynamics(robot, q, dq, ddq, RULE)
    gravity = np.array([0.0, 0.0, -robot.config.gravity]) * robot.total_mass
    for i in range(q.shape[0]):
        data = robot.new_data()
        configuration = robot.pin_configuration(q[i])
        rate = pin.computeCentroidalMomentumTimeVariation(
            robot.model, data, configuration, np.concatenate([np.zeros(6), dq[i]]),
            np.concatenate([np.zeros(6), ddq[i]])).vector.copy()
        force, moment = _world_wrench_at(robot, q[i], (result.right_wrench[i],
                                                       result.left_wrench[i]), data.com[0])
        np.testing.assert_allclose(force, rate[:3] - gravity, atol=1e-9)
        np.testing.assert_allclose(moment, rate[3:], atol=1e-9)


def test_standing_still_the_feet_carry_the_weight_under_the_com() -> None:
    robot, pose = spejbl(), standing()
    zero = np.zeros(12)
    result = double_support_dynamics(robot, pose.q, zero, zero, RULE)
    assert result.feasible[0] and result.margin[0] > 0.0
    assert result.normal_forces.sum() == pytest.approx(robot.weight, rel=1e-12)
    force, moment = _world_wrench_at(robot, pose.q, (result.right_wrench[0],
                                                     result.left_wrench[0]), np.zeros(3))
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-9)
    cop = np.array([-moment[1], moment[0]]) / force[2]
    np.testing.assert_allclose(cop, pose.com[:2], atol=1e-12)
    # the pose is its own mirror image: so is the split (E maps the torques to themselves)
    np.testing.assert_allclose(result.normal_forces[0, 0], result.normal_forces[0, 1],
                               rtol=1e-9)
    np.testing.assert_allclose(robot.exchange @ result.torque[0], result.torque[0], atol=1e-9)


def test_closure_jacobian_matches_finite_differences() -> None:
    robot = spejbl()
    rng = np.random.default_rng(11)
    q = random_samples(3, seed=7)[0]
    h = 1e-6
    for configuration in q:
        jacobian = closure_jacobian(robot, configuration)
        for _ in range(3):
            direction = rng.normal(size=12)
            columns = []
            for name in ('pelvis', 'l_sole'):
                def pose(x, name=name):
                    data = robot.new_data()
                    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(x))
                    return data.oMf[robot.frame_ids[name]]
                base = pose(configuration)
                plus = pin.log6(base.actInv(pose(configuration + h * direction))).vector
                minus = pin.log6(base.actInv(pose(configuration - h * direction))).vector
                columns.append((plus - minus) / (2 * h))
            np.testing.assert_allclose(jacobian @ direction, np.concatenate(columns),
                                       atol=1e-7)


def test_closed_chain_velocities_and_accelerations_match_finite_differences() -> None:
    """A pelvis path p(t), R_y(theta(t)) R_x(phi(t)); its IK differentiated numerically."""
    robot, pose = spejbl(), standing()
    start = pose.pose.pelvis_pose()

    def state(t):
        p = start[:3, 3] + np.array([0.02 * t + 0.1 * t ** 2, -0.03 * t ** 2, 0.01 * t ** 3])
        dp = np.array([0.02 + 0.2 * t, -0.06 * t, 0.03 * t ** 2])
        ddp = np.array([0.2, -0.06, 0.06 * t])
        angle, rate, rate_dot = 0.15 + 0.3 * t ** 2, 0.6 * t, 0.6
        rotation = pin.rpy.rpyToMatrix(0.0, angle, 0.0)
        omega = np.array([0.0, rate, 0.0])  # about the fixed y axis: body = world rate
        v_local = rotation.T @ dp
        a_local = rotation.T @ ddp - np.cross(omega, v_local)
        return (homogeneous(rotation, p), np.concatenate([v_local, omega]),
                np.concatenate([a_local, [0.0, rate_dot, 0.0]]))

    def joints(t):
        pelvis, twist, acceleration = state(t)
        return closed_chain_state(robot, pelvis, pose.left_sole, twist, acceleration)

    h = 1e-5
    for t in (0.05, 0.2, 0.4):
        q, dq, ddq = joints(t)
        (q_plus, dq_plus, _), (q_minus, dq_minus, _) = joints(t + h), joints(t - h)
        np.testing.assert_allclose((q_plus - q_minus) / (2 * h), dq, atol=1e-7)
        np.testing.assert_allclose((dq_plus - dq_minus) / (2 * h), ddq, atol=1e-6)


def test_a_batch_of_samples_gives_what_each_sample_gives_alone() -> None:
    """The rates and the load splits are computed for N samples at once: no sample mixes in."""
    robot = spejbl()
    q, dq, ddq = random_samples(6, seed=21)
    data, pelvis = robot.new_data(), robot.frame_ids["pelvis"]
    twists, accelerations = np.empty((6, 6)), np.empty((6, 6))
    for i in range(6):  # the pelvis motion of each sample, from Pinocchio
        pin.forwardKinematics(robot.model, data, robot.pin_configuration(q[i]),
                              np.r_[np.zeros(6), dq[i]], np.r_[np.zeros(6), ddq[i]])
        twists[i] = pin.getFrameVelocity(robot.model, data, pelvis, pin.LOCAL).vector
        accelerations[i] = pin.getFrameAcceleration(robot.model, data, pelvis,
                                                    pin.LOCAL).vector
    batch_dq, batch_ddq = closed_chain_rates(robot, q, twists, accelerations)
    np.testing.assert_allclose(batch_dq, dq, atol=1e-12)
    np.testing.assert_allclose(batch_ddq, ddq, atol=1e-10)
    limits = np.column_stack([np.full(6, np.inf), np.linspace(5.0, 40.0, 6)])
    for capped in (None, 2):  # then one sample caps the right foot too: its rows differ
        if capped is not None:
            limits[capped, 0] = 300.0
        _check_batch_against_samples(robot, q, dq, ddq, limits)


def _check_batch_against_samples(robot, q, dq, ddq, limits) -> None:
    """Assert that every sample of the batch's split is the sample's split alone."""
    batch = double_support_dynamics(robot, q, dq, ddq, RULE, normal_force_limits=limits)
    for i in range(6):
        alone = double_support_dynamics(robot, q[i], dq[i], ddq[i], RULE,
                                        normal_force_limits=limits[i:i + 1])
        for field in ("torque", "right_wrench", "left_wrench", "slack"):
            np.testing.assert_allclose(getattr(batch, field)[i], getattr(alone, field)[0],
                                       rtol=0.0, atol=1e-9)
        assert batch.feasible[i] == alone.feasible[0]


def test_the_split_is_the_minimum_torque_norm_one() -> None:
    """Scipy's SLSQP on the same problem, built from the equations of motion by hand."""
    robot = spejbl()
    q, dq, ddq = random_samples(4, seed=13)
    result = double_support_dynamics(robot, q, dq, ddq, RULE)
    rows, bounds, _ = wrench_cone_rows(robot.config.foot_length, robot.config.foot_width, RULE)
    weights = 1.0 / robot.limits.torque ** 2
    for i in range(q.shape[0]):
        data = robot.new_data()
        configuration = robot.pin_configuration(q[i])
        generalized = pin.rnea(robot.model, data, configuration,
                               np.concatenate([np.zeros(6), dq[i]]),
                               np.concatenate([np.zeros(6), ddq[i]]))
        pin.computeJointJacobians(robot.model, data, configuration)
        jr, jl = (pin.getFrameJacobian(robot.model, data, robot.frame_ids[n], pin.LOCAL)
                  for n in ('r_sole', 'l_sole'))

        def unpack(left):
            right = np.linalg.solve(jr[:, :6].T, generalized[:6] - jl[:, :6].T @ left)
            return right, generalized[6:] - jl[:, 6:].T @ left

        def cost(left):
            return float(weights @ unpack(left)[1] ** 2)

        limit = robot.limits.torque
        constraints = [{'type': 'ineq', 'fun': lambda w: bounds - rows @ unpack(w)[0]},
                       {'type': 'ineq', 'fun': lambda w: bounds - rows @ w},
                       {'type': 'ineq', 'fun': lambda w: limit - unpack(w)[1]},
                       {'type': 'ineq', 'fun': lambda w: limit + unpack(w)[1]}]

        def admissible(w):
            return min(float(np.min(c['fun'](w))) for c in constraints) >= -1e-9

        ours = cost(result.left_wrench[i])
        assert admissible(result.left_wrench[i])
        best = minimize(cost, result.left_wrench[i] + 0.5, constraints=constraints,
                        method='SLSQP', options={'ftol': 1e-14, 'maxiter': 500})
        if admissible(best.x):  # a point SLSQP may end on, whatever its stopping reason
            assert ours <= best.fun * (1 + 1e-6) + 1e-12
        # convex problem: no admissible point nearby is better
        rng = np.random.default_rng(i)
        for _ in range(200):
            nearby = result.left_wrench[i] + rng.normal(scale=1e-3, size=6)
            if admissible(nearby):
                assert cost(nearby) >= ours * (1 - 1e-9) - 1e-12
        np.testing.assert_allclose(result.torque[i], unpack(result.left_wrench[i])[1],
                                   atol=1e-12)


def test_wrench_cone_rows_are_the_sums_of_corner_forces_in_their_pyramids() -> None:
    """A wrench passes the rows iff four corner forces inside their pyramids make it (LP)."""
    robot = spejbl()
    length, width = robot.config.foot_length, robot.config.foot_width
    rows, bounds, names = wrench_cone_rows(length, width, RULE)
    assert len(names) == rows.shape[0] == 17
    half_x, half_y = 0.5 * length - RULE.cop_margin, 0.5 * width - RULE.cop_margin
    corners = np.array([[-0.5 * length + sx * half_x, sy * half_y, 0.0]
                        for sx in (1, -1) for sy in (1, -1)])
    mu = RULE.friction / np.sqrt(2.0)
    # corner force k has components (x, y, z); the wrench at the sole origin is linear in them
    generator = np.zeros((6, 12))
    pyramid_rows = []
    for k, corner in enumerate(corners):
        generator[:3, 3 * k:3 * k + 3] = np.eye(3)
        generator[3:, 3 * k:3 * k + 3] = np.array([[0, -corner[2], corner[1]],
                                                   [corner[2], 0, -corner[0]],
                                                   [-corner[1], corner[0], 0]])
        for axis in (0, 1):
            for sign in (1, -1):
                row = np.zeros(12)
                row[3 * k + axis], row[3 * k + 2] = sign, -mu
                pyramid_rows.append(row)
    pyramid_rows = np.array(pyramid_rows)
    rng = np.random.default_rng(17)
    checked = {True: 0, False: 0}
    for trial in range(400):
        if trial % 2:
            forces = np.concatenate([[rng.uniform(-1, 1) * mu * z, rng.uniform(-1, 1) * mu * z, z]
                                     for z in rng.uniform(0, 5, 4)])
            wrench = generator @ forces
        else:
            wrench = rng.normal(size=6) * [1.0, 1.0, 2.0, 0.2, 0.3, 0.1]
            wrench[2] = abs(wrench[2]) + 1.0
        slack = bounds - rows @ wrench
        if abs(slack.min()) < 1e-6:
            continue
        lp = linprog(np.zeros(12), A_ub=pyramid_rows, b_ub=np.zeros(pyramid_rows.shape[0]),
                     A_eq=generator, b_eq=wrench, bounds=(None, None), method='highs')
        assert (lp.status == 0) == (slack.min() > 0), (trial, wrench, slack.min())
        checked[bool(slack.min() > 0)] += 1
    assert checked[True] > 50 and checked[False] > 50


def test_an_unloaded_foot_carries_nothing_and_the_other_gives_single_support_dynamics() -> None:
    """The pelvis over the right sole, moving slowly: the left foot can be unloaded."""
    robot, pose = spejbl(), standing()
    rng = np.random.default_rng(19)
    pelvis = pose.pose.pelvis_pose()
    pelvis[1, 3] = 0.005  # over the right sole's centre line
    q, dq, ddq = (np.array(v) for v in zip(*[
        closed_chain_state(robot, pelvis, pose.left_sole, rng.uniform(-0.05, 0.05, 6),
                           rng.uniform(-0.3, 0.3, 6)) for _ in range(3)]))
    limits = np.column_stack([np.full(3, np.inf), np.zeros(3)])
    result = double_support_dynamics(robot, q, dq, ddq, RULE, normal_force_limits=limits)
    assert result.feasible.all()
    for i in range(3):
        np.testing.assert_allclose(result.left_wrench[i], 0.0, atol=1e-9)
        single = inverse_dynamics(robot, q[i], dq[i], ddq[i])
        np.testing.assert_allclose(result.torque[i], single.torque, atol=1e-9)
        np.testing.assert_allclose(result.right_wrench[i, :3], single.force, atol=1e-9)
        np.testing.assert_allclose(result.right_wrench[i, 3:], single.moment, atol=1e-9)


def test_an_impossible_sample_is_reported_with_its_constraint() -> None:
    robot, pose = spejbl(), standing()
    times = np.array([0.0, 0.01])
    # a 3 g sideways pelvis acceleration: no friction cone holds it
    q, dq, ddq = (np.array(v) for v in zip(
        closed_chain_state(robot, pose.pose.pelvis_pose(), pose.left_sole, np.zeros(6),
                           np.zeros(6)),
        closed_chain_state(robot, pose.pose.pelvis_pose(), pose.left_sole, np.zeros(6),
                           np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0]))))
    result = double_support_dynamics(robot, q, dq, ddq, RULE, times=times)
    assert result.feasible.tolist() == [True, False]
    assert result.margin[1] < 0.0 and 'friction' in result.limiting[1]
    with pytest.raises(DoubleSupportError, match=r'double support: sample 1 \(t = 0.01 s\).*'
                       r'friction') as error:
        double_support_dynamics(robot, q, dq, ddq, RULE, times=times, strict=True)
    assert error.value.sample == 1 and error.value.amount > 0.0


def test_a_sample_whose_left_sole_moves_or_floats_is_rejected() -> None:
    robot, pose = spejbl(), standing()
    moving = np.zeros(12)
    moving[10] = 1.0  # the left ankle pitch turns: the left sole moves
    with pytest.raises(ValueError, match='sample 0: the left sole velocity'):
        double_support_dynamics(robot, pose.q, moving, np.zeros(12), RULE)
    lifted = pose.q.copy()
    lifted[9] -= 0.1  # the left knee bends: the left sole leaves the ground
    with pytest.raises(ValueError, match='sample 0: the left sole is not flat'):
        double_support_dynamics(robot, lifted, np.zeros(12), np.zeros(12), RULE)
    with pytest.raises(ValueError, match='q must be finite'):
        double_support_dynamics(robot, np.full(12, np.nan), moving, moving, RULE)


def test_margins_per_family_are_the_physical_slacks() -> None:
    robot = spejbl()
    q, dq, ddq = random_samples(6, seed=23)
    result = double_support_dynamics(robot, q, dq, ddq, RULE)
    margins = result.margins()
    assert margins['torque'] == pytest.approx(
        1.0 - float(np.max(np.abs(result.torque) / robot.limits.torque)), abs=1e-12)
    for k, foot in enumerate(('right', 'left')):
        assert margins[f'{foot} unilateral'] == pytest.approx(
            result.normal_forces[:, k].min() / robot.weight, abs=1e-12)
        cop = result.center_of_pressure(foot)
        inside_x = np.minimum(-cop[:, 0], cop[:, 0] + robot.config.foot_length)
        inside_y = 0.5 * robot.config.foot_width - np.abs(cop[:, 1])
        cop_slack = (np.minimum(inside_x, inside_y) - RULE.cop_margin) * result.normal_forces[
            :, k]  # [N m]: the CoP rows are moments divided by the shrunk half size
        assert margins[f'{foot} CoP'] > 0.0 and np.all(cop_slack > 0.0)
    assert margins['right normal force limit'] == np.inf
    assert min(margins.values()) == pytest.approx(result.margin.min(), abs=1e-15)


def test_weak_actuators_make_standing_infeasible_naming_the_joint() -> None:
    config = spejbl().config
    weak = dataclasses.replace(config, joints={
        kind: dataclasses.replace(limits, torque_limit=0.05)
        for kind, limits in config.joints.items()})
    robot = build_robot_model(weak)
    pose = standing()
    zero = np.zeros(12)
    names = '|'.join(JOINT_NAMES)
    with pytest.raises(DoubleSupportError, match=f'sample 0: .* ({names}) torque violated by '
                       '.* of the torque limit'):
        double_support_dynamics(robot, pose.q, zero, zero, RULE, strict=True)
    relaxed = double_support_dynamics(robot, pose.q, zero, zero,
                                      dataclasses.replace(RULE, limit_torques=False))
    assert relaxed.feasible.all()  # the contact rows alone hold


def test_contact_rules_are_validated_and_come_from_the_gait_file() -> None:
    options = load_gait_options()
    rule = contact_rule(spejbl(), options.constraints)
    assert rule.friction == spejbl().config.friction_coefficient
    assert rule.cop_margin == options.constraints.cop_margin and rule.min_normal_force == 0.0
    for field, value in (('friction', 0.0), ('friction', float('nan')), ('cop_margin', -1e-3),
                         ('min_normal_force', float('inf')), ('friction', True)):
        with pytest.raises(ValueError, match=f'contact rule {field}'):
            ContactRule(**{'friction': 0.7, field: value})


def test_a_weight_shift_unloads_the_left_foot_continuously_to_zero() -> None:
    """Pelvis from the standing pose over the right sole (quintic), left load ramped to 0."""
    robot, pose = spejbl(), standing()
    start = pose.pose.pelvis_pose()
    shift = np.array([0.0, -start[1, 3], 0.0])  # over the right sole's centre line
    duration, times = 0.6, np.linspace(0.0, 0.6, 121)
    s = times / duration
    progress = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    rate = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration
    rate_dot = (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2
    rotation = start[:3, :3]
    states = [closed_chain_state(
        robot, homogeneous(rotation, start[:3, 3] + p * shift), pose.left_sole,
        np.concatenate([rotation.T @ (v * shift), np.zeros(3)]),
        np.concatenate([rotation.T @ (a * shift), np.zeros(3)]))
        for p, v, a in zip(progress, rate, rate_dot)]
    q, dq, ddq = (np.array(values) for values in zip(*states))
    limits = np.column_stack([np.full(times.size, np.inf), robot.weight * (1.0 - progress)])
    result = double_support_dynamics(robot, q, dq, ddq, RULE, times=times,
                                     normal_force_limits=limits, strict=True)
    left = result.normal_forces[:, 1]
    assert result.feasible.all()
    assert left[0] == pytest.approx(0.5 * robot.weight, rel=1e-3)  # mirror-symmetric start
    assert abs(left[-1]) < 1e-9 and np.all(left >= -1e-9)
    assert np.abs(np.diff(left)).max() < 0.02 * robot.weight  # no jump (0.6 s, 120 steps)
    np.testing.assert_allclose(result.left_wrench[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(result.normal_forces.sum(axis=1)[[0, -1]], robot.weight,
                               rtol=1e-9)  # at rest at both ends
