"""Where a command walk takes its gaits and transitions from: planned on the fly, or a library.

A source answers ``gait(command)`` (a :class:`Gait`: a verified stride) and ``route(a, b)``
(the hops from gait a to gait b: each a gait-to-gait transition half step, right stance, in
its r_sole frame, followed by the gait it leads to). :class:`PlannedGaits` plans only the
strides and transitions a script needs with the given gait options (a transition that finds
no feasible motion is split at the mean command, :data:`MAX_SPLITS` times at most);
:class:`LibraryGaits` snaps each command to a library's nearest feasible gait and walks its
transitions one grid neighbour at a time (``GaitLibrary.next_step``).
"""

from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path

import numpy as np

from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.library.entries import library_setup, stride_of
from spejbl_gait_planner.library.lookup import GaitLibrary
from spejbl_gait_planner.library.spec import gait_name, LibrarySpec
from spejbl_gait_planner.library.store import MANIFEST_NAME
from spejbl_gait_planner.nlp.gait_transition_parametrisation import (
    GaitTransitionParametrisation)
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.gait_transition_solver import solve_gait_transition
from spejbl_gait_planner.solve.stride_solver import check_turn_rate, solve_stride

#: Solve budget [s] of the library's options (library.json does not hold it; no solve uses it).
LIBRARY_SOLVE_TIME = 60.0
#: How often a failed transition is split at the mean of its two commands.
MAX_SPLITS = 2


@dataclass(frozen=True)
class Gait:
    """A verified gait of a command walk.

    Attributes:
        name: ``gait_vx.._vy.._wz..`` (``spec.gait_name``).
        command: its (vx, vy, wz) [m/s, m/s, rad/s].
        stride: its right- and left-stance half steps.
        note: how it was chosen (e.g. a library's clamping message), or ''.
    """

    name: str
    command: TurningCommand
    stride: Stride
    note: str = ""


@dataclass(frozen=True)
class Hop:
    """One gait-to-gait transition half step (right stance, r_sole) and the gait after it."""

    half_step: HalfStep
    target: Gait


def _key(command: TurningCommand) -> tuple[float, float, float]:
    vx = command.forward_velocity
    return (0.0 if vx is None else float(vx), float(command.lateral_velocity),
            float(command.turn_rate))


class PlannedGaits:
    """Strides and transitions planned on the fly with one robot and gait options.

    Each stride is warm-started from the nearest stride already planned (and planned cold
    when that does not lead to a verified one); each plan is kept for the walk.
    """

    def __init__(self, robot: RobotModel, options: GaitOptions) -> None:
        self.robot, self.options = robot, options
        self._gaits: dict[tuple[float, float, float], tuple[Gait, np.ndarray]] = {}
        self._hops: dict[tuple[str, str], list[Hop]] = {}

    def gait(self, command: TurningCommand) -> Gait:
        """Return the verified stride of ``command``.

        Raises:
            RequestError: the turn rate leaves the swing-foot yaw range (names it).
            PlanningError: no verified stride for the command (names it).
        """
        key = _key(command)
        if key in self._gaits:
            return self._gaits[key][0]
        check_turn_rate(self.robot, self.options, command)
        x0 = None
        if self._gaits:
            known = list(self._gaits)
            distance = [float(np.linalg.norm(np.subtract(k, key))) for k in known]
            x0 = self._gaits[known[int(np.argmin(distance))]][1]
        solution = solve_stride(self.robot, self.options, command, x0=x0,
                                raise_on_failure=False)
        if not solution.success and x0 is not None:
            solution = solve_stride(self.robot, self.options, command, raise_on_failure=False)
        if not solution.success:
            raise PlanningError(f"no verified stride for the command vx {key[0]:g} m/s, vy "
                                f"{key[1]:g} m/s, wz {key[2]:g} rad/s "
                                f"({solution.solver_message}; {solution.report.verdict()})")
        gait = Gait(gait_name(command), command, solution.stride)
        self._gaits[key] = (gait, solution.x)
        return gait

    def route(self, source: Gait, target: Gait, splits: int = MAX_SPLITS) -> list[Hop]:
        """Return the hops from ``source`` to ``target`` (split at mean commands if needed).

        Raises:
            PlanningError: no feasible transition even after the splits (names the gaits).
        """
        pair = (source.name, target.name)
        if pair in self._hops:
            return self._hops[pair]
        try:
            solution = solve_gait_transition(self.robot, self.options, source.stride,
                                             target.stride, (source.command, target.command))
            hops = [Hop(solution.half_step, target)]
        except PlanningError as error:
            if splits <= 0:
                raise PlanningError(f"no feasible transition from {source.name} to "
                                    f"{target.name}: {error}") from error
            middle = self.gait(TurningCommand(*(0.5 * (a + b) for a, b in zip(
                _key(source.command), _key(target.command)))))
            hops = (self.route(source, middle, splits - 1)
                    + self.route(middle, target, splits - 1))
        self._hops[pair] = hops
        return hops


class LibraryGaits:
    """The gaits and transitions of a planned library (``docs/library.md``).

    Args:
        directory: the library directory (``library.json``, ``index.csv``, entries).

    Attributes:
        robot, options: the library's robot and gait options (``entries.library_setup``).
    """

    def __init__(self, directory: str | Path) -> None:
        directory = Path(directory)
        self.library = GaitLibrary.load(directory)
        manifest = json.loads((directory / MANIFEST_NAME).read_text(encoding="utf-8"))
        bounds = manifest.get("step_duration_bounds")
        self.spec = LibrarySpec(
            name=str(manifest.get("name", "library")),
            axes=tuple(tuple(float(v) for v in manifest["axes"][k]) for k in ("vx", "vy", "wz")),
            step_duration=manifest.get("step_duration"),
            step_duration_bounds=None if bounds is None else (float(bounds[0]), float(bounds[1])),
            gait_config=manifest.get("gait_config"), max_solve_time=LIBRARY_SOLVE_TIME)
        self.robot, self.options = library_setup(self.spec)
        self._strides: dict[str, Stride] = {}

    def _gait(self, name: str, note: str = "") -> Gait:
        entry = self.library.gaits[name]
        if name not in self._strides:
            self._strides[name] = stride_of(self.spec, entry)[0]
        row = entry.row
        command = TurningCommand(float(row["vx"]), float(row["vy"]), float(row["wz"]))
        return Gait(name, command, self._strides[name], note)

    def gait(self, command: TurningCommand) -> Gait:
        """Return the library's feasible gait nearest to ``command`` (note: why clamped)."""
        choice = self.library.nearest(command)
        return self._gait(choice.entry.row["name"], choice.message if choice.clamped else "")

    def route(self, source: Gait, target: Gait) -> list[Hop]:
        """Return the library's transitions from ``source`` towards ``target``, in order.

        Raises:
            PlanningError: the library has no path of feasible transitions (names the gaits).
        """
        hops, current = [], source
        for _ in range(len(self.library.names)):
            if current.name == target.name:
                return hops
            entry, transition, _ = self.library.next_step(current.name, target.command)
            if transition is None:
                break
            after = self._gait(entry.row["name"])
            parametrisation = GaitTransitionParametrisation(self.robot, current.stride,
                                                            after.stride, 0)
            hops.append(Hop(parametrisation.half_step(transition.arrays["x"]), after))
            current = after
        raise PlanningError(f"the library has no path of feasible transitions from "
                            f"{source.name} to {target.name} (stuck at {current.name})")


__all__ = ["Gait", "Hop", "LibraryGaits", "MAX_SPLITS", "PlannedGaits"]
