"""Choosing gaits and transitions from a planned library (ROS-free; for a walking node).

:meth:`GaitLibrary.nearest` maps a command (vx, vy, wz) to the feasible gait nearest to it,
distances measured in grid steps of each axis; a command outside the feasible region is
clamped to that gait and the choice says so. :meth:`GaitLibrary.transition` returns the
planned transition between two gaits, :meth:`GaitLibrary.next_step` the gait and the
transition to walk next from the current gait towards a command (one grid step at a time,
since transitions join grid neighbours).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.library.entries import Entry
from spejbl_gait_planner.library.store import read_entries


@dataclass(frozen=True)
class Choice:
    """The gait chosen for a command.

    Attributes:
        entry: the feasible gait entry.
        command: what was asked (vx, vy, wz) [m/s, m/s, rad/s].
        clamped: the gait's command differs from the asked one by more than half a grid
            step on some axis (the command is outside the feasible region or between
            feasible gaits far from it).
        message: what was chosen and, if clamped, why.
    """

    entry: Entry
    command: tuple[float, float, float]
    clamped: bool
    message: str


def _command_tuple(command: TurningCommand | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(command, TurningCommand):
        vx = command.forward_velocity
        return (0.0 if vx is None else vx, command.lateral_velocity, command.turn_rate)
    values = tuple(float(v) for v in command)
    if len(values) != 3 or not np.all(np.isfinite(values)):
        raise ValueError(f"a command is (vx, vy, wz), finite; got {command!r}")
    return values  # type: ignore[return-value]


class GaitLibrary:
    """The feasible gaits and transitions of a library (module docstring).

    Args:
        entries: the library's entries (``store.read_entries``).

    Raises:
        ValueError: the library has no feasible gait.
    """

    def __init__(self, entries: Sequence[Entry]) -> None:
        gaits = [e for e in entries if e.row["kind"] == "gait" and e.feasible]
        if not gaits:
            raise ValueError("the library has no feasible gait")
        self.gaits = {e.row["name"]: e for e in gaits}
        self.names = [e.row["name"] for e in gaits]
        self.commands = np.array([[float(e.row[k]) for k in ("vx", "vy", "wz")] for e in gaits])
        every = np.array([[float(e.row[k]) for k in ("vx", "vy", "wz")]
                          for e in entries if e.row["kind"] == "gait"])
        steps = [np.diff(np.unique(every[:, a])) for a in range(3)]
        self.steps = np.array([s.min() if s.size else 1.0 for s in steps])
        self.transitions = {(e.row["source"], e.row["target"]): e for e in entries
                            if e.row["kind"] == "transition" and e.feasible}
        self.successors: dict[str, list[str]] = {name: [] for name in self.names}
        for source, target in self.transitions:
            if source in self.successors and target in self.gaits:
                self.successors[source].append(target)

    @classmethod
    def load(cls, directory: str | Path) -> "GaitLibrary":
        """Read and check a library directory (a damaged one is refused, naming the entry)."""
        return cls(read_entries(Path(directory)))

    def _distances(self, command: tuple[float, float, float],
                   among: np.ndarray | None = None) -> np.ndarray:
        rows = self.commands if among is None else self.commands[among]
        return np.sqrt((((rows - command) / self.steps) ** 2).sum(axis=1))

    def nearest(self, command: TurningCommand | Sequence[float]) -> Choice:
        """Return the feasible gait nearest to ``command`` (clamped to the region)."""
        asked = _command_tuple(command)
        index = int(np.argmin(self._distances(asked)))
        entry = self.gaits[self.names[index]]
        offset = np.abs(self.commands[index] - asked) / self.steps
        clamped = bool(offset.max() > 0.5 + 1e-9)
        chosen = ", ".join(f"{k} {v:g}" for k, v in zip(("vx", "vy", "wz"),
                                                        self.commands[index]))
        message = f"gait {self.names[index]} ({chosen})"
        if clamped:
            message = (f"command (vx {asked[0]:g}, vy {asked[1]:g}, wz {asked[2]:g}) is outside "
                       f"the library's feasible region: clamped to the nearest feasible "
                       f"{message}")
        return Choice(entry=entry, command=asked, clamped=clamped, message=message)

    def transition(self, source: str, target: str) -> Entry | None:
        """Return the feasible transition from gait ``source`` to gait ``target``, or None."""
        return self.transitions.get((source, target))

    def next_step(self, current: str, command: TurningCommand | Sequence[float]
                  ) -> tuple[Entry, Entry | None, Choice]:
        """Return the next gait, the transition to it (None: stay) and the command's choice.

        The next gait is the goal (``nearest``) when a transition leads there, else the
        successor of ``current`` nearest to the goal (one grid step on the way).

        Raises:
            KeyError: ``current`` is not a feasible gait of the library.
        """
        if current not in self.gaits:
            raise KeyError(f"{current!r} is not a feasible gait of the library")
        choice = self.nearest(command)
        goal = choice.entry.row["name"]
        if goal == current:
            return self.gaits[current], None, choice
        if (current, goal) in self.transitions:
            return self.gaits[goal], self.transitions[(current, goal)], choice
        successors = self.successors[current]
        if not successors:
            return self.gaits[current], None, choice
        indices = np.array([self.names.index(name) for name in successors])
        goal_command = self.commands[self.names.index(goal)]
        best = successors[int(np.argmin(self._distances(tuple(goal_command), indices)))]
        here = self._distances(tuple(goal_command), np.array([self.names.index(current)]))[0]
        there = self._distances(tuple(goal_command), np.array([self.names.index(best)]))[0]
        if there >= here:
            return self.gaits[current], None, choice
        return self.gaits[best], self.transitions[(current, best)], choice


__all__ = ["Choice", "GaitLibrary"]
