"""A gait library prepared for walking: everything a decision needs, computed once.

:func:`prepare_library` loads a library directory (``library.gait_sources.LibraryGaits``),
builds the stride of every feasible gait and the half step of every feasible transition,
the swing sole's landing pose of every half step (what the phase chain needs to place the
next one), and plans the start (``start_stop.plan_start``) and the stop
(``start_stop.plan_stop``) of one start gait: the nearest feasible gait to a start
command. A decision then only looks up (``GaitLibrary.next_step``) and places phases.
Frames: each half step in its stance sole frame (right-stance convention). Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time
from typing import Sequence

import numpy as np

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.library.command_walk import (hop_phases, start_phases, stop_phases,
                                                      stride_phases)
from spejbl_gait_planner.library.gait_sources import Gait, LibraryGaits
from spejbl_gait_planner.library.start_stop import plan_start, plan_stop
from spejbl_gait_planner.robot.double_support import contact_rule, ContactRule
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.walk.phase_chain import Phase, SingleSupportPhase
from spejbl_gait_planner.walk.transitions import TransitionPlan

#: Default start command (vx, vy, wz) [m/s, m/s, rad/s]: its nearest gait starts walks.
START_COMMAND = (0.2, 0.0, 0.0)


@dataclass
class PreparedLibrary:
    """A library ready for walking (module docstring).

    Attributes:
        directory: the library directory; source: its gaits and transitions.
        rule: the contact rule of the still phases.
        start_gait: the gait walks start on and stop from.
        start, stop: its planned start and stop.
        start_phases, stop_phases: their walk phases (``command_walk.start_phases`` ...).
        strides: gait name -> its stride's two phases (right, left stance).
        hops: (source, target) -> the transition half step and the target's left half step.
        commands: gait name -> its library command (vx, vy, wz).
        standing: (12,) the standing pose the start leaves and the stop ends in [rad].
        restart_error: max |q| difference [rad] of those two standing poses.
        startup_s: wall time the preparation took [s].
        swings: id of a half step -> its swing sole landing pose (:meth:`swing`).
    """

    directory: Path
    source: LibraryGaits
    rule: ContactRule
    start_gait: Gait
    start: TransitionPlan
    stop: TransitionPlan
    start_phases: list[Phase]
    stop_phases: list[Phase]
    strides: dict[str, list[Phase]]
    hops: dict[tuple[str, str], list[Phase]]
    commands: dict[str, tuple[float, float, float]]
    standing: np.ndarray
    restart_error: float
    startup_s: float
    swings: dict[int, np.ndarray]

    @property
    def robot(self):
        """Return the library's robot model."""
        return self.source.robot

    def swing(self, phase: SingleSupportPhase) -> np.ndarray:
        """Return (4, 4) the swing sole's pose at the end of ``phase`` in its stance sole."""
        key = id(phase.half_step)
        if key not in self.swings:
            self.swings[key] = _landing(self.robot, phase)
        return self.swings[key]


def _landing(robot, phase: SingleSupportPhase) -> np.ndarray:
    half_step = phase.half_step
    q_end = np.asarray(half_step.sample(np.array([float(half_step.duration)]))[0])[-1]
    return frame_placements(robot, q_end, ["l_sole"])["l_sole"]


def _check_routes(source: LibraryGaits, start_gait: str) -> None:
    """Raise ValueError naming a gait whose ``next_step`` route never reaches the start."""
    library = source.library
    goal = _command(source, start_gait)
    for name in library.names:
        current = name
        for _ in range(len(library.names)):
            if current == start_gait:
                break
            current = library.next_step(current, goal)[0].row["name"]
        if current != start_gait:
            raise ValueError(f"the library has no path of feasible transitions "
                             f"from {name} to the start gait {start_gait} (a walk there could "
                             f"not stop)")


def _command(source: LibraryGaits, name: str) -> tuple[float, float, float]:
    row = source.library.gaits[name].row
    return (float(row["vx"]), float(row["vy"]), float(row["wz"]))


def prepare_library(directory: str | Path,
                    start_command: Sequence[float] = START_COMMAND,
                    start_gait: str | None = None) -> PreparedLibrary:
    """Load and prepare a library (module docstring); optimisation happens only here.

    Args:
        directory: the library directory.
        start_command: (vx, vy, wz) whose nearest feasible gait is the start gait.
        start_gait: the start gait's name instead (e.g. from a decision log).

    Raises:
        ConfigError, LibraryError, ValueError: a missing or damaged library (names the file
            or entry); KeyError: an unknown ``start_gait``.
        PlanningError, PhaseError: the start or stop of the start gait is infeasible.
        ValueError: a gait from which no path of transitions leads to the start gait.
    """
    started = time.perf_counter()
    directory = Path(directory)
    source = LibraryGaits(directory)
    library = source.library
    commands = {name: _command(source, name) for name in library.names}
    gaits = {name: source.gait(TurningCommand(*command)) for name, command in commands.items()}
    if start_gait is None:
        start_gait = library.nearest(tuple(start_command)).entry.row["name"]
    if start_gait not in gaits:
        raise KeyError(f"start gait {start_gait!r} is not a feasible gait of {directory}")
    first = gaits[start_gait]
    _check_routes(source, start_gait)
    hops = {}
    for source_name, target_name in library.transitions:
        if source_name in gaits and target_name in gaits:
            route = source.route(gaits[source_name], gaits[target_name])
            hops[(source_name, target_name)] = hop_phases(route[0])
    strides = {name: stride_phases(gait) for name, gait in gaits.items()}
    options = source.options
    start = plan_start(source.robot, options, first.stride)
    stop = plan_stop(source.robot, options, first.stride)
    starting, stopping = start_phases(start, first), stop_phases(stop)
    standing = np.asarray(start.double_support[0].q[0], dtype=float).copy()
    end = np.asarray(stop.double_support[-1].q[-1], dtype=float)
    prepared = PreparedLibrary(
        directory=directory, source=source,
        rule=contact_rule(source.robot, options.constraints, options.friction_coefficient),
        start_gait=first, start=start, stop=stop, start_phases=starting,
        stop_phases=stopping, strides=strides, hops=hops, commands=commands,
        standing=standing, restart_error=float(np.abs(end - standing).max()),
        startup_s=0.0, swings={})
    for phases in [starting, stopping, *strides.values(), *hops.values()]:
        for phase in phases:
            if isinstance(phase, SingleSupportPhase):
                prepared.swing(phase)
    prepared.startup_s = time.perf_counter() - started
    return prepared


__all__ = ["PreparedLibrary", "START_COMMAND", "prepare_library"]
