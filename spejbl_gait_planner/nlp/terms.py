"""Terms of the gait program (after towr's ``NlpFormulation``): a cost and row families.

A :class:`~spejbl_gait_planner.nlp.problem.GaitProblem` is built from a list of terms:

* one :class:`Cost` (a scalar of the candidate, with its gradient and an optional
  Gauss-Newton Hessian), whose ``scale`` is fixed when the term is built;
* :class:`InequalityFamily` terms: scaled rows that are >= 0 when the constraint holds;
* :class:`EqualityFamily` terms: scaled rows that are 0 when the constraint holds.

A family owns its rows end to end: their values, their scale (``scale``), the bounds it
reads from the options and how the optimiser tightens them (``tightenings``, applied by
``bound`` when the context says ``tighten``), its worst violation (``worst_violation``) and
the tolerance the dense verification grants it (``tolerance``), and the Jacobian of its
rows, optionally for a subset of them. For the Jacobian it asks the candidate's
:class:`~spejbl_gait_planner.nlp.derivatives.CandidateDerivatives` ``d`` for the derivatives
it needs (computed on first request; their last axis is the optimisation variables). Terms
never import the problem that holds them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable, Iterable, TYPE_CHECKING

import numpy as np

from spejbl_gait_planner.nlp.evaluation import GridEvaluation
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.gait.parameters import PARAMETER_COUNT

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives

#: One centimetre [m]: the default row scale of the distance families.
CENTIMETRE = 0.01
#: Worst scaled violation of an inequality row that the dense verification accepts
#: (round-off): 1e-7 of a row unit, i.e. 1e-7 x the family's row scale in physical units.
INEQUALITY_TOLERANCE = 1e-7
#: Worst absolute scaled residual of an equality row that the dense verification accepts.
EQUALITY_TOLERANCE = 1e-4


@dataclass(frozen=True)
class ConstraintContext:
    """What the families need besides the samples.

    Attributes:
        robot: the biped.
        options: margins and bounds.
        friction: Coulomb coefficient mu [1].
        limit_scale: factor (<= 1) applied to torque, velocity and joint limits (the
            optimiser uses slightly tightened limits so that the dense verification holds
            between its samples).
        tighten: apply each family's own ``tightenings`` to the bounds it reads from
            ``options`` (True inside the optimiser, False for the dense verification).
    """

    robot: RobotModel
    options: ConstraintOptions
    friction: float
    limit_scale: float = 1.0
    tighten: bool = False

    @cached_property
    def weight(self) -> float:
        """Weight of the robot [N] (cached: the model's masses are summed once)."""
        return self.robot.weight

    @cached_property
    def impulse_scale(self) -> float:
        """Scale of the impact impulse rows [N s]: a tenth of the robot's mass in kg."""
        return self.robot.total_mass * 0.1

    @cached_property
    def torque_limit(self) -> np.ndarray:
        """Tightened torque limits (12,) [N m]."""
        return self.robot.limits.torque * self.limit_scale

    @cached_property
    def velocity_limit(self) -> np.ndarray:
        """Tightened velocity limits (12,) [rad/s]."""
        return self.robot.limits.velocity * self.limit_scale

    @cached_property
    def position_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint position bounds (12,) [rad] shrunk about their centres by limit_scale."""
        limits = self.robot.limits
        centre = 0.5 * (limits.lower + limits.upper)
        half = 0.5 * (limits.upper - limits.lower) * self.limit_scale
        return centre - half, centre + half


def output_array(out: np.ndarray | None, rows: int, columns: int) -> np.ndarray:
    """Return ``out`` (shape-checked) or a new (rows, columns) array."""
    if out is None:
        return np.empty((rows, columns))
    if out.shape != (rows, columns):
        raise ValueError(f"{out.shape=} but the family has {rows} rows and {columns} columns")
    return out


class RowFamily:
    """Shared interface of the inequality and equality families: named, scaled rows.

    Attributes:
        name, unit: the family's name and the unit of its physical margin.
        tolerance: worst scaled violation (``worst_violation``) the dense verification
            accepts.
        tightenings: option name -> (factor, offset): inside the optimiser (``ctx.tighten``)
            the bound ``options.<name>`` becomes ``bound * factor + offset``.
        enabled_by: options that switch the family on when they are not None (() = always).
    """

    name: str = "rows"
    unit: str = ""
    tolerance: float = INEQUALITY_TOLERANCE
    tightenings: dict[str, tuple[float, float]] = {}
    enabled_by: tuple[str, ...] = ()

    def values(self, ev: GridEvaluation, ctx: ConstraintContext) -> np.ndarray:
        """Return the scaled rows, flattened."""
        raise NotImplementedError

    def scale(self, ctx: ConstraintContext) -> float | np.ndarray:
        """Return the divisor (physical unit per row unit) that makes the rows O(1)."""
        return 1.0

    def bound(self, ctx: ConstraintContext, option: str) -> float:
        """Return ``ctx.options.<option>``, tightened as declared when ``ctx.tighten``."""
        value = getattr(ctx.options, option)
        if ctx.tighten and option in self.tightenings:
            factor, offset = self.tightenings[option]
            value = value * factor + offset
        return value

    def worst_violation(self, values: np.ndarray) -> float:
        """Return the largest scaled violation of the rows ``values`` (<= 0 when met)."""
        raise NotImplementedError

    def margin(self, ev: GridEvaluation, ctx: ConstraintContext) -> float:
        """Return the smallest margin in physical units (``unit``); negative when violated."""
        raise NotImplementedError

    def physical_tolerance(self, ctx: ConstraintContext) -> float:
        """Return ``tolerance`` in physical units: tolerance x the largest row scale."""
        return float(self.tolerance * np.max(self.scale(ctx)))

    def jacobian(self, ev: GridEvaluation, ctx: ConstraintContext, d: CandidateDerivatives,
                 out: np.ndarray | None = None) -> np.ndarray:
        """Return the Jacobian (rows, n) of ``values`` w.r.t. the n optimisation variables.

        Args:
            ev: the samples of the candidate.
            ctx: the context ``values`` is evaluated with.
            d: derivatives of the same candidate's samples.
            out: optional C-contiguous (rows, n) array to write into (returned).
        """
        raise NotImplementedError

    def jacobian_rows(self, ev: GridEvaluation, ctx: ConstraintContext,
                      d: CandidateDerivatives, rows: np.ndarray) -> np.ndarray:
        """Return the Jacobian (len(rows), n) of the selected rows (indices in the family).

        The default computes the whole Jacobian and selects; families with many rows
        override it to compute only the selected rows.
        """
        out = np.empty((self.values(ev, ctx).size, d.variables))
        return self.jacobian(ev, ctx, d, out=out)[rows]


class InequalityFamily(RowFamily):
    """A named group of inequality rows g(x) >= 0 (scipy's convention)."""

    name = "constraint"

    def worst_violation(self, values: np.ndarray) -> float:
        """Return -min(values) (0 without rows): > 0 when a row is violated."""
        return -float(values.min()) if values.size else 0.0


class EqualityFamily(RowFamily):
    """A named group of equality rows h(x) = 0 (the verification accepts |h| <= tolerance)."""

    name = "equality"
    tolerance: float = EQUALITY_TOLERANCE

    def worst_violation(self, values: np.ndarray) -> float:
        """Return max |values| (0 without rows)."""
        return float(np.abs(values).max()) if values.size else 0.0

    def margin(self, ev: GridEvaluation, ctx: ConstraintContext) -> float:
        """Return minus the largest scaled residual (in ``unit``; 0 when met exactly)."""
        return -self.worst_violation(self.values(ev, ctx))

    def physical_tolerance(self, ctx: ConstraintContext) -> float:
        """Return ``tolerance``: the margin of an equality family is its scaled residual."""
        return float(self.tolerance)


class Cost:
    """The objective: a scalar of the candidate divided by a scale fixed at construction.

    Attributes:
        scale: divisor of the value the optimiser sees (e.g. the value at the initial guess,
            so that the scaled cost is O(1)); fixed when the term is built.
    """

    name = "cost"
    unit = ""

    def __init__(self, scale: float = 1.0) -> None:
        if not np.isfinite(scale) or scale <= 0.0:
            raise ValueError(f"cost scale must be finite and > 0, got {scale!r}")
        self.scale = float(scale)

    def value(self, ev: GridEvaluation) -> float:
        """Return the term in physical units (not divided by ``scale``)."""
        raise NotImplementedError

    def gradient(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray:
        """Return the derivative (n,) of the physical-unit term w.r.t. the variables."""
        raise NotImplementedError

    def gauss_newton(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray | None:
        """Return a positive semi-definite Hessian approximation (n, n), or None if none."""
        return None


class MarginFamily(InequalityFamily):
    """A family whose rows are physical margins divided by one scale (cm by default)."""

    def _margins(self, ev: GridEvaluation, ctx: ConstraintContext) -> np.ndarray:
        raise NotImplementedError

    def scale(self, ctx: ConstraintContext) -> float:
        """Return the divisor that makes the rows O(1) (the margins' unit per row unit)."""
        return CENTIMETRE

    def values(self, ev: GridEvaluation, ctx: ConstraintContext) -> np.ndarray:
        """Return the margins divided by ``scale``."""
        return self._margins(ev, ctx) / self.scale(ctx)

    def margin(self, ev: GridEvaluation, ctx: ConstraintContext) -> float:
        """Return the smallest margin in physical units (0 when there are no rows)."""
        margins = self._margins(ev, ctx)
        return float(margins.min()) if margins.size else 0.0


def family_output(out: np.ndarray | None, rows: int) -> np.ndarray:
    """Return ``out`` (its row count checked) or a new (rows, 43) array."""
    if out is None:
        return np.empty((rows, PARAMETER_COUNT))
    return output_array(out, rows, out.shape[1] if out.ndim == 2 else PARAMETER_COUNT)


def violated_families(blocks: Iterable[tuple[RowFamily, np.ndarray]],
                      tolerance: Callable[[RowFamily], float]
                      ) -> list[tuple[str, float]]:
    """Return (name, worst scaled violation) of the violated families, worst first.

    A family is violated when its ``worst_violation`` of its rows is above
    ``tolerance(family)`` or not finite. The one place that judges rows (the problem and
    the dense verification both call it).

    Args:
        blocks: (family, its scaled rows) pairs.
        tolerance: the accepted worst violation of each family.
    """
    found = []
    for family, values in blocks:
        worst = family.worst_violation(values)
        if not np.isfinite(worst) or worst > tolerance(family):
            found.append((family.name, worst))
    return sorted(found, key=lambda item: -item[1])
