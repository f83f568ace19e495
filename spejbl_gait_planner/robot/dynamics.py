"""Newton-Euler dynamics of the biped in single support, ground reaction, CoP and impact.

Conventions: joint vectors are the paper's q1..q12 [rad, rad/s, rad/s^2]; the stance foot
(right) is fixed at the world origin (r_sole frame, REP 103 axes); the ground reaction
wrench is the force [N] and moment [N m] that the ground exerts on the stance foot, reduced
at the r_sole origin and expressed in r_sole axes. The impact (paper eqs. 11-13) is the
instantaneous inelastic contact of the whole left sole; its impulse is the impulse [N s] and
angular impulse [N m s] of the ground on the left foot at the l_sole origin, l_sole axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.model import RobotModel

_ZERO6 = np.zeros(6)


@dataclass(frozen=True)
class InverseDynamicsResult:
    """Torques and stance-foot ground reaction at one instant.

    Attributes:
        torque: joint torques (12,) [N m].
        force: ground reaction force on the stance foot (3,) [N], r_sole axes.
        moment: ground reaction moment at the r_sole origin (3,) [N m], r_sole axes.
    """

    torque: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def _full_state(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, robot: RobotModel
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (robot.pin_configuration(q), np.concatenate([_ZERO6, dq]),
            np.concatenate([_ZERO6, ddq]))


def inverse_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                     data: pin.Data | None = None) -> InverseDynamicsResult:
    """Newton-Euler (RNEA) torques and ground wrench with the stance foot fixed (eqs. 1, 4)."""
    data = data if data is not None else robot.new_data()
    generalized = pin.rnea(robot.model, data, *_full_state(q, dq, ddq, robot))
    return InverseDynamicsResult(
        torque=generalized[6:].copy(),
        force=R_REP_FROM_PAPER @ generalized[:3],
        moment=R_REP_FROM_PAPER @ generalized[3:6])


def inverse_dynamics_batch(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                           data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
    """RNEA over a time grid.

    Args:
        q, dq, ddq: (N, 12) joint positions, velocities, accelerations.

    Returns:
        torque (N, 12) [N m] and wrench (N, 6) [N, N m] (force then moment, r_sole axes).
    """
    data = data if data is not None else robot.new_data()
    model = robot.model
    count = q.shape[0]
    torque = np.empty((count, 12))
    wrench_local = np.empty((count, 6))
    configuration = robot.pin_configuration(np.zeros(12))
    velocity = np.zeros(18)
    acceleration = np.zeros(18)
    for i in range(count):
        configuration[7:] = q[i]
        velocity[6:] = dq[i]
        acceleration[6:] = ddq[i]
        generalized = pin.rnea(model, data, configuration, velocity, acceleration)
        torque[i] = generalized[6:]
        wrench_local[i] = generalized[:6]
    wrench = np.empty_like(wrench_local)
    wrench[:, :3] = wrench_local[:, :3] @ R_REP_FROM_PAPER.T
    wrench[:, 3:] = wrench_local[:, 3:] @ R_REP_FROM_PAPER.T
    return torque, wrench


def mass_matrix_newton_euler(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """D_s(q) (12, 12) and the gravity part of H_s the paper's way (section 2.3).

    Column i of D_s is the Newton-Euler torque with q_dot = 0, g = 0, q_ddot = e_i,
    computed as the torque with gravity minus G_s (the model is not modified).

    Returns:
        (D_s, G_s): inertia matrix [kg m^2] and gravity torques [N m].
    """
    model = robot.model
    data = robot.new_data()
    configuration = robot.pin_configuration(q)
    zero = np.zeros(18)
    gravity_torque = pin.rnea(model, data, configuration, zero, zero)[6:].copy()
    columns = []
    for i in range(12):
        acceleration = np.zeros(18)
        acceleration[6 + i] = 1.0
        # with q_dot = 0 the torque is D_s e_i + G_s: remove G_s instead of switching
        # the model's gravity off (the model is shared and never modified)
        columns.append(pin.rnea(model, data, configuration, zero, acceleration)[6:]
                       - gravity_torque)
    return np.column_stack(columns), gravity_torque


def nonlinear_terms_newton_euler(robot: RobotModel, q: np.ndarray, dq: np.ndarray
                                 ) -> np.ndarray:
    """H_s(q, q_dot) = C_s + G_s (12,) [N m]: the Newton-Euler torque with q_ddot = 0."""
    return inverse_dynamics(robot, q, dq, np.zeros(12)).torque


def center_of_pressure(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Compute the centre of pressure (..., 2) [m] on the sole plane z = 0.

    Args:
        force: (..., 3) ground reaction force [N], sole axes.
        moment: (..., 3) ground reaction moment at the sole-frame origin [N m], sole axes.
    """
    force = np.asarray(force)
    moment = np.asarray(moment)
    normal = force[..., 2]
    return np.stack([-moment[..., 1] / normal, moment[..., 0] / normal], axis=-1)


@dataclass(frozen=True)
class ImpactResult:
    """Outcome of the inelastic impact of the left sole (paper eqs. 11-13).

    Attributes:
        dq_after: joint velocities right after impact (12,) [rad/s].
        stance_foot_velocity_after: spatial velocity of the old stance (right) foot just
            after impact, (6,) linear [m/s] then angular [rad/s], r_sole axes at its origin.
        impulse: impulse of the ground on the left foot (6,): linear [N s] then angular
            [N m s] at the l_sole origin, in l_sole axes.
        velocity_before, velocity_after: generalized velocities (18,) (free flyer, joints).
        mass_matrix: joint-space inertia (18, 18) at the impact configuration (upper
            triangle as Pinocchio fills it; the energies symmetrise it).
        new_stance_sole: 4x4 pose of the left sole in r_sole at the impact configuration.
    """

    dq_after: np.ndarray
    stance_foot_velocity_after: np.ndarray
    impulse: np.ndarray
    velocity_before: np.ndarray
    velocity_after: np.ndarray
    mass_matrix: np.ndarray
    new_stance_sole: np.ndarray

    @cached_property
    def symmetric_mass_matrix(self) -> np.ndarray:
        """Return the inertia (18, 18) with its lower triangle filled from the upper one."""
        upper, strictly_upper = _triangle_masks(self.mass_matrix.shape[0])
        return self.mass_matrix * upper + (self.mass_matrix * strictly_upper).T

    def _kinetic_energy(self, velocity: np.ndarray) -> float:
        return float(0.5 * velocity @ self.symmetric_mass_matrix @ velocity)

    @property
    def kinetic_energy_before(self) -> float:
        """Kinetic energy just before the impact [J]."""
        return self._kinetic_energy(self.velocity_before)

    @property
    def kinetic_energy_after(self) -> float:
        """Kinetic energy just after the impact [J]."""
        return self._kinetic_energy(self.velocity_after)


@lru_cache(maxsize=4)
def _triangle_masks(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Masks (size, size) of the upper triangle with and without the diagonal."""
    upper = np.triu(np.ones((size, size)))
    return upper, upper - np.eye(size)


def impact(robot: RobotModel, q: np.ndarray, dq_before: np.ndarray,
           data: pin.Data | None = None) -> ImpactResult:
    """Impact map: from (q, q_dot^-) with the right foot at rest to q_dot^+ and the impulse.

    The whole robot (free-flyer right foot + joints) receives an impulse on the left sole
    that brings the left sole's 6-D velocity to zero; the right foot is free to leave.
    Solved with Pinocchio's impulse dynamics (restitution 0). The pose of the left sole
    comes from the same forward-kinematics pass (``new_stance_sole``).
    """
    data = data if data is not None else robot.new_data()
    model = robot.model
    configuration = robot.pin_configuration(q)
    velocity_before = np.zeros(18)
    velocity_before[6:] = dq_before
    frame = robot.frame_ids["l_sole"]
    pin.computeJointJacobians(model, data, configuration)
    new_stance_sole = pin.updateFramePlacement(model, data, frame).homogeneous.copy()
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL)
    velocity_after = pin.impulseDynamics(model, data, configuration, velocity_before,
                                         jacobian, 0.0, 0.0).copy()
    foot_velocity = np.empty(6)
    np.matmul(R_REP_FROM_PAPER, velocity_after[:3], out=foot_velocity[:3])
    np.matmul(R_REP_FROM_PAPER, velocity_after[3:6], out=foot_velocity[3:])
    return ImpactResult(dq_after=velocity_after[6:].copy(),
                        stance_foot_velocity_after=foot_velocity,
                        impulse=data.impulse_c.copy(), velocity_before=velocity_before,
                        velocity_after=velocity_after, mass_matrix=data.M.copy(),
                        new_stance_sole=new_stance_sole)


def point_velocities(spatial_velocity: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Velocities (n, 3) of points (n, 3) of a body with spatial velocity (v, w) at origin."""
    return spatial_velocity[:3] + np.cross(spatial_velocity[3:], points)
