"""Terms of the gait program (after towr's ``NlpFormulation``): a cost and row families.

A :class:`~spejbl_gait_planner.nlp.problem.GaitProblem` is built from a list of terms:

* one :class:`Cost` (a scalar of the candidate, with its gradient and an optional
  Gauss-Newton Hessian), whose ``scale`` is fixed when the term is built;
* :class:`InequalityFamily` terms: scaled rows that are >= 0 when the constraint holds;
* :class:`EqualityFamily` terms: scaled rows that are 0 when the constraint holds.

Every term maps a :class:`~spejbl_gait_planner.nlp.evaluation.GridEvaluation` (the candidate's
samples) and a :class:`ConstraintContext` (limits, margins, mu) to its values, and, given the
candidate's :class:`~spejbl_gait_planner.nlp.derivatives.CandidateDerivatives` ``d`` (whose last
axis is the optimisation variables), to the Jacobian of those values, optionally for a subset
of its rows. The row scale is declared once per family (``scale``). Terms never import the
problem that holds them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from spejbl_gait_planner.nlp.evaluation import GridEvaluation
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.gait.parameters import PARAMETER_COUNT

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives

#: One centimetre [m]: the default row scale of the distance families.
CENTIMETRE = 0.01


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
    """

    robot: RobotModel
    options: ConstraintOptions
    friction: float
    limit_scale: float = 1.0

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


def variable_count(d: CandidateDerivatives) -> int:
    """Return the number of optimisation variables of ``d`` (its arrays' last axis)."""
    return int(d.step_length.shape[-1])


def output_array(out: np.ndarray | None, rows: int, columns: int) -> np.ndarray:
    """Return ``out`` (shape-checked) or a new (rows, columns) array."""
    if out is None:
        return np.empty((rows, columns))
    if out.shape != (rows, columns):
        raise ValueError(f"{out.shape=} but the family has {rows} rows and {columns} columns")
    return out


class RowFamily:
    """Shared interface of the inequality and equality families: named, scaled rows."""

    name: str = "rows"
    unit: str = ""

    def values(self, ev: GridEvaluation, ctx: ConstraintContext) -> np.ndarray:
        """Return the scaled rows, flattened."""
        raise NotImplementedError

    def scale(self, ctx: ConstraintContext) -> float | np.ndarray:
        """Return the divisor (physical unit per row unit) that makes the rows O(1)."""
        return 1.0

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
        out = np.empty((self.values(ev, ctx).size, variable_count(d)))
        return self.jacobian(ev, ctx, d, out=out)[rows]


class InequalityFamily(RowFamily):
    """A named group of inequality rows g(x) >= 0 (scipy's convention)."""

    name = "constraint"

    def margin(self, ev: GridEvaluation, ctx: ConstraintContext) -> float:
        """Return the smallest margin in physical units (``unit``); negative when violated."""
        raise NotImplementedError


class EqualityFamily(RowFamily):
    """A named group of equality rows h(x) = 0.

    Attributes:
        tolerance: largest absolute scaled residual the dense verification accepts.
    """

    name = "equality"
    tolerance: float = 1e-4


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
