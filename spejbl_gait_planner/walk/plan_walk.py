"""One walk from standing to standing: the cyclic gait with its initiation and termination.

:func:`plan_walk` plans (or reuses) the cyclic gait, plans its initiation and termination
(:mod:`spejbl_gait_planner.walk.transitions`) and chains
(:func:`~spejbl_gait_planner.walk.phase_chain.chain_phases`), in the odom frame (the right
sole of the standing robot, REP 103, z up, ground z = 0):

``standing`` (held still, :data:`STAND_S`) -> the initiation's double-support phases (the
weight shift onto the right foot) -> the ``initiation`` half step (right stance, from rest to
the cycle's pre-impact state) -> impact -> N - 2 ``cyclic`` half steps (alternating stance,
mirrored by E for the left one) -> the ``termination`` half step (from the cycle's
post-impact state; it lands the swing sole in the standing stance) -> the double-support
impact -> the termination's double-support phases (the settle to rest) -> ``standing``.

N counts the single-support half steps including the initiation and the termination ones
(N >= 2); half step k has the right foot in stance for even k. When N is even the
termination is a left-stance half step, so the robot stops in the mirror image of the
standing stance (the same joint values: the standing pose is its own mirror image).
Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from spejbl_gait_planner.errors import PlanningError, RequestError
from spejbl_gait_planner.gait.phase_verification import verify_double_support
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.double_support import contact_rule
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.robot import standing
from spejbl_gait_planner.solve.solver import GaitSolution, solve
from spejbl_gait_planner.walk.chain import MAX_HALF_STEPS
from spejbl_gait_planner.walk.phase_chain import (chain_phases, ChainedWalk, SingleSupportPhase,
                                                  StillPhase)
from spejbl_gait_planner.walk.walk_csv import PHASE_CYCLIC, WALK_RATE, WalkTable
from spejbl_gait_planner.walk.transitions import (LANDING_IMPACT, plan_initiation,
                                                  plan_termination)

#: Phase names of the transition half steps.
INITIATION, TERMINATION = "initiation", "termination"
#: Time [s] the robot stands still before the walk and after it.
STAND_S = 0.2
#: Fewest half steps of a walk from rest to rest (the initiation and the termination).
MIN_HALF_STEPS = 2
#: Largest |dq| [rad/s] of a state taken as at rest (a still phase is added only there).
REST_TOLERANCE = 1e-9


@dataclass(frozen=True)
class PhaseSummary:
    """One phase of a planned walk.

    Attributes:
        name: phase name (as in walk.csv); stance: ``r``, ``l`` or ``both``.
        start_time, duration: [s] from the start of the walk.
        margins: the phase's verified margins (JSON-ready), or None (a still stand).
        cost: the criterion J [N^2 m s] of a planned half step, else None.
    """

    name: str
    stance: str
    start_time: float
    duration: float
    margins: dict[str, Any] | None
    cost: float | None

    def to_dict(self) -> dict[str, Any]:
        """Return the summary as a JSON-ready dict."""
        return {"name": self.name, "stance": self.stance, "start_time": self.start_time,
                "duration": self.duration, "margins": self.margins, "cost": self.cost}


@dataclass(frozen=True)
class PlannedWalk:
    """A walk from standing to standing (module docstring).

    Attributes:
        table: the rows of walk.csv (1 kHz, impacts as row pairs).
        ddq: (N, 12) joint accelerations [rad/s^2] of the rows.
        right_wrench, left_wrench: (N, 6) ground on each foot at its sole origin, sole axes.
        phases: one summary per phase, in order.
        distance: horizontal distance [m] between the first and the last pelvis position.
        duration: [s] from the first to the last row.
        half_steps: single-support half steps, initiation and termination included.
        cyclic: the cyclic gait the walk is made of.
        transitions: ``initiation`` and ``termination`` reports (``to_dict()``) and costs.
    """

    table: WalkTable
    ddq: np.ndarray
    right_wrench: np.ndarray
    left_wrench: np.ndarray
    phases: tuple[PhaseSummary, ...]
    distance: float
    duration: float
    half_steps: int
    cyclic: GaitSolution
    transitions: dict[str, Any]

    def summary(self) -> dict[str, Any]:
        """Return the JSON-ready summary: the whole walk and each phase."""
        return {"half_steps": self.half_steps, "distance_m": self.distance,
                "duration_s": self.duration, "rows": len(self.table),
                "rate_hz": WALK_RATE, "cyclic": {
                    "step_duration_s": self.cyclic.half_step.duration,
                    "step_length_m": self.cyclic.half_step.step_length,
                    "velocity_m_s": self.cyclic.half_step.velocity,
                    "cost": self.cyclic.report.cost},
                "transitions": self.transitions,
                "phases": [phase.to_dict() for phase in self.phases]}


def check_walk_half_steps(half_steps: Any) -> int:
    """Return ``half_steps`` as an int, or raise RequestError naming it and its range."""
    if isinstance(half_steps, bool) or not isinstance(half_steps, (int, np.integer)) or not (
            MIN_HALF_STEPS <= half_steps <= MAX_HALF_STEPS):
        raise RequestError("half_steps", half_steps,
                           f"must be an int in [{MIN_HALF_STEPS}, {MAX_HALF_STEPS}]: a walk "
                           "from rest to rest has an initiation and a termination half step")
    return int(half_steps)


def cyclic_gait(robot: RobotModel, options: GaitOptions,
                cyclic: GaitSolution | None = None) -> GaitSolution:
    """Return ``cyclic`` when it is a verified gait, else plan one.

    Raises:
        PlanningError: no verified feasible cyclic gait (names the constraints).
    """
    if cyclic is None:
        cyclic = solve(robot, options, raise_on_failure=True)
    if not cyclic.success:
        raise PlanningError(f"the cyclic gait is not verified feasible "
                            f"({cyclic.solver_message})", violations=cyclic.report.violations)
    return cyclic


def walk_phases(robot: RobotModel, cyclic: GaitSolution, initiation: Any, termination: Any,
                half_steps: int) -> list:
    """Return the phases of the walk in order (module docstring), for :func:`chain_phases`.

    ``initiation`` and ``termination`` are transition plans (``half_step``,
    ``double_support``: sampled double-support phases in order).
    """
    half_steps = check_walk_half_steps(half_steps)
    start = list(initiation.double_support)
    end = list(termination.double_support)
    phases: list = []
    first = start[0].q[0] if start else initiation.half_step.sample(np.zeros(1))[0][0]
    if start and np.abs(start[0].dq[0]).max() <= REST_TOLERANCE:
        phases.append(StillPhase(standing.PHASE, first, STAND_S))
    phases += start
    phases.append(SingleSupportPhase(INITIATION, initiation.half_step))
    phases += [SingleSupportPhase(PHASE_CYCLIC, cyclic.half_step)] * (half_steps - 2)
    phases.append(SingleSupportPhase(TERMINATION, termination.half_step))
    phases += end
    if end and np.abs(end[-1].dq[-1]).max() <= REST_TOLERANCE:
        phases.append(StillPhase(standing.PHASE, end[-1].q[-1], STAND_S))
    return phases


def _phase_report(reports: dict[str, Any], name: str) -> dict[str, Any] | None:
    """Return the entry of phase ``name`` in a transition report (``phases`` by name)."""
    for report in reports.values():
        phases = report.get("phases") if isinstance(report, dict) else None
        if isinstance(phases, dict) and isinstance(phases.get(name), dict):
            return phases[name]
    return None


def _double_support_margins(robot: RobotModel, samples: Any) -> dict[str, Any]:
    """Verify a sampled double-support phase on its grid; margins as a transition reports."""
    report = verify_double_support(robot, samples)
    return {"duration_s": report.duration, "feasible": report.feasible,
            "margins": {m.constraint: m.margin for m in report.margins},
            "margin_units": {m.constraint: m.unit for m in report.margins}, "cost": None,
            "verdict": "feasible" if report.feasible else
            f"violated: {', '.join(m.constraint for m in report.violated())}"}


def cyclic_margins(cyclic: GaitSolution) -> dict[str, Any]:
    """Return the verified margins of the cyclic half step as a phase summary holds them."""
    verified = cyclic.report
    return {"duration_s": cyclic.half_step.duration, "feasible": verified.feasible,
            "margins": dict(verified.margins), "margin_units": dict(verified.units),
            "cost": verified.cost, "verdict": verified.verdict()}


def cyclic_walk_phases(cyclic: GaitSolution, half_steps: int) -> tuple[PhaseSummary, ...]:
    """Return the phases of a walk of ``half_steps`` bare cyclic half steps (chain.py).

    Half step k starts at k Ts, has the right foot in stance for even k, and the cyclic half
    step's margins and J.
    """
    duration = float(cyclic.half_step.duration)
    margins = cyclic_margins(cyclic)
    return tuple(PhaseSummary(PHASE_CYCLIC, "l" if k % 2 else "r", k * duration, duration,
                              margins, float(cyclic.report.cost)) for k in range(half_steps))


def reported_phases(walk: PlannedWalk) -> tuple[PhaseSummary, ...]:
    """Return the walk's phases with the termination's landing impact after its half step.

    The landing impact (both soles down, an instant: duration 0, stance ``both``) is not a
    phase of the walk table; its margins are those of the termination's report. A walk whose
    termination report has no landing impact gets its phases unchanged.
    """
    report = walk.transitions.get(TERMINATION, {}).get("report", {})
    landing = (report.get("phases") or {}).get(LANDING_IMPACT)
    result = []
    for phase in walk.phases:
        result.append(phase)
        if phase.name == TERMINATION and landing is not None:
            result.append(PhaseSummary(LANDING_IMPACT, "both",
                                       phase.start_time + phase.duration, 0.0, landing, None))
    return tuple(result)


def _summaries(robot: RobotModel, chained: ChainedWalk, phases: list, cyclic: GaitSolution,
               reports: dict[str, Any], costs: dict[str, float]) -> tuple[PhaseSummary, ...]:
    result = []
    margins_of_cycle = cyclic_margins(cyclic)
    for span, phase in zip(chained.spans, phases):
        margins, cost = None, None
        if isinstance(phase, SingleSupportPhase) and span.name == PHASE_CYCLIC:
            margins, cost = margins_of_cycle, cyclic.report.cost
        elif isinstance(phase, SingleSupportPhase):
            margins = _phase_report(reports, span.name) or reports.get(span.name)
            cost = costs.get(span.name)
        elif not isinstance(phase, StillPhase):
            margins = (_phase_report(reports, span.name)
                       or _double_support_margins(robot, phase))
        result.append(PhaseSummary(span.name, span.stance, span.start_time, span.duration,
                                   margins, cost))
    return tuple(result)


def assemble_walk(robot: RobotModel, options: GaitOptions, cyclic: GaitSolution,
                  initiation: Any, termination: Any, half_steps: int) -> PlannedWalk:
    """Chain a cyclic gait with given transition plans into a :class:`PlannedWalk`.

    Raises:
        WalkFileError: the phases do not meet (names them and the gap).
    """
    phases = walk_phases(robot, cyclic, initiation, termination, half_steps)
    rule = contact_rule(robot, options.constraints, options.friction_coefficient)
    chained = chain_phases(robot, phases, rule)
    plans = {INITIATION: initiation, TERMINATION: termination}
    reports = {name: plan.report.to_dict() for name, plan in plans.items()}
    costs = {INITIATION: float(initiation.cost), TERMINATION: float(termination.cost)}
    table = chained.table
    distance = float(np.linalg.norm(table.pelvis_position[-1, :2]
                                    - table.pelvis_position[0, :2]))
    return PlannedWalk(
        table=table, ddq=chained.ddq, right_wrench=chained.right_wrench,
        left_wrench=chained.left_wrench,
        phases=_summaries(robot, chained, phases, cyclic, reports, costs), distance=distance,
        duration=float(table.t[-1] - table.t[0]), half_steps=int(half_steps), cyclic=cyclic,
        transitions={name: {"report": reports[name], "cost": costs[name]}
                     for name in (INITIATION, TERMINATION)})


def plan_walk(robot: RobotModel, options: GaitOptions, half_steps: int,
              cyclic: GaitSolution | None = None) -> PlannedWalk:
    """Plan a walk of ``half_steps`` half steps from standing to standing (module docstring).

    Args:
        robot: the biped.
        options: the gait options (cyclic gait, transitions, contact rule).
        half_steps: N >= 2, the initiation and termination half steps included.
        cyclic: a verified cyclic gait to reuse (None: plan it with ``options``).

    Raises:
        RequestError: ``half_steps`` out of range (checked before anything is planned).
        PlanningError: no verified cyclic gait.
        PhaseError: a transition phase cannot be planned or violates a constraint (names
            the phase and the constraint).
    """
    half_steps = check_walk_half_steps(half_steps)
    cyclic = cyclic_gait(robot, options, cyclic)
    initiation = plan_initiation(robot, options, cyclic)
    termination = plan_termination(robot, options, cyclic)
    return assemble_walk(robot, options, cyclic, initiation, termination, half_steps)


__all__ = ["INITIATION", "MIN_HALF_STEPS", "PhaseSummary", "PlannedWalk", "STAND_S",
           "TERMINATION", "assemble_walk", "check_walk_half_steps", "cyclic_gait",
           "cyclic_margins", "cyclic_walk_phases", "plan_walk", "reported_phases",
           "walk_phases"]
