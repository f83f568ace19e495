"""The nonlinear program (28): minimise J_Gamma(p) subject to g_i(p) >= 0.

``build_problem`` returns an inspectable :class:`GaitProblem`; ``solver.solve`` runs it.
The problem caches the evaluation of the last parameter vector, so the cost, the
constraints and their Jacobians for one candidate share a single pass over the grid; the
exact derivatives (``options.solver.gradient == "exact"``, module ``derivatives``) add one
derivative pass that reuses that evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .constraints import ConstraintContext, ConstraintFamily, default_families
from .derivatives import DerivativeEvaluator
from .evaluation import GridEvaluation, GridEvaluator, trapezoid_weights, uniform_grid
from .gait import build_half_step
from .hardware_constraints import hardware_families  # hardware terms, enabled by options
from .model import RobotModel
from .options import ConstraintOptions, GaitOptions
from .parameters import GaitParameters, LAYOUT, PARAMETER_COUNT, POSE_NAMES

#: Tightening applied inside the optimiser so that the dense verification holds between
#: samples of the coarser optimisation grid.
LIMIT_SAFETY = 0.99
#: Extra samples inside the first and last grid interval (lift-off and touch-down).
END_REFINEMENT = 3


def tightened(options: ConstraintOptions) -> ConstraintOptions:
    """Constraint options made slightly stricter for the optimiser's grid."""
    return replace(
        options, cop_margin=options.cop_margin + 0.001,
        clearance_height=options.clearance_height * 1.1 + 0.0005,
        double_support_foot_gap=options.double_support_foot_gap + 0.0005,
        swing_foot_gap=options.swing_foot_gap + 0.001, leg_gap=options.leg_gap + 0.001,
        max_hip_ankle_distance=options.max_hip_ankle_distance - 0.0005,
        min_normal_force=options.min_normal_force + 0.2)


@dataclass
class _Cache:
    x: np.ndarray | None = None
    evaluation: GridEvaluation | None = None
    cost: float = np.nan
    inequalities: np.ndarray | None = None
    equalities: np.ndarray | None = None
    jacobian_x: np.ndarray | None = None
    jacobians: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


class GaitProblem:
    """Cost, constraints, bounds and Jacobians of the gait optimisation.

    Attributes:
        robot, options: inputs.
        friction: mu used by the friction cones.
        times: the optimiser's time grid [s].
        families: the inequality families (values >= 0 when feasible).
        context: the (tightened) context the families are evaluated with.
        cost_scale: J at the initial guess; the optimiser sees J / cost_scale.
        lower, upper: bounds of the 43 parameters.
        evaluator: the value pass on ``times`` (one per candidate, cached for the last x).
        evaluations: number of grid evaluations so far.
        derivative_evaluations: number of exact derivative passes so far.
    """

    def __init__(self, robot: RobotModel, options: GaitOptions) -> None:
        self.robot = robot
        self.options = options
        self.duration = options.step_duration
        self.friction = (options.friction_coefficient if options.friction_coefficient
                         is not None else robot.config.friction_coefficient)
        self.times = uniform_grid(self.duration, options.grid_intervals, END_REFINEMENT)
        self.evaluator = GridEvaluator(robot, self.duration, self.times)
        self.families: list[ConstraintFamily] = default_families()
        # hardware terms (hardware_constraints.py), on when their constraint options are set
        self.families += hardware_families(options.constraints)
        self.context = ConstraintContext(robot, tightened(options.constraints), self.friction,
                                         limit_scale=LIMIT_SAFETY)
        self.lower, self.upper = parameter_bounds(robot)
        self.cost_scale = 1.0
        self.evaluations = 0
        self.derivative_evaluations = 0
        self._weights = trapezoid_weights(self.times)
        self._derivatives: DerivativeEvaluator | None = None
        self._cache = _Cache()
        self._sizes: list[int] | None = None

    # -- evaluation -------------------------------------------------------------------
    def evaluate(self, x: np.ndarray) -> GridEvaluation:
        """Evaluate parameter vector x (43,) on the grid (cached for the last x)."""
        x = np.asarray(x, dtype=float)
        cache = self._cache
        if cache.x is not None and np.array_equal(cache.x, x):
            return cache.evaluation
        half_step = build_half_step(self.robot, GaitParameters.from_vector(x), self.duration)
        evaluation = self.evaluator.evaluate(half_step)
        self.evaluations += 1
        self._cache = _Cache(x=x.copy(), evaluation=evaluation,
                             cost=self._criterion(evaluation) / self.cost_scale,
                             inequalities=self._inequalities(evaluation),
                             equalities=self._equalities(evaluation))
        return evaluation

    def _criterion(self, evaluation: GridEvaluation) -> float:
        """J (27) [N^2 m s] with precomputed trapezoid weights (= ``criterion.criterion``)."""
        length = evaluation.half_step.step_length
        if length <= 0.0:
            return float("inf")
        torque = evaluation.torque
        return float(self._weights @ np.einsum("ij,ij->i", torque, torque)) / length

    def _inequalities(self, evaluation: GridEvaluation) -> np.ndarray:
        blocks = [family.values(evaluation, self.context) for family in self.families]
        if self._sizes is None:
            self._sizes = [block.size for block in blocks]
        return np.concatenate(blocks)

    def _equalities(self, evaluation: GridEvaluation) -> np.ndarray:
        target = self.options.target_velocity
        if target is None:
            return np.zeros(0)
        return np.array([(evaluation.half_step.velocity - target) / target])

    def cost(self, x: np.ndarray) -> float:
        """Scaled criterion J(x) / cost_scale."""
        self.evaluate(x)
        return self._cache.cost

    def inequalities(self, x: np.ndarray) -> np.ndarray:
        """All inequality rows (>= 0 when feasible)."""
        self.evaluate(x)
        return self._cache.inequalities

    def equalities(self, x: np.ndarray) -> np.ndarray:
        """Equality rows (the prescribed average velocity, when set)."""
        self.evaluate(x)
        return self._cache.equalities

    @property
    def has_equalities(self) -> bool:
        """Tell whether a target velocity is prescribed (one equality row)."""
        return self.options.target_velocity is not None

    # -- derivatives ------------------------------------------------------------------
    def jacobians(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient of the cost (43,), Jacobians of inequalities (m, 43) and equalities.

        Uses the mode set in ``options.solver.gradient``; both share one cache per x.
        """
        x = np.asarray(x, dtype=float)
        cache = self._cache
        if cache.jacobian_x is not None and np.array_equal(cache.jacobian_x, x):
            return cache.jacobians
        if self.options.solver.gradient == "exact":
            from .derivatives import exact_jacobians
            result = exact_jacobians(self, x)
        else:
            result = self.finite_difference_jacobians(x)
        self.evaluate(x)
        self._cache.jacobian_x = x.copy()
        self._cache.jacobians = result
        return result

    @property
    def derivative_evaluator(self) -> DerivativeEvaluator:
        """Return the derivative pass on this problem's grid (created on first use)."""
        if self._derivatives is None:
            self._derivatives = DerivativeEvaluator(self.robot, self.evaluator)
        return self._derivatives

    def finite_difference_jacobians(self, x: np.ndarray, step: float = 1e-7
                                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forward-difference derivatives of cost, inequalities and equalities."""
        x = np.asarray(x, dtype=float)
        base = (self.cost(x), self.inequalities(x).copy(), self.equalities(x).copy())
        gradient = np.empty(PARAMETER_COUNT)
        jac_ineq = np.empty((base[1].size, PARAMETER_COUNT))
        jac_eq = np.empty((base[2].size, PARAMETER_COUNT))
        for i in range(PARAMETER_COUNT):
            h = step * max(1.0, abs(x[i]))
            shifted = x.copy()
            shifted[i] += h
            gradient[i] = (self.cost(shifted) - base[0]) / h
            jac_ineq[:, i] = (self.inequalities(shifted) - base[1]) / h
            jac_eq[:, i] = (self.equalities(shifted) - base[2]) / h
        self.evaluate(x)
        return gradient, jac_ineq, jac_eq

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
        values = self.inequalities(x)
        found = []
        for name, part in self.family_slices().items():
            worst = -float(values[part].min()) if values[part].size else 0.0
            if worst > tolerance:
                found.append((name, worst))
        if self.has_equalities:
            residual = float(np.abs(self.equalities(x)).max())
            if residual > tolerance:
                found.append(("target_velocity", residual))
        return sorted(found, key=lambda item: -item[1])


def parameter_bounds(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds (43,) of the parameters: joint limits, velocity limits, pose ranges."""
    lower = np.empty(PARAMETER_COUNT)
    upper = np.empty(PARAMETER_COUNT)
    limits = robot.limits
    for block in ("q_int1", "q_int2"):
        lower[LAYOUT[block]], upper[LAYOUT[block]] = limits.lower, limits.upper
    lower[LAYOUT["dq_minus"]], upper[LAYOUT["dq_minus"]] = -limits.velocity, limits.velocity
    config = robot.config
    leg = config.d1 + config.d3 + config.d4
    pose_bounds = {
        "swing_foot_x": (-2.0 * leg, -0.01),
        "swing_foot_y": (0.5 * config.foot_width, 3 * config.d7),
        "swing_foot_yaw": (-0.6, 0.6), "pelvis_x": (-2.0 * leg, leg),
        "pelvis_y": (-config.d7, 2.0 * config.d7), "pelvis_z": (0.3 * leg, leg),
        "pelvis_pitch": (-0.6, 0.6)}
    pose_slice = LAYOUT["pose"]
    for offset, name in enumerate(POSE_NAMES):
        lower[pose_slice.start + offset], upper[pose_slice.start + offset] = pose_bounds[name]
    return lower, upper


def build_problem(robot: RobotModel, options: GaitOptions) -> GaitProblem:
    """Create the optimisation problem for a robot and options."""
    return GaitProblem(robot, options)
