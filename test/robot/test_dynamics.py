"""Physics checks of the Newton-Euler dynamics, ground reaction, CoP and impact map."""

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.robot.dynamics import (
    center_of_pressure, impact, inverse_dynamics, inverse_dynamics_batch,
    mass_matrix_newton_euler, nonlinear_terms_newton_euler, point_velocities)
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.kinematics import double_support_configuration, frame_placements

from helpers import random_configurations, random_double_support_poses, spejbl


def _velocity_after(result):
    """Whole-body velocity (18,) after impact: free-flyer velocity in its local frame."""
    foot = result.stance_foot_velocity_after
    return np.concatenate([R_REP_FROM_PAPER.T @ foot[:3], R_REP_FROM_PAPER.T @ foot[3:],
                           result.dq_after])


def _fixed_base_mass_matrix(robot, q):
    data = robot.model.createData()
    full = pin.crba(robot.model, data, robot.pin_configuration(q))
    full = np.triu(full) + np.triu(full, 1).T
    return full[6:, 6:]


def test_newton_euler_mass_matrix_equals_crba_and_is_spd():
    robot = spejbl()
    for q in random_configurations(robot, 20, seed=10):
        inertia, _ = mass_matrix_newton_euler(robot, q)
        assert np.allclose(inertia, _fixed_base_mass_matrix(robot, q), atol=1e-12)
        assert np.allclose(inertia, inertia.T, atol=1e-14)
        assert np.linalg.eigvalsh(inertia).min() > 0.0


def test_newton_euler_nonlinear_terms_equal_pinocchio_nle():
    robot = spejbl()
    rng = np.random.default_rng(11)
    data = robot.model.createData()
    for q in random_configurations(robot, 20, seed=12):
        dq = rng.normal(scale=3.0, size=12)
        velocity = np.concatenate([np.zeros(6), dq])
        expected = pin.nonLinearEffects(robot.model, data, robot.pin_configuration(q),
                                        velocity)[6:]
        assert np.allclose(nonlinear_terms_newton_euler(robot, q, dq), expected, atol=1e-12)


def test_lagrange_form_reproduces_rnea_torque():
    """Gamma = D_s q_ddot + H_s (eq. 2)."""
    robot = spejbl()
    rng = np.random.default_rng(13)
    for q in random_configurations(robot, 10, seed=14):
        dq, ddq = rng.normal(size=12), rng.normal(size=12)
        inertia, _ = mass_matrix_newton_euler(robot, q)
        expected = inertia @ ddq + nonlinear_terms_newton_euler(robot, q, dq)
        assert np.allclose(inverse_dynamics(robot, q, dq, ddq).torque, expected, atol=1e-12)


def test_static_pose_ground_reaction_is_weight_and_cop_under_com():
    robot = spejbl()
    data = robot.model.createData()
    for q in random_configurations(robot, 20, seed=15):
        result = inverse_dynamics(robot, q, np.zeros(12), np.zeros(12))
        assert np.allclose(result.force, [0.0, 0.0, robot.weight], atol=1e-10)
        com = pin.centerOfMass(robot.model, data, robot.pin_configuration(q))
        cop = center_of_pressure(result.force, result.moment)
        assert np.allclose(cop, com[:2], atol=1e-12)


def test_ground_reaction_balances_momentum_rate():
    """Newton-Euler for the whole robot: F = m a_com - m g, M = dH/dt - com x m g."""
    robot = spejbl()
    rng = np.random.default_rng(16)
    data = robot.model.createData()
    for q in random_configurations(robot, 10, seed=17):
        dq, ddq = rng.normal(size=12), rng.normal(size=12)
        configuration = robot.pin_configuration(q)
        velocity = np.concatenate([np.zeros(6), dq])
        acceleration = np.concatenate([np.zeros(6), ddq])
        pin.centerOfMass(robot.model, data, configuration, velocity, acceleration)
        result = inverse_dynamics(robot, q, dq, ddq)
        gravity = np.array([0.0, 0.0, -robot.config.gravity])
        assert np.allclose(result.force, robot.total_mass * (data.acom[0] - gravity),
                           atol=1e-10)
        # moment about the world origin: rate of angular momentum minus gravity moment
        pin.computeCentroidalMomentumTimeVariation(robot.model, data, configuration,
                                                   velocity, acceleration)
        com = data.com[0]
        h_dot = data.dhg
        angular_rate_origin = h_dot.angular + np.cross(com, h_dot.linear)
        moment = angular_rate_origin - np.cross(com, robot.total_mass * gravity)
        assert np.allclose(result.moment, moment, atol=1e-10)


def test_batch_matches_single_calls():
    robot = spejbl()
    rng = np.random.default_rng(18)
    q = random_configurations(robot, 7, seed=19)
    dq, ddq = rng.normal(size=(7, 12)), rng.normal(size=(7, 12))
    torque, wrench = inverse_dynamics_batch(robot, q, dq, ddq)
    for i in range(7):
        single = inverse_dynamics(robot, q[i], dq[i], ddq[i])
        assert np.allclose(torque[i], single.torque, atol=1e-13)
        assert np.allclose(wrench[i], np.concatenate([single.force, single.moment]),
                           atol=1e-13)


def test_torque_matches_lagrangian_by_finite_differences():
    """Gamma = d/dt dL/d(q_dot) - dL/dq along a smooth trajectory (fixed stance foot)."""
    robot = spejbl()
    data = robot.model.createData()
    rng = np.random.default_rng(20)
    amplitude, frequency, phase = rng.uniform(0.1, 0.4, 12), rng.uniform(1, 3, 12), \
        rng.uniform(0, 6, 12)
    centre = 0.5 * (robot.limits.lower + robot.limits.upper)

    def trajectory(t):
        angle = frequency * t + phase
        return (centre + amplitude * np.sin(angle), amplitude * frequency * np.cos(angle),
                -amplitude * frequency ** 2 * np.sin(angle))

    def lagrangian(q, dq):
        inertia = _fixed_base_mass_matrix(robot, q)
        com = pin.centerOfMass(robot.model, data, robot.pin_configuration(q))
        return 0.5 * dq @ inertia @ dq - robot.total_mass * robot.config.gravity * com[2]

    step = 1e-5
    for t in (0.1, 0.7, 1.3):
        q, dq, ddq = trajectory(t)
        momentum = [_fixed_base_mass_matrix(robot, trajectory(t + s)[0]) @ trajectory(t + s)[1]
                    for s in (-step, step)]
        momentum_rate = (momentum[1] - momentum[0]) / (2 * step)
        dl_dq = np.array([
            (lagrangian(q + step * e, dq) - lagrangian(q - step * e, dq)) / (2 * step)
            for e in np.eye(12)])
        torque = inverse_dynamics(robot, q, dq, ddq).torque
        assert np.allclose(torque, momentum_rate - dl_dq, atol=2e-6, rtol=1e-6)


@pytest.fixture(scope="module")
def impact_cases():
    robot = spejbl()
    rng = np.random.default_rng(21)
    cases = []
    for pose in random_double_support_poses(15, seed=22):
        q = double_support_configuration(robot, pose)
        dq = rng.normal(scale=1.5, size=12)
        cases.append((q, dq, impact(robot, q, dq)))
    return robot, cases


def test_impact_stops_the_swing_sole(impact_cases):
    robot, cases = impact_cases
    data = robot.model.createData()
    for q, _, result in cases:
        pin.forwardKinematics(robot.model, data, robot.pin_configuration(q),
                              _velocity_after(result))
        pin.updateFramePlacements(robot.model, data)
        sole_velocity = pin.getFrameVelocity(robot.model, data, robot.frame_ids["l_sole"],
                                             pin.LOCAL)
        assert np.allclose(sole_velocity.vector, 0.0, atol=1e-10)


def test_impact_does_not_create_energy(impact_cases):
    robot, cases = impact_cases
    for _, _, result in cases:
        assert result.kinetic_energy_after <= result.kinetic_energy_before + 1e-12


def test_impact_reports_the_inertia_and_the_new_stance_sole(impact_cases):
    """The stored inertia is CRBA's (symmetric), the sole pose is the left sole's FK."""
    robot, cases = impact_cases
    data = robot.model.createData()
    for q, dq, result in cases:
        configuration = robot.pin_configuration(q)
        mass = pin.crba(robot.model, data, configuration)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(result.symmetric_mass_matrix, mass, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(result.velocity_before[6:], dq)
        energy = 0.5 * result.velocity_before @ mass @ result.velocity_before
        assert result.kinetic_energy_before == pytest.approx(energy, rel=1e-12)
        pin.framesForwardKinematics(robot.model, data, configuration)
        np.testing.assert_allclose(result.new_stance_sole,
                                   data.oMf[robot.frame_ids["l_sole"]].homogeneous,
                                   rtol=0, atol=1e-12)


def test_impulse_balances_momentum_jump(impact_cases):
    """The change of linear and angular momentum equals the impulse on the left sole."""
    robot, cases = impact_cases
    data = robot.model.createData()
    for q, dq, result in cases:
        configuration = robot.pin_configuration(q)
        before = np.concatenate([np.zeros(6), dq])
        after = _velocity_after(result)
        h_before = pin.computeCentroidalMomentum(robot.model, data, configuration, before)
        h_before = (h_before.linear.copy(), h_before.angular.copy())
        h_after = pin.computeCentroidalMomentum(robot.model, data, configuration, after)
        com = data.com[0]
        sole = frame_placements(robot, q, ["l_sole"])["l_sole"]
        impulse_world = sole[:3, :3] @ result.impulse[:3]
        angular_world = sole[:3, :3] @ result.impulse[3:]
        assert np.allclose(h_after.linear - h_before[0], impulse_world, atol=1e-10)
        lever = sole[:3, 3] - com
        assert np.allclose(h_after.angular - h_before[1],
                           angular_world + np.cross(lever, impulse_world), atol=1e-10)


def test_point_velocities_rigid_body():
    spatial = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    points = np.array([[0.0, 1.0, 0.0]])
    assert np.allclose(point_velocities(spatial, points), [[-1.0, 0.0, 0.0]])
