"""A walk from rest to rest that follows a command script through gaits and transitions.

The phases, chained in odom by ``walk.phase_chain.chain_phases`` (each stance sole placed
where the previous swing sole landed, so the pelvis path turns with the strides):

``standing`` -> the start onto the first command's gait (``start_stop.plan_start``: weight
shift, ``initiation`` half step, right stance) -> the gait's left-stance half step -> at
each stride boundary (before a right-stance half step, walk time t): the script's command
at t (the last row with t_start <= t). The same gait: its right- and left-stance half
steps. Another gait: the route to it (``gait_transition`` right-stance half steps, each
followed by the left-stance half step of the gait it leads to). The stop: the
``termination`` half step from the current gait (``start_stop.plan_stop``), the landing
impact, the settle, ``standing``.

Phase names in walk.csv: ``standing``, ``weight_shift``, ``initiation``, the gait name
(``gait_vx0.30_vy+0.00_wz+0.30``), ``gait_transition``, ``termination``, ``settle``.
The planned heading change [rad] is the sum of the half steps' swing-sole yaws (each in
its stance sole frame; negated for a left stance), the termination's landing yaw included.
Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Protocol, Sequence

import numpy as np

from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.gait.double_support_phase import DoubleSupportSamples
from spejbl_gait_planner.library.commands import Command
from spejbl_gait_planner.library.gait_sources import Gait, Hop
from spejbl_gait_planner.library.start_stop import plan_start, plan_stop
from spejbl_gait_planner.library.walk_joins import check_joins
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot import standing
from spejbl_gait_planner.robot.double_support import contact_rule
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.gait_transition_solver import GAIT_TRANSITION
from spejbl_gait_planner.walk.chain import MAX_HALF_STEPS
from spejbl_gait_planner.walk.phase_chain import (chain_phases, Phase, SingleSupportPhase,
                                                  StillPhase)
from spejbl_gait_planner.walk.plan_walk import (INITIATION, PhaseSummary, REST_TOLERANCE,
                                                STAND_S, TERMINATION)
from spejbl_gait_planner.walk.transitions import TransitionPlan
from spejbl_gait_planner.walk.walk_csv import WALK_RATE, WalkTable
from spejbl_gait_planner.walk.walk_path import planned_path_length


class GaitSource(Protocol):
    """Gaits and transitions (``gait_sources.PlannedGaits`` or ``LibraryGaits``)."""

    def gait(self, command: Any) -> Gait:
        """Return the verified gait of a command."""

    def route(self, source: Gait, target: Gait) -> list[Hop]:
        """Return the transitions from ``source`` to ``target``."""


@dataclass(frozen=True)
class CommandWalk:
    """A command walk from rest to rest (module docstring); read as a ``PlannedWalk``.

    Attributes:
        table, ddq, right_wrench, left_wrench: the rows, as ``plan_walk.PlannedWalk``.
        phases: one summary per phase, in order.
        distance: [m] between the first and the last pelvis position (horizontal).
        path_length: [m] of the sole-midpoint path (``walk.walk_path``; no pelvis sway).
        heading_change: [rad] planned (module docstring), counter-clockwise > 0.
        duration: [s]; half_steps: single-support half steps.
        gaits: the gaits walked, in order of first use (name -> summary).
        join_error: the worst joint position [rad] or velocity [rad/s] mismatch at a join
            of two phases (``walk_joins.check_joins``; impacts mapped).
        schedule: per stride boundary: walk time [s], the script row and its command, the
            gait chosen for it and what was walked.
        notes: how commands were mapped (e.g. a library's clamping), in order.
    """

    table: WalkTable
    ddq: np.ndarray
    right_wrench: np.ndarray
    left_wrench: np.ndarray
    phases: tuple[PhaseSummary, ...]
    distance: float
    path_length: float
    heading_change: float
    duration: float
    half_steps: int
    gaits: dict[str, dict[str, Any]]
    join_error: float
    schedule: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """Return the JSON-ready summary: the whole walk, its gaits, schedule and phases."""
        return {"kind": "command_walk", "half_steps": self.half_steps,
                "distance_m": self.distance, "path_length_m": self.path_length,
                "heading_change_rad": self.heading_change,
                "heading_change_deg": math.degrees(self.heading_change),
                "join_error": self.join_error,
                "duration_s": self.duration, "rows": len(self.table), "rate_hz": WALK_RATE,
                "gaits": self.gaits, "schedule": self.schedule, "notes": self.notes,
                "phases": [phase.to_dict() for phase in self.phases]}


def active_command(commands: Sequence[Command], time: float) -> Command:
    """Return the command that holds at walk time ``time`` [s] (the last t_start <= it)."""
    current = commands[0]
    for command in commands:
        if command.t_start <= time + 1e-12:
            current = command
    return current


def _duration(phase: Any) -> float:
    if isinstance(phase, SingleSupportPhase):
        return float(phase.half_step.duration)
    if isinstance(phase, StillPhase):
        return float(phase.duration)
    return float(phase.times[-1])


def _yaw(half_step: Any) -> float:
    return float(planar.planar_pose(half_step.step)[2])


def _gait_summary(gait: Gait) -> dict[str, Any]:
    stride = gait.stride
    return {"command": [float(v) for v in (gait.command.forward_velocity or 0.0,
                                           gait.command.lateral_velocity,
                                           gait.command.turn_rate)],
            "twist": [float(v) for v in stride.twist], "step_duration_s": stride.duration,
            "heading_change_per_stride_rad": stride.heading_change,
            "path_length_per_stride_m": stride.path_length, "note": gait.note}


class _Builder:
    """The phase list of a command walk, its walk time and its half-step yaws."""

    def __init__(self) -> None:
        self.phases: list = []
        self.yaws: list[float] = []
        self.time = 0.0

    def add(self, phase: Any, yaw: float | None = None) -> None:
        self.phases.append(phase)
        self.time += _duration(phase)
        if isinstance(phase, SingleSupportPhase):
            if len(self.yaws) >= MAX_HALF_STEPS:
                raise PlanningError(f"the command walk needs more than {MAX_HALF_STEPS} half "
                                    f"steps; shorten the script")
            sign = -1.0 if len(self.yaws) % 2 else 1.0  # odd half steps: left stance
            self.yaws.append(sign * (_yaw(phase.half_step) if yaw is None else yaw))

    def add_all(self, phases: Sequence[Phase], yaws: dict[str, float] | None = None) -> None:
        for phase in phases:
            name = phase.phase.name if isinstance(phase, DoubleSupportSamples) else phase.name
            self.add(phase, (yaws or {}).get(name))


def start_phases(start: TransitionPlan, gait: Gait) -> list[Phase]:
    """Return the start onto ``gait``: [standing,] weight shift, initiation, its left half step.

    The standing phase (:data:`STAND_S`) leads when the weight shift starts at rest.
    """
    phases: list[Phase] = []
    first = start.double_support
    if first and np.abs(first[0].dq[0]).max() <= REST_TOLERANCE:
        phases.append(StillPhase(standing.PHASE, first[0].q[0], STAND_S))
    phases.extend(first)
    phases.append(SingleSupportPhase(INITIATION, start.half_step))
    phases.append(SingleSupportPhase(gait.name, gait.stride.half_steps[1]))
    return phases


def stride_phases(gait: Gait) -> list[Phase]:
    """Return one stride of ``gait``: its right- then left-stance half step."""
    return [SingleSupportPhase(gait.name, half_step) for half_step in gait.stride.half_steps]


def hop_phases(hop: Hop) -> list[Phase]:
    """Return a transition half step and the left-stance half step of the gait it leads to."""
    return [SingleSupportPhase(GAIT_TRANSITION, hop.half_step),
            SingleSupportPhase(hop.target.name, hop.target.stride.half_steps[1])]


def stop_phases(stop: TransitionPlan) -> list[Phase]:
    """Return the stop: termination, settle [, standing (:data:`STAND_S`) when at rest]."""
    phases: list[Phase] = [SingleSupportPhase(TERMINATION, stop.half_step)]
    phases.extend(stop.double_support)
    end = stop.double_support
    if end and np.abs(end[-1].dq[-1]).max() <= REST_TOLERANCE:
        phases.append(StillPhase(standing.PHASE, end[-1].q[-1], STAND_S))
    return phases


def plan_command_walk(robot: RobotModel, options: GaitOptions, commands: Sequence[Command],
                      gaits: GaitSource) -> CommandWalk:
    """Plan the walk of a checked command script (module docstring).

    Args:
        robot: the biped; options: the gait options of the start, stop and contact rule.
        commands: ``commands.read_commands`` rows (first t_start 0, last the stop).
        gaits: where the strides and transitions come from.

    Raises:
        RequestError: a command the gaits cannot plan (a turn rate out of range).
        PlanningError, PhaseError: a stride, transition, start or stop is infeasible (named).
        WalkFileError: the phases do not meet (names them and the gap).
    """
    build, schedule, used = _Builder(), [], {}
    current = gaits.gait(commands[0].turning())
    used[current.name] = current
    start = plan_start(robot, options, current.stride)
    build.add_all(start_phases(start, current), {INITIATION: _yaw(current.stride.half_steps[0])})
    while True:
        command = active_command(commands, build.time)
        entry = {"t_s": build.time, "row": command.row, "command": list(command.key)}
        if command.is_stop:
            schedule.append({**entry, "walked": TERMINATION})
            break
        target = gaits.gait(command.turning())
        entry["gait"] = target.name
        if target.name == current.name:
            build.add_all(stride_phases(current))
            schedule.append({**entry, "walked": current.name})
            continue
        hops = gaits.route(current, target)
        for hop in hops:
            build.add_all(hop_phases(hop))
            used.setdefault(hop.target.name, hop.target)
        schedule.append({**entry, "walked": " -> ".join(
            [current.name] + [hop.target.name for hop in hops])})
        current = target
    stop = plan_stop(robot, options, current.stride)
    build.add_all(stop_phases(stop))
    landing = None if stop.impact is None else stop.impact.dq_after
    join_error = check_joins(robot, build.phases, landing)
    chained = chain_phases(robot, build.phases,
                           contact_rule(robot, options.constraints,
                                        options.friction_coefficient))
    table = chained.table
    costs = {INITIATION: float(start.cost), TERMINATION: float(stop.cost)}
    reports = {**start.report.to_dict().get("phases", {}),
               **stop.report.to_dict().get("phases", {})}
    summaries = tuple(
        PhaseSummary(span.name, span.stance, span.start_time, span.duration,
                     reports.get(span.name), costs.get(span.name))
        for span in chained.spans)
    xy = table.pelvis_position[:, :2]
    return CommandWalk(
        table=table, ddq=chained.ddq, right_wrench=chained.right_wrench,
        left_wrench=chained.left_wrench, phases=summaries,
        distance=float(np.linalg.norm(xy[-1] - xy[0])),
        path_length=planned_path_length(robot, table),
        heading_change=float(sum(build.yaws)), duration=float(table.t[-1] - table.t[0]),
        half_steps=len(build.yaws), gaits={n: _gait_summary(g) for n, g in used.items()},
        join_error=join_error, schedule=schedule,
        notes=[g.note for g in used.values() if g.note])


__all__ = ["CommandWalk", "GaitSource", "active_command", "hop_phases", "plan_command_walk",
           "start_phases", "stop_phases", "stride_phases"]
