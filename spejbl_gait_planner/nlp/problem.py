"""The nonlinear program (28): minimise J_Gamma(p) subject to g_i(p) >= 0, h_j(p) = 0.

``build_problem`` composes an inspectable :class:`GaitProblem` from terms (module ``terms``):
the cost (:class:`~spejbl_gait_planner.nlp.costs.criterion.TorqueCriterion`, its scale fixed at the
initial guess), the inequality families (``constraints.default_families`` plus any extra
families the caller passes) and the equality families (the prescribed velocity). The problem
caches everything computed for the last parameter vector, so the cost, the constraints and
their Jacobians for one candidate share a single pass over the grid; the exact derivatives
(``options.solver.gradient == "exact"``, module ``derivatives``) add one derivative pass that
reuses that evaluation, and Jacobian rows can be asked for a subset of rows only.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from spejbl_gait_planner.nlp.constraints.paper import constraint_terms
from spejbl_gait_planner.nlp.costs.criterion import TorqueCriterion
from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives, DerivativeEvaluator
from spejbl_gait_planner.nlp.candidate import Candidate, CandidateRows
from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator, uniform_grid
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.nlp.parametrisation import (CyclicParametrisation, half_step_of,
                                                     initial_variables, Parametrisation)
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.nlp.terms import (ConstraintContext, Cost, EqualityFamily,
                                           InequalityFamily, RowFamily, violated_families)

#: Factor on the torque, speed and joint limits inside the optimiser, so that the dense
#: verification holds between samples of the coarser optimisation grid (each family
#: tightens its own margins likewise, ``RowFamily.tightenings``).
LIMIT_SAFETY = 0.99
#: Extra samples inside the first and last grid interval (lift-off and touch-down).
END_REFINEMENT = 3


Term = Cost | InequalityFamily | EqualityFamily


class GaitProblem(CandidateRows):
    """Cost, constraints, bounds and Jacobians of the gait optimisation, built from terms.

    Args:
        robot: the biped.
        options: the gait options (grid, margins, gradient mode).
        terms: exactly one :class:`Cost`, then inequality and equality families (their
            order is the row order).
        evaluator: the value pass on the optimiser's grid (default: built from options).
        parametrisation: x -> half step, bounds, exactness (default: the cyclic half step).

    Attributes:
        robot, options: inputs.
        cost_term: the cost; the optimiser sees cost_term.value / cost_term.scale.
        families: the inequality families (values >= 0 when feasible).
        equality_families: the equality families (values = 0 when feasible).
        friction: mu used by the friction cones.
        times: the optimiser's time grid [s] (of the last evaluated Ts).
        context: the (tightened) context the families are evaluated with.
        parametrisation: the map x -> half step (module ``parametrisation``).
        lower, upper: bounds of the variables (cyclic: the 43 parameters, then Ts if free).
        variable_count: cyclic: 43, or 44 when Ts is free (``parameters.DURATION_INDEX``).
        evaluator: the value pass on ``times`` (one per candidate, cached for the last x).
        evaluations: number of grid evaluations so far.
        derivative_evaluations: number of exact derivative passes so far.
    """

    def __init__(self, robot: RobotModel, options: GaitOptions, terms: Sequence[Term],
                 evaluator: GridEvaluator | None = None,
                 parametrisation: Parametrisation | None = None) -> None:
        costs = [term for term in terms if isinstance(term, Cost)]
        if len(costs) != 1:
            raise ValueError(f"a gait problem needs exactly one Cost term, got {len(costs)}")
        unknown = [term for term in terms if not isinstance(term, (Cost, RowFamily))]
        if unknown:
            raise TypeError(f"not a problem term: {unknown!r}")
        self.robot = robot
        self.options = options
        self.cost_term: Cost = costs[0]
        self.families: list[InequalityFamily] = [
            term for term in terms if isinstance(term, InequalityFamily)]
        self.equality_families: list[EqualityFamily] = [
            term for term in terms if isinstance(term, EqualityFamily)]
        self.friction = problem_friction(robot, options)
        if evaluator is None:
            evaluator = GridEvaluator(robot, options.step_duration, optimiser_grid(options))
        self.evaluator = evaluator
        self._half_step_data = robot.new_data()
        self.context = optimiser_context(robot, options)
        self.parametrisation = parametrisation if parametrisation is not None else \
            CyclicParametrisation(robot, options)
        self.lower, self.upper = self.parametrisation.lower, self.parametrisation.upper
        self.variable_count = self.lower.size
        self.evaluations = 0
        self.derivative_evaluations = 0
        self._derivatives: DerivativeEvaluator | None = None
        self._last: Candidate | None = None
        self._sizes: list[int] | None = None

    @property
    def times(self) -> np.ndarray:
        """Return the optimiser's time grid [s] (it stretches with Ts when Ts is free)."""
        return self.evaluator.times

    # -- values -----------------------------------------------------------------------
    @property
    def cost_scale(self) -> float:
        """J at the initial guess (fixed when the problem is built)."""
        return self.cost_term.scale

    def _candidate(self, x: np.ndarray) -> Candidate:
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        last = self._last
        if last is not None and last.key == key and last.x.shape == x.shape:
            return last
        half_step = self.half_step(x)
        evaluation = self.evaluator.evaluate(half_step)
        self.evaluations += 1
        blocks = [family.values(evaluation, self.context) for family in self.families]
        if self._sizes is None:
            self._sizes = [block.size for block in blocks]
        equalities = [family.values(evaluation, self.context)
                      for family in self.equality_families]
        self._last = Candidate(
            x=x.copy(), key=key, evaluation=evaluation,
            cost=self.cost_term.value(evaluation) / self.cost_term.scale,
            inequalities=np.concatenate(blocks) if blocks else np.zeros(0),
            equalities=np.concatenate(equalities) if equalities else np.zeros(0))
        return self._last

    def half_step(self, x: np.ndarray) -> HalfStep:
        """Build the half step of the variables x (the parametrisation's)."""
        return self.parametrisation.half_step(x, self._half_step_data)

    def evaluate(self, x: np.ndarray) -> GridEvaluation:
        """Evaluate parameter vector x on the grid (cached for the last x)."""
        return self._candidate(x).evaluation

    @property
    def has_equalities(self) -> bool:
        """Tell whether the problem has equality rows (e.g. a prescribed velocity)."""
        return bool(self.equality_families)

    # -- derivatives ------------------------------------------------------------------
    @property
    def derivative_evaluator(self) -> DerivativeEvaluator:
        """Return the derivative pass on this problem's grid (created on first use)."""
        if self._derivatives is None:
            self._derivatives = self.parametrisation.derivative_evaluator(self.robot,
                                                                          self.evaluator)
        return self._derivatives

    @property
    def exact(self) -> bool:
        """Tell whether derivatives come from the chain rule (else forward differences)."""
        return self.options.solver.gradient == "exact" and self.parametrisation.exact

    def derivatives(self, x: np.ndarray) -> CandidateDerivatives:
        """Return the exact derivatives of the candidate's samples (cached for the last x)."""
        candidate = self._candidate(x)
        if candidate.derivatives is None:
            candidate.derivatives = self.derivative_evaluator.evaluate(candidate.evaluation)
            self.derivative_evaluations += 1
        return candidate.derivatives

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Gradient (n,) of the scaled cost."""
        if not self.exact:
            return self.jacobians(x)[0]
        candidate = self._candidate(x)
        return self.cost_term.gradient(candidate.evaluation, self.derivatives(x)) \
            / self.cost_term.scale

    def gauss_newton(self, x: np.ndarray) -> np.ndarray | None:
        """Gauss-Newton Hessian (n, n) of the scaled cost, or None (not exact / undefined)."""
        if not self.exact:
            return None
        hessian = self.cost_term.gauss_newton(self._candidate(x).evaluation,
                                              self.derivatives(x))
        return None if hessian is None else hessian / self.cost_term.scale

    def inequality_jacobian(self, x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Jacobian of the inequality rows (m, n), or only of ``rows`` (sorted indices).

        With exact derivatives only the asked rows are computed (each family's
        ``jacobian_rows``); with forward differences the whole Jacobian is selected from.
        """
        if rows is None or not self.exact:
            full = self.jacobians(x)[1]
            return full if rows is None else full[rows]
        candidate = self._candidate(x)
        d = self.derivatives(x)
        rows = np.asarray(rows, dtype=int)
        result = np.empty((rows.size, self.variable_count))
        for family, part in zip(self.families, self.family_slices().values()):
            lo, hi = np.searchsorted(rows, [part.start, part.stop])
            if hi > lo:
                local = rows[lo:hi] - part.start
                if local.size == part.stop - part.start:
                    family.jacobian(candidate.evaluation, self.context, d, out=result[lo:hi])
                else:
                    result[lo:hi] = family.jacobian_rows(candidate.evaluation, self.context,
                                                         d, local)
        return result

    def equality_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Jacobian (m_eq, n) of the equality rows (alone, with exact derivatives)."""
        candidate = self._candidate(x)
        if candidate.jacobians is not None or not self.exact:
            return self.jacobians(x)[2]
        return self._equality_jacobian(candidate, self.derivatives(x))

    def _equality_jacobian(self, candidate: Candidate, d: CandidateDerivatives
                           ) -> np.ndarray:
        jac_eq = np.empty((candidate.equalities.size, self.variable_count))
        start = 0
        for family, size in zip(self.equality_families, self._equality_sizes(candidate)):
            family.jacobian(candidate.evaluation, self.context, d,
                            out=jac_eq[start:start + size])
            start += size
        return jac_eq

    def jacobians(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient of the cost (n,), Jacobians of all inequalities (m, n) and equalities.

        Uses the mode set in ``options.solver.gradient``; both share one cache per x.
        """
        candidate = self._candidate(x)
        if candidate.jacobians is None:
            if self.exact:
                candidate.jacobians = self._exact_jacobians(candidate)
            else:
                candidate.jacobians = self.finite_difference_jacobians(candidate.x)
        return candidate.jacobians

    def _exact_jacobians(self, candidate: Candidate
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One derivative pass; every family writes its rows into the stacked Jacobians."""
        d = self.derivatives(candidate.x)
        ev = candidate.evaluation
        gradient = self.cost_term.gradient(ev, d) / self.cost_term.scale
        jac_ineq = np.empty((candidate.inequalities.size, self.variable_count))
        for family, part in zip(self.families, self.family_slices().values()):
            family.jacobian(ev, self.context, d, out=jac_ineq[part])
        return gradient, jac_ineq, self._equality_jacobian(candidate, d)

    def _equality_sizes(self, candidate: Candidate) -> list[int]:
        return [family.values(candidate.evaluation, self.context).size
                for family in self.equality_families]

    # -- reporting --------------------------------------------------------------------
    def family_slices(self) -> dict[str, slice]:
        """Row range of each family in the inequality vector."""
        if self._sizes is None:
            raise RuntimeError("evaluate the problem once before asking for row slices")
        slices, start = {}, 0
        for family, size in zip(self.families, self._sizes):
            slices[family.name] = slice(start, start + size)
            start += size
        return slices

    def violations(self, x: np.ndarray, tolerance: float = 0.0) -> list[tuple[str, float]]:
        """(family, largest scaled violation) for every violated family, worst first."""
        candidate = self._candidate(x)
        blocks = [(family, candidate.inequalities[part])
                  for family, part in zip(self.families, self.family_slices().values())]
        start = 0
        for family, size in zip(self.equality_families, self._equality_sizes(candidate)):
            blocks.append((family, candidate.equalities[start:start + size]))
            start += size
        return violated_families(blocks, lambda family: tolerance)


def problem_friction(robot: RobotModel, options: GaitOptions) -> float:
    """Return mu: the options' override, else the robot's."""
    return (options.friction_coefficient if options.friction_coefficient is not None
            else robot.config.friction_coefficient)


def optimiser_context(robot: RobotModel, options: GaitOptions) -> ConstraintContext:
    """Return the constraint context the optimiser holds its families to.

    Each family tightens the bounds it reads (``tighten``), the torque and speed limits are
    scaled by ``LIMIT_SAFETY``, mu comes from :func:`problem_friction`; the dense
    verification uses the configured values instead.
    """
    return ConstraintContext(robot, options.constraints, problem_friction(robot, options),
                             limit_scale=LIMIT_SAFETY, tighten=True)


def optimiser_grid(options: GaitOptions) -> np.ndarray:
    """Return the optimiser's time grid [s] (uniform, refined near both ends)."""
    return uniform_grid(options.step_duration, options.grid_intervals, END_REFINEMENT)


def build_problem(robot: RobotModel, options: GaitOptions, x0: np.ndarray | None = None,
                  extra_families: Iterable[InequalityFamily] = ()) -> GaitProblem:
    """Compose the optimisation problem for a robot and options.

    The cost scale is J at ``x0`` (default: the deterministic initial walk), fixed here, so
    the optimiser sees an O(1) cost.

    Args:
        robot: the biped.
        options: the gait options.
        x0: the initial parameters the cost is scaled at (clipped to the bounds).
        extra_families: inequality families added to the defaults, e.g. hardware limits
            (``InequalityFamily`` subclasses with ``values(ev, ctx)``, ``margin(ev, ctx)``
            and ``jacobian(ev, ctx, d, out=None)``); the dense verification checks them too.

    Raises:
        GaitPlannerError: when the half step of x0 cannot be built (e.g. out of reach).
    """
    x0 = initial_variables(robot, options, x0)
    evaluator = GridEvaluator(robot, options.step_duration, optimiser_grid(options))
    first = TorqueCriterion().value(evaluator.evaluate(half_step_of(robot, options, x0)))
    scale = first if np.isfinite(first) and first > 1e-9 else 1.0
    terms = [TorqueCriterion(scale), *constraint_terms(options, extra_families)]
    problem = GaitProblem(robot, options, terms, evaluator)
    problem.evaluate(x0)
    return problem
