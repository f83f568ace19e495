"""Run a design study on Dask distributed and stream its rows to ``results.csv``.

One Dask task is one variant: it builds the variant's robot, solves the free optimum at each
step duration through :func:`~spejbl_gait_planner.planning.plan`, then walks the prescribed
speeds outwards from the free optimum's velocity (down, then up), each point warm-started
from its neighbour and approached through intermediate speeds when the jump fails (the
continuation of :mod:`~spejbl_gait_planner.studies.sweep`). The rows of a finished task are appended
to ``results.csv`` at once, so an interrupted study resumes where it stopped (``resume``).

Dask runs on a ``LocalCluster`` of worker processes on this machine (loopback only) unless a
scheduler address is given. A worker that dies loses only the tasks it held: the scheduler
gives them to another worker (up to ``distributed.scheduler.allowed-failures`` deaths per
task); a task that raises is retried once, then recorded as ``failed`` (not done on resume).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Any, Callable, Iterable, Sequence, TextIO

import numpy as np

from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.nlp.problem import optimiser_context
from spejbl_gait_planner.studies.study import Study, Variant

#: Columns of results.csv, in order ("margin_<family>" are the verified physical margins).
MARGIN_FAMILIES: tuple[str, ...] = tuple(family.name for family in default_families())
RESULT_FIELDS: tuple[str, ...] = (
    "variant", "parameter", "level", "changes", "target_velocity", "step_duration_setting",
    "status", "feasible", "converged", "cost", "step_length", "velocity", "step_duration",
    "binding", "violated", *(f"margin_{name}" for name in MARGIN_FAMILIES), "iterations",
    "solve_time_s", "worker_pid", "message")
#: Columns that depend on the machine (left out when results are compared); every other
#: column depends on the study alone, unless ``status`` is ``time_limit``.
TIMING_FIELDS = ("solve_time_s", "worker_pid")
#: ``status`` of a row: ended on iterations or convergence; ended on the wall-clock safety
#: net ``max_solve_time`` (machine-dependent); the variant's task failed.
STATUS_OK, STATUS_TIME_LIMIT, STATUS_FAILED = "ok", "time_limit", "failed"
#: A family binds when its smallest scaled row on the dense grid, judged with the constraints
#: the optimiser holds (its tightened margins and limits), is below this: 2 % of a torque or
#: speed limit, 0.02 rad of a joint range, 0.2 mm of a distance, 2 % of the weight.
BINDING_TOLERANCE = 0.02
FREE = "free"
MANIFEST_NAME, RESULTS_NAME = "study.json", "results.csv"
#: How long to try to reach a scheduler given by address.
CONNECT_TIMEOUT = "30s"


@dataclass(frozen=True)
class VariantTask:
    """Everything a worker needs for one variant (plain data, cheap to send).

    Attributes:
        variant: name, parameter, level and changes (JSON) of the variant.
        robot, gait: the variant's robot file and gait options as mappings.
        speeds: prescribed velocities [m/s].
        step_durations: fixed Ts values [s], or None when Ts is a bounded variable.
        step_duration_bounds: (low, high) of Ts [s] or None.
        max_iterations, point_iteration_budget, max_solve_time: solver budget (see
            SolverBudget).
    """

    variant: tuple[str, str, float, str]
    robot: dict[str, Any]
    gait: dict[str, Any]
    speeds: tuple[float, ...]
    step_durations: tuple[float, ...] | None
    step_duration_bounds: tuple[float, float] | None
    max_iterations: int
    point_iteration_budget: int
    max_solve_time: float


def make_task(study: Study, variant: Variant) -> VariantTask:
    """Return the task of one variant of ``study``."""
    return VariantTask(
        variant=(variant.name, variant.parameter, variant.level,
                 json.dumps(variant.changes, sort_keys=True)),
        robot=variant.robot, gait=variant.gait, speeds=study.speeds,
        step_durations=study.step_durations, step_duration_bounds=study.step_duration_bounds,
        max_iterations=study.budget.max_iterations,
        point_iteration_budget=study.budget.point_iteration_budget,
        max_solve_time=study.budget.max_solve_time)


def _settings(task: VariantTask) -> list[tuple[str, float | None]]:
    """(label, fixed Ts, or None when Ts is a variable) of each step-duration setting."""
    if task.step_durations is not None:
        return [(repr(float(d)), float(d)) for d in task.step_durations]
    low, high = task.step_duration_bounds
    return [(f"[{low:g}, {high:g}]", None)]


def expected_keys(study: Study, variant: Variant) -> set[tuple[str, str, str]]:
    """Row keys (variant, target velocity or 'free', Ts setting) a variant produces."""
    task = make_task(study, variant)
    targets = [FREE] + [repr(float(v)) for v in study.speeds]
    return {(variant.name, target, label) for label, _ in _settings(task) for target in targets}


def _binding(solution) -> tuple[list[str], list[str]]:
    """Families the optimiser holds active (see BINDING_TOLERANCE), and the violated ones."""
    context = optimiser_context(solution.robot, solution.options)
    binding = []
    for family in default_families():
        values = family.values(solution.report.evaluation, context)
        if values.size and float(values.min()) < BINDING_TOLERANCE:
            binding.append(family.name)
    return binding, [name for name, _ in solution.report.violations]


def _row(task: VariantTask, target: float | None, setting: str, solution, message: str,
         elapsed: float, iterations: int | None = None, timed_out: bool = False
         ) -> dict[str, Any]:
    """One row of results.csv.

    ``iterations``: SQP iterations of the row (a prescribed speed's continuation included);
    None: the solution's own. ``timed_out``: a wall-clock limit ended a solve of the row.
    """
    name, parameter, level, changes = task.variant
    row: dict[str, Any] = {
        "variant": name, "parameter": parameter, "level": level, "changes": changes,
        "target_velocity": FREE if target is None else repr(float(target)),
        "step_duration_setting": setting,
        "status": STATUS_TIME_LIMIT if timed_out else STATUS_OK, "feasible": False,
        "converged": False, "cost": math.nan, "step_length": math.nan, "velocity": math.nan,
        "step_duration": math.nan, "binding": "", "violated": "",
        **{f"margin_{family}": math.nan for family in MARGIN_FAMILIES},
        "iterations": iterations or 0, "solve_time_s": elapsed, "worker_pid": os.getpid(),
        "message": message}
    if solution is None:
        return row
    step = solution.half_step
    binding, violated = _binding(solution)
    row.update(feasible=bool(solution.success), converged=bool(solution.converged),
               cost=float(solution.report.cost), step_length=float(step.step_length),
               velocity=float(step.velocity), step_duration=float(step.duration),
               binding=";".join(binding), violated=";".join(violated),
               iterations=int(solution.iterations if iterations is None else iterations))
    for family in MARGIN_FAMILIES:
        row[f"margin_{family}"] = float(solution.report.margins.get(family, math.nan))
    return row


def _outward(speeds: Sequence[float], pivot: float) -> list[list[float]]:
    """Two chains leaving ``pivot``: the speeds below it downwards, the others upwards."""
    ordered = sorted(float(v) for v in speeds)
    return [chain for chain in ([v for v in reversed(ordered) if v < pivot],
                                [v for v in ordered if v >= pivot]) if chain]


def solve_variant(task: VariantTask) -> list[dict[str, Any]]:
    """Solve one variant: free optimum and every prescribed speed, per Ts setting (a worker).

    Every solve ends on its iteration limit or on convergence, and every prescribed speed on
    ``point_iteration_budget`` at the latest, so the rows depend on the task alone; only
    ``max_solve_time``, a safety net, is wall-clock time (rows it ended: ``time_limit``).

    Returns:
        one row per (target velocity or free, Ts setting), free first.
    """
    from spejbl_gait_planner.robot.config import robot_config_from_mapping
    from spejbl_gait_planner.robot.model import build_robot_model
    from spejbl_gait_planner.options import gait_options_from_mapping
    from spejbl_gait_planner.planning import plan, PlanRequest
    from spejbl_gait_planner.studies.sweep import solve_point

    robot = build_robot_model(robot_config_from_mapping(task.robot))
    base = gait_options_from_mapping(task.gait).with_solver(
        max_iterations=task.max_iterations, max_solve_time=task.max_solve_time)
    rows = []
    for setting, duration in _settings(task):
        if duration is None:  # Ts a variable in the bounds, from the gait file's Ts
            options = base.with_step_duration_bounds(task.step_duration_bounds)
            request = PlanRequest()
        else:
            options = base.with_step_duration_bounds(None).with_overrides(
                step_duration=duration)
            request = PlanRequest(step_duration=duration)
        started = time.monotonic()
        free = plan(robot, request, options)
        message = free.message
        if free.success:  # plan's message quotes the solve time
            message = "verified feasible: " + free.solution.solver_message
        rows.append(_row(task, None, setting, free.solution, message,
                         time.monotonic() - started,
                         timed_out=free.solution is not None
                         and free.solution.stopped_at_time_limit))
        anchor = None
        if free.success:
            anchor = (free.solution.half_step.velocity, free.solution.x)
        pivot = anchor[0] if anchor is not None else float(np.median(task.speeds or [0.0]))
        for chain in _outward(task.speeds, pivot):
            warm = anchor
            for velocity in chain:
                started = time.monotonic()
                point = solve_point(robot, options, velocity, options.step_duration, warm,
                                    iteration_budget=task.point_iteration_budget)
                message = point.message
                if point.solution is not None:
                    warm = (velocity, point.solution.x)
                    message = "verified feasible: " + message
                message += (f" ({point.iterations} iterations in {point.solves} "
                            f"solve{'s' if point.solves != 1 else ''}; budget "
                            f"{task.point_iteration_budget})")
                rows.append(_row(task, velocity, setting, point.last_attempt, message,
                                 time.monotonic() - started, iterations=point.iterations,
                                 timed_out=point.stopped_at_time_limit))
    return rows


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_rows(path: Path) -> list[dict[str, str]]:
    """Rows of a results.csv (an incomplete last line, as a killed run may leave, dropped)."""
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as stream:
        text = stream.read()
    complete = text if text.endswith("\n") else text[:text.rfind("\n") + 1]
    reader = csv.DictReader(complete.splitlines(keepends=True))
    if reader.fieldnames is not None and tuple(reader.fieldnames) != RESULT_FIELDS:
        raise ConfigError(str(path), reader.fieldnames,
                          f"has other columns than this planner writes: {list(RESULT_FIELDS)}")
    return [row for row in reader if None not in row.values() and None not in row]


def _key(row: dict[str, Any]) -> tuple[str, str, str]:
    return (row["variant"], row["target_velocity"], row["step_duration_setting"])


class ResultsWriter:
    """Appends rows to results.csv, each batch flushed and synced to disk."""

    def __init__(self, path: Path, keep: Iterable[dict[str, str]]) -> None:
        """Start the file anew with the header and the rows to ``keep`` (atomically)."""
        from spejbl_gait_planner.walk.results import write_atomic
        import io

        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=RESULT_FIELDS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(keep)
        write_atomic(path, buffer.getvalue())
        self._stream: TextIO = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._stream, fieldnames=RESULT_FIELDS,
                                      lineterminator="\n")

    def write(self, rows: Sequence[dict[str, Any]]) -> None:
        """Append the rows of one variant and sync them to disk."""
        self._writer.writerows([{k: _cell(v) for k, v in row.items()} for row in rows])
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Close the file."""
        self._stream.close()


def _failed_rows(study: Study, variant: Variant, error: BaseException) -> list[dict[str, Any]]:
    task = make_task(study, variant)
    rows = []
    for _, target, setting in sorted(expected_keys(study, variant)):
        row = _row(task, None if target == FREE else float(target), setting, None,
                   f"task failed: {type(error).__name__}: {error}", 0.0)
        row.update(status=STATUS_FAILED, worker_pid="")
        rows.append(row)
    return rows


class ProgressBar:
    """A one-line text progress bar of finished variants (redrawn on a terminal)."""

    def __init__(self, total: int, done: int, stream: TextIO | None) -> None:
        """Start at ``done`` of ``total`` variants."""
        self.total, self.done, self.failed, self.stream = total, done, 0, stream
        self.started = time.monotonic()
        self.interactive = stream is not None and hasattr(stream, "isatty") and stream.isatty()
        self.show()

    def step(self, failed: bool) -> None:
        """Count one finished variant."""
        self.done += 1
        self.failed += int(failed)
        self.show()

    def show(self) -> None:
        """Draw the bar."""
        if self.stream is None:
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        text = (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} variants"
                f", {self.failed} failed, {time.monotonic() - self.started:6.0f} s")
        self.stream.write(("\r" + text) if self.interactive else (text + "\n"))
        if self.interactive and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def _manifest(study: Study) -> dict[str, Any]:
    return {"name": study.name, "design": study.design, "fingerprint": study.fingerprint,
            "variants": len(study.variants), "speeds": list(study.speeds),
            "step_durations": study.step_durations,
            "step_duration_bounds": study.step_duration_bounds,
            "parameters": [{"label": p.label, "target": p.target, "paths": list(p.paths),
                            "nominal": p.nominal, "relative": p.relative}
                           for p in study.parameters]}


def _prepare(study: Study, out: Path, resume: bool) -> list[dict[str, str]]:
    """Check the output folder and return the rows already done (resume)."""
    from spejbl_gait_planner.walk.results import write_atomic

    manifest_path, results_path = out / MANIFEST_NAME, out / RESULTS_NAME
    if results_path.exists() and not resume:
        raise ConfigError("--out", str(out), f"already holds {RESULTS_NAME}; pass --resume to "
                                             "continue that study, or choose another folder")
    kept: list[dict[str, str]] = []
    if resume and results_path.exists():
        if manifest_path.exists():
            previous = json.loads(manifest_path.read_text(encoding="utf-8"))
            if previous.get("fingerprint") != study.fingerprint:
                raise ConfigError("--resume", str(out), "the folder holds another study "
                                  f"(fingerprint {previous.get('fingerprint')}, this one "
                                  f"{study.fingerprint})")
        rows = [row for row in read_rows(results_path) if row["status"] != STATUS_FAILED]
        have = {_key(row) for row in rows}
        complete = {v.name for v in study.variants if expected_keys(study, v) <= have}
        kept = [row for row in rows if row["variant"] in complete]
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(manifest_path, json.dumps(_manifest(study), indent=2) + "\n")
    return kept


def make_client(scheduler: str | None = None, workers: int | None = None):
    """Return a Dask client of the scheduler at ``scheduler``, or of a new LocalCluster.

    The LocalCluster has ``workers`` single-threaded worker processes (default: the number
    of cores) and listens on 127.0.0.1 only (its dashboard too, on a free port).
    """
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    import logging

    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           silence_logs=logging.ERROR)
    return Client(cluster)


@dataclass
class StudyRun:
    """What a run did.

    Attributes:
        rows: every row of results.csv at the end (resumed ones included).
        skipped: variants already done (resume).
        solved: variants run now.
        failed: variants whose task failed.
        elapsed: wall time [s].
    """

    rows: list[dict[str, str]]
    skipped: int
    solved: int
    failed: int
    elapsed: float


def run_study(study: Study, out: Path, *, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, client=None,
              progress: TextIO | None = sys.stderr,
              on_row_batch: Callable[[list[dict[str, Any]]], None] | None = None) -> StudyRun:
    """Run every variant not yet done and stream its rows to ``out/results.csv``.

    Args:
        study: the validated study.
        out: output folder (results.csv, study.json).
        scheduler: address of a running Dask scheduler (default: a new LocalCluster).
        workers: worker processes of the LocalCluster (default: the number of cores).
        resume: keep the complete variants of an earlier run of the same study.
        client: an existing Dask client to use (then ``scheduler``/``workers`` are ignored).
        progress: stream of the progress bar (None: silent).
        on_row_batch: called with the rows of each finished variant (after they are written).
    """
    from distributed import as_completed

    started = time.monotonic()
    out = Path(out)
    kept = _prepare(study, out, resume)
    done = {row["variant"] for row in kept}
    pending = [v for v in study.variants if v.name not in done]
    own = client is None and bool(pending)
    if own:
        try:
            client = make_client(scheduler, workers)
        except (OSError, TimeoutError) as error:  # results.csv is not touched then
            raise ConfigError("--scheduler", scheduler, f"cannot start or reach the Dask "
                                                        f"cluster: {error}") from error
    writer = ResultsWriter(out / RESULTS_NAME, kept)
    bar = ProgressBar(len(study.variants), len(done), progress)
    failed = 0
    try:
        futures = {client.submit(solve_variant, make_task(study, variant), retries=1,
                                 key=f"{study.name}-{study.fingerprint}-{index}"): variant
                   for index, variant in enumerate(study.variants) if variant.name not in done}
        for future in as_completed(list(futures)):
            variant = futures.pop(future)
            try:
                rows = future.result()
            except Exception as error:  # noqa: BLE001 - a task's own failure becomes rows
                rows = _failed_rows(study, variant, error)
                failed += 1
            future.release()
            writer.write(rows)
            if on_row_batch is not None:
                on_row_batch(rows)
            bar.step(rows[0]["status"] == STATUS_FAILED)
    finally:
        writer.close()
        if own:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
    return StudyRun(rows=read_rows(out / RESULTS_NAME), skipped=len(done),
                    solved=len(pending) - failed, failed=failed,
                    elapsed=time.monotonic() - started)


def run_serially(study: Study) -> list[dict[str, Any]]:
    """Every variant's rows, solved one after another in this process (the reference)."""
    return [{k: _cell(v) for k, v in row.items()}
            for variant in study.variants for row in solve_variant(make_task(study, variant))]


def run_study_command(study_file: Path, out: Path, *, scheduler: str | None = None,
                      workers: int | None = None, resume: bool = False) -> int:
    """``spejbl-gait study``: validate, run, write the figures and print the headline.

    Returns:
        0 when every variant ran, 1 when some task failed (its rows say why).

    Raises:
        ConfigError: the study file, a variant or the output folder is invalid (nothing
            has run then).
    """
    from spejbl_gait_planner.studies.study import load_study
    from spejbl_gait_planner.studies.figures import plot_study, summarise

    study = load_study(study_file)
    where = scheduler or f"a LocalCluster of {workers or os.cpu_count()} worker processes"
    durations = (", ".join(f"{d:g}" for d in study.step_durations) if study.step_durations
                 else f"variable in {list(study.step_duration_bounds)}")
    print(f"study {study.name}: {study.design}, {len(study.parameters)} parameters, "
          f"{len(study.variants)} variants x (free + {len(study.speeds)} speeds) x Ts "
          f"{durations} s, on {where}", file=sys.stderr)
    run = run_study(study, Path(out), scheduler=scheduler, workers=workers, resume=resume,
                    progress=sys.stderr)
    figures = plot_study(run.rows, Path(out) / "figures")
    print(f"{'variant':<44} {'J':>8} {'d [m]':>7} {'v [m/s]':>7} {'v max':>6}  binding")
    for summary in summarise(run.rows):
        print(f"{summary.name[:44]:<44} {summary.cost:8.4g} {summary.step_length:7.4f} "
              f"{summary.velocity:7.3f} {summary.highest_speed:6.3f}  {summary.binding}")
    print(f"{run.solved} variants solved, {run.skipped} already done, {run.failed} failed, "
          f"in {run.elapsed:.0f} s; {out}/{RESULTS_NAME}, figures: "
          f"{', '.join(p.name for p in figures)}", file=sys.stderr)
    return 0 if run.failed == 0 else 1
