"""The walker's decision log, and the walk it planned rebuilt from it (e.g. for walk.csv).

A :class:`Decision` is one planned phase in walk order: its walker time, its walk.csv
phase name, its gait and, for a transition, the two gaits. Rebuilt with the same library
(:func:`walk_from_decisions`), the log gives the phases again: ``standing`` (the start's
lead, or after ``settle`` the stop's), ``weight_shift``, ``initiation``, a gait's right- or
left-stance half step (alternating from the initiation, right first), ``gait_transition``
(source -> target), ``termination``, ``settle``; the time between two walks is spent
standing. :func:`chain_walk` chains them as ``walk.phase_chain`` does, a new walk starting
in the frame of the sole the robot stands on. The table's t is 0 at the first decision.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from spejbl_gait_planner.gait.double_support_phase import DoubleSupportSamples
from spejbl_gait_planner.robot import standing
from spejbl_gait_planner.solve.gait_transition_solver import GAIT_TRANSITION
from spejbl_gait_planner.walk.phase_chain import (ChainedWalk, Phase, PhaseChain,
                                                  SingleSupportPhase, StillPhase)
from spejbl_gait_planner.walk.plan_walk import INITIATION, TERMINATION
from spejbl_gait_planner.walk.walk_csv import WalkTable
from spejbl_gait_planner.walker.commands import VelocityCommand
from spejbl_gait_planner.walker.prepared import prepare_library, PreparedLibrary

#: Gaps [s] between two decisions shorter than this are not filled with standing.
GAP_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Decision:
    """One planned phase, in walk order (enough to rebuild the walk).

    Attributes:
        index: its position in the log; start, duration: walker time [s].
        phase: walk.csv phase name; gait: the gait walked ('' standing, weight shift,
            settle); source, target: a transition's gaits, else ''.
        command: the command it was decided for.
        decision_s: wall time the decision that planned it took [s].
    """

    index: int
    start: float
    duration: float
    phase: str
    gait: str
    source: str
    target: str
    command: VelocityCommand
    decision_s: float


def _name(phase: Phase) -> str:
    return phase.phase.name if isinstance(phase, DoubleSupportSamples) else phase.name


def chain_walk(prepared: PreparedLibrary,
               timed: Sequence[tuple[Phase, float, float]]) -> ChainedWalk:
    """Chain (phase, start [s], duration [s]) in order, standing in the gaps (module doc).

    Raises:
        WalkFileError: two phases do not meet (names them).
    """
    chain = PhaseChain(prepared.robot, prepared.rule)
    rest = prepared.stop.double_support[-1].q[-1]
    end = None
    for phase, start, duration in timed:
        if end is not None and start - end > GAP_TOLERANCE:
            chain.append(StillPhase(standing.PHASE, rest, start - end))
        if isinstance(phase, SingleSupportPhase) and phase.name == INITIATION:
            chain.stand()
        chain.append(phase)
        end = start + duration
    return chain.walk()


def _by_name(phases: Sequence[Phase], name: str) -> Phase:
    for phase in phases:
        if _name(phase) == name:
            return phase
    raise KeyError(name)


def decided_phases(prepared: PreparedLibrary, decisions: Sequence[Decision]) -> list[Phase]:
    """Return the phase of every decision (module docstring).

    Raises:
        ValueError: a decision the library cannot give (names it and its gaits).
    """
    phases, singles, previous = [], 0, ""
    starting, stopping = prepared.start_phases, prepared.stop_phases
    for decision in decisions:
        name = decision.phase
        try:
            if name == standing.PHASE:
                phase = stopping[-1] if previous == "settle" else starting[0]
            elif name == INITIATION:
                phase, singles = _by_name(starting, INITIATION), 0
            elif name == TERMINATION:
                phase = _by_name(stopping, TERMINATION)
            elif name == GAIT_TRANSITION:
                phase = prepared.hops[(decision.source, decision.target)][0]
            elif name in prepared.strides:
                phase = prepared.strides[name][singles % 2]
            else:
                phase = _by_name([*starting, *stopping], name)
        except KeyError:
            raise ValueError(f"decision {decision.index} ({name}, gait {decision.gait!r}, "
                             f"{decision.source!r} -> {decision.target!r}) is not in the "
                             f"library {prepared.directory}") from None
        if isinstance(phase, SingleSupportPhase):
            singles += 1
        phases.append(phase)
        previous = name
    return phases


def walk_from_decisions(directory: str | Path, decisions: Sequence[Decision], *,
                        prepared: PreparedLibrary | None = None) -> WalkTable:
    """Rebuild the walk table of a decision log with the library in ``directory``.

    Args:
        prepared: the prepared library (else prepared here, its start gait the log's).

    Raises:
        ValueError: an empty log, or a decision the library cannot give (named).
    """
    if not decisions:
        raise ValueError("an empty decision log holds no walk")
    if prepared is None:
        gaits = [d.gait for d in decisions if d.phase == INITIATION]
        prepared = prepare_library(directory, start_gait=gaits[0] if gaits else None)
    phases = decided_phases(prepared, decisions)
    timed = [(p, d.start, d.duration) for p, d in zip(phases, decisions)]
    return chain_walk(prepared, timed).table


__all__ = ["Decision", "GAP_TOLERANCE", "chain_walk", "decided_phases", "walk_from_decisions"]
