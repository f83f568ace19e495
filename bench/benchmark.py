"""Benchmark of the gait planner, every figure measured in one run, side by side.

Run with ``make bench`` (or ``.venv/bin/python bench/benchmark.py``). Prints a table and
writes ``bench/results.json``. Figures:

* ``rnea_floor_s``: N_grid x the time of one ``pin.rnea`` call on this model (the cost of
  the Newton-Euler torques alone for one candidate), measured in alternation with ``eval_s``
  (``measure_eval_ratio``).
* ``eval_s`` / ``eval_ratio``: cost and all constraint rows of one new candidate (half step:
  IK, impact, splines; grid pass; families), and its ratio to the RNEA floor; ``eval_*_s``:
  its pieces, each timed alone (``measure_evaluation_parts``).
* ``grad_exact_s`` / ``grad_fd_s`` / ``grad_speedup``: derivatives of cost, inequalities and
  equalities for one candidate whose values are already computed: the exact chain rule
  (``derivatives``) against the forward differences (43 more evaluations).
* ``plan_s`` / ``plan_reference_s`` / ``speedup``: the nominal plan (packaged options,
  Ts = 0.58 s, default initial guess) with our SQP (``solver.method: sqp``) and with SLSQP
  (``slsqp``), median of ``--repeats`` solves each (alternating), with iterations, J and the
  dense verification of each; speedup = plan_reference_s / plan_s.
* ``start_plan_s`` / ``stop_plan_s`` / ``start_ratio`` / ``stop_ratio``: the whole
  ``walk.transitions.plan_initiation`` (standing pose, weight shift sampled and verified at
  1 kHz, initiation half step) and ``plan_termination`` (termination half step, landing
  impact, settle) of the cycle that our SQP just planned for ``plan_s``, timed in the same
  repeats, alternating with it (sqp, initiation, termination, slsqp, ...); medians of
  ``--repeats``, and their ratios to ``plan_s`` (target of issue 21: <= 2 each).
* ``sweep_s``: ``sweep.run_sweep`` over 10 prescribed velocities (0.15 .. 0.6 m/s) at the
  configured Ts (0.58 s), and the number of worker processes it used.
* ``max_feasible_velocity``: the highest verified feasible speed of a sweep from 0.15 to
  0.8 m/s in steps of 0.05 with Ts a variable in [0.3, 0.8] s.
* ``library_s`` / ``transition_plan_s`` / ``lookup_s`` (issue 22 item 5, ``measure_library``):
  the default gait library on 2 local workers (``--no-library`` skips it), one transition
  between neighbouring gaits (median of 5), the choice of the next gait and transition.
* ``walker_decision_p99_ms`` / ``walker_decision_p50_ms`` / ``walker_startup_s`` (issue 23,
  ``walker.benchmark.benchmark_walker``): a 2-minute scripted walk in walker time (no ROS) on
  the library just planned (or ``--walker-library DIR``): the decision (next gait and
  transition, its phases placed) p50 / p99, and the walker's startup (start and stop planned).
* ``walker_command_to_window_s`` / ``walker_command_to_motion_s`` (issue 23 item 5,
  ``walker_latency.py``): the real node in this process, a new ``cmd_vel`` -> the first
  window planning its gait, and -> the planned start of that motion (median of 4 switches).
* ``plan_peak_rss_mb``: peak resident memory of ``spejbl-gait plan --quiet`` (figures and bag
  included) run as a child process (``ru_maxrss`` of the children; measured first, before
  any other child process exists).

Micro-benchmarks (rnea, eval, gradients) take the best of several batches (robust on a
shared machine); the plan takes the median. The machine's load is recorded alongside.
"""

from __future__ import annotations

import argparse
from datetime import datetime, timezone
import json
import os
from pathlib import Path
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from typing import Any, Callable

import spejbl_gait_planner  # noqa: F401  (before numpy: one BLAS thread, see its docstring)
import numpy as np
import pinocchio as pin
import scipy

from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.gait.parameters import LAYOUT
from spejbl_gait_planner.nlp.problem import build_problem, GaitProblem
from spejbl_gait_planner.solve.solver import GaitSolution, solve
from spejbl_gait_planner.studies.sweep import highest_feasible_velocity, run_sweep
from spejbl_gait_planner.walk.transitions import plan_initiation, plan_termination

BENCH_DIR = Path(__file__).resolve().parent
SWEEP_VELOCITIES = tuple(round(float(v), 10) for v in np.linspace(0.15, 0.6, 10))
#: The speed-range sweep: 0.15 .. 0.8 m/s in steps of 0.05 with Ts free in FREE_STEP_DURATION.
MAX_SPEED_SWEEP = tuple(round(0.15 + 0.05 * k, 10) for k in range(14))
FREE_STEP_DURATION = (0.3, 0.8)
#: Targets of issues 6, 11 and 21 (reported next to the measurements; no test depends on them).
TARGETS = {"plan_s": ("<=", 0.25), "speedup": (">=", 8.0), "eval_ratio": ("<=", 3.0),
           "grad_speedup": (">=", 10.0), "sweep_s": ("<=", 5.0),
           "max_feasible_velocity": (">=", 0.73), "plan_peak_rss_mb": ("<=", 300.0),
           "start_ratio": ("<=", 2.0), "stop_ratio": ("<=", 2.0)}
#: The transitions timed after each SQP plan: key prefix and planning function.
TRANSITIONS = (("start_plan", plan_initiation), ("stop_plan", plan_termination))


def best_time(function: Callable[[], Any], number: int, repeat: int = 7) -> float:
    """Return the best per-call time [s] over ``repeat`` batches of ``number`` calls."""
    return min(timeit.repeat(function, number=number, repeat=repeat)) / number


def candidates(robot: RobotModel, options: GaitOptions, count: int, seed: int = 6
               ) -> list[np.ndarray]:
    """Return distinct parameter vectors near the initial guess (each one a new candidate)."""
    base = initial_parameters(robot, options).to_vector()
    rng = np.random.default_rng(seed)
    result = []
    for _ in range(count):
        noise = rng.normal(scale=1e-3, size=base.size)
        noise[LAYOUT["pose"]] *= 0.1
        result.append(base + noise)
    return result


def measure_eval_ratio(robot: RobotModel, problem: GaitProblem, rounds: int = 9
                       ) -> dict[str, Any]:
    """Return the RNEA floor, the evaluation of one new candidate and their ratio.

    The floor is N_grid x one ``pin.rnea`` call; the evaluation is cost + all constraints of
    a new candidate (a pool of 64 distinct ones). The two are measured in alternation,
    ``rounds`` times (this machine's speed drifts over seconds), each round taking the best
    of 3 batches of each; ``eval_ratio`` is the median of the rounds' ratios, ``eval_s`` and
    ``rnea_call_s`` are the medians of their rounds.
    """
    model, data = robot.model, robot.model.createData()
    ev = problem.evaluate(initial_parameters(robot, problem.options).to_vector())
    i = ev.times.size // 2
    configuration = robot.pin_configuration(ev.q[i])
    velocity = np.concatenate([np.zeros(6), ev.dq[i]])
    acceleration = np.concatenate([np.zeros(6), ev.ddq[i]])
    pool = candidates(robot, problem.options, 64)
    state = {"k": 0}

    def rnea() -> None:
        pin.rnea(model, data, configuration, velocity, acceleration)

    def evaluate() -> None:
        state["k"] += 1
        x = pool[state["k"] % len(pool)]
        problem.cost(x)
        problem.inequalities(x)
        problem.equalities(x)

    calls, evaluations = [], []
    for _ in range(rounds):
        calls.append(best_time(rnea, 1000, repeat=3))
        evaluations.append(best_time(evaluate, 40, repeat=3))
    count = int(ev.times.size)
    ratios = [e / (c * count) for c, e in zip(calls, evaluations)]
    call = statistics.median(calls)
    return {"rnea_call_s": call, "grid_samples": count, "rnea_floor_s": call * count,
            "eval_s": statistics.median(evaluations), "eval_ratio": statistics.median(ratios),
            "eval_ratio_range": [min(ratios), max(ratios)],
            "rows": int(problem.inequalities(pool[0]).size)}


def measure_evaluation_parts(robot: RobotModel, problem: GaitProblem) -> dict[str, float]:
    """Return the pieces of one candidate's evaluation, each timed alone in a hot loop [s].

    ``eval_half_step_s`` (IK, impact, knots), ``eval_rnea_s`` (the grid's batched RNEA),
    ``eval_placements_s`` (the joint-placement chain), ``eval_grid_s`` (the whole grid pass,
    RNEA and placements included), ``eval_families_s`` (every family's rows) and
    ``eval_cost_s``. Timed alone they stay in the cache, so their sum is below ``eval_s``.
    """
    x = candidates(robot, problem.options, 1, seed=8)[0]
    step = problem.half_step(x)
    evaluator = problem.evaluator
    evaluation = evaluator.evaluate(step)
    count = evaluation.times.size
    configuration = np.tile(robot.pin_configuration(np.zeros(12)), (count, 1))
    configuration[:, 7:] = evaluation.q
    velocity = np.zeros((count, 18))
    velocity[:, 6:] = evaluation.dq
    acceleration = np.zeros((count, 18))
    acceleration[:, 6:] = evaluation.ddq
    out = np.empty((count, 18))
    pool = pin.ModelPool(robot.model, 1)
    context = problem.context
    return {
        "eval_half_step_s": best_time(lambda: problem.half_step(x), 200),
        "eval_rnea_s": best_time(lambda: pin.rneaInParallel(
            1, pool, configuration.T, velocity.T, acceleration.T, out.T), 200),
        "eval_placements_s": best_time(
            lambda: evaluator.kinematics.placements(evaluation.q), 200),
        "eval_grid_s": best_time(lambda: evaluator.evaluate(step), 200),
        "eval_families_s": best_time(
            lambda: [family.values(evaluation, context) for family in problem.families], 200),
        "eval_cost_s": best_time(lambda: problem.cost_term.value(evaluation), 500)}


def measure_gradients(robot: RobotModel, problem: GaitProblem) -> dict[str, float]:
    """Return the exact and the forward-difference derivative times for one candidate."""
    pool = candidates(robot, problem.options, 64, seed=7)
    for x in pool:  # values computed before each derivative (as in SLSQP)
        problem.evaluate(x)
    state = {"k": 0}

    def exact() -> None:
        state["k"] += 1
        x = pool[state["k"] % len(pool)]
        problem.evaluate(x)
        problem.jacobians(x)

    def forward() -> None:
        state["k"] += 1
        x = pool[state["k"] % len(pool)]
        problem.evaluate(x)
        problem.finite_difference_jacobians(x)

    def value() -> None:
        state["k"] += 1
        problem.evaluate(pool[state["k"] % len(pool)])

    value_time = best_time(value, 20)
    exact_time = best_time(exact, 20) - value_time
    forward_time = best_time(forward, 2, repeat=5) - value_time
    return {"grad_exact_s": exact_time, "grad_fd_s": forward_time,
            "grad_speedup": forward_time / exact_time}


def measure_plans(robot: RobotModel, options: GaitOptions, repeats: int) -> dict[str, Any]:
    """Return the median wall time of the nominal plan with our SQP and with SLSQP.

    The two solvers alternate (sqp, slsqp, sqp, ...) so that both see the same load; after
    each SQP plan, the initiation and the termination of that cycle are timed too
    (``time_transitions``), so that ``start_ratio`` and ``stop_ratio`` compare times taken
    under the same load.
    """
    times: dict[str, list[float]] = {"sqp": [], "slsqp": []}
    runs: dict[str, list[Any]] = {"sqp": [], "slsqp": []}
    transitions: list[dict[str, Any]] = []
    for _ in range(repeats):
        for method in ("sqp", "slsqp"):
            started = time.perf_counter()
            solution = solve(robot, options.with_solver(method=method), raise_on_failure=False)
            times[method].append(time.perf_counter() - started)
            runs[method].append(solution)
            if method == "sqp":
                transitions.append(time_transitions(robot, options.with_solver(method=method),
                                                    solution))
    results: dict[str, Any] = {}
    for method, prefix in (("sqp", "plan"), ("slsqp", "plan_reference")):
        last = runs[method][-1]
        results.update({
            f"{prefix}_s": statistics.median(times[method]),
            f"{prefix}_times_s": times[method],
            f"{prefix}_iterations": [s.iterations for s in runs[method]],
            f"{prefix}_cost": float(last.report.cost),
            f"{prefix}_step_length_m": float(last.half_step.step_length),
            f"{prefix}_feasible": bool(last.success), f"{prefix}_message": last.solver_message,
            f"{prefix}_grid_intervals": int(last.options.grid_intervals)})
    results["speedup"] = results["plan_reference_s"] / results["plan_s"]
    for prefix, _ in TRANSITIONS:
        samples = [run[prefix] for run in transitions]
        results.update({
            f"{prefix}_s": statistics.median(s["time_s"] for s in samples),
            f"{prefix}_times_s": [s["time_s"] for s in samples],
            f"{prefix}_iterations": [s["iterations"] for s in samples],
            f"{prefix}_cost": samples[-1]["cost"],
            f"{prefix}_feasible": all(s["feasible"] for s in samples),
            f"{prefix}_message": samples[-1]["message"]})
    for name, prefix in (("start_ratio", "start_plan"), ("stop_ratio", "stop_plan")):
        results[name] = results[f"{prefix}_s"] / results["plan_s"]
        results[f"{name}_per_repeat"] = [t / p for t, p in
                                         zip(results[f"{prefix}_times_s"], times["sqp"])]
    return results


def time_transitions(robot: RobotModel, options: GaitOptions, cyclic: GaitSolution
                     ) -> dict[str, dict[str, Any]]:
    """Return the wall time [s], iterations, J and outcome of each of ``TRANSITIONS``.

    A transition that raises ``PlanningError`` is recorded as infeasible with its message
    (its time is then that of the failing call).
    """
    out = {}
    for prefix, plan in TRANSITIONS:
        started = time.perf_counter()
        try:
            transition = plan(robot, options, cyclic)
        except PlanningError as error:
            out[prefix] = {"time_s": time.perf_counter() - started, "iterations": 0,
                           "cost": float("nan"), "feasible": False, "message": str(error)}
            continue
        out[prefix] = {"time_s": time.perf_counter() - started,
                       "iterations": int(transition.solution.iterations),
                       "cost": float(transition.cost),
                       "feasible": bool(transition.report.feasible),
                       "message": transition.solution.message}
    return out


def measure_sweep(options: GaitOptions) -> dict[str, Any]:
    """Return the wall time of a 10-velocity sweep at the configured Ts and its outcome."""
    started = time.perf_counter()
    points, workers = run_sweep(None, options, SWEEP_VELOCITIES)
    elapsed = time.perf_counter() - started
    return {"sweep_s": elapsed, "sweep_workers": int(workers),
            "sweep_velocities": list(SWEEP_VELOCITIES),
            "sweep_feasible": [bool(p.feasible) for p in points],
            "sweep_costs": [float(p.cost) for p in points],
            "sweep_iterations": [int(p.iterations) for p in points],
            "sweep_point_times_s": [float(p.solve_time_s) for p in points]}


def measure_speed_range(options: GaitOptions) -> dict[str, Any]:
    """Return the highest verified feasible speed of the free-Ts sweep (MAX_SPEED_SWEEP)."""
    started = time.perf_counter()
    points, workers = run_sweep(None, options.with_step_duration_bounds(FREE_STEP_DURATION),
                                MAX_SPEED_SWEEP)
    best = highest_feasible_velocity(points)
    return {"max_feasible_velocity": best if best is not None else 0.0,
            "free_ts_sweep_s": time.perf_counter() - started,
            "free_ts_bounds_s": list(FREE_STEP_DURATION),
            "free_ts_velocities": list(MAX_SPEED_SWEEP),
            "free_ts_feasible": [bool(p.feasible) for p in points],
            "free_ts_costs": [float(p.cost) for p in points],
            "free_ts_step_durations_s": [float(p.step_duration) for p in points],
            "free_ts_messages": [p.message for p in points if not p.feasible]}


def measure_plan_memory() -> dict[str, Any]:
    """Return the peak RSS of ``spejbl-gait plan`` run as a child process [MB]."""
    executable = Path(sys.executable).parent / "spejbl-gait"
    command = [str(executable), "plan", "--quiet"]
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = subprocess.run(command + ["--out", out], capture_output=True, text=True,
                                timeout=900)
        elapsed = time.perf_counter() - started
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    return {"plan_peak_rss_mb": peak_kib / 1024.0, "cli_plan_s": elapsed,
            "cli_exit_code": result.returncode}


def table(results: dict[str, Any]) -> str:
    """Format the headline figures as a Markdown table."""
    rows = [
        ("grid samples N", f"{results['grid_samples']}", ""),
        ("inequality rows", f"{results['rows']}", ""),
        ("one pin.rnea call", f"{results['rnea_call_s'] * 1e6:.2f} us", ""),
        ("rnea_floor_s (N x rnea)", f"{results['rnea_floor_s'] * 1e3:.3f} ms", ""),
        ("eval_s (cost + all constraints)", f"{results['eval_s'] * 1e3:.3f} ms", ""),
        ("eval_ratio (median of paired rounds)",
         f"{results['eval_ratio']:.2f} ({results['eval_ratio_range'][0]:.2f}-"
         f"{results['eval_ratio_range'][1]:.2f})", _target("eval_ratio", results)),
        ("  of which (alone): half step / grid pass",
         f"{results['eval_half_step_s'] * 1e6:.0f} / {results['eval_grid_s'] * 1e6:.0f} us", ""),
        ("  grid pass: batched RNEA / placements",
         f"{results['eval_rnea_s'] * 1e6:.0f} / {results['eval_placements_s'] * 1e6:.0f} us",
         ""),
        ("  families / cost",
         f"{results['eval_families_s'] * 1e6:.0f} / {results['eval_cost_s'] * 1e6:.1f} us", ""),
        ("grad_exact_s", f"{results['grad_exact_s'] * 1e3:.2f} ms", ""),
        ("grad_fd_s (43 forward differences)", f"{results['grad_fd_s'] * 1e3:.2f} ms", ""),
        ("grad_speedup", f"{results['grad_speedup']:.1f}", _target("grad_speedup", results)),
    ]
    for prefix, name in (("plan", "sqp"), ("plan_reference", "slsqp")):
        rows += [
            (f"{prefix}_s ({name}, median of {len(results[prefix + '_times_s'])})",
             f"{results[prefix + '_s']:.3f} s",
             _target("plan_s", results) if prefix == "plan" else ""),
            (f"{prefix} iterations", ", ".join(map(str, results[prefix + "_iterations"])), ""),
            (f"{prefix} J / step length",
             f"{results[prefix + '_cost']:.4f} N^2 m s / "
             f"{results[prefix + '_step_length_m']:.4f} m",
             "verified feasible" if results[prefix + "_feasible"] else "NOT FEASIBLE")]
    rows.append(("speedup (plan_reference_s / plan_s)", f"{results['speedup']:.1f}",
                 _target("speedup", results)))
    for prefix, ratio, name in (("start_plan", "start_ratio", "initiation"),
                                ("stop_plan", "stop_ratio", "termination")):
        rows += [
            (f"{prefix}_s ({name}, median of {len(results[prefix + '_times_s'])})",
             f"{results[prefix + '_s']:.3f} s, J {results[prefix + '_cost']:.4f}",
             "verified feasible" if results[prefix + "_feasible"] else "NOT FEASIBLE"),
            (f"{ratio} ({prefix}_s / plan_s)",
             f"{results[ratio]:.2f} ({min(results[ratio + '_per_repeat']):.2f}-"
             f"{max(results[ratio + '_per_repeat']):.2f})", _target(ratio, results))]
    if "sweep_s" in results:
        rows.append((f"sweep_s (10 velocities, {results['sweep_workers']} workers)",
                     f"{results['sweep_s']:.1f} s", _target("sweep_s", results)))
        rows.append(("sweep feasible points", f"{sum(results['sweep_feasible'])} / 10", ""))
    if "max_feasible_velocity" in results:
        rows.append((f"max_feasible_velocity (Ts free in {results['free_ts_bounds_s']} s)",
                     f"{results['max_feasible_velocity']:.2f} m/s",
                     _target("max_feasible_velocity", results)))
        rows.append(("free-Ts sweep time", f"{results['free_ts_sweep_s']:.1f} s", ""))
    if "plan_peak_rss_mb" in results:
        rows.append(("spejbl-gait plan peak RSS", f"{results['plan_peak_rss_mb']:.0f} MB",
                     _target("plan_peak_rss_mb", results)))
    width = max(len(name) for name, _, _ in rows)
    lines = [f"| {'quantity':{width}} | {'value':>28} | target |",
             f"|{'-' * (width + 2)}|{'-' * 30}|--------|"]
    lines += [f"| {name:{width}} | {value:>28} | {note} |" for name, value, note in rows]
    return "\n".join(lines)


def _target(key: str, results: dict[str, Any]) -> str:
    sense, bound = TARGETS[key]
    value = results[key]
    met = value <= bound if sense == "<=" else value >= bound
    return f"{sense} {bound:g} ({'met' if met else 'not met'})"


#: Targets of issue 22 item 5 (the gait library).
TARGETS.update({"library_s": ("<=", 600.0), "transition_plan_s": ("<=", 0.2),
                "lookup_s": ("<=", 1e-3)})


def measure_library(plan_library: bool) -> dict[str, Any]:
    """Return library_s, transition_plan_s and lookup_s (issue 22 item 5).

    ``library_s``: the default library (``config/library.yaml``) on 2 local workers (only
    when ``plan_library``; else the two strides of the transition are solved here).
    ``transition_plan_s``: the median of 5 plans of the transition between the straight
    gait and its turning neighbour (vx 0.3 m/s; wz 0 -> 0.2 rad/s), started from the two
    gaits' knots. ``lookup_s``: the best mean time of ``GaitLibrary.next_step`` (the next
    gait and transition for a command) over 200 random commands.
    """
    from spejbl_gait_planner.gait.stride import TurningCommand
    from spejbl_gait_planner.library.entries import library_setup, plan_gait, stride_of
    from spejbl_gait_planner.library.lookup import GaitLibrary
    from spejbl_gait_planner.library.runner import run_library
    from spejbl_gait_planner.library.spec import gait_name, load_library_spec
    from spejbl_gait_planner.solve.gait_transition_solver import solve_gait_transition

    spec = load_library_spec(BENCH_DIR.parent / "config" / "library.yaml")
    results: dict[str, Any] = {}
    commands = (TurningCommand(0.3, 0.0, 0.0), TurningCommand(0.3, 0.0, 0.2))
    with tempfile.TemporaryDirectory() as directory:
        if plan_library:
            started = time.perf_counter()
            run = run_library(spec, Path(directory), workers=2, progress=None)
            results["library_s"] = time.perf_counter() - started
            entries = run.entries
            results["library_feasible"] = sum(e.row["status"] == "feasible" for e in entries)
            results["library_entries"] = len(entries)
            results.update(measure_walker(Path(directory)))
            named = {e.row["name"]: e for e in entries}
            pair = [named[gait_name(c)] for c in commands]
        else:
            first = plan_gait(spec, commands[0])
            pair = [first, plan_gait(spec, commands[1], first)]
            entries = pair
    robot, options = library_setup(spec)
    strides = [stride_of(spec, entry)[0] for entry in pair]
    times = []
    for _ in range(5):
        started = time.perf_counter()
        solve_gait_transition(robot, options, strides[0], strides[1], commands)
        times.append(time.perf_counter() - started)
    results["transition_plan_s"] = statistics.median(times)
    library = GaitLibrary(entries)
    generator = np.random.default_rng(3)
    asked = generator.uniform([0.0, -0.15, -0.8], [0.8, 0.15, 0.8], size=(200, 3))
    current = library.names[0]
    results["lookup_s"] = best_time(
        lambda: [library.next_step(current, tuple(c)) for c in asked], 1) / len(asked)
    return results


#: Target of issue 23 item 5 (the walker's decision at a half-step boundary).
TARGETS.update({"walker_decision_p99_ms": ("<=", 5.0)})


def measure_walker(directory: Path) -> dict[str, Any]:
    """Return the walker figures of a 2-minute scripted walk on the library ``directory``."""
    from spejbl_gait_planner.walker.benchmark import benchmark_walker
    from walker_latency import measure_walker_latency

    return {**benchmark_walker(directory, duration=120.0), **measure_walker_latency(directory)}


def library_lines(results: dict[str, Any]) -> str:
    """Format the library figures (issue 22 item 5) with their targets."""
    lines = []
    for key, unit, scale in (("library_s", "s", 1.0), ("transition_plan_s", "s", 1.0),
                             ("lookup_s", "us", 1e6), ("walker_decision_p99_ms", "ms", 1.0),
                             ("walker_command_to_window_s", "s", 1.0),
                             ("walker_command_to_motion_s", "s", 1.0)):
        if key in results:
            target = f", target {_target(key, results)}" if key in TARGETS else ""
            lines.append(f"{key}: {results[key] * scale:.3f} {unit}{target}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="plan solves (median)")
    parser.add_argument("--no-sweep", action="store_true", help="skip the velocity sweep")
    parser.add_argument("--no-memory", action="store_true", help="skip the CLI memory run")
    parser.add_argument("--no-speed-range", action="store_true",
                        help="skip the free-Ts sweep for the highest feasible speed")
    parser.add_argument("--no-library", action="store_true",
                        help="skip planning the default library (library_s, ~15 min)")
    parser.add_argument("--walker-library", type=Path, default=None,
                        help="time the walker on this library (default: the one planned)")
    parser.add_argument("--out", type=Path, default=BENCH_DIR / "results.json")
    args = parser.parse_args(argv)

    results: dict[str, Any] = {"load_average_at_start": os.getloadavg()}
    if not args.no_memory:  # first: RUSAGE_CHILDREN is a maximum over every child so far
        results.update(measure_plan_memory())
    robot = build_robot_model(load_robot_config())
    options = load_gait_options()
    results["gradient"] = options.solver.gradient
    problem = build_problem(robot, options)
    results.update(measure_eval_ratio(robot, problem))
    results.update(measure_evaluation_parts(robot, problem))
    results.update(measure_gradients(robot, problem))
    results.update(measure_plans(robot, options, args.repeats))
    if not args.no_sweep:
        results.update(measure_sweep(options))
    if not args.no_speed_range:
        results.update(measure_speed_range(options))
    results.update(measure_library(not args.no_library))
    if args.walker_library is not None:
        results.update(measure_walker(args.walker_library))
    results["machine"] = {
        "cores": os.cpu_count(), "load_average": os.getloadavg(),
        "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "pinocchio": pin.__version__,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    print(table(results))
    print(library_lines(results))
    args.out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    shown = args.out.relative_to(Path.cwd()) if args.out.is_relative_to(Path.cwd()) else args.out
    print(f"wrote {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
