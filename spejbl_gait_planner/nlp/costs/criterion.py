"""Criterion (27): J = (1 / d) * integral over the half step of Gamma^T Gamma dt.

Written once here, with its gradient and its Gauss-Newton Hessian, as the problem's
:class:`~spejbl_gait_planner.nlp.terms.Cost` term (:class:`TorqueCriterion`); ``criterion``
evaluates the same expression for reports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from spejbl_gait_planner.nlp.evaluation import GridEvaluation, trapezoid_weights
from spejbl_gait_planner.nlp.terms import Cost

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives


def criterion(ev: GridEvaluation) -> float:
    """J_Gamma [N^2 m s] of eq. (27), with d the half-step length of the solution.

    Returns +inf when the step length is zero (no progress: the criterion is undefined).
    """
    length = ev.half_step.step_length
    if length <= 0.0:
        return float("inf")
    weights = ev.weights if ev.weights is not None else trapezoid_weights(ev.times)
    return float(weights @ np.einsum("ij,ij->i", ev.torque, ev.torque)) / length


class TorqueCriterion(Cost):
    """J (27) as the problem's cost, seen by the optimiser as J / scale.

    With trapezoid weights w_n on the grid, J = I / d, I = sum_n w_n |Gamma_n|^2, so

        dJ = 2 sum_n w_n Gamma_n . dGamma_n / d - J dd / d,

    and, as J is a sum of squares of r_n = sqrt(w_n / d) Gamma_n, its Gauss-Newton
    Hessian is 2 sum_n (w_n / d) dGamma_n^T dGamma_n (the curvature of d left out).
    When Ts is a variable the weights scale with Ts (w_n = Ts w~_n), which adds I / (Ts d)
    dTs to dJ.
    """

    name, unit = "criterion", "N^2 m s"

    def value(self, ev: GridEvaluation) -> float:
        """Return J [N^2 m s] (+inf for a zero step length)."""
        return criterion(ev)

    def gradient(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray:
        """Return dJ/dx (n,) [N^2 m s per unit of x]; zero where J is undefined (d <= 0)."""
        length = ev.half_step.step_length
        if length <= 0.0:
            return np.zeros(d.variables)
        weighted = ev.torque * trapezoid_weights(ev.times)[:, None]
        integral = float(np.einsum("nj,nj->", weighted, ev.torque))
        gradient = (2.0 / length) * np.einsum("nj,njx->x", weighted, d.torque)
        gradient -= (integral / length**2) * d.step_length
        if d.duration is not None:
            gradient += (integral / (length * ev.half_step.duration)) * d.duration
        return gradient

    def gauss_newton(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray | None:
        """Return 2 sum_n (w_n / d) dGamma_n^T dGamma_n (n, n), or None for d <= 0."""
        length = ev.half_step.step_length
        if length <= 0.0:
            return None
        root = np.sqrt(trapezoid_weights(ev.times) / length)
        residual = (d.torque * root[:, None, None]).reshape(-1, d.torque.shape[-1])
        return 2.0 * residual.T @ residual


class FixedLengthCriterion(Cost):
    """J = (1 / d0) * integral of Gamma^T Gamma dt with a FIXED length d0 [m].

    The cost of a transition half step (gait initiation, termination): its own step is not
    the cycle's, and a termination lands beside the stance foot (no progress), so the
    integral is divided by the cycle's step length d0, which keeps J in the cycle's units and
    comparable with it. dJ = 2 sum_n w_n Gamma_n . dGamma_n / d0 (+ I / (Ts d0) dTs when Ts
    is a variable); Gauss-Newton Hessian 2 sum_n (w_n / d0) dGamma_n^T dGamma_n.
    """

    name, unit = "criterion", "N^2 m s"

    def __init__(self, length: float, scale: float = 1.0) -> None:
        super().__init__(scale)
        if not np.isfinite(length) or length <= 0.0:
            raise ValueError(f"criterion length must be finite and > 0 [m], got {length!r}")
        self.length = float(length)

    def value(self, ev: GridEvaluation) -> float:
        """Return J [N^2 m s] (per metre of the cycle's step)."""
        weights = ev.weights if ev.weights is not None else trapezoid_weights(ev.times)
        return float(weights @ np.einsum("ij,ij->i", ev.torque, ev.torque)) / self.length

    def gradient(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray:
        """Return dJ/dx (n,)."""
        weighted = ev.torque * trapezoid_weights(ev.times)[:, None]
        gradient = (2.0 / self.length) * np.einsum("nj,njx->x", weighted, d.torque)
        if d.duration is not None:
            integral = float(np.einsum("nj,nj->", weighted, ev.torque))
            gradient += (integral / (self.length * ev.half_step.duration)) * d.duration
        return gradient

    def gauss_newton(self, ev: GridEvaluation, d: CandidateDerivatives) -> np.ndarray | None:
        """Return 2 sum_n (w_n / d0) dGamma_n^T dGamma_n (n, n)."""
        root = np.sqrt(trapezoid_weights(ev.times) / self.length)
        residual = (d.torque * root[:, None, None]).reshape(-1, d.torque.shape[-1])
        return 2.0 * residual.T @ residual
