"""The landing impact after which BOTH soles stay on the ground (termination of a walk).

Before the impact the right foot is the stance foot, at rest (the model's base at the origin
of ``r_sole``); the left sole touches the ground flat with velocity q_dot^-. The impact is
instantaneous and inelastic (paper section 2.5) but, unlike eqs. (11)-(13), the old stance
foot does not lift off: two 6-D constraints hold after it, both soles at rest::

    M (v+ - v-) = J_r^T I_r + J_l^T I_l,     J_r v+ = 0,     J_l v+ = 0

with v = (base twist, q_dot) (18,), M the joint-space inertia (with rotor armature), J_r,
J_l the LOCAL Jacobians of ``r_sole`` and ``l_sole``. J_r v+ = 0 keeps the base at rest, so
the joint rows give q_dot^+ and I_l from a KKT system and the base rows give I_r. An impulse
I = (linear [N s], angular [N m s]) acts on the foot at its sole origin, in sole axes.

Admissibility of each impulse (eqs. 22 and 24 of the paper, for both feet; REP 103 axes, so
the normal is z): ``impulse friction`` mu I_z - |(I_x, I_y)| >= 0 (the exact Coulomb cone),
``impulse unilateral`` I_z - min_normal_impulse >= 0, and ``impulse CoP`` the centre of
pressure of the impulse at least ``cop_margin`` inside the sole [m] (a flat sole's impulse is
distributed over the sole). Margins: [N s] for the first two, [m] for the CoP.

The stance foot: each leg has six joints that carry no impulsive torque, so the impulse
barely crosses a leg; the landing foot's impulse mostly stops the landing foot itself, and
the stance foot's impulse is tiny (about 1e-5 N s for SPEJBL, of either sign). What keeps the
stance foot down and still is the finite ground force it already carries, which the
instantaneous model drops. So, given the pre-impact joint accelerations, the stance foot is
checked on I_r + delta w_r, with w_r its pre-impact ground wrench (single-support Newton-Euler,
same frame) and delta the impact duration (:data:`IMPACT_DURATION`, 1 ms: a stated
assumption); without them it is checked on I_r alone (strict, and usually marginal).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.robot.dynamics import inverse_dynamics
from spejbl_gait_planner.robot.model import RobotModel

#: Name of the phase in messages.
PHASE = "impact"
FEET = ("right", "left")
#: Largest accepted height [m] and tilt [rad] of the landing left sole.
FLAT_TOLERANCE = 1e-6
#: Assumed duration [s] of the impact for the stance foot's pre-load (module docstring).
IMPACT_DURATION = 1e-3
#: Margin families and their units.
UNITS = {"impulse friction": "N s", "impulse unilateral": "N s", "impulse CoP": "m"}


class ImpactError(GaitPlannerError, ValueError):
    """A double-support impact is not admissible; names the constraint and the amount."""

    def __init__(self, constraint: str, amount: float, unit: str) -> None:
        self.constraint, self.amount = constraint, amount
        super().__init__(f"phase {PHASE!r}: {constraint} violated by {amount:.4g} {unit}")


@dataclass(frozen=True)
class DoubleSupportImpact:
    """Outcome of the impact (module docstring).

    Attributes:
        q: (12,) configuration [rad]; dq_before, dq_after: (12,) joint velocities [rad/s].
        right_impulse, left_impulse: (6,) impulses on each foot at its sole origin, in its
            sole axes: linear [N s] then angular [N m s].
        right_preload: (6,) delta w_r added to the right impulse for its margins (zeros
            when no pre-impact acceleration was given).
        margins: margin per ``<foot> <family>`` (units in :data:`UNITS`; < 0 violated).
        kinetic_energy_before, kinetic_energy_after: [J].
    """

    q: np.ndarray
    dq_before: np.ndarray
    dq_after: np.ndarray
    right_impulse: np.ndarray
    left_impulse: np.ndarray
    right_preload: np.ndarray
    margins: dict[str, float]
    kinetic_energy_before: float
    kinetic_energy_after: float

    @property
    def feasible(self) -> bool:
        """Return whether every margin is >= 0 (to 1e-12)."""
        return all(value >= -1e-12 for value in self.margins.values())

    def check(self) -> "DoubleSupportImpact":
        """Return self, or raise ImpactError naming the worst violated constraint."""
        name, value = min(self.margins.items(), key=lambda item: item[1])
        if value < -1e-12:
            raise ImpactError(name, -value, UNITS[name.split(" ", 1)[1]])
        return self

    def to_dict(self) -> dict[str, Any]:
        """Return plain JSON-ready types."""
        return {"dq_before": self.dq_before.tolist(), "dq_after": self.dq_after.tolist(),
                "right_impulse": self.right_impulse.tolist(),
                "left_impulse": self.left_impulse.tolist(),
                "right_preload": self.right_preload.tolist(), "margins": dict(self.margins),
                "kinetic_energy_before_J": self.kinetic_energy_before,
                "kinetic_energy_after_J": self.kinetic_energy_after,
                "feasible": self.feasible}


def impulse_margins(impulse: np.ndarray, friction: float, length: float, width: float,
                    cop_margin: float = 0.0, min_normal_impulse: float = 0.0
                    ) -> dict[str, float]:
    """Margins of one foot's impulse (module docstring), keyed by family.

    Args:
        impulse: (6,) at the sole origin (toe tip, mid-width), sole axes.
        friction: mu.
        length: sole length [m] (the sole spans x in [-length, 0]).
        width: sole width [m] (|y| <= width / 2).
        cop_margin: required distance [m] of the impulse's CoP inside the sole.
        min_normal_impulse: smallest admissible normal impulse [N s].
    """
    return {name: float(value) for name, value in impulse_margin_arrays(
        impulse, friction, length, width, cop_margin, min_normal_impulse).items()}


def impulse_margin_arrays(impulses: np.ndarray, friction: float, length: float,
                          width: float, cop_margin: float = 0.0,
                          min_normal_impulse: float = 0.0) -> dict[str, np.ndarray]:
    """:func:`impulse_margins` of impulses (..., 6), elementwise over the leading axes.

    Friction [N s], unilateral [N s] and CoP [m] margins; the CoP margin is -inf where the
    normal impulse is not positive (no CoP).
    """
    impulses = np.asarray(impulses, dtype=float)
    normal = impulses[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        cop_x, cop_y = -impulses[..., 4] / normal, impulses[..., 3] / normal
        cop = np.minimum(0.5 * length - np.abs(cop_x + 0.5 * length),
                         0.5 * width - np.abs(cop_y)) - cop_margin
    return {"impulse friction": friction * normal - np.hypot(impulses[..., 0],
                                                             impulses[..., 1]),
            "impulse unilateral": normal - min_normal_impulse,
            "impulse CoP": np.where(normal > 0.0, cop, -np.inf)}


def double_support_impact(robot: RobotModel, q: np.ndarray, dq_before: np.ndarray,
                          friction: float | None = None, cop_margin: float = 0.0,
                          min_normal_impulse: float = 0.0,
                          ddq_before: np.ndarray | None = None,
                          impact_duration: float = IMPACT_DURATION,
                          data: pin.Data | None = None) -> DoubleSupportImpact:
    """Impact of the left sole with both soles at rest afterwards (module docstring).

    Args:
        robot: the biped.
        q: (12,) configuration with the left sole flat on the ground.
        dq_before: (12,) joint velocities before the impact (right foot at rest).
        friction: mu (default: the robot's).
        cop_margin, min_normal_impulse: admissibility margins [m], [N s].
        ddq_before: (12,) joint accelerations just before the impact; when given, the
            stance foot is checked with its pre-load (module docstring).
        impact_duration: delta [s] of the pre-load.
        data: Pinocchio scratch data owned by the caller.

    Raises:
        ValueError: bad shapes, or a left sole that is not flat on the ground (names the
            height and tilt).
    """
    q, dq_before = np.asarray(q, dtype=float), np.asarray(dq_before, dtype=float)
    if q.shape != (12,) or dq_before.shape != (12,) or not (
            np.all(np.isfinite(q)) and np.all(np.isfinite(dq_before))):
        raise ValueError(f"q and dq_before must be finite (12,), got {q.shape=}, "
                         f"{dq_before.shape=}")
    model, data = robot.model, data if data is not None else robot.new_data()
    configuration = robot.pin_configuration(q)
    pin.computeJointJacobians(model, data, configuration)
    frames = robot.frame_ids["r_sole"], robot.frame_ids["l_sole"]
    placement = pin.updateFramePlacement(model, data, frames[1])
    height = abs(float(placement.translation[2]))
    tilt = math.acos(min(1.0, float(placement.rotation[2, 2])))
    if height > FLAT_TOLERANCE or tilt > FLAT_TOLERANCE:
        raise ValueError(f"{PHASE}: the left sole must land flat on the ground (height "
                         f"{height:.3e} m, tilt {tilt:.3e} rad)")
    right_j, left_j = (pin.getFrameJacobian(model, data, f, pin.LOCAL) for f in frames)
    mass = pin.crba(model, data, configuration)
    mass = np.triu(mass) + np.triu(mass, 1).T
    joints = mass[6:, 6:]
    constraint = left_j[:, 6:]
    kkt = np.block([[joints, -constraint.T], [constraint, np.zeros((6, 6))]])
    solution = np.linalg.solve(kkt, np.concatenate([joints @ dq_before, np.zeros(6)]))
    dq_after, left = solution[:12], solution[12:]
    change = dq_after - dq_before
    # base rows: M_bj (dq+ - dq-) = J_r,b^T I_r + J_l,b^T I_l
    right = np.linalg.solve(right_j[:, :6].T, mass[:6, 6:] @ change - left_j[:, :6].T @ left)
    preload = np.zeros(6)
    if ddq_before is not None:
        stance = inverse_dynamics(robot, q, dq_before, np.asarray(ddq_before, dtype=float))
        preload = float(impact_duration) * np.concatenate([stance.force, stance.moment])
    mu = robot.config.friction_coefficient if friction is None else float(friction)
    length, width = robot.config.foot_length, robot.config.foot_width
    margins = {}
    for foot, impulse in zip(FEET, (right + preload, left)):
        for name, value in impulse_margins(impulse, mu, length, width, cop_margin,
                                           min_normal_impulse).items():
            margins[f"{foot} {name}"] = float(value)
    return DoubleSupportImpact(
        q=q.copy(), dq_before=dq_before.copy(), dq_after=dq_after, right_impulse=right,
        left_impulse=left, right_preload=preload, margins=margins,
        kinetic_energy_before=float(0.5 * dq_before @ joints @ dq_before),
        kinetic_energy_after=float(0.5 * dq_after @ joints @ dq_after))


__all__ = ["DoubleSupportImpact", "FEET", "IMPACT_DURATION", "ImpactError", "PHASE", "UNITS",
           "double_support_impact", "impulse_margin_arrays", "impulse_margins"]
