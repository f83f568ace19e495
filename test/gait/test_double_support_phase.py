"""Double-support phases: closed chain, exact boundary states, load transfer, dense margins."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from double_support_helpers import rule, standing
from helpers import pinocchio_both_soles, spejbl
from spejbl_gait_planner.gait.double_support_phase import (DoubleSupportPhase, NormalForceRamp,
                                                           PhaseError, sample_double_support,
                                                           smooth_step)
from spejbl_gait_planner.gait.phase_verification import verify_double_support
from spejbl_gait_planner.gait.pose_spline import PelvisState
from spejbl_gait_planner.gait.standing_phases import (COM_MARGIN, com_pelvis_jacobian,
                                                      default_com_target,
                                                      right_sole_margin, shifted_pose,
                                                      weight_return_phase, weight_shift_phase)
from spejbl_gait_planner.robot.kinematics import frame_placements, whole_body_configuration
from spejbl_gait_planner.robot.standing import center_of_mass


@pytest.fixture(scope="module")
def shift():
    """Sample the default weight shift on its 1 kHz grid."""
    return sample_double_support(spejbl(), weight_shift_phase(spejbl(), standing()), rule())


def test_both_soles_stay_where_they_are_fixed_at_every_sample(shift) -> None:
    robot = spejbl()
    data = robot.new_data()
    for i in range(0, shift.times.size):
        placements = frame_placements(robot, shift.q[i], ["r_sole", "l_sole", "pelvis"], data)
        np.testing.assert_allclose(placements["r_sole"], np.eye(4), atol=1e-10)
        np.testing.assert_allclose(placements["l_sole"], standing().left_sole, atol=1e-10)
        np.testing.assert_allclose(placements["pelvis"], shift.pelvis[i], atol=1e-10)


def test_joint_velocities_and_accelerations_are_derivatives_of_the_joints(shift) -> None:
    """Central differences on the 1 ms grid give dq and ddq (to the O(h^2) error)."""
    h = np.diff(shift.times)[0]
    np.testing.assert_allclose((shift.q[2:] - shift.q[:-2]) / (2 * h), shift.dq[1:-1],
                               atol=2e-5)
    np.testing.assert_allclose((shift.dq[2:] - shift.dq[:-2]) / (2 * h), shift.ddq[1:-1],
                               atol=2e-3)


def test_the_weight_shift_starts_and_ends_at_rest_exactly(shift) -> None:
    robot, pose = spejbl(), standing()
    np.testing.assert_allclose(shift.q[0], pose.q, atol=1e-9)
    target_pelvis, target_q = shifted_pose(robot, pose)
    np.testing.assert_allclose(shift.q[-1], target_q, atol=1e-9)
    np.testing.assert_allclose(shift.pelvis[-1], target_pelvis, atol=1e-12)
    for row in (0, -1):
        np.testing.assert_allclose(shift.dq[row], 0.0, atol=1e-9)
        np.testing.assert_allclose(shift.ddq[row], 0.0, atol=1e-9)


def test_the_shifted_com_is_over_the_right_sole_with_the_stated_margin() -> None:
    robot = spejbl()
    pelvis, q = shifted_pose(robot, standing())
    com = center_of_mass(robot, q)
    np.testing.assert_allclose(com[:2], default_com_target(robot), atol=1e-12)
    assert right_sole_margin(robot, com) == pytest.approx(COM_MARGIN, abs=1e-12)
    # only the pelvis position moved: height and orientation are the standing ones
    standing_pelvis = standing().pose.pelvis_pose()
    np.testing.assert_allclose(pelvis[:3, :3], standing_pelvis[:3, :3], atol=1e-15)
    assert pelvis[2, 3] == standing_pelvis[2, 3]
    assert np.all(q >= robot.limits.lower) and np.all(q <= robot.limits.upper)


@pytest.mark.parametrize("seed", range(3))
def test_the_com_pelvis_jacobian_matches_finite_differences(seed: int) -> None:
    """The CoM Jacobian of a pelvis translation against central differences of IK + CoM."""
    robot, pose = spejbl(), standing()
    rng = np.random.default_rng(seed)
    pelvis = pose.pose.pelvis_pose()
    pelvis[:3, 3] += rng.uniform([-0.02, -0.05, -0.02], [0.02, 0.0, 0.0])
    pelvis[:3, :3] = pelvis[:3, :3] @ pin.exp3(rng.uniform(-0.1, 0.1, 3))

    def com(position: np.ndarray) -> np.ndarray:
        moved = pelvis.copy()
        moved[:3, 3] = position
        return center_of_mass(robot, whole_body_configuration(robot, moved, pose.left_sole))

    q = whole_body_configuration(robot, pelvis, pose.left_sole)
    h = 1e-6
    difference = np.column_stack([(com(pelvis[:3, 3] + h * e) - com(pelvis[:3, 3] - h * e))
                                  / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(com_pelvis_jacobian(robot, q, pelvis[:3, :3]), difference,
                               atol=1e-8)


def test_the_left_foot_unloads_continuously_to_zero_at_lift_off(shift) -> None:
    robot = spejbl()
    forces = shift.dynamics.normal_forces
    assert shift.dynamics.feasible.all()
    # standing still at the start: the weight on both feet; at the end all on the right
    assert forces[0].sum() == pytest.approx(robot.weight, rel=1e-9)
    assert forces[0].min() > 0.3 * robot.weight
    assert abs(forces[-1, 1]) <= 1e-9
    assert forces[-1, 0] == pytest.approx(robot.weight, rel=1e-9)
    np.testing.assert_allclose(shift.dynamics.left_wrench[-1], 0.0, atol=1e-9)
    # continuity: per 1 ms no foot's load changes by more than 0.5 % of the weight, and the
    # load never exceeds the ramp's cap
    assert np.abs(np.diff(forces, axis=0)).max() < 5e-3 * robot.weight
    assert np.all(forces[:, 1] <= shift.normal_force_limits[:, 1] + 1e-9)
    ramp = robot.weight * (1.0 - smooth_step(shift.times / shift.phase.duration))
    np.testing.assert_allclose(shift.normal_force_limits[:, 1], ramp)


def test_the_verification_reports_every_constraint_with_its_time(shift) -> None:
    report = verify_double_support(spejbl(), shift).check()
    assert report.feasible and report.samples == 1001
    names = {m.constraint for m in report.margins}
    for foot in ("right", "left"):
        for family in ("friction", "CoP", "yaw friction", "unilateral", "CoP distance"):
            assert f"{foot} {family}" in names
    assert {"torque", "joint speed", "joint range", "left normal force cap"} <= names
    assert "right normal force cap" not in names  # the right foot is not capped
    assert 0.0 < report.margin("torque") < 1.0 and 0.0 < report.margin("joint speed") < 1.0
    assert report.margin("right CoP distance") > 0.0
    for margin in report.margins:
        assert 0.0 <= margin.time <= 1.0
    assert report.end_normal_forces[1] == pytest.approx(0.0, abs=1e-9)
    assert json.loads(json.dumps(report.to_dict()))["margins"]["torque"]["where"]


def test_the_weight_return_loads_the_left_foot_from_zero() -> None:
    robot = spejbl()
    back = sample_double_support(robot, weight_return_phase(robot, standing()), rule())
    forces = back.dynamics.normal_forces
    assert abs(forces[0, 1]) <= 1e-9 and forces[-1, 1] > 0.3 * robot.weight
    assert np.abs(np.diff(forces, axis=0)).max() < 5e-3 * robot.weight
    verify_double_support(robot, back).check()
    np.testing.assert_allclose(back.q[-1], standing().q, atol=1e-9)


def test_a_one_metre_lateral_shift_is_refused_naming_phase_constraint_and_time() -> None:
    robot, pose = spejbl(), standing()
    far = pose.pose.pelvis_pose()
    far[1, 3] -= 1.0
    phase = DoubleSupportPhase("weight_shift", 1.0, PelvisState.at_rest(
        pose.pose.pelvis_pose()), PelvisState.at_rest(far), pose.left_sole,
        NormalForceRamp("left"))
    with pytest.raises(PhaseError, match=r"phase 'weight_shift': leg reach at t = ") as error:
        sample_double_support(robot, phase, rule())
    assert error.value.constraint == "leg reach" and 0.0 < error.value.time < 1.0


def test_a_too_fast_weight_shift_names_the_violated_contact_constraint_and_time() -> None:
    robot = spejbl()
    fast = sample_double_support(robot, weight_shift_phase(robot, standing(), 0.25), rule())
    report = verify_double_support(robot, fast)
    assert not report.feasible
    with pytest.raises(PhaseError, match=r"phase 'weight_shift': .* at t = .* violated by"
                       ) as error:
        report.check()
    worst = report.violated()[0]
    assert error.value.constraint == worst.constraint and error.value.time == worst.time
    assert worst.constraint.split()[0] in ("right", "left") and 0.0 < worst.time < 0.25


def test_impossible_com_targets_are_refused_naming_the_constraint() -> None:
    robot, pose = spejbl(), standing()
    with pytest.raises(PhaseError, match="CoM margin"):
        shifted_pose(robot, pose, (-0.085, -0.1))  # beside the right sole
    # the sole's centre line needs more ankle roll than SPEJBL has
    with pytest.raises(PhaseError, match="joint range of r_ankle_roll"):
        shifted_pose(robot, pose, (-0.085, 0.0))


def test_a_left_sole_off_the_ground_is_refused() -> None:
    sole = standing().left_sole.copy()
    sole[2, 3] = 0.01
    rest = PelvisState.at_rest(standing().pose.pelvis_pose())
    with pytest.raises(PhaseError, match="left sole: must lie flat"):
        DoubleSupportPhase("settle", 0.5, rest, rest, sole)
    with pytest.raises(PhaseError, match="duration"):
        DoubleSupportPhase("settle", -1.0, rest, rest, standing().left_sole)


def test_pinocchio_contact_dynamics_reproduces_the_samples(shift) -> None:
    """With the planned torques, Pinocchio's 6-D contact dynamics gives back ddq and wrenches."""
    robot = spejbl()
    for i in (0, 250, 500, 900, 1000):
        acceleration, wrenches = pinocchio_both_soles(robot, shift.q[i], shift.dq[i],
                                                      shift.torque[i])
        np.testing.assert_allclose(acceleration[6:], shift.ddq[i], atol=1e-7)
        np.testing.assert_allclose(wrenches[0], shift.dynamics.right_wrench[i], atol=1e-7)
        np.testing.assert_allclose(wrenches[1], shift.dynamics.left_wrench[i], atol=1e-7)
