"""Time the walker's decisions over a scripted walk in walker time (no ROS).

:func:`benchmark_walker` prepares a library (the startup cost), then drives a walk of
``duration`` walker seconds as a node would: every 1 / ``stream_rate`` s it takes the
script's command, advances the plan and builds a window. The script holds each feasible
gait's command (and one far outside the region: clamped) for :data:`HOLD_S` s in turn, then
stops. Reported: the decision times (choose the next gait and transition, place its
phases) p50 / p99 / max [ms], the window times p50 / p99 [ms] (phase points expanded on
first use), the startup [s]. Run: ``python -m spejbl_gait_planner.walker.benchmark DIR``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from spejbl_gait_planner.walker.commands import VelocityCommand
from spejbl_gait_planner.walker.walker import Walker, WalkState

#: How long [s] the script holds each command.
HOLD_S = 4.0


def script_commands(walker: Walker) -> list[VelocityCommand]:
    """Return the script's commands: every feasible gait's, then one outside the region."""
    commands = [VelocityCommand(*walker.prepared.commands[name])
                for name in sorted(walker.prepared.commands)]
    return commands + [VelocityCommand(5.0, 0.0, 3.0)]


def benchmark_walker(directory: str | Path, duration: float = 120.0,
                     stream_rate: float = 20.0, horizon: float = 1.0) -> dict[str, Any]:
    """Drive the scripted walk (module docstring) and return its figures."""
    started = time.perf_counter()
    walker = Walker.from_library(directory, horizon=horizon)
    startup = time.perf_counter() - started
    commands = script_commands(walker)
    step = 1.0 / stream_rate
    window_times, k = [], 0
    while True:
        now = k * step
        if now < duration:
            walker.set_command(commands[int(now // HOLD_S) % len(commands)], now)
        elif now - step < duration:
            walker.request_stop(now)
        began = time.perf_counter()
        walker.advance(now)
        walker.window(now)
        window_times.append(time.perf_counter() - began)
        if now >= duration and walker.status(now).state == WalkState.STANDING:
            break
        k += 1
    decisions = np.array(walker.decision_times) * 1e3
    windows = np.array(window_times) * 1e3
    return {"walker_startup_s": startup, "walker_decisions": int(decisions.size),
            "walker_decision_p50_ms": float(np.percentile(decisions, 50)),
            "walker_decision_p99_ms": float(np.percentile(decisions, 99)),
            "walker_decision_max_ms": float(decisions.max()),
            "walker_window_p50_ms": float(np.percentile(windows, 50)),
            "walker_window_p99_ms": float(np.percentile(windows, 99)),
            "walker_walk_s": float(now), "walker_phases": len(walker.phases)}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark on a library directory; print the figures as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("library", type=Path, help="the library directory")
    parser.add_argument("--duration", type=float, default=120.0, help="walk [s]")
    args = parser.parse_args(argv)
    results = benchmark_walker(args.library, args.duration)
    print(f"decision p50 {results['walker_decision_p50_ms']:.3f} ms, p99 "
          f"{results['walker_decision_p99_ms']:.3f} ms over {results['walker_decisions']} "
          f"decisions; startup {results['walker_startup_s']:.2f} s")
    print(json.dumps(results, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
