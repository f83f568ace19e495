"""Dense verification of a double-support phase: one margin per constraint, JSON-ready.

Every constraint is checked at every sample of the phase's grid (1 kHz and both ends by
default); a margin is the smallest slack over the samples (> 0: satisfied), with the time
where it occurs. Families and units:

- ``torque``: 1 - |tau_i| / tau_max_i over the joints [fraction of the limit];
- ``joint speed``: 1 - |q_dot_i| / q_dot_max_i [fraction of the limit];
- ``joint range``: min(q_i - q_min_i, q_max_i - q_i) [rad];
- per foot (``right``/``left``) the contact rows of the contact rule
  (:func:`~spejbl_gait_planner.robot.double_support.wrench_cone_rows`): ``friction``,
  ``CoP``, ``yaw friction``, ``unilateral``, and ``normal force cap`` where a ramp caps the
  foot [fraction of the weight: the normal force the foot could lose before the row fails].
  These rows scale with the normal force, so an unloading foot's margins go to 0 at its
  lift-off by construction (its whole wrench is 0 there);
- per foot ``CoP distance``: distance [m] of the foot's CoP inside its sole shrunk by the
  rule's ``cop_margin``, over the samples where the foot carries at least
  :data:`COP_MIN_LOAD` of the weight (where the CoP is meaningful).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any

import numpy as np

from spejbl_gait_planner.gait.double_support_phase import DoubleSupportSamples, PhaseError
from spejbl_gait_planner.robot.double_support import FEET
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel

#: Largest violation still counted as satisfied (rounding of the QP and of the IK).
FEASIBILITY_TOLERANCE = 1e-9
UNITS = {"torque": "fraction of the torque limit", "joint speed": "fraction of the speed limit",
         "joint range": "rad"}
CONTACT_UNIT = "fraction of the weight"
#: Smallest normal force [fraction of the weight] at which a CoP distance is checked.
COP_MIN_LOAD = 0.01


@dataclass(frozen=True)
class ConstraintMargin:
    """The smallest slack of one constraint over a phase.

    Attributes:
        constraint: its name (``torque``, ``left CoP``, ...).
        margin: the smallest slack (units in ``unit``; < 0: violated).
        time: when it occurs [s from the phase start].
        where: the joint or row that has it (e.g. ``r_knee``), or ``""``.
        unit: the unit of ``margin``.
    """

    constraint: str
    margin: float
    time: float
    where: str
    unit: str


@dataclass(frozen=True)
class PhaseReport:
    """Margins of a verified phase (module docstring).

    Attributes:
        phase: the phase name; duration [s]; samples: number of samples checked.
        margins: one entry per constraint.
        start_normal_forces, end_normal_forces: (right, left) normal forces [N] at the ends.
        max_normal_force_step: largest change [N] of a foot's normal force between two
            consecutive samples (a jump would show here).
    """

    phase: str
    duration: float
    samples: int
    margins: tuple[ConstraintMargin, ...]
    start_normal_forces: tuple[float, float]
    end_normal_forces: tuple[float, float]
    max_normal_force_step: float

    @property
    def worst(self) -> ConstraintMargin:
        """Return the entry with the smallest margin (the families' units differ)."""
        return min(self.margins, key=lambda m: m.margin)

    @property
    def feasible(self) -> bool:
        """Return whether every margin is >= -FEASIBILITY_TOLERANCE."""
        return all(m.margin >= -FEASIBILITY_TOLERANCE for m in self.margins)

    def margin(self, constraint: str) -> float:
        """Return the margin of ``constraint`` (KeyError naming it when absent)."""
        for entry in self.margins:
            if entry.constraint == constraint:
                return entry.margin
        raise KeyError(f"no constraint {constraint!r} in phase {self.phase!r}")

    def violated(self) -> list[ConstraintMargin]:
        """Return the violated constraints, worst first."""
        return sorted((m for m in self.margins if m.margin < -FEASIBILITY_TOLERANCE),
                      key=lambda m: m.margin)

    def check(self) -> "PhaseReport":
        """Return self, or raise PhaseError naming the worst violated constraint and time."""
        violated = self.violated()
        if violated:
            worst = violated[0]
            where = f" ({worst.where})" if worst.where else ""
            raise PhaseError(self.phase, worst.constraint + where,
                             f"violated by {-worst.margin:.4g} {worst.unit}", worst.time,
                             -worst.margin)
        return self

    def to_dict(self) -> dict[str, Any]:
        """Return plain JSON-ready types (margins keyed by constraint)."""
        out = asdict(self)
        out["margins"] = {m.constraint: {k: v for k, v in asdict(m).items()
                                         if k != "constraint"} for m in self.margins}
        out["feasible"] = self.feasible
        return out


def _smallest(values: np.ndarray, times: np.ndarray, labels: tuple[str, ...],
              constraint: str, unit: str) -> ConstraintMargin:
    """Return the smallest entry of ``values`` (N, k) as a margin (labels per column)."""
    row, column = np.unravel_index(int(np.argmin(values)), values.shape)
    return ConstraintMargin(constraint=constraint, margin=float(values[row, column]),
                            time=float(times[row]), where=labels[column], unit=unit)


def _cop_distance(robot: RobotModel, samples: DoubleSupportSamples, cop_margin: float,
                  foot: str) -> ConstraintMargin | None:
    """Return the CoP distance margin of ``foot`` (None when it never carries load)."""
    loaded = samples.dynamics.normal_forces[:, FEET.index(foot)] >= COP_MIN_LOAD * robot.weight
    if not loaded.any():
        return None
    cop = samples.dynamics.center_of_pressure(foot)[loaded]
    half_x = 0.5 * robot.config.foot_length - cop_margin
    half_y = 0.5 * robot.config.foot_width - cop_margin
    distance = np.minimum(half_x - np.abs(cop[:, 0] + 0.5 * robot.config.foot_length),
                          half_y - np.abs(cop[:, 1]))
    return _smallest(distance[:, None], samples.times[loaded], ("",), f"{foot} CoP distance",
                     "m")


def verify_double_support(robot: RobotModel, samples: DoubleSupportSamples) -> PhaseReport:
    """Compute the margins of the module docstring on the samples' grid."""
    times, limits = samples.times, robot.limits
    margins = [
        _smallest(1.0 - np.abs(samples.torque) / limits.torque, times, JOINT_NAMES,
                  "torque", UNITS["torque"]),
        _smallest(1.0 - np.abs(samples.dq) / limits.velocity, times, JOINT_NAMES,
                  "joint speed", UNITS["joint speed"]),
        _smallest(np.minimum(samples.q - limits.lower, limits.upper - samples.q), times,
                  JOINT_NAMES, "joint range", UNITS["joint range"])]
    dynamics = samples.dynamics
    capped = np.isfinite(samples.normal_force_limits).any(axis=0)
    families: dict[str, list[int]] = {}
    for column, name in enumerate(dynamics.row_names):
        if name.endswith(" torque"):
            continue
        foot, family = name.split(" ", 1)
        if family == "normal force limit":
            if not capped[0 if foot == "right" else 1]:
                continue
            family = "normal force cap"
        families.setdefault(f"{foot} {family}", []).append(column)
    for constraint, columns in families.items():
        values = dynamics.slack[:, columns]
        margins.append(_smallest(values, times, ("",) * len(columns), constraint,
                                 CONTACT_UNIT))
    for foot in FEET:
        distance = _cop_distance(robot, samples, samples.rule.cop_margin, foot)
        if distance is not None:
            margins.append(distance)
    forces = dynamics.normal_forces
    step = float(np.abs(np.diff(forces, axis=0)).max()) if len(times) > 1 else 0.0
    return PhaseReport(phase=samples.phase.name, duration=float(samples.phase.duration),
                       samples=int(times.size), margins=tuple(margins),
                       start_normal_forces=(float(forces[0, 0]), float(forces[0, 1])),
                       end_normal_forces=(float(forces[-1, 0]), float(forces[-1, 1])),
                       max_normal_force_step=step if math.isfinite(step) else math.inf)


__all__ = ["CONTACT_UNIT", "COP_MIN_LOAD", "ConstraintMargin", "FEASIBILITY_TOLERANCE",
           "PhaseReport",
           "UNITS", "verify_double_support"]
