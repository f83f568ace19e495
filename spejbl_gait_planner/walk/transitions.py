"""Gait initiation and termination: walking from standing at rest, and back to it.

A walk from rest to rest is: weight shift -> **initiation** half step -> the cycle's impact
-> N cyclic half steps -> **termination** half step -> double-support impact -> settle. The
two transition half steps are single-support half steps (right foot in stance, r_sole frame,
REP 103, SI units) optimised with the cyclic gait's own terms (module
``nlp.transition_parametrisation`` says which knots are fixed and which are variables):

* :func:`plan_initiation`: the standing pose of the cyclic gait
  (``robot.standing.standing_pose_for_gait``), the weight shift onto the right foot
  (``gait.standing_phases.weight_shift_phase``: the left sole unloaded to 0 N, at rest),
  then a half step from that rest state (dq = 0 and ddq = 0 at t = 0, so the torques do not
  jump at the join) to the cycle's pre-impact state (q_f, dq^-) exactly; the cycle's own
  impact follows, and the walk is on the cycle.
* :func:`plan_termination`: a half step from the cycle's post-impact state (the cyclic half
  step's q_i, dq_i) that lands the left sole in the standing stance (q_f = the standing q)
  with a free pre-impact velocity, the double-support impact (both soles stay down, its
  impulses admissible: families ``landing_impulse``, ``landing_impulse_cop``), then the
  settle (``settle_phase``) to rest in the standing pose.

Every family of the cyclic gait that applies holds and is re-verified on the dense 1 kHz
grid (torque, joint speed and range, hip-ankle, foot gap, collision, clearance, friction,
unilateral, CoP, the impact, and the hardware families that the gait file enables); the
double-support phases are verified by ``gait.phase_verification``. With Ts fixed the
transitions have exact derivatives (``nlp.transition_derivatives``), else forward
differences.
The cost is the torque integral divided by the cycle's step length (``FixedLengthCriterion``)
so that J is in the cycle's units.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from typing import Any

import numpy as np

from spejbl_gait_planner.errors import GaitPlannerError, PlanningError
from spejbl_gait_planner.gait.double_support_phase import (DoubleSupportSamples, PhaseError,
                                                           sample_double_support)
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.phase_verification import verify_double_support
from spejbl_gait_planner.gait.standing_phases import (settle_phase, SETTLE_DURATION,
                                                      shifted_pose, WEIGHT_SHIFT,
                                                      WEIGHT_SHIFT_DURATION, weight_shift_phase)
from spejbl_gait_planner.nlp.constraints.geometry import ForwardProgress
from spejbl_gait_planner.nlp.constraints.impact import ImpactFriction, ImpactUnilateral, LiftOff
from spejbl_gait_planner.nlp.constraints.landing_impact import (LandingImpulse,
                                                                LandingImpulseCoP,
                                                                SettleStartSpeed)
from spejbl_gait_planner.nlp.constraints.paper import constraint_terms
from spejbl_gait_planner.nlp.costs.criterion import FixedLengthCriterion
from spejbl_gait_planner.nlp.transition_parametrisation import (
    InitiationParametrisation, initiation_residual, TerminationParametrisation,
    termination_residual)
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.double_support import contact_rule
from spejbl_gait_planner.robot.double_support_impact import DoubleSupportImpact, ImpactError
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.robot.standing import (StandingPose, standing_pose,
                                                standing_pose_for_gait, StandingPoseError)
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.solve.transition_solver import solve_transition, TransitionSolution

#: Phase names (walk files, reports, messages).
INITIATION, TERMINATION, LANDING_IMPACT = "initiation", "termination", "landing_impact"
#: Default bound [rad/s] of the joint speeds right after the termination's landing.
SETTLE_START_SPEED = 1.0


@dataclass(frozen=True)
class PhaseSummary:
    """Margins of one phase of a transition.

    Attributes:
        phase: its name; duration: [s] (0 for an impact).
        feasible: every margin holds (within the verification's stated tolerance).
        margins: smallest margin per constraint (units in ``units``).
        cost: J of the phase [N^2 m s], or None (double-support phases are not optimised).
        verdict: the verification's verdict in words.
    """

    phase: str
    duration: float
    feasible: bool
    margins: dict[str, float]
    units: dict[str, str]
    cost: float | None = None
    verdict: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Return plain JSON-ready types."""
        return {"duration_s": self.duration, "feasible": self.feasible,
                "margins": dict(self.margins), "margin_units": dict(self.units),
                "cost": self.cost, "verdict": self.verdict}


@dataclass(frozen=True)
class TransitionReport:
    """Per-phase margins of a transition, in time order."""

    phases: tuple[PhaseSummary, ...]

    @property
    def feasible(self) -> bool:
        """Return whether every phase holds."""
        return all(phase.feasible for phase in self.phases)

    def phase(self, name: str) -> PhaseSummary:
        """Return the summary of phase ``name`` (KeyError naming it when absent)."""
        for phase in self.phases:
            if phase.phase == name:
                return phase
        raise KeyError(f"no phase {name!r} in {[p.phase for p in self.phases]}")

    def to_dict(self) -> dict[str, Any]:
        """Return plain JSON-ready types: phases by name, in time order."""
        return {"feasible": self.feasible,
                "phases": {phase.phase: phase.to_dict() for phase in self.phases}}


@dataclass
class TransitionPlan:
    """A planned and verified transition (module docstring).

    Attributes:
        name: ``initiation`` or ``termination``.
        half_step: the single-support half step (``sample(times)``, ``duration``).
        double_support: the sampled double-support phases in time order (initiation:
            [weight shift], termination: [settle]).
        report: per-phase margins (``to_dict()``).
        cost: J of the half step [N^2 m s] (torque integral / the cycle's step length).
        standing: the standing pose the transition starts from or ends in.
        solution: the optimisation of the half step (iterations, status, variables).
        impact: the double-support landing impact (termination), else None.
        plan_time: wall-clock time of the whole planning call [s].
    """

    name: str
    half_step: HalfStep
    double_support: list[DoubleSupportSamples]
    report: TransitionReport
    cost: float
    standing: StandingPose
    solution: TransitionSolution
    impact: DoubleSupportImpact | None = None
    plan_time: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


def transition_options(options: GaitOptions, duration: float) -> GaitOptions:
    """Return the options of a transition half step: its Ts, no target velocity.

    The gradient mode is the gait file's; a transition with a free Ts has no exact
    derivatives and uses forward differences whatever it says.
    """
    return options.with_overrides(step_duration=float(duration), step_duration_bounds=None,
                                  target_velocity=None)


def _standing(robot: RobotModel, options: GaitOptions, cyclic: GaitSolution,
              stance_width: float | None) -> StandingPose:
    pose = cyclic.half_step.parameters.pose
    try:
        if stance_width is None:
            return standing_pose_for_gait(robot, pose, options.constraints)
        return standing_pose(robot, float(stance_width), pose.pelvis_z, pose.pelvis_pitch)
    except StandingPoseError as error:
        raise PlanningError(f"phase 'standing': {error}",
                            violations=[(error.constraint, math.nan)]) from error


def _phase_failure(error: PhaseError | ImpactError, phase: str) -> PlanningError:
    amount = error.amount if error.amount is not None else math.nan
    message = str(error) if str(error).startswith("phase ") else f"phase {phase!r}: {error}"
    return PlanningError(message, violations=[(error.constraint, amount)])


def _ds_phase(robot: RobotModel, samples: DoubleSupportSamples) -> PhaseSummary:
    report = verify_double_support(robot, samples)
    try:
        report.check()
    except PhaseError as error:
        raise _phase_failure(error, samples.phase.name) from error
    return PhaseSummary(phase=report.phase, duration=report.duration, feasible=report.feasible,
                        margins={m.constraint: m.margin for m in report.margins},
                        units={m.constraint: m.unit for m in report.margins},
                        verdict="feasible (every margin >= -tolerance)")


def _half_step_phase(name: str, solution: TransitionSolution) -> PhaseSummary:
    report = solution.report
    return PhaseSummary(phase=name, duration=solution.half_step.duration,
                        feasible=report.feasible, margins=dict(report.margins),
                        units=dict(report.units), cost=solution.cost, verdict=report.verdict())


def plan_initiation(robot: RobotModel, options: GaitOptions, cyclic: GaitSolution, *,
                    duration: float | None = None,
                    duration_bounds: tuple[float, float] | None = None,
                    weight_shift_duration: float = WEIGHT_SHIFT_DURATION,
                    stance_width: float | None = None, zero_start_acceleration: bool = True,
                    x0: np.ndarray | None = None) -> TransitionPlan:
    """Plan the weight shift and the initiation half step onto the cycle (module docstring).

    Args:
        robot: the biped; options: the gait file's options; cyclic: the planned cycle.
        duration: Ts of the initiation [s] (default: the cycle's); with ``duration_bounds``
            (min, max) Ts is a variable starting there.
        weight_shift_duration: [s].
        stance_width: lateral offset [m] of the standing soles (default: the cycle's, with
            the gait file's foot and leg gaps checked).
        zero_start_acceleration: ddq(0) = 0 (else only dq(0) = 0).
        x0: starting variables (default: the cycle's q_int2, or q_int1 and q_int2).

    Raises:
        PlanningError: a phase is infeasible; the message names the phase (``standing``,
            ``weight_shift``, ``initiation``) and the violated constraint.
    """
    started = time.monotonic()
    standing = _standing(robot, options, cyclic, stance_width)
    rule = contact_rule(robot, options.constraints, cyclic.friction)
    try:
        shift = sample_double_support(
            robot, weight_shift_phase(robot, standing, weight_shift_duration), rule)
        _, start = shifted_pose(robot, standing)
    except (PhaseError, GaitPlannerError) as error:
        if isinstance(error, PhaseError):
            raise _phase_failure(error, WEIGHT_SHIFT) from error
        raise PlanningError(f"phase {WEIGHT_SHIFT!r}: {error}") from error
    shift_summary = _ds_phase(robot, shift)
    ts = cyclic.half_step.duration if duration is None else float(duration)
    topts = transition_options(options, ts)
    parametrisation = InitiationParametrisation(robot, start, cyclic.half_step, ts,
                                                zero_start_acceleration, duration_bounds)
    length = cyclic.half_step.step_length
    solution = solve_transition(robot, topts, INITIATION, parametrisation,
                                lambda scale: FixedLengthCriterion(length, scale),
                                constraint_terms(topts), initiation_residual(parametrisation),
                                x0)
    report = TransitionReport((shift_summary, _half_step_phase(INITIATION, solution)))
    return TransitionPlan(name=INITIATION, half_step=solution.half_step, double_support=[shift],
                          report=report, cost=solution.cost, standing=standing,
                          solution=solution, plan_time=time.monotonic() - started)


def termination_terms(options: GaitOptions,
                      settle_start_speed: float | None = SETTLE_START_SPEED) -> list:
    """Return the cycle's terms that apply to a termination, plus its landing families.

    The cyclic impact's families (the left impulse alone, the right sole's lift-off) and the
    forward progress (the left sole lands beside the right one) give way to both feet's
    impulse families of the double-support impact, and (unless None) the bound
    ``settle_start_speed`` [rad/s] on the post-impact joint speeds (``SettleStartSpeed``).
    """
    replaced = (ImpactFriction, ImpactUnilateral, LiftOff, ForwardProgress)
    terms = [term for term in constraint_terms(options) if not isinstance(term, replaced)]
    terms += [LandingImpulse(), LandingImpulseCoP()]
    if settle_start_speed is not None:
        terms.append(SettleStartSpeed(settle_start_speed))
    return terms


def plan_termination(robot: RobotModel, options: GaitOptions, cyclic: GaitSolution, *,
                     duration: float | None = None,
                     duration_bounds: tuple[float, float] | None = None,
                     settle_duration: float = SETTLE_DURATION,
                     stance_width: float | None = None,
                     settle_start_speed: float | None = SETTLE_START_SPEED,
                     x0: np.ndarray | None = None) -> TransitionPlan:
    """Plan the termination half step, its double-support impact and the settle.

    Args:
        robot: the biped; options: the gait file's options; cyclic: the planned cycle.
        duration, duration_bounds, stance_width, x0: as :func:`plan_initiation`
            (variables: q_int1, q_int2, dq^- [, Ts]).
        settle_duration: [s].
        settle_start_speed: bound [rad/s] on |q_dot^+| after the landing (None: none).

    Raises:
        PlanningError: a phase is infeasible; the message names the phase (``standing``,
            ``termination``, ``landing_impact``, ``settle``) and the violated constraint.
    """
    started = time.monotonic()
    standing = _standing(robot, options, cyclic, stance_width)
    ts = cyclic.half_step.duration if duration is None else float(duration)
    topts = transition_options(options, ts)
    parametrisation = TerminationParametrisation(
        robot, cyclic.half_step, standing.q, standing.pose, options.constraints,
        cyclic.friction, ts, duration_bounds)
    length = cyclic.half_step.step_length
    solution = solve_transition(robot, topts, TERMINATION, parametrisation,
                                lambda scale: FixedLengthCriterion(length, scale),
                                termination_terms(topts, settle_start_speed),
                                termination_residual(parametrisation),
                                x0)
    half_step = solution.half_step
    try:
        impact = parametrisation.landing(half_step.dq_before_impact,
                                         parametrisation.end_acceleration(half_step),
                                         reference=True).check()
        rule = contact_rule(robot, options.constraints, cyclic.friction)
        settle = sample_double_support(
            robot, settle_phase(robot, standing.q, impact.dq_after, standing, settle_duration),
            rule)
    except ImpactError as error:
        raise _phase_failure(error, LANDING_IMPACT) from error
    except PhaseError as error:
        raise _phase_failure(error, "settle") from error
    impact_summary = PhaseSummary(
        phase=LANDING_IMPACT, duration=0.0, feasible=impact.feasible,
        margins=dict(impact.margins),
        units={name: ("m" if name.endswith("CoP") else "N s") for name in impact.margins},
        verdict="feasible (every margin >= 0)")
    report = TransitionReport((_half_step_phase(TERMINATION, solution), impact_summary,
                               _ds_phase(robot, settle)))
    return TransitionPlan(name=TERMINATION, half_step=solution.half_step,
                          double_support=[settle], report=report, cost=solution.cost,
                          standing=standing, solution=solution, impact=impact,
                          plan_time=time.monotonic() - started)


__all__ = ["INITIATION", "LANDING_IMPACT", "PhaseSummary", "TERMINATION", "TransitionPlan",
           "TransitionReport", "plan_initiation", "plan_termination", "termination_terms",
           "transition_options"]
