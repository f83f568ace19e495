"""Rotor inertia (armature): read from the robot file, on the mass-matrix diagonal everywhere."""

from __future__ import annotations

from dataclasses import replace

from helpers import spejbl
import numpy as np
import pinocchio as pin
import pytest
from spejbl_gait_planner.robot.config import (JOINT_KINDS, load_robot_config,
                                              robot_config_from_mapping)
from spejbl_gait_planner.robot.dynamics import (impact, inverse_dynamics, mass_matrix_newton_euler,
                                                nonlinear_terms_newton_euler)
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.robot.model import build_robot_model
import yaml

#: Rotor inertia per joint kind [kg m^2] (distinct values, to catch a mix-up of joints).
ARMATURE = dict(zip(JOINT_KINDS, (1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3)))


@pytest.fixture(scope="module")
def geared():
    """Build the SPEJBL model with a rotor inertia on every joint."""
    config = load_robot_config()
    joints = {kind: replace(limits, armature=ARMATURE[kind])
              for kind, limits in config.joints.items()}
    return build_robot_model(replace(config, joints=joints))


def test_paper_file_has_no_armature():
    assert np.array_equal(spejbl().limits.armature, np.zeros(12))
    assert np.array_equal(spejbl().model.armature, np.zeros(18))


def test_armature_is_mirrored_to_the_left_leg(geared):
    right = geared.limits.armature[:6]
    assert right == pytest.approx(list(ARMATURE.values()))
    assert geared.limits.armature[6:] == pytest.approx(right[::-1])  # q7..q12 mirror q6..q1


def test_torques_are_mass_matrix_with_armature_times_acceleration_plus_h(geared):
    """Torques are (D_s(q) + diag(armature)) q_ddot + H_s(q, q_dot), D_s of the links."""
    rng = np.random.default_rng(5)
    rigid = spejbl()
    for _ in range(5):
        q, dq, ddq = rng.uniform(-0.5, 0.5, 12), rng.normal(size=12), rng.normal(size=12)
        links, _ = mass_matrix_newton_euler(rigid, q)
        expected = ((links + np.diag(geared.limits.armature)) @ ddq
                    + nonlinear_terms_newton_euler(rigid, q, dq))
        assert inverse_dynamics(geared, q, dq, ddq).torque == pytest.approx(expected,
                                                                            abs=1e-12)
        with_armature, _ = mass_matrix_newton_euler(geared, q)
        assert with_armature - links == pytest.approx(np.diag(geared.limits.armature),
                                                      abs=1e-12)
        # the ground wrench does not see the rotors (they turn inside the links)
        assert inverse_dynamics(geared, q, dq, ddq).force == pytest.approx(
            inverse_dynamics(rigid, q, dq, ddq).force, abs=1e-12)


def test_impact_uses_the_armature(geared):
    """The impulse dynamics solve M (v+ - v-) = J^T lambda with the rotors' inertia in M."""
    rng = np.random.default_rng(6)
    q, dq = rng.uniform(-0.3, 0.3, 12), rng.normal(size=12)
    result = impact(geared, q, dq)
    model, data = geared.model, geared.new_data()
    configuration = geared.pin_configuration(q)
    mass = pin.crba(model, data, configuration)
    mass = np.triu(mass) + np.triu(mass, 1).T
    rigid = pin.crba(spejbl().model, spejbl().new_data(), configuration)
    added = np.diag(mass)[6:] - np.diag(rigid)[6:]
    assert added == pytest.approx(geared.limits.armature, abs=1e-12)
    pin.computeJointJacobians(model, data, configuration)
    pin.framesForwardKinematics(model, data, configuration)
    jacobian = pin.getFrameJacobian(model, data, geared.frame_ids["l_sole"], pin.LOCAL)
    before = np.concatenate([np.zeros(6), dq])
    after = np.concatenate([impact_base_velocity(geared, q, dq), result.dq_after])
    assert mass @ (after - before) == pytest.approx(jacobian.T @ result.impulse, abs=1e-10)
    assert not np.allclose(result.dq_after, impact(spejbl(), q, dq).dq_after, atol=1e-6)


def impact_base_velocity(robot, q, dq) -> np.ndarray:
    """Return the free-flyer (stance foot) velocity after impact in Pinocchio's local frame."""
    model, data = robot.model, robot.new_data()
    configuration = robot.pin_configuration(q)
    pin.computeJointJacobians(model, data, configuration)
    pin.framesForwardKinematics(model, data, configuration)
    jacobian = pin.getFrameJacobian(model, data, robot.frame_ids["l_sole"], pin.LOCAL)
    return pin.impulseDynamics(model, data, configuration, np.concatenate([np.zeros(6), dq]),
                               jacobian, 0.0, 0.0)[:6]


def test_negative_armature_is_named():
    data = yaml.safe_load(open(_robot_file(), encoding="utf-8"))
    data["joints"]["knee"]["armature"] = -1e-3
    with pytest.raises(ConfigError, match="joints.knee.armature"):
        robot_config_from_mapping(data)
    del data["joints"]["knee"]["armature"]
    assert robot_config_from_mapping(data).joints["knee"].armature == 0.0


def _robot_file():
    from spejbl_gait_planner.resources import config_file
    return config_file("spejbl.yaml")


def test_urdf_carries_the_rotor_inertias(geared):
    """One transmission per geared joint with drake:rotor_inertia; none for the paper."""
    import xml.etree.ElementTree as ET

    from spejbl_gait_planner.robot.model import JOINT_NAMES
    from spejbl_gait_planner.robot.urdf_export import DRAKE_NAMESPACE, robot_to_urdf

    root = ET.fromstring(robot_to_urdf(geared))
    values = {transmission.find("joint").get("name"): float(
        transmission.find(f"actuator/{{{DRAKE_NAMESPACE}}}rotor_inertia").get("value"))
        for transmission in root.findall("transmission")}
    assert values == pytest.approx(dict(zip(JOINT_NAMES, geared.limits.armature)))
    assert ET.fromstring(robot_to_urdf(spejbl())).findall("transmission") == []
