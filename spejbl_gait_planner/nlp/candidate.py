"""The last candidate of an optimisation problem, and the row accessors problems share.

A problem (:class:`~spejbl_gait_planner.nlp.problem.GaitProblem`,
:class:`~spejbl_gait_planner.nlp.stride_problem.StrideProblem`) computes everything for one
parameter vector at once and keeps it as a :class:`Candidate`; :class:`CandidateRows` gives
the optimiser's accessors (scaled cost, inequality and equality rows, worst violation) over
the problem's ``_candidate(x)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Candidate:
    """What has been computed for one parameter vector (a problem keeps the last one).

    Attributes:
        x: the variables; key: ``x.tobytes()``, the cache test (same bits, same candidate).
        evaluation: the problem's samples of x (a grid evaluation, or both of a stride's).
        cost: the scaled criterion J(x) / cost_scale.
        inequalities: every inequality row (>= 0 when feasible), scaled.
        equalities: every equality row (0 when feasible), scaled.
        derivatives, jacobians: computed on first use, else None.
    """

    x: np.ndarray
    key: bytes
    evaluation: Any
    cost: float
    inequalities: np.ndarray
    equalities: np.ndarray
    derivatives: Any = None
    jacobians: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


class CandidateRows:
    """The accessors of a problem over its ``_candidate(x)`` (see the module docstring).

    A problem sets ``variable_count`` and keeps its last candidate in ``_last``.
    """

    variable_count: int
    _last: Candidate | None

    def _candidate(self, x: np.ndarray) -> Candidate:
        raise NotImplementedError

    def cost(self, x: np.ndarray) -> float:
        """Return the scaled criterion J(x) / cost_scale."""
        return self._candidate(x).cost

    def inequalities(self, x: np.ndarray) -> np.ndarray:
        """Return all inequality rows (>= 0 when feasible)."""
        return self._candidate(x).inequalities

    def equalities(self, x: np.ndarray) -> np.ndarray:
        """Return all equality rows (0 when feasible)."""
        return self._candidate(x).equalities

    def max_violation(self, x: np.ndarray) -> float:
        """Return the largest scaled violation over every row (0 if none)."""
        candidate = self._candidate(x)
        worst = max(0.0, -float(candidate.inequalities.min())) \
            if candidate.inequalities.size else 0.0
        if candidate.equalities.size:
            worst = max(worst, float(np.abs(candidate.equalities).max()))
        return worst

    def finite_difference_jacobians(self, x: np.ndarray, step: float = 1e-7
                                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return forward-difference derivatives of the cost and of every row.

        Each variable moves by ``step * max(1, |x_i|)``; the base candidate stays the last.
        """
        x = np.asarray(x, dtype=float)
        base = self._candidate(x)
        count = self.variable_count
        gradient = np.empty(count)
        jac_ineq = np.empty((base.inequalities.size, count))
        jac_eq = np.empty((base.equalities.size, count))
        for i in range(count):
            h = step * max(1.0, abs(x[i]))
            shifted = x.copy()
            shifted[i] += h
            moved = self._candidate(shifted)
            gradient[i] = (moved.cost - base.cost) / h
            jac_ineq[:, i] = (moved.inequalities - base.inequalities) / h
            jac_eq[:, i] = (moved.equalities - base.equalities) / h
        self._last = base
        return gradient, jac_ineq, jac_eq
