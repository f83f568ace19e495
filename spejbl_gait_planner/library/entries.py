"""Planning one library entry (a gait or a transition) on a Dask worker.

A task gets plain data (the spec, a command, its parent's or its two gaits' results) and
returns an :class:`Entry`: its ``index.csv`` row and the arrays of its ``.npz`` file
(module ``store``). Nothing is written on the worker; the client writes each entry as it
arrives. A solve that finds no verified feasible motion is an entry too (status
``infeasible``, with the reason); only an exception in our code makes a task fail.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import json
import os
import time
from typing import Any

import numpy as np

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.library.spec import gait_name, LibrarySpec, transition_name
from spejbl_gait_planner.nlp.stride_parametrisation import StrideParametrisation
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model, JOINT_NAMES, RobotModel
from spejbl_gait_planner.solve.gait_transition_solver import (IN_PLACE_LENGTH,
                                                              solve_gait_transition)
from spejbl_gait_planner.solve.stride_solver import solve_stride
from spejbl_gait_planner.walk.stride_results import stride_rows

FEASIBLE, INFEASIBLE, FAILED = "feasible", "infeasible", "failed"
#: The columns of index.csv, in order (docs/library.md).
INDEX_FIELDS: tuple[str, ...] = (
    "kind", "name", "vx", "vy", "wz", "source", "target", "status", "step_duration", "cost",
    "cost_unit", "achieved_vx", "achieved_vy", "achieved_wz", "margin_torque",
    "margin_joint_velocity", "margin_cop", "margin_friction", "margin_clearance",
    "margins", "reason", "iterations", "solve_time", "worker_pid", "file", "sha256")
#: The margins with their own column (every family's is in the ``margins`` JSON).
MARGIN_COLUMNS = ("torque", "joint_velocity", "cop", "friction", "clearance")


@dataclass
class Entry:
    """One planned entry: its index row (without file and sha256) and its arrays."""

    row: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """Tell whether the entry is verified feasible."""
        return self.row["status"] == FEASIBLE


@functools.lru_cache(maxsize=4)
def _setup(gait_config: str | None, step_duration: float | None,
           bounds: tuple[float, float] | None, budget: float) -> tuple[RobotModel, GaitOptions]:
    robot = build_robot_model(load_robot_config())
    options = load_gait_options(gait_config).with_solver(max_solve_time=budget)
    if bounds is not None:
        options = options.with_step_duration_bounds(bounds)
    else:
        options = options.with_overrides(step_duration=step_duration, step_duration_bounds=None)
    return robot, options


def library_setup(spec: LibrarySpec) -> tuple[RobotModel, GaitOptions]:
    """Return the robot and the gait options of a library's gaits (cached per process)."""
    return _setup(spec.gait_config, spec.step_duration, spec.step_duration_bounds,
                  spec.max_solve_time)


def _base_row(kind: str, name: str, command: TurningCommand) -> dict[str, Any]:
    row = {key: "" for key in INDEX_FIELDS}
    row.update(kind=kind, name=name, vx=command.forward_velocity, vy=command.lateral_velocity,
               wz=command.turn_rate, worker_pid=os.getpid())
    return row


def _margins(row: dict[str, Any], margins: dict[str, float]) -> None:
    for name in MARGIN_COLUMNS:
        row[f"margin_{name}"] = float(margins.get(name, float("nan")))
    row["margins"] = json.dumps({k: float(v) for k, v in margins.items()}, sort_keys=True)


def plan_gait(spec: LibrarySpec, command: TurningCommand,
              parent: Entry | None = None) -> Entry:
    """Plan the stride of ``command``, warm-started from its parent's feasible stride.

    When that start does not lead to a verified stride, the solve is repeated from the
    straight gait's initial walk (``StrideParametrisation.initial``).

    The arrays: ``x`` (the stride variables), ``t`` [s] over [0, 2 Ts], ``stance`` (0 right,
    1 left), ``q``, ``dq``, ``tau`` (N, 12) of the URDF joints (``joint_names``) at 1 kHz.
    """
    robot, options = library_setup(spec)
    row = _base_row("gait", gait_name(command), command)
    x0 = None if parent is None else parent.arrays.get("warm_start")
    started = time.monotonic()
    try:
        solution = solve_stride(robot, options, command, x0=x0, raise_on_failure=False)
        if not solution.success and x0 is not None:  # the parent's start did not lead there
            cold = solve_stride(robot, options, command, raise_on_failure=False)
            if cold.success:
                solution = cold
    except GaitPlannerError as error:
        row.update(status=INFEASIBLE, reason=str(error), solve_time=time.monotonic() - started)
        return Entry(row, {} if x0 is None else {"warm_start": x0})
    report = solution.report
    row.update(status=FEASIBLE if solution.success else INFEASIBLE,
               step_duration=solution.stride.duration, cost=report.cost,
               cost_unit=report.cost_unit, achieved_vx=float(report.twist[0]),
               achieved_vy=float(report.twist[1]), achieved_wz=float(report.twist[2]),
               reason="" if solution.success else
               f"{solution.solver_message}; {report.verdict()}",
               iterations=solution.iterations, solve_time=time.monotonic() - started)
    _margins(row, report.margins)
    samples = stride_rows(solution)
    values = np.array([sample[2:] for sample in samples], dtype=float)
    warm = solution.x if solution.success or x0 is None else x0
    arrays = {"x": solution.x, "warm_start": np.asarray(warm, dtype=float),
              "t": np.array([sample[0] for sample in samples]),
              "stance": np.array([0 if sample[1] == "r" else 1 for sample in samples],
                                 dtype=np.int8),
              "q": values[:, :12], "dq": values[:, 12:24], "tau": values[:, 24:36],
              "joint_names": np.array(JOINT_NAMES)}
    return Entry(row, arrays)


def stride_of(spec: LibrarySpec, entry: Entry):
    """Return the stride of a gait entry (from its variables ``x``)."""
    robot, options = library_setup(spec)
    row = entry.row
    command = TurningCommand(float(row["vx"]), float(row["vy"]), float(row["wz"]))
    return StrideParametrisation(robot, options, command).stride(entry.arrays["x"]), command


def plan_transition(spec: LibrarySpec, source: Entry, target: Entry) -> Entry:
    """Plan the transition from gait ``source`` to gait ``target`` (both feasible).

    The arrays: ``x`` (q_int1, q_int2), ``t`` [s] over [0, Ts], ``q``, ``dq``, ``tau``
    (N, 12) of the URDF joints at 1 kHz (right stance, r_sole frame).
    """
    robot, options = library_setup(spec)
    (first, a), (second, b) = stride_of(spec, source), stride_of(spec, target)
    row = _base_row("transition", transition_name(source.row["name"], target.row["name"]), a)
    row.update(source=source.row["name"], target=target.row["name"])
    started = time.monotonic()
    topts = options.with_solver(max_solve_time=0.1 * spec.max_solve_time)
    try:
        solution = solve_gait_transition(robot, topts, first, second, (a, b))
    except GaitPlannerError as error:
        row.update(status=INFEASIBLE, reason=str(error), solve_time=time.monotonic() - started,
                   step_duration=0.5 * (first.duration + second.duration))
        return Entry(row)
    report = solution.report
    per_time = 0.25 * (first.path_length + second.path_length) < IN_PLACE_LENGTH
    row.update(status=FEASIBLE, step_duration=solution.half_step.duration,
               cost=solution.cost, cost_unit="N^2 m^2" if per_time else "N^2 m s",
               iterations=solution.iterations, solve_time=solution.solve_time)
    _margins(row, report.margins)
    ev = report.evaluation
    return Entry(row, {"x": solution.x, "t": ev.times.copy(), "q": ev.q.copy(),
                       "dq": ev.dq.copy(), "tau": ev.torque.copy(),
                       "joint_names": np.array(JOINT_NAMES)})


def skipped_transition(source: Entry, target: Entry) -> Entry:
    """Return the entry of a transition not planned because a gait of it is infeasible."""
    command = TurningCommand(float(source.row["vx"]), float(source.row["vy"]),
                             float(source.row["wz"]))
    row = _base_row("transition", transition_name(source.row["name"], target.row["name"]),
                    command)
    bad = [e.row["name"] for e in (source, target) if not e.feasible]
    row.update(source=source.row["name"], target=target.row["name"], status=INFEASIBLE,
               reason=f"not planned: gait {' and '.join(bad)} infeasible")
    return Entry(row)


def plan_pair(spec: LibrarySpec, source: Entry, target: Entry) -> Entry:
    """Plan the transition source -> target, or record why it is not planned."""
    if source.feasible and target.feasible:
        return plan_transition(spec, source, target)
    return skipped_transition(source, target)


def failed_entry(kind: str, name: str, command: TurningCommand, error: BaseException) -> Entry:
    """Return the entry of a task that raised (status ``failed``: planned again on resume)."""
    row = _base_row(kind, name, command)
    row.update(status=FAILED, reason=f"{type(error).__name__}: {error}", worker_pid="")
    return Entry(row)


__all__ = ["Entry", "FAILED", "FEASIBLE", "INDEX_FIELDS", "INFEASIBLE", "MARGIN_COLUMNS",
           "failed_entry", "library_setup", "plan_gait", "plan_pair", "plan_transition",
           "skipped_transition", "stride_of"]
