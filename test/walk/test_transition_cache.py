"""The transitions of one cyclic gait are planned once, and refused once, per gait."""

from __future__ import annotations

import threading
from dataclasses import replace

from helpers import spejbl
import pytest
from spejbl_gait_planner.errors import Cancelled, PlanningError
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.walk.transition_cache import gait_key, TransitionCache
from walk_helpers import cyclic


def _cache(calls: list, fail: bool = False, cancel: threading.Event | None = None):
    def planner(name: str):
        def plan(robot, options, cycle):
            calls.append((name, options.friction_coefficient))
            if cancel is not None:
                cancel.set()
            if fail:
                raise PlanningError(f"phase {name!r}: friction violated by 0.1")
            return f'{name} of {id(cycle)}'
        return plan
    return TransitionCache(planner('initiation'), planner('termination'))


def test_one_gait_is_planned_once() -> None:
    calls: list = []
    cache, robot, options = _cache(calls), spejbl(), load_gait_options()
    first = cache.transitions(robot, options, cyclic())
    second = cache.transitions(robot, options, cyclic())
    assert not first.reused and second.reused and cache.planned == 1
    assert (second.initiation, second.termination) == (first.initiation, first.termination)
    assert [name for name, _ in calls] == ['initiation', 'termination']
    # other options, or another gait (its variables), are another key: planned again
    other = options.with_overrides(friction_coefficient=0.6)
    assert not cache.transitions(robot, other, cyclic()).reused
    moved = replace(cyclic(), x=cyclic().x + 1e-12)
    assert gait_key(options, moved) != gait_key(options, cyclic())
    assert not cache.transitions(robot, options, moved).reused
    assert cache.planned == 3 and len(calls) == 6


def test_a_failure_is_kept_and_a_cancelled_planning_is_not() -> None:
    calls: list = []
    cache, robot, options = _cache(calls, fail=True), spejbl(), load_gait_options()
    for _ in range(2):
        with pytest.raises(PlanningError, match="phase 'initiation'"):
            cache.transitions(robot, options, cyclic())
    assert len(calls) == 1 and cache.planned == 1
    cancel = threading.Event()
    stopped = _cache(calls := [], cancel=cancel)
    with pytest.raises(Cancelled):
        stopped.transitions(robot, options, cyclic(), cancel)
    assert [name for name, _ in calls] == ['initiation'] and stopped.planned == 0
    assert not stopped.transitions(robot, options, cyclic()).reused  # no cancel: planned
