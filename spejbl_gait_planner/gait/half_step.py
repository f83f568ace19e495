"""The cyclic half step (paper section 3.1): from the 43 parameters to joint splines.

q_i comes from the double-support IK of the pose; q_f = E q_i (eq. 14); the spline ends
with the velocity q_dot^- (parameters), the impact map gives q_dot^+, and the half step starts
with q_dot_i = E q_dot^+ (eq. 15). The gait is therefore cyclic by construction: the next
half step, seen from the other foot and mirrored, is the same motion.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.dynamics import impact, ImpactResult
from spejbl_gait_planner.robot.frames import yaw_of
from spejbl_gait_planner.robot.kinematics import double_support_configuration
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.gait.spline import knot_matrix, spline_basis


@dataclass(frozen=True)
class HalfStep:
    """A fully defined half step (right foot in stance).

    Attributes:
        duration: Ts [s].
        parameters: the 43 parameters it was built from.
        q_initial, q_final: double-support configurations at t = 0 and t = Ts [rad].
        dq_initial: joint velocities at t = 0+ [rad/s] (E q_dot^+).
        dq_before_impact: joint velocities at t = Ts- [rad/s].
        impact: the impact at t = Ts (q_dot^+ and the impulse on the left sole).
        knots: (6, 12) spline knot matrix (q_i, q_int1, q_int2, q_f, dq_i, dq_f).
        step: 4x4 pose of the new stance (left) sole in r_sole at the impact.
    """

    duration: float
    parameters: GaitParameters
    q_initial: np.ndarray
    q_final: np.ndarray
    dq_initial: np.ndarray
    dq_before_impact: np.ndarray
    impact: ImpactResult
    knots: np.ndarray
    step: np.ndarray

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities, accelerations (N, 12) at ``times`` in [0, Ts]."""
        basis = spline_basis(self.duration, times)
        return (basis.position @ self.knots, basis.velocity @ self.knots,
                basis.acceleration @ self.knots)

    @property
    def cycle_displacement(self) -> np.ndarray:
        """Horizontal displacement (2,) [m] of the robot over a full cycle (two half steps).

        The second half step is the mirror image of the first, so the right sole moves by
        p + R(psi) M p, with p and psi the position and yaw of the new stance sole.
        """
        return cycle_displacement(self.step)

    @cached_property
    def step_length(self) -> float:
        """Half-step length d [m]: half the distance travelled in a full cycle (cached)."""
        return 0.5 * float(np.linalg.norm(self.cycle_displacement))

    @property
    def velocity(self) -> float:
        """Average walking speed d / Ts [m/s]."""
        return self.step_length / self.duration


def cycle_displacement(step: np.ndarray) -> np.ndarray:
    """Displacement (2,) over two mirrored half steps whose first ends at pose ``step``."""
    x, y = step[0, 3], step[1, 3]
    psi = yaw_of(step[:3, :3])
    c, s = np.cos(psi), np.sin(psi)
    return np.array([x + c * x + s * y, y + s * x - c * y])


def build_half_step(robot: RobotModel, parameters: GaitParameters, duration: float,
                    data: pin.Data | None = None) -> HalfStep:
    """Assemble the half step defined by the parameters (IK, exchange, impact, splines).

    Args:
        robot: the biped.
        parameters: the 43 parameters.
        duration: Ts [s].
        data: Pinocchio scratch data owned by the caller (a new one when None).

    Raises:
        InverseKinematicsError: when the double-support pose is out of reach.
    """
    q_initial = double_support_configuration(robot, parameters.pose, check=False, clamp=True)
    q_final = robot.exchange @ q_initial
    impact_result = impact(robot, q_final, parameters.dq_minus, data)
    dq_initial = robot.exchange @ impact_result.dq_after
    knots = knot_matrix(q_initial, parameters.q_int1, parameters.q_int2, q_final,
                        dq_initial, parameters.dq_minus)
    return HalfStep(duration=duration, parameters=parameters, q_initial=q_initial,
                    q_final=q_final, dq_initial=dq_initial,
                    dq_before_impact=parameters.dq_minus.copy(), impact=impact_result,
                    knots=knots, step=impact_result.new_stance_sole)
