"""The walker's planned phases on its clock, and their trajectory points.

Each :class:`PlannedPhase` is a walk phase placed in odom (``phase_chain.Placement``, its
times on the walker clock [s]) with what the walk state and the decision log report.
Points (:func:`point_times`) lie on the absolute grid k / rate of the walker clock plus
every phase boundary; grid times closer than :data:`MIN_GAP` to a boundary are left out, so
times increase by at least that. A phase owns its points in (start, end] and the first
phase of a walk also its start; the point at a boundary is the state at the end of the
phase before it (at an impact: the pre-impact state, as ``walk.walk_points`` picks it).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
import math

import numpy as np

from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.phase_chain import Phase, Placement, SingleSupportPhase
from spejbl_gait_planner.walker.commands import VelocityCommand
from spejbl_gait_planner.walker.sampling import sample_phase

#: Smallest spacing [s] of a grid point from a phase boundary.
MIN_GAP = 1e-4
#: Kinds of phases: of the start, of walking, of the stop.
START, WALK, STOP = "start", "walk", "stop"


@dataclass(frozen=True)
class PlannedPhase:
    """One planned phase (module docstring).

    Attributes:
        index: its position in the timeline; walk: the walk it belongs to (0, 1, ...).
        phase: the phase (``walk.phase_chain``); name: its walk.csv phase name.
        placement: where and when it is drawn (walker clock [s]).
        kind: :data:`START`, :data:`WALK` or :data:`STOP`.
        gait, source, target: the gait walked ('' standing); a transition's gaits.
        command: the latest command when it was decided; applied: its gait's command.
        first: the first phase of its walk; last: the walk's last phase.
        decision_s: wall time of the decision that planned it [s].
        half_steps: single-support half steps of its walk up to it (itself included).
    """

    index: int
    walk: int
    phase: Phase
    name: str
    placement: Placement
    kind: str
    gait: str
    source: str
    target: str
    command: VelocityCommand
    applied: VelocityCommand
    first: bool
    last: bool
    decision_s: float
    half_steps: int = 0

    @property
    def start(self) -> float:
        """Return the walker time [s] the phase starts at."""
        return self.placement.start_time

    @property
    def end(self) -> float:
        """Return the walker time [s] the phase ends at."""
        return self.placement.start_time + self.placement.duration

    @property
    def single(self) -> bool:
        """Return whether it is a single-support half step."""
        return isinstance(self.phase, SingleSupportPhase)


def grid_floor(time: float, rate: float) -> float:
    """Return the largest grid time k / rate <= ``time`` [s]."""
    return math.floor(time * rate + 1e-9) / rate


def point_times(start: float, end: float, rate: float, first: bool) -> np.ndarray:
    """Return the absolute times [s] of a phase's points (module docstring)."""
    low, high = math.floor(start * rate) + 1, math.ceil(end * rate) - 1
    grid = np.arange(low, high + 1, dtype=float) / rate if high >= low else np.zeros(0)
    grid = grid[(grid - start >= MIN_GAP) & (end - grid >= MIN_GAP)]
    parts = ([np.array([start])] if first else []) + [grid, np.array([end])]
    return np.concatenate(parts)


@dataclass(frozen=True)
class PhasePoints:
    """A phase's points: absolute times [s] and joint states (N, 12) in URDF order."""

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


class Timeline:
    """The planned phases in order, with a cache of their points (module docstring)."""

    def __init__(self, robot: RobotModel, rate: float) -> None:
        self.robot, self.rate = robot, rate
        self.phases: list[PlannedPhase] = []
        self._starts: list[float] = []
        self._points: dict[int, PhasePoints] = {}

    def add(self, phase: PlannedPhase) -> None:
        """Append a phase (its index must be the next one)."""
        if phase.index != len(self.phases):
            raise ValueError(f"phase index {phase.index} != {len(self.phases)}")
        self.phases.append(phase)
        self._starts.append(phase.start)

    @property
    def end(self) -> float | None:
        """Return the end [s] of the last planned phase (None: nothing planned)."""
        return self.phases[-1].end if self.phases else None

    def at(self, time: float) -> PlannedPhase | None:
        """Return the phase with start <= ``time`` < end, or None."""
        index = bisect_right(self._starts, time) - 1
        if index < 0:
            return None
        phase = self.phases[index]
        return phase if time < phase.end else None

    def latest(self, time: float) -> PlannedPhase | None:
        """Return the last phase with start <= ``time``, or None."""
        index = bisect_right(self._starts, time) - 1
        return self.phases[index] if index >= 0 else None

    def forget(self, before: float) -> None:
        """Drop the cached points of the phases that end before ``before`` [s]."""
        for index in [i for i in self._points if self.phases[i].end < before]:
            del self._points[index]

    def points(self, index: int) -> PhasePoints:
        """Return the points of phase ``index`` (computed once)."""
        if index not in self._points:
            planned = self.phases[index]
            times = point_times(planned.start, planned.end, self.rate, planned.first)
            local = times - planned.start
            local[-1] = planned.placement.duration  # the end state exactly
            samples = sample_phase(self.robot, planned.phase, planned.placement, local)
            self._points[index] = PhasePoints(times, samples.q, samples.dq, samples.ddq)
        return self._points[index]


__all__ = ["MIN_GAP", "PhasePoints", "PlannedPhase", "START", "STOP", "Timeline", "WALK",
           "grid_floor", "point_times"]
