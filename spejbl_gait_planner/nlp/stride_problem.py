"""The nonlinear program of a stride: the program (28) over two half steps.

:class:`StrideProblem` offers the optimisers (``solve.sqp``, SciPy's SLSQP in
``solve.solver``) the interface of :class:`~spejbl_gait_planner.nlp.problem.GaitProblem`
(scaled cost, rows, their Jacobians, bounds), for the variables of a
:class:`~spejbl_gait_planner.nlp.stride_parametrisation.StrideParametrisation`. Each
inequality family of ``stride_terms.stride_families`` is evaluated on both half steps (rows
family by family, the right-stance half step's first), with the straight gait's tightened
context; the equality rows and the cost are the stride's own (``stride_terms``). Everything
computed for the last x is cached, as in ``GaitProblem``.
"""

from __future__ import annotations


import numpy as np

from spejbl_gait_planner.gait.stride import STANCES, Stride, TurningCommand
from spejbl_gait_planner.nlp.candidate import Candidate, CandidateRows
from spejbl_gait_planner.nlp.evaluation import GridEvaluator
from spejbl_gait_planner.nlp.problem import optimiser_context, optimiser_grid, problem_friction
from spejbl_gait_planner.nlp.stride_derivatives import StrideDerivativeEvaluator, StrideDerivatives
from spejbl_gait_planner.nlp.stride_parametrisation import StrideParametrisation
from spejbl_gait_planner.nlp.stride_terms import (StrideCriterion, StrideEvaluation,
                                                  stride_families, StrideVelocity)
from spejbl_gait_planner.nlp.terms import InequalityFamily
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel


def row_name(family: InequalityFamily, stance: int) -> str:
    """Return the name of a family's rows on one half step, e.g. ``torque (left stance)``."""
    return f"{family.name} ({STANCES[stance]} stance)"


class StrideProblem(CandidateRows):
    """Cost, rows, bounds and Jacobians of the stride optimisation (module docstring).

    Args:
        robot: the biped.
        options: the gait options (grid, margins, gradient mode, Ts fixed or bounded).
        command: vx, vy and wz of the stride.
        cost_scale: J at the starting point (the optimiser sees J / cost_scale).
        extra_families: inequality families added to ``stride_families`` (both half steps).

    Attributes:
        parametrisation: the stride's variables.
        cost_term: the :class:`StrideCriterion`.
        families: the inequality families (each on both half steps).
        equality_families: the stride's equality rows (:class:`StrideVelocity`).
        blocks: (family, stance) of each block of inequality rows, in row order.
    """

    def __init__(self, robot: RobotModel, options: GaitOptions, command: TurningCommand,
                 cost_scale: float = 1.0, extra_families: tuple[InequalityFamily, ...] = ()
                 ) -> None:
        self.robot, self.options, self.command = robot, options, command
        self.parametrisation = StrideParametrisation(robot, options, command)
        self.lower, self.upper = self.parametrisation.lower, self.parametrisation.upper
        self.variable_count = self.lower.size
        self.cost_term = StrideCriterion(per_time=command.in_place, scale=cost_scale)
        self.families = stride_families(options, command) + list(extra_families)
        self.equality_families = [StrideVelocity(command)]
        self.blocks = [(family, stance) for family in self.families for stance in (0, 1)]
        self.friction = problem_friction(robot, options)
        self.context = optimiser_context(robot, options)
        self.evaluators = tuple(GridEvaluator(robot, options.step_duration,
                                              optimiser_grid(options)) for _ in STANCES)
        self._data = robot.new_data()
        self._derivatives: StrideDerivativeEvaluator | None = None
        self._last: Candidate | None = None
        self._sizes: list[int] | None = None
        self.evaluations = 0

    @property
    def cost_scale(self) -> float:
        """Return the cost's divisor (J at the starting point)."""
        return self.cost_term.scale

    @property
    def has_equalities(self) -> bool:
        """Tell whether the problem has equality rows (always: vy is commanded)."""
        return True

    @property
    def exact(self) -> bool:
        """Tell whether derivatives come from the chain rule (else forward differences)."""
        return self.options.solver.gradient == "exact"

    # -- values -----------------------------------------------------------------------
    def stride(self, x: np.ndarray) -> Stride:
        """Build the stride of the variables x."""
        return self.parametrisation.stride(x, self._data)

    def _candidate(self, x: np.ndarray) -> Candidate:
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        last = self._last
        if last is not None and last.key == key:
            return last
        stride = self.stride(x)
        pairs = zip(self.evaluators, stride.half_steps)
        evaluation = StrideEvaluation(stride, tuple(evaluator.evaluate(step)
                                                    for evaluator, step in pairs))
        self.evaluations += 1
        blocks = [family.values(evaluation.half_steps[stance], self.context)
                  for family, stance in self.blocks]
        if self._sizes is None:
            self._sizes = [block.size for block in blocks]
        equalities = np.concatenate([family.values(evaluation, self.context)
                                     for family in self.equality_families])
        self._last = Candidate(x=x.copy(), key=key, evaluation=evaluation,
                               cost=self.cost_term.value(evaluation) / self.cost_scale,
                               inequalities=np.concatenate(blocks), equalities=equalities)
        return self._last

    def evaluate(self, x: np.ndarray) -> StrideEvaluation:
        """Return both half steps' samples of x (cached for the last x)."""
        return self._candidate(x).evaluation

    # -- derivatives ------------------------------------------------------------------
    def derivatives(self, x: np.ndarray) -> StrideDerivatives:
        """Return the exact derivatives of the candidate (cached for the last x)."""
        candidate = self._candidate(x)
        if candidate.derivatives is None:
            if self._derivatives is None:
                self._derivatives = StrideDerivativeEvaluator(self.robot, self.evaluators,
                                                              self.parametrisation)
            candidate.derivatives = self._derivatives.evaluate(
                candidate.evaluation.stride, candidate.evaluation.half_steps)
        return candidate.derivatives

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Return the derivative (n,) of the scaled cost."""
        if not self.exact:
            return self.jacobians(x)[0]
        return self.cost_term.gradient(self.evaluate(x), self.derivatives(x)) / self.cost_scale

    def gauss_newton(self, x: np.ndarray) -> np.ndarray | None:
        """Return the Gauss-Newton Hessian (n, n) of the scaled cost, or None."""
        if not self.exact:
            return None
        hessian = self.cost_term.gauss_newton(self.evaluate(x), self.derivatives(x))
        return None if hessian is None else hessian / self.cost_scale

    def inequality_jacobian(self, x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Return the Jacobian of the inequality rows (m, n), or only of sorted ``rows``."""
        if rows is None or not self.exact:
            full = self.jacobians(x)[1]
            return full if rows is None else full[rows]
        candidate, d = self._candidate(x), self.derivatives(x)
        rows = np.asarray(rows, dtype=int)
        result = np.empty((rows.size, self.variable_count))
        for (family, stance), part in zip(self.blocks, self._slices()):
            lo, hi = np.searchsorted(rows, [part.start, part.stop])
            if hi > lo:
                ev, dk = candidate.evaluation.half_steps[stance], d.half_steps[stance]
                local = rows[lo:hi] - part.start
                if local.size == part.stop - part.start:
                    family.jacobian(ev, self.context, dk, out=result[lo:hi])
                else:
                    result[lo:hi] = family.jacobian_rows(ev, self.context, dk, local)
        return result

    def equality_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Return the Jacobian (m_eq, n) of the equality rows."""
        if not self.exact:
            return self.jacobians(x)[2]
        return self._equality_jacobian(self._candidate(x), self.derivatives(x))

    def _equality_jacobian(self, candidate: Candidate, d: StrideDerivatives) -> np.ndarray:
        return np.vstack([family.jacobian(candidate.evaluation, self.context, d)
                          for family in self.equality_families])

    def jacobians(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the cost gradient, the inequality and the equality Jacobians."""
        candidate = self._candidate(x)
        if candidate.jacobians is None:
            if self.exact:
                d = self.derivatives(x)
                gradient = self.cost_term.gradient(candidate.evaluation, d) / self.cost_scale
                candidate.jacobians = (gradient, self.inequality_jacobian(
                    x, np.arange(candidate.inequalities.size)),
                    self._equality_jacobian(candidate, d))
            else:
                candidate.jacobians = self.finite_difference_jacobians(candidate.x)
        return candidate.jacobians

    # -- reporting --------------------------------------------------------------------
    def _slices(self) -> list[slice]:
        if self._sizes is None:
            raise RuntimeError("evaluate the problem once before asking for row slices")
        starts = np.concatenate([[0], np.cumsum(self._sizes)])
        return [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]

    def family_slices(self) -> dict[str, slice]:
        """Return the row range of each family on each half step (``row_name``)."""
        return {row_name(family, stance): part
                for (family, stance), part in zip(self.blocks, self._slices())}

    def violations(self, x: np.ndarray, tolerance: float = 0.0) -> list[tuple[str, float]]:
        """Return (rows, largest scaled violation) of every violated block, worst first."""
        candidate = self._candidate(x)
        worst = [(row_name(family, stance), family.worst_violation(candidate.inequalities[part]))
                 for (family, stance), part in zip(self.blocks, self._slices())]
        worst += [(family.name, family.worst_violation(
            family.values(candidate.evaluation, self.context)))
            for family in self.equality_families]
        return sorted([(name, value) for name, value in worst
                       if not np.isfinite(value) or value > tolerance], key=lambda item: -item[1])

    def set_cost_scale(self, scale: float) -> None:
        """Set the cost's divisor (finite, > 0) and forget the cached candidate."""
        if not np.isfinite(scale) or scale <= 0.0:
            raise ValueError(f"cost scale must be finite and > 0, got {scale!r}")
        self.cost_term.scale = float(scale)
        self._last = None


def build_stride_problem(robot: RobotModel, options: GaitOptions, command: TurningCommand,
                         x0: np.ndarray | None = None,
                         extra_families: tuple[InequalityFamily, ...] = ()) -> StrideProblem:
    """Compose the stride problem, its cost scaled at x0 (default: the initial walk).

    Args:
        robot: the biped.
        options: the gait options.
        command: vx, vy and wz.
        x0: the stride variables (or a straight half step's, ``StrideParametrisation.initial``).
        extra_families: more inequality families (both half steps).
    """
    problem = StrideProblem(robot, options, command, extra_families=extra_families)
    x0 = problem.parametrisation.initial(x0)
    first = problem.cost_term.value(problem.evaluate(x0))
    problem.set_cost_scale(first if np.isfinite(first) and first > 1e-9 else 1.0)
    problem.evaluate(x0)
    return problem


__all__ = ["StrideProblem", "build_stride_problem", "row_name"]
