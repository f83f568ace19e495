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
  Jacobian at q_f.

Per candidate, :class:`DerivativeEvaluator` returns a :class:`CandidateDerivatives` whose
quantities are computed when a term first asks for them (in preallocated work arrays) and
shared by every later asker: the cost gradient and the families' Jacobians take what they
need, nothing else is computed (this module knows neither the terms nor the problem).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator, TRACKED_POINTS
from spejbl_gait_planner.nlp.local_jacobians import (ik_jacobian, impact_jacobians,
                                                     ImpactJacobians, step_jacobian,
                                                     step_length_gradient)
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.gait.parameters import LAYOUT, PARAMETER_COUNT
from spejbl_gait_planner.gait.spline import duration_derivative, spline_basis

_POSE = LAYOUT["pose"]
_DQ_MINUS = LAYOUT["dq_minus"]


class CandidateDerivatives:
    """Derivatives of one candidate's samples w.r.t. the n variables, computed on request.

    Each attribute below is computed when it is first asked for (a term asks for what its
    rows need) and then kept; the arrays live in work arrays of the
    :class:`DerivativeEvaluator`, valid until its next ``evaluate`` (asking a stale record
    for a quantity not yet computed raises RuntimeError).

    Attributes:
        variables: n, the number of optimisation variables (the arrays' last axis).
        duration: (n,) d Ts / dx when Ts is a variable, else None (Ts fixed).
        q_initial: (12, n) d q_i / dx [rad per unit of x].
        knots: (6, 12, n) d K / dx.
        q, dq, ddq: (N, 12, n) derivatives of the joint samples.
        torque: (N, 12, n) [N m per unit of x].
        wrench: (N, 6, n) stance wrench (force, moment at the r_sole origin, r_sole axes).
        points: by TRACKED_POINTS name, (N, 3, n) [m per unit of x].
        swing_corners: (N, 4, 3, n).
        dq_after: (12, n) q_dot^+.
        impulse: (6, n) impact impulse (l_sole axes).
        stance_foot_velocity_after: (6, n) spatial velocity of the old stance foot.
        step: (3, n) x, y [m] and yaw [rad] of the new stance sole in r_sole.
        step_length: (n,) half-step length d [m per unit of x].
    """

    def __init__(self, evaluator: DerivativeEvaluator, ev: GridEvaluation,
                 generation: int) -> None:
        self._evaluator = evaluator
        self._ev = ev
        self._generation = generation
        self.variables: int = evaluator.variables
        self.duration: np.ndarray | None = evaluator.duration_unit

    def _fresh(self) -> DerivativeEvaluator:
        """Return the evaluator, refusing when it has moved on to another candidate."""
        if self._generation != self._evaluator.generation:
            raise RuntimeError("these derivatives belong to an earlier candidate: the "
                               "derivative pass has evaluated another one since")
        return self._evaluator

    def pose_columns(self, jacobian: np.ndarray) -> np.ndarray:
        """Return a (rows, 7) derivative w.r.t. the pose as (rows, n): zero elsewhere."""
        result = np.zeros((jacobian.shape[0], self.variables))
        result[:, _POSE] = jacobian
        return result

    @cached_property
    def _local(self) -> tuple[np.ndarray, np.ndarray, ImpactJacobians]:
        """Return d q_i / d pose, d q_f / d pose (12, 7) and the impact's Jacobians."""
        return self._fresh().local_jacobians(self._ev)

    def _chain(self, blocks: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Return the (r, n) derivative of an impact output from its (q_f, dq^-) blocks."""
        result = np.zeros((blocks[0].shape[0], self.variables))
        result[:, _POSE] = blocks[0] @ self._local[1]
        result[:, _DQ_MINUS] = blocks[1]
        return result

    @cached_property
    def dq_after(self) -> np.ndarray:  # noqa: D102 - see the class docstring
        return self._chain(self._local[2].dq_after)

    @cached_property
    def impulse(self) -> np.ndarray:  # noqa: D102
        return self._chain(self._local[2].impulse)

    @cached_property
    def stance_foot_velocity_after(self) -> np.ndarray:  # noqa: D102
        return self._chain(self._local[2].stance_foot_velocity_after)

    @cached_property
    def q_initial(self) -> np.ndarray:  # noqa: D102
        return self.pose_columns(self._local[0])

    @cached_property
    def knots(self) -> np.ndarray:  # noqa: D102
        return self._fresh().knot_derivatives(self._local, self.dq_after)

    @cached_property
    def _samples(self) -> np.ndarray:
        return self._fresh().sample_derivatives(self._ev, self.knots)

    @cached_property
    def q(self) -> np.ndarray:  # noqa: D102
        return self._samples[:, :12]

    @cached_property
    def dq(self) -> np.ndarray:  # noqa: D102
        return self._samples[:, 12:24]

    @cached_property
    def ddq(self) -> np.ndarray:  # noqa: D102
        return self._samples[:, 24:]

    @cached_property
    def _dynamics(self) -> tuple[np.ndarray, np.ndarray]:
        return self._fresh().dynamics_derivatives(self._ev, self._samples)

    @cached_property
    def torque(self) -> np.ndarray:  # noqa: D102
        return self._dynamics[0][:, 6:]

    @cached_property
    def wrench(self) -> np.ndarray:  # noqa: D102
        return self._dynamics[1]

    @cached_property
    def _all_points(self) -> np.ndarray:
        return self._fresh().point_derivatives(self._ev, self._samples)

    @cached_property
    def points(self) -> dict[str, np.ndarray]:  # noqa: D102
        points = self._all_points
        return {name: points[:, k] for k, name in enumerate(TRACKED_POINTS)}

    @cached_property
    def swing_corners(self) -> np.ndarray:  # noqa: D102
        return self._all_points[:, len(TRACKED_POINTS):]

    @cached_property
    def step(self) -> np.ndarray:  # noqa: D102
        d_step = np.zeros((3, self.variables))
        d_step[:, _POSE] = step_jacobian(self._ev.half_step.step,
                                         self._local[2].sole_jacobian) @ self._local[1]
        return d_step

    @cached_property
    def step_length(self) -> np.ndarray:  # noqa: D102
        return step_length_gradient(self._ev.half_step.step, self.step)


# -- the per-candidate pass ------------------------------------------------------------------
class DerivativeEvaluator:
    """Computes :class:`CandidateDerivatives` on the grid of a :class:`GridEvaluator`.

    Work arrays (knot derivatives, per-sample RNEA derivatives, products) are allocated
    once; the identity blocks of dK/dx are written once.

    With ``free_duration`` the variables are the 43 parameters and Ts (the last one:
    DURATION_INDEX in the cyclic layout): the grid stretches with Ts (module
    ``evaluation``), so the samples' derivative w.r.t. Ts is dB/dTs K
    (``spline.duration_derivative``); the knots, the impact and the step do not depend on Ts.

    Args:
        robot: the biped.
        evaluator: the value pass whose evaluations this differentiates.
        free_duration: Ts is the last variable (the 44th of the cyclic layout).
        knot_jacobian: the constant part of dK/dx (6, 12, n) of another parametrisation;
            its n variables replace the 43 parameters (``transition_derivatives``,
            ``stride_derivatives``).
    """

    def __init__(self, robot: RobotModel, evaluator: GridEvaluator,
                 free_duration: bool = False, knot_jacobian: np.ndarray | None = None) -> None:
        self.robot = robot
        self.evaluator = evaluator
        count = evaluator.times.size
        self.count = count
        self.free_duration = free_duration
        n = PARAMETER_COUNT + 1 if free_duration else PARAMETER_COUNT
        if knot_jacobian is not None:  # another parametrisation: a constant dK/dx
            if knot_jacobian.ndim != 3 or knot_jacobian.shape[:2] != (6, 12):
                raise ValueError(f"a constant knot Jacobian is (6, 12, n), got "
                                 f"{knot_jacobian.shape}")
            n = knot_jacobian.shape[2]
        self.variables = n
        #: Index of Ts in the variables (the last one) when it is free, else None.
        self.duration_index: int | None = n - 1 if free_duration else None
        self._basis_duration: float | None = None
        self._data = robot.model.createData()
        self._impact_data = robot.model.createData()
        self._configuration = np.tile(robot.pin_configuration(np.zeros(12)), (count, 1))
        self._velocity = np.zeros((count, 18))
        self._acceleration = np.zeros((count, 18))
        self._knots = np.zeros((6, 12, n))
        if knot_jacobian is not None:
            self._knots[:] = knot_jacobian
        else:
            eye = np.eye(12)
            self._knots[1, :, LAYOUT["q_int1"]] = eye
            self._knots[2, :, LAYOUT["q_int2"]] = eye
            self._knots[5, :, _DQ_MINUS] = eye
        self.duration_unit: np.ndarray | None = None
        if free_duration:
            self.duration_unit = np.zeros(n)
            self.duration_unit[self.duration_index] = 1.0
        self.generation = 0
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
        """Return the derivatives of the evaluation ``ev`` (of this evaluator's grid).

        Nothing is computed yet: each quantity is computed when a term asks for it.
        Earlier records become stale.
        """
        if ev.times.size != self.count or ev.joint_placements is None:
            raise ValueError(f"{ev.times.size=} samples (with joint placements expected) "
                             f"but the derivative pass has {self.count}")
        self._update_basis(ev.half_step.duration, ev.times)
        self.generation += 1
        return CandidateDerivatives(self, ev, self.generation)

    def local_jacobians(self, ev: GridEvaluation
                        ) -> tuple[np.ndarray, np.ndarray, ImpactJacobians]:
        """Return d q_i / d pose, d q_f / d pose (12, 7) and the impact's Jacobians."""
        step = ev.half_step
        q_initial_pose = ik_jacobian(self.robot, step.parameters.pose, step.q_initial,
                                     self._impact_data)
        impact = impact_jacobians(self.robot, step.q_final, step.parameters.dq_minus,
                                  self._impact_data, step.impact)
        return q_initial_pose, self.robot.exchange @ q_initial_pose, impact

    def knot_derivatives(self, local: tuple[np.ndarray, np.ndarray, ImpactJacobians],
                         dq_after: np.ndarray) -> np.ndarray:
        """Return d K / dx (6, 12, n) (a work array) from the local Jacobians and d dq^+/dx."""
        knots = self._knots
        knots[0, :, _POSE] = local[0]
        knots[3, :, _POSE] = local[1]
        np.matmul(self.robot.exchange, dq_after, out=knots[4])
        return knots

    def sample_derivatives(self, ev: GridEvaluation, knots: np.ndarray) -> np.ndarray:
        """Return (N, 36, n) = [dq/dx; d(dq)/dx; d(ddq)/dx] per sample (a work array)."""
        count, n = self.count, self.variables
        np.matmul(self._interleaved, knots.reshape(6, -1), out=self._samples)
        samples = self._samples.reshape(count, 36, n)
        if self.free_duration:
            # dB/dTs K, added to the knots' own Ts column (a stride's yaw follows Ts)
            samples[:, :, self.duration_index] += (self._interleaved_duration
                                                   @ ev.half_step.knots).reshape(count, 36)
        return samples

    def dynamics_derivatives(self, ev: GridEvaluation, samples: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """Return the derivatives of the generalized forces (N, 18, n) and of the wrench.

        Per sample, ``pin.computeRNEADerivatives`` (joint columns: the free-flyer stance
        foot stays fixed) times the samples' derivatives; the wrench (N, 6, n) is rotated
        from the free flyer's paper axes to r_sole axes.
        """
        model, data, count = self.robot.model, self._data, self.count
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
        return generalized, wrench

    def point_derivatives(self, ev: GridEvaluation, samples: np.ndarray) -> np.ndarray:
        """Return (N, P, 3, n) derivatives of the tracked points then the sole corners.

        dp/dq_k = z_k x (p - o_k) for the ancestors k (from the evaluation's placements).
        """
        count = self.count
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
                  out=points.reshape(count, -1, self.variables))
        return points
