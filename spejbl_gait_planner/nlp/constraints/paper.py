"""The constraint terms of a request: the paper's families (16)-(25), then the others.

One module per family (or small group) holds each family end to end (``limits``,
``hip_ankle``, ``geometry``, ``contact``, ``impact``, ``velocity``; the hardware families in
``hardware``); this module only lists them in reporting order.
"""

from __future__ import annotations

from typing import Iterable

from spejbl_gait_planner.nlp.constraints.contact import (CenterOfPressure, StanceFriction,
                                                         StanceUnilateral)
from spejbl_gait_planner.nlp.constraints.geometry import (DoubleSupportFootGap,
                                                          ForwardProgress, LegCollision,
                                                          SwingClearance)
from spejbl_gait_planner.nlp.constraints.hardware import hardware_families
from spejbl_gait_planner.nlp.constraints.hip_ankle import HipAnkleDistance
from spejbl_gait_planner.nlp.constraints.impact import (ImpactFriction, ImpactUnilateral,
                                                        LiftOff)
from spejbl_gait_planner.nlp.constraints.limits import (JointPositionLimits, TorqueLimits,
                                                        VelocityLimits)
from spejbl_gait_planner.nlp.constraints.velocity import TargetVelocity
from spejbl_gait_planner.nlp.terms import EqualityFamily, InequalityFamily
from spejbl_gait_planner.options import GaitOptions


def default_families() -> list[InequalityFamily]:
    """Return all inequality families of the paper's problem, in reporting order."""
    return [TorqueLimits(), VelocityLimits(), JointPositionLimits(), HipAnkleDistance(),
            DoubleSupportFootGap(), LegCollision(), SwingClearance(), StanceFriction(),
            StanceUnilateral(), CenterOfPressure(), ImpactFriction(), ImpactUnilateral(),
            LiftOff(), ForwardProgress()]


def constraint_terms(options: GaitOptions,
                     extra_families: Iterable[InequalityFamily] = ()
                     ) -> list[InequalityFamily | EqualityFamily]:
    """Return the constraint terms of a request: the inequality families, then equalities.

    Families that the options switch on (e.g. hardware limits configured in
    ``options.constraints``) belong here, after the defaults, so that the optimiser and the
    dense verification both see them; callers can also pass their own (``build_problem``,
    ``solver.solve``).

    Args:
        options: the gait options (a target velocity adds the equality term).
        extra_families: more inequality families (e.g. hardware limits), appended after
            ``default_families`` in the given order.
    """
    terms: list[InequalityFamily | EqualityFamily] = list(default_families())
    terms += hardware_families(options.constraints)
    for family in extra_families:
        if not isinstance(family, InequalityFamily):
            raise TypeError(f"extra families must be InequalityFamily terms, got {family!r}")
        terms.append(family)
    if options.target_velocity is not None:
        terms.append(TargetVelocity(options.target_velocity))
    return terms
