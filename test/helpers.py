"""Shared fixtures' building blocks for the tests (seeded, deterministic)."""

from __future__ import annotations

import functools

import numpy as np

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.kinematics import DoubleSupportPose
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel


@functools.lru_cache(maxsize=1)
def spejbl() -> RobotModel:
    """Return the packaged SPEJBL model (built once per test session)."""
    return build_robot_model(load_robot_config())


def random_configurations(robot: RobotModel, count: int, seed: int) -> np.ndarray:
    """Joint vectors (count, 12) drawn uniformly inside the joint limits."""
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.limits.lower, robot.limits.upper, size=(count, 12))


def random_double_support_poses(count: int, seed: int) -> list[DoubleSupportPose]:
    """Reachable double-support poses around a plausible walking stance."""
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(count):
        foot_x = rng.uniform(-0.22, -0.05)
        poses.append(DoubleSupportPose(
            swing_foot_x=foot_x, swing_foot_y=rng.uniform(0.13, 0.16),
            swing_foot_yaw=rng.uniform(-0.15, 0.15),
            pelvis_x=-0.095 + 0.5 * foot_x + rng.uniform(-0.02, 0.02),
            pelvis_y=rng.uniform(0.05, 0.09), pelvis_z=rng.uniform(0.2, 0.235),
            pelvis_pitch=rng.uniform(-0.1, 0.1)))
    return poses


#: Settings of Pinocchio's proximal contact solver in the double-support checks (exact).
PROXIMAL = dict(accuracy=1e-14, mu=0.0, max_iter=1)


def pinocchio_both_soles(robot: RobotModel, q: np.ndarray, dq: np.ndarray,
                         tau: np.ndarray | None = None) -> tuple[np.ndarray, list[np.ndarray]]:
    """Pinocchio's answer with 6-D contacts on both soles (the soles where q puts them).

    With ``tau``: the constrained forward dynamics, (ddq (18,), the two sole wrenches). Without:
    the impulse dynamics of a plastic impact of both soles, (dq after (18,), the two impulses).
    The base (first 6 velocity entries) is free and at rest; wrenches are in LOCAL sole frames.
    """
    import pinocchio as pin

    model, data = robot.model, robot.new_data()
    configuration = robot.pin_configuration(q)
    pin.framesForwardKinematics(model, data, configuration)
    contacts = []
    for name in ('r_sole', 'l_sole'):
        frame = model.frames[robot.frame_ids[name]]
        contacts.append(pin.RigidConstraintModel(
            pin.ContactType.CONTACT_6D, model, frame.parentJoint, frame.placement, 0,
            data.oMf[robot.frame_ids[name]], pin.LOCAL))
    contacts = pin.StdVec_RigidConstraintModel(contacts)
    contact_data = pin.StdVec_RigidConstraintData([c.createData() for c in contacts])
    pin.initConstraintDynamics(model, data, contacts, contact_data)
    settings = pin.ProximalSettings(PROXIMAL['accuracy'], PROXIMAL['mu'], PROXIMAL['max_iter'])
    velocity = np.concatenate([np.zeros(6), dq])
    if tau is None:
        result = pin.impulseDynamics(model, data, configuration, velocity, contacts,
                                     contact_data, 0.0, settings)
    else:
        result = pin.constraintDynamics(model, data, configuration, velocity,
                                        np.concatenate([np.zeros(6), tau]), contacts,
                                        contact_data, settings)
    return result.copy(), [c.contact_force.vector.copy() for c in contact_data]
