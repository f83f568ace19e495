"""Exact first derivatives of a stride candidate (chain rule, as module ``derivatives``).

Each half step of the stride (``gait.stride``) has the cyclic half step's structure, but its
boundary knots come from both half steps' parameters:

    q_i(k)  = IK(pose_k)                       -> pose_k columns
    q_f(k)  = E IK(pose_o)                     -> pose_o columns (o: the other half step)
    dq^+(k) = impact(q_f(k), dq^-(k))          -> pose_o, dq^-(k) columns
    dq_i(k) = E dq^+(o)                        -> pose_k, dq^-(o) columns

with each pose an affine map of x (``StrideParametrisation.pose_maps``: the swing-foot yaw
follows Ts). :class:`StrideLocalJacobians` computes the IK and impact Jacobians of both half
steps once per candidate and chains them to x; :class:`HalfStepDerivatives` gives each
half step's families the same quantities as ``CandidateDerivatives`` (their last axis is the
stride's variables), so every family of the straight gait differentiates a stride's half
step unchanged. The grid part (samples, RNEA, points) is the cyclic pass's, one work set
per half step (:class:`HalfStepEvaluator`). :class:`StrideDerivatives` adds the stride's own
quantity: the arc (u, v, theta) of the robot frame, ``Stride.arc``.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.gait.parameters import LAYOUT, POSE_NAMES
from spejbl_gait_planner.gait.stride import Stride
from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives, DerivativeEvaluator
from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator
from spejbl_gait_planner.nlp.local_jacobians import (ik_jacobian, impact_jacobians,
                                                     step_jacobian, step_length_gradient)
from spejbl_gait_planner.nlp.stride_parametrisation import StrideParametrisation
from spejbl_gait_planner.robot.model import RobotModel

#: d(mirror_pose)/d pose: (x, y, yaw) -> (x, -y, -yaw).
_MIRROR = np.diag([1.0, -1.0, -1.0])
#: d Stride.reference_frame / d pose (3, 7): the pelvis x, y and half the swing-foot yaw.
_REFERENCE = np.zeros((3, 7))
_REFERENCE[0, POSE_NAMES.index("pelvis_x")] = 1.0
_REFERENCE[1, POSE_NAMES.index("pelvis_y")] = 1.0
_REFERENCE[2, POSE_NAMES.index("swing_foot_yaw")] = 0.5


class StrideLocalJacobians:
    """The IK and impact Jacobians of both half steps of one stride, chained to x.

    Attributes:
        initial: per half step, d q_i / dx (12, n).
        final: per half step, d q_f / dx (12, n) (E times the other's d q_i / dx).
        impacts: per half step, the impact's Jacobians w.r.t. (q_f, dq^-) (``ImpactJacobians``).
        pose_maps: per half step, d pose / dx (7, n).
    """

    def __init__(self, robot: RobotModel, stride: Stride,
                 parametrisation: StrideParametrisation) -> None:
        data = robot.new_data()
        self.pose_maps = parametrisation.pose_maps
        self._dq_minus = [parametrisation.columns(k)[LAYOUT["dq_minus"]] for k in range(2)]
        self.initial = [ik_jacobian(robot, step.parameters.pose, step.q_initial, data)
                        @ self.pose_maps[k] for k, step in enumerate(stride.half_steps)]
        self.final = [robot.exchange @ self.initial[1], robot.exchange @ self.initial[0]]
        self.impacts = [impact_jacobians(robot, step.q_final, step.dq_before_impact, data,
                                         step.impact) for step in stride.half_steps]
        self.variables = self.initial[0].shape[1]

    def chain(self, stance: int, blocks: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Return the (r, n) derivative of an output of half step ``stance``'s impact."""
        result = blocks[0] @ self.final[stance]
        result[:, self._dq_minus[stance]] += blocks[1]
        return result

    @cached_property
    def dq_after(self) -> tuple[np.ndarray, np.ndarray]:
        """Return d dq^+ / dx (12, n) of both half steps' impacts."""
        return (self.chain(0, self.impacts[0].dq_after),
                self.chain(1, self.impacts[1].dq_after))


class HalfStepDerivatives(CandidateDerivatives):
    """Derivatives of one half step of a stride w.r.t. the stride's variables.

    The grid quantities (q, dq, ddq, torque, wrench, points, swing_corners) are the cyclic
    pass's, from the knots below; the boundary quantities come from ``local``.
    """

    def __init__(self, evaluator: HalfStepEvaluator, ev: GridEvaluation, generation: int,
                 local: StrideLocalJacobians, stance: int) -> None:
        super().__init__(evaluator, ev, generation)
        self.local, self.stance = local, stance

    def pose_columns(self, jacobian: np.ndarray) -> np.ndarray:
        """Return a (rows, 7) derivative w.r.t. this half step's pose as (rows, n)."""
        return jacobian @ self.local.pose_maps[self.stance]

    @cached_property
    def dq_after(self) -> np.ndarray:  # noqa: D102 - see CandidateDerivatives
        return self.local.dq_after[self.stance]

    @cached_property
    def impulse(self) -> np.ndarray:  # noqa: D102
        return self.local.chain(self.stance, self.local.impacts[self.stance].impulse)

    @cached_property
    def stance_foot_velocity_after(self) -> np.ndarray:  # noqa: D102
        return self.local.chain(self.stance,
                                self.local.impacts[self.stance].stance_foot_velocity_after)

    @cached_property
    def q_initial(self) -> np.ndarray:  # noqa: D102
        return self.local.initial[self.stance]

    @cached_property
    def knots(self) -> np.ndarray:  # noqa: D102
        return self._fresh().stride_knots(self.local, self.stance)

    @cached_property
    def step(self) -> np.ndarray:  # noqa: D102
        sole = self.local.impacts[self.stance].sole_jacobian
        return step_jacobian(self._ev.half_step.step, sole) @ self.local.final[self.stance]

    @cached_property
    def step_length(self) -> np.ndarray:  # noqa: D102 - of HalfStep.step_length
        return step_length_gradient(self._ev.half_step.step, self.step)


class HalfStepEvaluator(DerivativeEvaluator):
    """The grid derivative pass of one half step of a stride (its own work arrays).

    Args:
        robot: the biped.
        evaluator: the value pass of this half step's grid.
        parametrisation: the stride's variables.
        stance: 0 (right stance) or 1 (left stance).
    """

    def __init__(self, robot: RobotModel, evaluator: GridEvaluator,
                 parametrisation: StrideParametrisation, stance: int) -> None:
        n = parametrisation.variable_count
        constant = np.zeros((6, 12, n))
        columns = parametrisation.columns(stance)
        for row, block in ((1, "q_int1"), (2, "q_int2"), (5, "dq_minus")):
            constant[row, :, columns[LAYOUT[block]]] = np.eye(12)
        super().__init__(robot, evaluator, parametrisation.duration is None, constant)
        self.stance = stance

    def evaluate_in_stride(self, ev: GridEvaluation, local: StrideLocalJacobians
                           ) -> HalfStepDerivatives:
        """Return the (lazy) derivatives of this half step's evaluation ``ev``."""
        self.evaluate(ev)
        return HalfStepDerivatives(self, ev, self.generation, local, self.stance)

    def stride_knots(self, local: StrideLocalJacobians, stance: int) -> np.ndarray:
        """Return d K / dx (6, 12, n) (a work array): q_i, q_f and dq_i from ``local``."""
        knots = self._knots
        knots[0] = local.initial[stance]
        knots[3] = local.final[stance]
        np.matmul(self.robot.exchange, local.dq_after[1 - stance], out=knots[4])
        return knots


class StrideDerivatives:
    """Derivatives of one stride candidate: both half steps' and the arc's.

    Attributes:
        variables: n.
        duration: (n,) d Ts / dx when Ts is a variable, else None.
        half_steps: the two :class:`HalfStepDerivatives` (right stance, left stance).
        local: the shared :class:`StrideLocalJacobians`.
    """

    def __init__(self, stride: Stride, half_steps: tuple[HalfStepDerivatives, ...],
                 local: StrideLocalJacobians) -> None:
        self.stride, self.half_steps, self.local = stride, half_steps, local
        self.variables = local.variables
        self.duration = half_steps[0].duration

    @cached_property
    def arc(self) -> np.ndarray:
        """Return d(u, v, theta)/dx (3, n) of ``Stride.arc``."""
        first, second = (planar.planar_pose(step.step) for step in self.stride.half_steps)
        sole, d_compose = planar.compose(first, planar.mirror_pose(second))
        d_sole = d_compose[:, :3] @ self.half_steps[0].step \
            + d_compose[:, 3:] @ _MIRROR @ self.half_steps[1].step
        displacement, d_conjugate = planar.conjugate(sole, self.stride.reference_frame)
        d_displacement = d_conjugate[:, :3] @ d_sole \
            + d_conjugate[:, 3:] @ (_REFERENCE @ self.local.pose_maps[0])
        return planar.log(displacement)[1] @ d_displacement


class StrideDerivativeEvaluator:
    """Computes :class:`StrideDerivatives` on the grids of the stride's two half steps.

    Args:
        robot: the biped.
        evaluators: the value passes of the right- and the left-stance half step.
        parametrisation: the stride's variables.
    """

    def __init__(self, robot: RobotModel, evaluators: tuple[GridEvaluator, GridEvaluator],
                 parametrisation: StrideParametrisation) -> None:
        self.robot, self.parametrisation = robot, parametrisation
        self.half_steps = tuple(HalfStepEvaluator(robot, evaluator, parametrisation, k)
                                for k, evaluator in enumerate(evaluators))

    def evaluate(self, stride: Stride, evaluations: tuple[GridEvaluation, GridEvaluation]
                 ) -> StrideDerivatives:
        """Return the (lazy) derivatives of the stride whose half steps gave ``evaluations``."""
        local = StrideLocalJacobians(self.robot, stride, self.parametrisation)
        records = tuple(evaluator.evaluate_in_stride(ev, local)
                        for evaluator, ev in zip(self.half_steps, evaluations))
        return StrideDerivatives(stride, records, local)


__all__ = ["HalfStepDerivatives", "HalfStepEvaluator", "StrideDerivativeEvaluator",
           "StrideDerivatives", "StrideLocalJacobians"]
