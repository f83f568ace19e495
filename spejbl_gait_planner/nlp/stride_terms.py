"""The terms of a stride program: its criterion, its velocity rows and its row families.

Every inequality family of the straight gait applies to each half step of a stride, in that
half step's own stance frame (``stride_families``); two terms are the stride's own, on a
:class:`StrideEvaluation` (both half steps' samples) and its
:class:`~spejbl_gait_planner.nlp.stride_derivatives.StrideDerivatives`:

* :class:`StrideCriterion`, eq. (27) over a stride: J = (I_r + I_l) / L with I the integral
  of Gamma^T Gamma over each half step and L the robot frame's path (``Stride.path_length``,
  2 d for a straight gait, so J is the straight gait's J there). Stepping in place
  (vx = vy = 0) has no length: J = (I_r + I_l) / (2 Ts), the mean squared torque
  [N^2 m^2] (normalised by time).
* :class:`StrideVelocity`, the commanded velocity: rows (vx - vx*) / s when vx is
  prescribed and (vy - vy*) / s always, s = max(|(vx*, vy*)|, VELOCITY_SCALE); wz needs no
  row (the swing-foot yaws are fixed to it, ``stride_parametrisation``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.nlp.constraints.geometry import ForwardProgress
from spejbl_gait_planner.nlp.constraints.hardware import hardware_families
from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.nlp.evaluation import GridEvaluation
from spejbl_gait_planner.nlp.terms import (ConstraintContext, Cost, EqualityFamily,
                                           InequalityFamily, output_array)
from spejbl_gait_planner.options import GaitOptions

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.nlp.stride_derivatives import StrideDerivatives

#: Smallest row scale of the velocity rows [m/s] (the scale of a stride in place).
VELOCITY_SCALE = 0.1


@dataclass
class StrideEvaluation:
    """Both half steps of a stride sampled on their grids (right stance, then left)."""

    stride: Stride
    half_steps: tuple[GridEvaluation, GridEvaluation]


def torque_integral(ev: GridEvaluation) -> float:
    """Return the trapezoidal integral of Gamma^T Gamma over a half step [N^2 m^2 s]."""
    return float(ev.weights @ np.einsum("ij,ij->i", ev.torque, ev.torque))


class StrideCriterion(Cost):
    """J over a stride (module docstring): per path length, or per time when in place.

    Args:
        per_time: divide by the stride's duration 2 Ts instead of its path length.
        scale: the cost's divisor (``Cost``).
    """

    name = "criterion"

    def __init__(self, per_time: bool = False, scale: float = 1.0) -> None:
        super().__init__(scale)
        self.per_time = bool(per_time)
        self.unit = "N^2 m^2" if per_time else "N^2 m s"

    def _divisor(self, sev: StrideEvaluation) -> float:
        stride = sev.stride
        return 2.0 * stride.duration if self.per_time else stride.path_length

    def value(self, sev: StrideEvaluation) -> float:
        """Return J (+inf when the path length is zero and J is per length)."""
        divisor = self._divisor(sev)
        if divisor <= 0.0:
            return float("inf")
        return sum(torque_integral(ev) for ev in sev.half_steps) / divisor

    def gradient(self, sev: StrideEvaluation, d: StrideDerivatives) -> np.ndarray:
        """Return dJ/dx (n,); zero where J is undefined."""
        divisor = self._divisor(sev)
        if divisor <= 0.0:
            return np.zeros(d.variables)
        integral = 0.0
        d_integral = np.zeros(d.variables)
        for ev, dk in zip(sev.half_steps, d.half_steps):
            weighted = ev.torque * ev.weights[:, None]
            integral += float(np.einsum("nj,nj->", weighted, ev.torque))
            d_integral += 2.0 * np.einsum("nj,njx->x", weighted, dk.torque)
        duration = sev.stride.duration
        if d.duration is not None:  # the weights scale with Ts
            d_integral += (integral / duration) * d.duration
        if self.per_time:
            d_divisor = 2.0 * d.duration if d.duration is not None else np.zeros(d.variables)
        else:
            arc = sev.stride.arc
            d_divisor = (arc[0] * d.arc[0] + arc[1] * d.arc[1]) / divisor
        return d_integral / divisor - (integral / divisor**2) * d_divisor

    def gauss_newton(self, sev: StrideEvaluation, d: StrideDerivatives) -> np.ndarray | None:
        """Return 2 sum_k sum_n (w_n / L) dGamma^T dGamma (n, n), or None where undefined."""
        divisor = self._divisor(sev)
        if divisor <= 0.0:
            return None
        hessian = np.zeros((d.variables, d.variables))
        for ev, dk in zip(sev.half_steps, d.half_steps):
            residual = (dk.torque * np.sqrt(ev.weights / divisor)[:, None, None]
                        ).reshape(-1, d.variables)
            hessian += 2.0 * residual.T @ residual
        return hessian


class StrideVelocity(EqualityFamily):
    """The commanded (vx, vy) of the robot frame's planar velocity (``Stride.twist``).

    Args:
        command: the stride's command (vx None: no vx row).
    """

    name, unit = "stride_velocity", "1"

    def __init__(self, command: TurningCommand) -> None:
        self.command = command
        self.components = ([0] if command.forward_velocity is not None else []) + [1]
        self.targets = np.array([command.forward_velocity or 0.0,
                                 command.lateral_velocity])[self.components]
        self._scale = max(math.hypot(command.forward_velocity or 0.0,
                                     command.lateral_velocity), VELOCITY_SCALE)

    def scale(self, ctx: ConstraintContext) -> float:
        """Return the rows' divisor [m/s]."""
        return self._scale

    def values(self, sev: StrideEvaluation, ctx: ConstraintContext) -> np.ndarray:
        """Return (v - v*) / s of the prescribed components."""
        return (sev.stride.twist[self.components] - self.targets) / self._scale

    def jacobian(self, sev: StrideEvaluation, ctx: ConstraintContext, d: StrideDerivatives,
                 out: np.ndarray | None = None) -> np.ndarray:
        """Return d rows / dx: v = arc / (2 Ts), so dv = d arc / (2 Ts) - v dTs / Ts."""
        out = output_array(out, len(self.components), d.variables)
        duration = sev.stride.duration
        out[:] = d.arc[self.components] / (2.0 * duration)
        if d.duration is not None:
            out -= np.outer(sev.stride.twist[self.components] / duration, d.duration)
        out /= self._scale
        return out


def stride_families(options: GaitOptions, command: TurningCommand) -> list[InequalityFamily]:
    """Return the inequality families every half step of the stride is held to.

    The straight gait's (``default_families`` and the hardware families of the options),
    except ForwardProgress when the command's vx is 0 (in place or sideways: the new stance
    sole lands beside the old one, not ahead).
    """
    families = default_families() + hardware_families(options.constraints)
    if command.forward_velocity == 0.0:
        families = [family for family in families if not isinstance(family, ForwardProgress)]
    return families


__all__ = ["StrideCriterion", "StrideEvaluation", "StrideVelocity", "VELOCITY_SCALE",
           "stride_families", "torque_integral"]
