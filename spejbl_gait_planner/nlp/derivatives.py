"""Exact first derivatives of the cost and of every constraint family (chain rule).

For one candidate x (43 parameters: q_int1, q_int2, dq^-, pose) the half step is

    pose --IK--> q_i --E--> q_f --impact(q_f, dq^-)--> dq^+ --E--> dq_i
    knots K = (q_i, q_int1, q_int2, q_f, dq_i, dq^-)                  (6, 12)
    samples (q, dq, ddq)(t_n) = B(t_n) K        (clamped splines, linear in K)
    RNEA(q, dq, ddq) -> torque, stance wrench;  FK(q) -> tracked points, sole corners.

so every derivative is assembled from a few local Jacobians:

* dK/dx (6, 12, 43): identity blocks for q_int1, q_int2 and dq^-, plus
  dq_i/dpose (12, 7) from the implicit function theorem on the IK targets (pelvis and left
  sole poses are fixed by the pose: [J_pelvis; J_l_sole] dq_i = d(targets)/dpose, with
  LOCAL_WORLD_ALIGNED frame Jacobians), and dq^+/d(q_f, dq^-) from the impact map. Where the
  IK clamps an out-of-reach leg, dq_i/dpose falls back to central differences of the IK.
* The impact map (``dynamics.impact``) solves the KKT system M (v+ - v-) = J^T lambda,
  J v+ = 0; its derivatives w.r.t. q_f and dq^- come from differentiating that system
  (``impact_jacobians``: RNEA derivatives with the impulse as an external force, the
  left-sole velocity derivatives, one 24 x 24 solve), exactly.
* Per grid sample, ``pin.computeRNEADerivatives`` gives dtau/dq, dtau/dv and M = dtau/da;
  their joint columns (the free-flyer stance foot stays fixed) times dq/dx, d(dq)/dx,
  d(ddq)/dx give the torques' and the stance wrench's derivatives (the wrench rows are
  rotated from the free-flyer's paper axes to r_sole axes, as in the evaluation).
* Points on the chain move with dp/dq_k = z_k x (p - o_k) for the revolute ancestors k of
  their link (z_k, o_k from the evaluation's joint placements), vectorised over the grid.
* The step (pose of the new stance sole) and its length follow from the left-sole frame
  Jacobian at q_f; the hip-ankle distances (eq. 19) are differentiated analytically.

Everything per candidate is computed once (:class:`DerivativeEvaluator`, with preallocated
work arrays) and shared by the cost gradient and all the families' Jacobians (the problem
assembles them; this module knows neither the terms nor the problem).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator, TRACKED_POINTS
from spejbl_gait_planner.robot.dynamics import impact, ImpactResult
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.kinematics import (_leg_constants, double_support_configuration, DoubleSupportPose,
                         hip_ankle_vectors)
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.gait.parameters import DURATION_INDEX, LAYOUT, PARAMETER_COUNT
from spejbl_gait_planner.gait.spline import duration_derivative, spline_basis

#: Central-difference step of the IK fallback w.r.t. the pose [m, rad].
IK_STEP = 1e-6
#: Largest IK target residual [m] for which the implicit-function Jacobian is used.
IK_RESIDUAL_TOLERANCE = 1e-9

_POSE = LAYOUT["pose"]
_DQ_MINUS = LAYOUT["dq_minus"]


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


@dataclass
class CandidateDerivatives:
    """Derivatives of one candidate's samples w.r.t. the 43 parameters (the last axis).

    The arrays may be work arrays of the :class:`DerivativeEvaluator`: they are valid until
    its next ``evaluate`` call.

    Attributes:
        q_initial: (12, 43) d q_i / dx [rad per unit of x].
        knots: (6, 12, 43) d K / dx.
        q, dq, ddq: (N, 12, 43) derivatives of the joint samples.
        torque: (N, 12, 43) [N m per unit of x].
        wrench: (N, 6, 43) stance wrench (force, moment at the r_sole origin, r_sole axes).
        points: by TRACKED_POINTS name, (N, 3, 43) [m per unit of x].
        swing_corners: (N, 4, 3, 43).
        dq_after: (12, 43) q_dot^+.
        impulse: (6, 43) impact impulse (l_sole axes).
        stance_foot_velocity_after: (6, 43) spatial velocity of the old stance foot.
        step: (3, 43) x, y [m] and yaw [rad] of the new stance sole in r_sole.
        step_length: (43,) half-step length d [m per unit of x].
        hip_ankle_distances: (2, 43) eq. (19) distances.
        duration: (43,) d Ts / dx when Ts is a variable, else None (Ts fixed).
    """

    q_initial: np.ndarray
    knots: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    torque: np.ndarray
    wrench: np.ndarray
    points: dict[str, np.ndarray]
    swing_corners: np.ndarray
    dq_after: np.ndarray
    impulse: np.ndarray
    stance_foot_velocity_after: np.ndarray
    step: np.ndarray
    step_length: np.ndarray
    hip_ankle_distances: np.ndarray
    duration: np.ndarray | None = None


# -- local Jacobians -------------------------------------------------------------------------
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


def hip_ankle_jacobian(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    """Return d(hip-ankle distances)/d pose (2, 7) of ``kinematics.hip_ankle_distances``.

    Each distance is |v| with v = hip - ankle, so its derivative is u . dv (u = v / |v|):
    the pelvis position moves the hips one to one, the pitch turns them about y, and the
    swing-foot position and yaw move the left ankle.
    """
    (right_hip, left_hip), (_, left_ankle) = _leg_constants(robot).leg_points
    c, s = math.cos(pose.pelvis_pitch), math.sin(pose.pelvis_pitch)
    cz, sz = math.cos(pose.swing_foot_yaw), math.sin(pose.swing_foot_yaw)
    rows = [[0.0] * 7 for _ in range(2)]
    for row, (hip, vector) in enumerate(zip((right_hip, left_hip),
                                            hip_ankle_vectors(robot, pose))):
        length = math.sqrt(vector[0] ** 2 + vector[1] ** 2 + vector[2] ** 2)
        ux, uy, uz = vector[0] / length, vector[1] / length, vector[2] / length
        values = rows[row]
        values[3:6] = ux, uy, uz                                       # pelvis x, y, z
        # d hip / d pitch = (-s h0 + c h2, 0, -c h0 - s h2)
        values[6] = ux * (-s * hip[0] + c * hip[2]) + uz * (-c * hip[0] - s * hip[2])
        if row == 1:
            values[0:2] = -ux, -uy                                     # swing foot x, y
            # d ankle / d yaw = (-sz a0 - cz a1, cz a0 - sz a1, 0)
            values[2] = -(ux * (-sz * left_ankle[0] - cz * left_ankle[1])
                          + uy * (cz * left_ankle[0] - sz * left_ankle[1]))  # foot yaw
    return np.array(rows)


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


# -- the per-candidate pass ------------------------------------------------------------------
class DerivativeEvaluator:
    """Computes :class:`CandidateDerivatives` on the grid of a :class:`GridEvaluator`.

    Work arrays (knot derivatives, per-sample RNEA derivatives, products) are allocated
    once; the identity blocks of dK/dx are written once.

    With ``free_duration`` the variables are the 43 parameters and Ts (index
    DURATION_INDEX): the grid stretches with Ts (module ``evaluation``), so the samples'
    derivative w.r.t. Ts is dB/dTs K (``spline.duration_derivative``); the knots, the impact
    and the step do not depend on Ts.

    Args:
        robot: the biped.
        evaluator: the value pass whose evaluations this differentiates.
        free_duration: Ts is the 44th variable.
    """

    def __init__(self, robot: RobotModel, evaluator: GridEvaluator,
                 free_duration: bool = False) -> None:
        self.robot = robot
        self.evaluator = evaluator
        count = evaluator.times.size
        self.count = count
        self.free_duration = free_duration
        n = PARAMETER_COUNT + 1 if free_duration else PARAMETER_COUNT
        self.variables = n
        self._basis_duration: float | None = None
        self._data = robot.model.createData()
        self._impact_data = robot.model.createData()
        self._configuration = np.tile(robot.pin_configuration(np.zeros(12)), (count, 1))
        self._velocity = np.zeros((count, 18))
        self._acceleration = np.zeros((count, 18))
        self._knots = np.zeros((6, 12, n))
        eye = np.eye(12)
        self._knots[1, :, LAYOUT["q_int1"]] = eye
        self._knots[2, :, LAYOUT["q_int2"]] = eye
        self._knots[5, :, _DQ_MINUS] = eye
        self._duration_unit = None
        if free_duration:
            self._duration_unit = np.zeros(n)
            self._duration_unit[DURATION_INDEX] = 1.0
        self._samples = np.empty((3 * count, 12 * n))
        self._dynamics = np.empty((count, 18, 36))
        self._rnea_derivatives = np.empty((count, 3, 18, 18))
        self._generalized = np.empty((count, 18, n))
        self._wrench = np.empty((count, 6, n))
        points = evaluator.points
        self._ancestors = points.ancestors[None, :, :]            # (1, P, 12)
        self._point_count = points.local.shape[0]
        self._point_jacobian = np.empty((count, self._point_count, 3, 12))
        self._points = np.empty((count, self._point_count, 3, n))

    def _update_basis(self, duration: float, times: np.ndarray) -> None:
        """Interleave the grid's basis (and its Ts derivative) for ``duration``."""
        if duration == self._basis_duration:
            return
        basis = spline_basis(duration, times)
        count = self.count
        # rows (n, c): sample n of position (c = 0), velocity (1), acceleration (2)
        self._interleaved = np.stack([basis.position, basis.velocity, basis.acceleration],
                                     axis=1).reshape(3 * count, 6)
        derivative = duration_derivative(basis, duration)
        self._interleaved_duration = np.stack(
            [derivative.position, derivative.velocity, derivative.acceleration],
            axis=1).reshape(3 * count, 6)
        self._basis_duration = duration

    def evaluate(self, ev: GridEvaluation) -> CandidateDerivatives:
        """Differentiate the evaluation ``ev`` (of this evaluator's grid) w.r.t. x."""
        if ev.times.size != self.count or ev.joint_placements is None:
            raise ValueError(f"{ev.times.size=} samples (with joint placements expected) "
                             f"but the derivative pass has {self.count}")
        robot, model, data = self.robot, self.robot.model, self._data
        n = self.variables
        self._update_basis(ev.half_step.duration, ev.times)
        step = ev.half_step
        parameters = step.parameters
        exchange = robot.exchange
        count = self.count
        # knots
        q_initial_pose = ik_jacobian(robot, parameters.pose, step.q_initial, self._impact_data)
        impact = impact_jacobians(robot, step.q_final, parameters.dq_minus, self._impact_data,
                                  step.impact)
        q_final_pose = exchange @ q_initial_pose

        def chain(blocks: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
            result = np.zeros((blocks[0].shape[0], n))
            result[:, _POSE] = blocks[0] @ q_final_pose
            result[:, _DQ_MINUS] = blocks[1]
            return result

        dq_after = chain(impact.dq_after)
        impulse = chain(impact.impulse)
        foot_velocity = chain(impact.stance_foot_velocity_after)
        knots = self._knots
        knots[0, :, _POSE] = q_initial_pose
        knots[3, :, _POSE] = q_final_pose
        np.matmul(exchange, dq_after, out=knots[4])
        q_initial = np.zeros((12, n))
        q_initial[:, _POSE] = q_initial_pose
        # samples: (N, 36, 43) = [dq/dx; d(dq)/dx; d(ddq)/dx] per sample
        np.matmul(self._interleaved, knots.reshape(6, -1), out=self._samples)
        samples = self._samples.reshape(count, 36, n)
        if self.free_duration:
            samples[:, :, DURATION_INDEX] = (self._interleaved_duration @ step.knots).reshape(
                count, 36)
        # per-sample RNEA derivatives (joint columns)
        configuration, velocity, acceleration = (self._configuration, self._velocity,
                                                 self._acceleration)
        configuration[:, 7:] = ev.q
        velocity[:, 6:] = ev.dq
        acceleration[:, 6:] = ev.ddq
        blocks = self._rnea_derivatives   # (N, 3, 18, 18): d/dq, d/dv, d/da per sample
        derivatives = pin.computeRNEADerivatives
        for i in range(count):  # the returned arrays are views of data: copied at once
            blocks[i] = derivatives(model, data, configuration[i], velocity[i], acceleration[i])
        dynamics = self._dynamics
        dynamics.reshape(count, 18, 3, 12)[:] = blocks[:, :, :, 6:].transpose(0, 2, 1, 3)
        generalized = np.matmul(dynamics, samples, out=self._generalized)
        wrench = self._wrench
        np.matmul(R_REP_FROM_PAPER, generalized[:, :3], out=wrench[:, :3])
        np.matmul(R_REP_FROM_PAPER, generalized[:, 3:6], out=wrench[:, 3:])
        # points: dp/dq_k = z_k x (p - o_k) for the ancestors k
        placements = ev.joint_placements
        axes = placements[:, None, :, :, 2]                       # (N, 1, 12, 3)
        arms = ev.all_points[:, :, None, :] - placements[:, None, :, :, 3]   # (N, P, 12, 3)
        jac = self._point_jacobian
        ancestors = self._ancestors
        np.multiply(axes[..., 1] * arms[..., 2] - axes[..., 2] * arms[..., 1], ancestors,
                    out=jac[:, :, 0])
        np.multiply(axes[..., 2] * arms[..., 0] - axes[..., 0] * arms[..., 2], ancestors,
                    out=jac[:, :, 1])
        np.multiply(axes[..., 0] * arms[..., 1] - axes[..., 1] * arms[..., 0], ancestors,
                    out=jac[:, :, 2])
        points = self._points
        np.matmul(jac.reshape(count, -1, 12), samples[:, :12],
                  out=points.reshape(count, -1, n))
        tracked = len(TRACKED_POINTS)
        # step, its length, eq. (19)
        d_step = np.zeros((3, n))
        d_step[:, _POSE] = step_jacobian(step.step, impact.sole_jacobian) @ q_final_pose
        hip_ankle = np.zeros((2, n))
        hip_ankle[:, _POSE] = hip_ankle_jacobian(robot, parameters.pose)
        return CandidateDerivatives(
            q_initial=q_initial, knots=knots, q=samples[:, :12], dq=samples[:, 12:24],
            ddq=samples[:, 24:], torque=generalized[:, 6:], wrench=wrench,
            points={name: points[:, k] for k, name in enumerate(TRACKED_POINTS)},
            swing_corners=points[:, tracked:], dq_after=dq_after, impulse=impulse,
            stance_foot_velocity_after=foot_velocity, step=d_step,
            step_length=step_length_gradient(step.step, d_step),
            hip_ankle_distances=hip_ankle, duration=self._duration_unit)
