"""The walking state machine: velocity commands in, planned phases, windows and odometry out.

standing -> starting (the start gait's weight shift and initiation) -> walking (at each
stride boundary, before a right-stance half step: ``GaitLibrary.next_step`` from the gait
walked towards the latest command, one grid step per transition) -> stopping (a zero
command or :meth:`Walker.request_stop`: the route to the start gait, its termination and
settle) -> standing. Decisions use the prepared library only (``walker.prepared``: no
optimisation after construction) and keep the plan ``horizon`` ahead of ``now``; a decided
phase never changes. A nonzero command while standing starts a new walk from where the
last one ended, on the point grid. The clock: walker time [s] (monotonic, any origin).
Thread-safe: every public method holds one lock.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path
import threading
import time
from typing import Sequence

import numpy as np

from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.walk.phase_chain import Phase, PhaseChain, SingleSupportPhase
from spejbl_gait_planner.walk.walk_csv import WalkTable
from spejbl_gait_planner.walker.commands import check_command, VelocityCommand
from spejbl_gait_planner.walker.decisions import chain_walk, Decision, walk_from_decisions
from spejbl_gait_planner.walker.odometry import Odometry, phase_odometry, standing_odometry
from spejbl_gait_planner.walker.prepared import prepare_library, PreparedLibrary
from spejbl_gait_planner.walker.timeline import (grid_floor, PlannedPhase, START, STOP,
                                                 Timeline, WALK)
from spejbl_gait_planner.walker.windows import build_window, Window

ZERO = VelocityCommand()
#: Cached points of phases that ended this long [s] before a window's now are dropped.
KEEP_POINTS_S = 2.0


class WalkState(str, Enum):
    """The walk's state (module docstring)."""

    STANDING = "standing"
    STARTING = "starting"
    WALKING = "walking"
    STOPPING = "stopping"


@dataclass(frozen=True)
class WalkStatus:
    """The walk at one time.

    Attributes:
        state: the state; command: the latest valid command (zeros before any);
        applied: the library command of the gait walked now (zeros standing);
        gait: the gait walked now ('' standing); phase: walk.csv phase name now;
        half_step_index: single-support half steps begun since the walk started;
        clamped: '' or the library's clamping message of the latest command.
    """

    state: WalkState
    command: VelocityCommand
    applied: VelocityCommand
    gait: str
    phase: str
    half_step_index: int
    clamped: str


def _duration(phase: Phase) -> float:
    if isinstance(phase, SingleSupportPhase):
        return float(phase.half_step.duration)
    if hasattr(phase, "times"):
        return float(phase.times[-1])
    return float(phase.duration)


class Walker:
    """The state machine (module docstring) on a prepared library.

    Args:
        prepared: ``prepare_library``'s result.
        horizon: [s] the plan and the windows reach ahead of now (> 0).
        point_rate: [Hz] of the window point grid, in (0, 1000].
    """

    def __init__(self, prepared: PreparedLibrary, *, horizon: float = 1.0,
                 point_rate: float = 100.0) -> None:
        if not (np.isfinite(horizon) and horizon > 0.0):
            raise ValueError(f"horizon must be > 0 s, got {horizon!r}")
        if not (np.isfinite(point_rate) and 0.0 < point_rate <= 1000.0):
            raise ValueError(f"point_rate must be in (0, 1000] Hz, got {point_rate!r}")
        self.prepared, self.horizon, self.point_rate = prepared, float(horizon), point_rate
        robot = prepared.robot
        self._library = prepared.source.library
        self._chain = PhaseChain(robot, prepared.rule)
        self._timeline = Timeline(robot, point_rate)
        self._lock = threading.RLock()
        self._command, self._clamped, self._go = ZERO, "", False
        self._walk, self._complete, self._current, self._singles = -1, True, "", 0
        self._plan_version, self._stop_since = 0, None
        self.decision_times: list[float] = []

    @classmethod
    def from_library(cls, directory: str | Path, *,
                     start_command: Sequence[float] = (0.2, 0.0, 0.0), horizon: float = 1.0,
                     point_rate: float = 100.0) -> "Walker":
        """Load and prepare a library (start and stop planned here) and return a walker.

        Raises:
            ConfigError, LibraryError, ValueError: a missing or damaged library (named).
            PlanningError, PhaseError: the start gait's start or stop is infeasible.
        """
        return cls(prepare_library(directory, start_command), horizon=horizon,
                   point_rate=point_rate)

    # -- commands ------------------------------------------------------------------------

    def set_command(self, command: VelocityCommand, now: float) -> None:
        """Take the latest valid command; a zero command means stop (module docstring).

        Raises:
            CommandError: a NaN, inf or absurd value (``commands.check_command``); the last
                valid command holds.
        """
        command = check_command(command.vx, command.vy, command.wz)
        with self._lock:
            self._command = command
            if command.is_zero():
                self._go, self._clamped = False, ""
                self._stop(now)
                return
            self._go = True
            if not self._complete:
                self._stop_since = None
            choice = self._library.nearest(command.as_tuple())
            self._clamped = choice.message if choice.clamped else ""

    def request_stop(self, now: float) -> None:
        """End the walk with the termination, at rest (a later nonzero command walks again)."""
        with self._lock:
            self._go = False
            self._stop(now)

    def _stop(self, now: float) -> None:
        if not self._complete and self._stop_since is None:
            self._stop_since = now

    # -- planning ------------------------------------------------------------------------

    def _place(self, began: float, phases: Sequence[Phase], kind: str, gaits: Sequence[str],
               source: str = "", target: str = "", last: bool = False) -> None:
        """Place ``phases`` (one decision, begun at perf_counter ``began``) in the plan."""
        placements = [self._chain.place(phase, _duration(phase), self.prepared.swing(phase)
                                        if isinstance(phase, SingleSupportPhase) else None)
                      for phase in phases]
        elapsed = time.perf_counter() - began
        self.decision_times.append(elapsed)
        timeline, count = self._timeline, len(phases)
        for k, (phase, placement) in enumerate(zip(phases, placements)):
            gait = gaits[k]
            self._singles += isinstance(phase, SingleSupportPhase)
            timeline.add(PlannedPhase(
                index=len(timeline.phases), walk=self._walk, phase=phase,
                name=phase.phase.name if hasattr(phase, "dynamics") else phase.name,
                placement=placement,
                kind=WALK if kind == START and k == count - 1 else kind, gait=gait,
                source=source if k == 0 else "", target=target if k == 0 else "",
                command=self._command,
                applied=VelocityCommand(*self.prepared.commands[gait]) if gait else ZERO,
                first=kind == START and k == 0, last=last and k == count - 1,
                decision_s=elapsed, half_steps=self._singles))

    def _begin(self, start: float) -> None:
        """Start a walk at walker time ``start`` [s] with the start gait's start."""
        began = time.perf_counter()
        self._walk += 1
        self._stop_since, self._singles = None, 0
        self._chain.stand()
        self._chain.time = start
        name = self.prepared.start_gait.name
        phases = self.prepared.start_phases
        self._current, self._complete = name, False
        self._place(began, phases, START,
                    [name if isinstance(p, SingleSupportPhase) else "" for p in phases])

    def _decide(self) -> None:
        """Plan the next stride (or the stop) from the gait at the plan's end."""
        began = time.perf_counter()
        prepared, current = self.prepared, self._current
        start_gait = prepared.start_gait.name
        stopping = not self._go
        if stopping and current == start_gait:
            phases = prepared.stop_phases
            self._complete = True
            self._place(began, phases, STOP,
                        [current if isinstance(p, SingleSupportPhase) else "" for p in phases],
                        last=True)
            return
        goal = prepared.commands[start_gait] if stopping else self._command.as_tuple()
        entry, transition, _ = self._library.next_step(current, goal)
        target = entry.row["name"]
        if transition is None:
            phases, source, to = prepared.strides[current], "", ""
        else:
            phases, source, to = prepared.hops[(current, target)], current, target
        self._current = target
        self._place(began, phases, STOP if stopping else WALK, [target, target], source, to)

    def advance(self, now: float) -> bool:
        """Decide phases so that the plan covers ``now + horizon``; True if it changed."""
        with self._lock:
            changed = False
            end = self._timeline.end
            if self._complete:
                if not self._go or (end is not None and now < end):
                    return False
                start = grid_floor(now, self.point_rate)
                self._begin(start if end is None else max(start, end))
                changed = True
            while not self._complete and self._timeline.end < now + self.horizon:
                self._decide()
                changed = True
            if changed:
                self._plan_version += 1
            return changed

    # -- outputs -------------------------------------------------------------------------

    def window(self, now: float) -> Window | None:
        """Return the points from the grid time <= ``now`` to ``now + horizon`` (or None)."""
        with self._lock:
            window = build_window(self._timeline, now, self.horizon, JOINT_NAMES,
                                  self._plan_version)
            self._timeline.forget(now - KEEP_POINTS_S)
            return window

    def status(self, now: float) -> WalkStatus:
        """Return the walk's state at ``now`` (module docstring)."""
        with self._lock:
            planned = self._timeline.at(now)
            if planned is None:
                return WalkStatus(WalkState.STANDING, self._command, ZERO, "", "standing", 0,
                                  self._clamped)
            since = self._stop_since if planned.walk == self._walk else None
            if planned.kind == STOP or (since is not None and now >= since):
                state = WalkState.STOPPING
            elif planned.kind == START:
                state = WalkState.STARTING
            else:
                state = WalkState.WALKING
            return WalkStatus(state, self._command, planned.applied, planned.gait,
                              planned.name, planned.half_steps, self._clamped)

    def odometry(self, now: float) -> Odometry:
        """Return the planned pelvis pose and twist at ``now`` (``walker.odometry``)."""
        with self._lock:
            robot = self.prepared.robot
            planned = self._timeline.at(now)
            if planned is not None:
                return phase_odometry(robot, planned, now)
            return standing_odometry(robot, self._timeline.latest(now),
                                     self.prepared.standing)

    @property
    def plan_version(self) -> int:
        """Return the number of times decisions changed the planned future."""
        return self._plan_version

    @property
    def phases(self) -> list[PlannedPhase]:
        """Return every phase planned since construction, in order."""
        with self._lock:
            return list(self._timeline.phases)

    @property
    def decisions(self) -> list[Decision]:
        """Return the decision log: every phase planned since construction, in order."""
        with self._lock:
            return [Decision(p.index, p.start, p.placement.duration, p.name, p.gait, p.source,
                             p.target, p.command, p.decision_s)
                    for p in self._timeline.phases]

    def standing_positions(self) -> np.ndarray:
        """Return (12,) the standing pose before and after a walk [rad], URDF order."""
        return self.prepared.standing.copy()

    def table(self) -> WalkTable:
        """Return the walk.csv rows of every planned phase (t = 0 at the first phase).

        Raises:
            ValueError: nothing is planned yet.
        """
        with self._lock:
            phases = self._timeline.phases
            if not phases:
                raise ValueError("nothing is planned yet: no walk table")
            return chain_walk(self.prepared, [(p.phase, p.start, p.placement.duration)
                                              for p in phases]).table


__all__ = ["Decision", "WalkState", "WalkStatus", "Walker", "Window", "walk_from_decisions"]
