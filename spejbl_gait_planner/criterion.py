"""Criterion (27): J = (1 / d) * integral over the half step of Gamma^T Gamma dt."""

from __future__ import annotations

import numpy as np

from .evaluation import GridEvaluation


def torque_integral(times: np.ndarray, torque: np.ndarray) -> float:
    """Trapezoidal integral of the squared torque norm [N^2 m^2 s] over the grid."""
    squared = np.einsum("ij,ij->i", torque, torque)
    return float(np.trapezoid(squared, times))


def criterion(ev: GridEvaluation) -> float:
    """J_Gamma [N^2 m s] of eq. (27), with d the half-step length of the solution.

    Returns +inf when the step length is zero (no progress: the criterion is undefined).
    """
    length = ev.half_step.step_length
    if length <= 0.0:
        return float("inf")
    return torque_integral(ev.times, ev.torque) / length
