"""Parametrisations of the transition half steps: gait initiation and termination.

Both are right-stance half steps on the same three-segment C2 cubic splines as the cycle
(knots q_i, q_int1, q_int2, q_f, dq_i, dq_f; module ``gait.spline``), optimised with the
cycle's terms; only which knots are fixed differs:

* :class:`InitiationParametrisation`: from rest at q_s (the end of the weight shift:
  dq_i = 0) to the cycle's pre-impact state (q_f, dq^-), both fixed, so the spline meets
  them exactly and the cycle's own impact follows. The joint accelerations at t = 0 are
  zero as well (the weight shift ends at rest with zero acceleration, so the torques do not
  jump where the phases join): ddq(0) is linear in the knots with a non-zero coefficient
  5.6 / h^2 (h = Ts / 3) on q_int1, so q_int1 is eliminated and the variables are q_int2
  (12). ``zero_start_acceleration=False`` keeps q_int1 free (24 variables).
* :class:`TerminationParametrisation`: from the cycle's post-impact state (q_i, dq_i of the
  cyclic half step, which is E-mirrored) to the standing pose q_f with a free pre-impact
  velocity dq^-; variables q_int1, q_int2, dq^- (36). Its impact is the double-support impact
  (``robot.double_support_impact``: both soles stay down), with the pre-impact accelerations.

Either may append the duration Ts [s] as the last variable (``duration_bounds``). With Ts
fixed the knots are affine in x and the exact derivatives of module
``transition_derivatives`` apply (``exact``); with Ts free the problem uses forward
differences.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.gait.spline import end_acceleration_rows, knot_matrix
from spejbl_gait_planner.nlp.evaluation import GridEvaluator
from spejbl_gait_planner.nlp.parametrisation import Parametrisation
from spejbl_gait_planner.nlp.transition_derivatives import (LandingModel,
                                                            TransitionDerivativeEvaluator)
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.robot.double_support_impact import (double_support_impact,
                                                             DoubleSupportImpact)
from spejbl_gait_planner.robot.kinematics import DoubleSupportPose
from spejbl_gait_planner.robot.model import RobotModel

JOINTS = 12


def _check_duration(duration: float, bounds: tuple[float, float] | None) -> None:
    if not (np.isfinite(duration) and duration > 0.0):
        raise ValueError(f"transition duration must be finite and > 0 s, got {duration!r}")
    if bounds is not None and not (0.0 < bounds[0] <= duration <= bounds[1]):
        raise ValueError(f"transition duration bounds must hold the duration {duration!r} s "
                         f"and be > 0, got {bounds!r}")


class _TransitionParametrisation(Parametrisation):
    """Shared bounds, duration and spline rows of the transition parametrisations."""

    def __init__(self, robot: RobotModel, blocks: list[tuple[np.ndarray, np.ndarray]],
                 duration: float, duration_bounds: tuple[float, float] | None) -> None:
        _check_duration(duration, duration_bounds)
        self.robot = robot
        self.nominal_duration = float(duration)
        self.duration = None if duration_bounds is not None else float(duration)
        lower = [block[0] for block in blocks]
        upper = [block[1] for block in blocks]
        if duration_bounds is not None:
            lower.append([duration_bounds[0]])
            upper.append([duration_bounds[1]])
        self.lower, self.upper = np.concatenate(lower), np.concatenate(upper)

    @property
    def exact(self) -> bool:  # type: ignore[override]
        """Exact derivatives exist when Ts is fixed (module ``transition_derivatives``)."""
        return self.duration is not None

    def knot_jacobian(self) -> np.ndarray:
        """Return the constant dK/dx (6, 12, n) (Ts fixed)."""
        raise NotImplementedError

    def derivative_evaluator(self, robot: RobotModel, evaluator: GridEvaluator
                             ) -> TransitionDerivativeEvaluator:
        """Return the transition's exact derivative pass (Ts fixed)."""
        if self.duration is None:
            raise ValueError("no exact derivatives with a free transition duration")
        return TransitionDerivativeEvaluator(robot, evaluator, self.knot_jacobian())

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        x = np.asarray(x, dtype=float)
        if x.shape != self.lower.shape:
            raise ValueError(f"expected {self.lower.size} transition variables, got {x.shape}")
        if self.duration is None:
            return x[:-1], float(x[-1])
        return x, self.duration

    def _given(self, x0: np.ndarray) -> np.ndarray:
        """Return the caller's start x0: its variables, the duration appended when free."""
        return self._with_duration(np.asarray(x0, dtype=float)[:self.lower.size
                                                               - (self.duration is None)])

    def _with_duration(self, knots: np.ndarray) -> np.ndarray:
        x = np.asarray(knots, dtype=float)
        if self.duration is None:
            x = np.append(x, self.nominal_duration)
        return np.clip(x, self.lower, self.upper)


class InitiationParametrisation(_TransitionParametrisation):
    """Rest at q_s -> the cycle's (q_f, dq^-) (module docstring).

    Args:
        robot: the biped.
        start: q_s (12,) [rad], the end of the weight shift (left sole unloaded).
        cyclic: the cyclic half step (its q_f, dq^-, impact, step and pose are kept).
        duration: Ts [s] (the start value when ``duration_bounds`` are given).
        zero_start_acceleration: eliminate q_int1 so that ddq(0) = 0.
        duration_bounds: (min, max) Ts [s] to make Ts a variable, or None.
    """

    def __init__(self, robot: RobotModel, start: np.ndarray, cyclic: HalfStep,
                 duration: float, zero_start_acceleration: bool = True,
                 duration_bounds: tuple[float, float] | None = None) -> None:
        limits = robot.limits
        blocks = [(limits.lower, limits.upper)] * (1 if zero_start_acceleration else 2)
        super().__init__(robot, blocks, duration, duration_bounds)
        self.start = np.asarray(start, dtype=float).copy()
        self.cyclic = cyclic
        self.zero_start_acceleration = zero_start_acceleration

    def q_int1(self, q_int2: np.ndarray, duration: float) -> np.ndarray:
        """Return the first intermediate knot (12,) [rad] that makes ddq(0) = 0."""
        row, _ = end_acceleration_rows(duration)
        fixed = row[0] * self.start + row[2] * q_int2 + row[3] * self.cyclic.q_final \
            + row[5] * self.cyclic.dq_before_impact
        return -fixed / row[1]

    def knot_jacobian(self) -> np.ndarray:
        """Return dK/dx: q_int2 (and q_int1) free; q_int1 = c q_int2 + const when eliminated."""
        count = self.variable_count - (self.duration is None)
        jacobian = np.zeros((6, JOINTS, count))
        eye = np.eye(JOINTS)
        if self.zero_start_acceleration:
            row, _ = end_acceleration_rows(self.nominal_duration)
            jacobian[1] = -row[2] / row[1] * eye
            jacobian[2] = eye
        else:
            jacobian[1, :, :JOINTS], jacobian[2, :, JOINTS:] = eye, eye
        return jacobian

    def half_step(self, x: np.ndarray, data: pin.Data | None = None) -> HalfStep:
        """Return the initiation half step of x (q_int2 [, q_int1 first] [, Ts])."""
        knots, duration = self._split(x)
        if self.zero_start_acceleration:
            q_int2 = knots
            q_int1 = self.q_int1(q_int2, duration)
        else:
            q_int1, q_int2 = knots[:JOINTS], knots[JOINTS:]
        cyclic = self.cyclic
        zero = np.zeros(JOINTS)
        parameters = GaitParameters(q_int1=q_int1.copy(), q_int2=q_int2.copy(),
                                    dq_minus=cyclic.dq_before_impact.copy(),
                                    pose=cyclic.parameters.pose)
        return HalfStep(duration=duration, parameters=parameters, q_initial=self.start.copy(),
                        q_final=cyclic.q_final.copy(), dq_initial=zero,
                        dq_before_impact=cyclic.dq_before_impact.copy(), impact=cyclic.impact,
                        knots=knot_matrix(self.start, q_int1, q_int2, cyclic.q_final, zero,
                                          cyclic.dq_before_impact),
                        step=cyclic.step.copy())

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return x0, or the cycle's own q_int2 (and q_int1): its second half lands alike."""
        if x0 is not None:
            return self._given(x0)
        parameters = self.cyclic.parameters
        guess = parameters.q_int2 if self.zero_start_acceleration else np.concatenate(
            [parameters.q_int1, parameters.q_int2])
        return self._with_duration(guess)


class TerminationParametrisation(_TransitionParametrisation):
    """The cycle's post-impact state -> standing q_f, free dq^- (module docstring).

    Args:
        robot: the biped.
        cyclic: the cyclic half step (its q_i and dq_i start the termination).
        end: the standing configuration (12,) [rad]; end_pose: its double-support pose.
        constraints: the gait file's margins (the impact's CoP margin, min normal impulse).
        friction: mu of the impact's friction cones.
        duration, duration_bounds: as :class:`InitiationParametrisation`.
    """

    def __init__(self, robot: RobotModel, cyclic: HalfStep, end: np.ndarray,
                 end_pose: DoubleSupportPose, constraints: ConstraintOptions, friction: float,
                 duration: float, duration_bounds: tuple[float, float] | None = None) -> None:
        limits = robot.limits
        blocks = [(limits.lower, limits.upper)] * 2 + [(-limits.velocity, limits.velocity)]
        super().__init__(robot, blocks, duration, duration_bounds)
        self.cyclic = cyclic
        self.end = np.asarray(end, dtype=float).copy()
        self.end_pose = end_pose
        self.constraints = constraints
        self.friction = float(friction)
        self.model = LandingModel(robot, self.end, self.friction, constraints.cop_margin,
                                  constraints.min_normal_impulse)

    def landing(self, dq_minus: np.ndarray, ddq_before: np.ndarray,
                data: pin.Data | None = None, reference: bool = False) -> DoubleSupportImpact:
        """Return the double-support impact at the standing q for (q_dot^-, ddq(Ts)).

        The optimiser uses the linear maps of ``model`` (:class:`LandingModel`);
        ``reference=True`` solves ``double_support_impact`` itself.
        """
        if reference:
            return double_support_impact(
                self.robot, self.end, dq_minus, self.friction, self.constraints.cop_margin,
                self.constraints.min_normal_impulse, ddq_before=ddq_before, data=data)
        return self.model.impact(dq_minus, ddq_before)

    def end_acceleration(self, half_step: HalfStep) -> np.ndarray:
        """Return ddq(Ts) (12,) [rad/s^2] of a half step of this parametrisation."""
        _, row = end_acceleration_rows(half_step.duration)
        return row @ half_step.knots

    def knot_jacobian(self) -> np.ndarray:
        """Return dK/dx: q_int1, q_int2 and dq^- are the variables."""
        jacobian = np.zeros((6, JOINTS, 3 * JOINTS))
        eye = np.eye(JOINTS)
        jacobian[1, :, :JOINTS] = eye
        jacobian[2, :, JOINTS:2 * JOINTS] = eye
        jacobian[5, :, 2 * JOINTS:] = eye
        return jacobian

    def derivative_evaluator(self, robot: RobotModel, evaluator: GridEvaluator
                             ) -> TransitionDerivativeEvaluator:
        """Return the exact derivative pass, with the landing impact's (Ts fixed)."""
        if self.duration is None:
            raise ValueError("no exact derivatives with a free transition duration")
        return TransitionDerivativeEvaluator(robot, evaluator, self.knot_jacobian(),
                                             self.model)

    def half_step(self, x: np.ndarray, data: pin.Data | None = None) -> HalfStep:
        """Return the termination half step of x (q_int1, q_int2, dq^- [, Ts])."""
        knots, duration = self._split(x)
        q_int1, q_int2 = knots[:JOINTS], knots[JOINTS:2 * JOINTS]
        dq_minus = knots[2 * JOINTS:3 * JOINTS]
        cyclic = self.cyclic
        matrix = knot_matrix(cyclic.q_initial, q_int1, q_int2, self.end, cyclic.dq_initial,
                             dq_minus)
        ddq_before = end_acceleration_rows(duration)[1] @ matrix
        impact = self.landing(dq_minus, ddq_before, data)
        parameters = GaitParameters(q_int1=q_int1.copy(), q_int2=q_int2.copy(),
                                    dq_minus=dq_minus.copy(), pose=self.end_pose)
        return HalfStep(duration=duration, parameters=parameters,
                        q_initial=cyclic.q_initial.copy(), q_final=self.end.copy(),
                        dq_initial=cyclic.dq_initial.copy(), dq_before_impact=dq_minus.copy(),
                        impact=impact, knots=matrix,
                        step=self.end_pose.swing_foot_pose())

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return x0, or the cycle's q_int1, q_int2 and a third of its dq^-."""
        if x0 is not None:
            return self._given(x0)
        parameters = self.cyclic.parameters
        return self._with_duration(np.concatenate(
            [parameters.q_int1, parameters.q_int2, parameters.dq_minus / 3.0]))


def initiation_residual(parametrisation: InitiationParametrisation):
    """Return residual(robot, half_step): the initiation's boundary mismatch [rad, rad/s].

    q(0) = q_s, dq(0) = 0, ddq(0) = 0 (when eliminated), q(Ts) = q_f and dq(Ts) = dq^- of
    the cycle.
    """
    def residual(robot: RobotModel, half_step: HalfStep) -> float:
        q, dq, ddq = half_step.sample(np.array([0.0, half_step.duration]))
        cyclic = parametrisation.cyclic
        parts = [q[0] - parametrisation.start, dq[0], q[1] - cyclic.q_final,
                 dq[1] - cyclic.dq_before_impact]
        if parametrisation.zero_start_acceleration:
            parts.append(ddq[0] * half_step.duration ** 2)  # rad: the scale of a knot
        return float(max(np.abs(part).max() for part in parts))
    return residual


def termination_residual(parametrisation: TerminationParametrisation):
    """Return residual(robot, half_step): the termination's boundary mismatch.

    q(0), dq(0) = the cycle's q_i, dq_i; q(Ts) = the standing q; dq(Ts) = dq^-; the left
    sole flat on the ground at Ts [m, rad]; both soles at rest after the impact (the
    impact's sole velocities, from its KKT solution) [m/s].
    """
    def residual(robot: RobotModel, half_step: HalfStep) -> float:
        from spejbl_gait_planner.robot.kinematics import frame_placements

        q, dq, _ = half_step.sample(np.array([0.0, half_step.duration]))
        cyclic = parametrisation.cyclic
        sole = frame_placements(robot, q[1], ["l_sole"])["l_sole"]
        parts = [q[0] - cyclic.q_initial, dq[0] - cyclic.dq_initial,
                 q[1] - parametrisation.end, dq[1] - half_step.dq_before_impact,
                 np.array([sole[2, 3]]), sole[:3, 2] - [0.0, 0.0, 1.0],
                 _sole_velocities_after(robot, half_step)]
        return float(max(np.abs(part).max() for part in parts))
    return residual


def _sole_velocities_after(robot: RobotModel, half_step: HalfStep) -> np.ndarray:
    """Spatial velocities (12,) of both soles after the impact (right sole fixed)."""
    data = robot.new_data()
    configuration = robot.pin_configuration(half_step.q_final)
    velocity = np.concatenate([np.zeros(6), half_step.impact.dq_after])
    pin.forwardKinematics(robot.model, data, configuration, velocity)
    return np.concatenate([pin.getFrameVelocity(robot.model, data, robot.frame_ids[name],
                                                pin.LOCAL).vector
                           for name in ("r_sole", "l_sole")])


__all__ = ["InitiationParametrisation", "TerminationParametrisation",
           "initiation_residual", "termination_residual"]
