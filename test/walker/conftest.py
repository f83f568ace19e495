"""Shared walker fixtures: the test library and one scripted walk through it."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from spejbl_gait_planner.walker.commands import VelocityCommand
from spejbl_gait_planner.walker.walker import Walker
from walker_helpers import walker_library_dir

#: The acceptance script: (walker time [s], command or None = the command timeout's stop).
SCRIPT = ((0.0, VelocityCommand(0.3, 0.0, 0.0)), (3.0, VelocityCommand(0.3, 0.0, 0.3)),
          (6.0, VelocityCommand(0.5, 0.0, 0.0)), (8.5, None))
#: Stream rate [Hz] of the scripted walk.
RATE = 20.0


@dataclass
class Run:
    """A walker driven through a script: its windows and states at each tick."""

    walker: Walker
    ticks: list = field(default_factory=list)  # (now, window or None, status)


def drive(walker: Walker, script, until: float, start: float = 0.0) -> Run:
    """Run ``script`` (times from ``start``) at :data:`RATE` until ``until`` [s]; record."""
    run = Run(walker)
    step = round(1.0 / RATE, 12)
    k, pending = 0, list(script)
    while (now := start + k * step) < until:
        while pending and pending[0][0] <= now - start + 1e-9:
            _, command = pending.pop(0)
            if command is None:
                walker.request_stop(now)
            else:
                walker.set_command(command, now)
        walker.advance(now)
        run.ticks.append((now, walker.window(now), walker.status(now)))
        k += 1
    return run


@pytest.fixture(scope='session')
def library_dir():
    """Return the cached test library's directory (built on first use)."""
    return walker_library_dir()


@pytest.fixture(scope='session')
def prepared(scripted):
    """Return the scripted walker's prepared library (for fresh walkers: ``Walker(prepared)``)."""
    return scripted.walker.prepared


@pytest.fixture(scope='session')
def scripted(library_dir) -> Run:
    """Return the acceptance script's walk, from rest to rest (about 12 s walker time)."""
    return drive(Walker.from_library(library_dir), SCRIPT, 16.0)
