"""Local Jacobians of the half step's building blocks (the chain rule's factors).

* ``ik_jacobian``: d q_i / d pose (12, 7) of the double-support IK, from the implicit
  function theorem on the IK targets (pelvis and left sole poses, LOCAL_WORLD_ALIGNED frame
  Jacobians); central differences of the clamped IK where a leg is out of reach.
* ``impact_jacobians``: the impact map's derivatives w.r.t. q_f and dq^- (one KKT solve).
* ``step_jacobian`` / ``step_length_gradient``: the new stance sole's pose and the half-step
  length w.r.t. q_f.

Module ``derivatives`` chains them into the derivatives of a candidate's samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.dynamics import impact, ImpactResult
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.kinematics import double_support_configuration, DoubleSupportPose
from spejbl_gait_planner.robot.model import RobotModel

#: Central-difference step of the IK fallback w.r.t. the pose [m, rad].
IK_STEP = 1e-6
#: Largest IK target residual [m] for which the implicit-function Jacobian is used.
IK_RESIDUAL_TOLERANCE = 1e-9


@dataclass
class ImpactJacobians:
    """Derivatives of the impact map at (q_f, dq^-), joint columns only.

    Attributes:
        dq_after: (12, 12) d dq^+ / d q_f and (12, 12) d dq^+ / d dq^- [1/s], [1].
        impulse: (6, 12) d impulse / d q_f and (6, 12) d impulse / d dq^- (l_sole axes).
        stance_foot_velocity_after: (6, 12) and (6, 12), r_sole axes.
        sole_jacobian: (6, 12) LOCAL_WORLD_ALIGNED Jacobian of l_sole at q_f (the step).
    """

    dq_after: tuple[np.ndarray, np.ndarray]
    impulse: tuple[np.ndarray, np.ndarray]
    stance_foot_velocity_after: tuple[np.ndarray, np.ndarray]
    sole_jacobian: np.ndarray


_IK_TARGETS = np.zeros((12, 7))
# pelvis origin follows pelvis_x, _y, _z; its rotation rot_y(pitch) turns about world y.
_IK_TARGETS[0, 3] = _IK_TARGETS[1, 4] = _IK_TARGETS[2, 5] = _IK_TARGETS[4, 6] = 1.0
# left sole origin follows swing_foot_x, _y; its rotation rot_z(yaw) turns about world z.
_IK_TARGETS[6, 0] = _IK_TARGETS[7, 1] = _IK_TARGETS[11, 2] = 1.0


def ik_jacobian(robot: RobotModel, pose: DoubleSupportPose, q_initial: np.ndarray,
                data: pin.Data | None = None) -> np.ndarray:
    """Return d q_i / d pose (12, 7) of the double-support IK at ``q_initial``.

    Uses the implicit function theorem on the IK targets when q_initial reaches them
    (residual <= IK_RESIDUAL_TOLERANCE and a regular target Jacobian), otherwise (a
    clamped, out-of-reach leg) central differences of the clamped IK itself.

    Args:
        robot: the biped.
        pose: the double-support pose.
        q_initial: its IK solution (12,) [rad].
        data: Pinocchio data to work in (default: a new one).
    """
    model = robot.model
    data = data if data is not None else model.createData()
    pin.computeJointJacobians(model, data, robot.pin_configuration(q_initial))
    targets = np.empty((12, 12))
    residual = 0.0
    for rows, name, goal in ((slice(0, 6), "pelvis", pose.pelvis_pose()),
                             (slice(6, 12), "l_sole", pose.swing_foot_pose())):
        frame_id = robot.frame_ids[name]
        targets[rows] = pin.getFrameJacobian(model, data, frame_id,
                                             pin.LOCAL_WORLD_ALIGNED)[:, 6:]
        residual = max(residual, float(np.abs(data.oMf[frame_id].homogeneous - goal).max()))
    if residual <= IK_RESIDUAL_TOLERANCE:
        try:
            return np.linalg.solve(targets, _IK_TARGETS)
        except np.linalg.LinAlgError:  # a stretched leg: singular target Jacobian
            pass
    return _ik_jacobian_by_differences(robot, pose)


def _ik_jacobian_by_differences(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    """Central differences (12, 7) of the clamped double-support IK (14 IK solutions)."""
    values = pose.as_array()
    jacobian = np.empty((12, 7))
    for k in range(7):
        shifted = values.copy()
        shifted[k] += IK_STEP
        plus = double_support_configuration(robot, DoubleSupportPose.from_array(shifted),
                                            check=False, clamp=True)
        shifted[k] -= 2.0 * IK_STEP
        minus = double_support_configuration(robot, DoubleSupportPose.from_array(shifted),
                                             check=False, clamp=True)
        jacobian[:, k] = (plus - minus) / (2.0 * IK_STEP)
    return jacobian


def impact_jacobians(robot: RobotModel, q_final: np.ndarray, dq_minus: np.ndarray,
                     data: pin.Data | None = None,
                     result: ImpactResult | None = None) -> ImpactJacobians:
    """Return the derivatives of the impact map w.r.t. q_f and dq^- (joint columns).

    The impact (``dynamics.impact``, restitution 0) solves the KKT system
    M (v+ - v-) = J^T lambda, J v+ = 0 with M(q), J(q) the inertia and the LOCAL left-sole
    Jacobian; differentiating it gives [[M, -J^T], [J, 0]] d(v+, lambda) = -dF with
    dF/dq = [d(M a - J^T lambda)/dq at a = v+ - v- ; d(J v+)/dq] (RNEA derivatives with the
    impulse as external force and without gravity, frame velocity derivatives) and
    dF/dv- = [-M ; 0]. One 24 x 24 solve gives both, exactly.

    Args:
        robot: the biped.
        q_final: configuration at impact (12,) [rad].
        dq_minus: joint velocities before impact (12,) [rad/s].
        data: Pinocchio data to work in (default: a new one).
        result: the impact at (q_final, dq_minus) (``dynamics.impact``), whose velocities,
            impulse and inertia are reused; solved here when None.
    """
    model = robot.model
    data = data if data is not None else model.createData()
    frame_id = robot.frame_ids["l_sole"]
    frame = model.frames[frame_id]
    configuration = robot.pin_configuration(q_final)
    pin.computeJointJacobians(model, data, configuration)
    contact = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL)
    sole_jacobian = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:, 6:]
    if result is None:
        result = impact(robot, q_final, dq_minus, data)
    before, after, impulse = result.velocity_before, result.velocity_after, result.impulse
    mass = result.symmetric_mass_matrix
    forces = pin.StdVec_Force()
    forces.extend([pin.Force.Zero()] * model.njoints)
    forces[frame.parentJoint] = frame.placement.act(pin.Force(impulse))
    balance_dq = pin.computeRNEADerivatives(model, data, configuration, np.zeros(model.nv),
                                            after - before, forces)[0].copy()
    balance_dq -= pin.computeGeneralizedGravityDerivatives(model, data, configuration)
    pin.computeForwardKinematicsDerivatives(model, data, configuration, after,
                                            np.zeros(model.nv))
    sole_velocity_dq = pin.getFrameVelocityDerivatives(model, data, frame_id, pin.LOCAL)[0]
    kkt = np.zeros((24, 24))
    kkt[:18, :18] = mass
    kkt[:18, 18:] = -contact.T
    kkt[18:, :18] = contact
    rhs = np.zeros((24, 24))
    rhs[:18, :12] = -balance_dq[:, 6:]
    rhs[18:, :12] = -sole_velocity_dq[:, 6:]
    rhs[:18, 12:] = mass[:, 6:]
    solution = np.linalg.solve(kkt, rhs)   # rows: v+ (18), lambda (6); columns: q_f, dq^-
    after_d, impulse_d = solution[:18], solution[18:]
    foot = np.concatenate((R_REP_FROM_PAPER @ after_d[:3], R_REP_FROM_PAPER @ after_d[3:6]))
    return ImpactJacobians(dq_after=(after_d[6:, :12], after_d[6:, 12:]),
                           impulse=(impulse_d[:, :12], impulse_d[:, 12:]),
                           stance_foot_velocity_after=(foot[:, :12], foot[:, 12:]),
                           sole_jacobian=sole_jacobian)


def step_jacobian(step: np.ndarray, sole_jacobian: np.ndarray) -> np.ndarray:
    """Return d(x, y, yaw)/dq_f (3, 12) of the new stance sole pose ``step`` (4x4).

    Args:
        step: pose of l_sole in r_sole at q_f.
        sole_jacobian: (6, 12) LOCAL_WORLD_ALIGNED Jacobian of l_sole at q_f.
    """
    rotation = step[:3, :3]
    linear, angular = sole_jacobian[:3], sole_jacobian[3:]
    # yaw = atan2(R10, R00), dR = [w]x R
    d_r10 = angular[2] * rotation[0, 0] - angular[0] * rotation[2, 0]
    d_r00 = angular[1] * rotation[2, 0] - angular[2] * rotation[1, 0]
    norm = rotation[0, 0]**2 + rotation[1, 0]**2
    d_yaw = (rotation[0, 0] * d_r10 - rotation[1, 0] * d_r00) / norm
    return np.vstack([linear[0], linear[1], d_yaw])


def step_length_gradient(step: np.ndarray, d_step: np.ndarray) -> np.ndarray:
    """Return the derivative of the half-step length (``gait.cycle_displacement``).

    Args:
        step: pose (4x4) of the new stance sole.
        d_step: (3, n) derivatives of its x, y, yaw.
    """
    x, y = step[0, 3], step[1, 3]
    yaw = np.arctan2(step[1, 0], step[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    displacement = np.array([x + c * x + s * y, y + s * x - c * y])
    d_displacement = np.array([[1.0 + c, s, -s * x + c * y],
                               [s, 1.0 - c, c * x + s * y]]) @ d_step
    norm = np.linalg.norm(displacement)
    if norm == 0.0:
        return np.zeros(d_step.shape[1])
    return 0.5 * (displacement @ d_displacement) / norm
