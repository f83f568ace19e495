"""serve() decides, without ROS, what a request gets: plan, walk, simulation, publish, record.

The walk from rest to rest (the default) is built from a solved cyclic gait and synthetic
transitions (``walk_helpers``: kinematically exact bridges) handed in through a counting
:class:`TransitionCache`, except in the one slow test that plans and simulates a real walk.
"""

from __future__ import annotations

import threading
from typing import Any

from double_support_helpers import standing
from helpers import spejbl
import numpy as np
import pytest
from ros_helpers import guess_solution
from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import (CYCLIC, plan, PlanOutcome, PlanRequest,
                                          resolve_options, REST_TO_REST, VALIDATION_HALF_STEPS)
from spejbl_gait_planner.serving import CANCELLED_MESSAGE, serve, ServeSettings
from spejbl_gait_planner.walk.chain import sample_times, Walk
from spejbl_gait_planner.walk.plan_walk import STAND_S
from spejbl_gait_planner.walk.transition_cache import TransitionCache
from spejbl_gait_planner.walk.walk_points import repeated_walk, WalkPoints
from walk_helpers import cyclic, synthetic_walk, transitions

ROBOT = spejbl()
OPTIONS = load_gait_options()
SOLUTION = guess_solution(ROBOT, OPTIONS)


def _settings(**changes: Any) -> ServeSettings:
    values = dict(options=OPTIONS, options_error='', default_half_steps=2,
                  validate_in_simulation=False, record=True, trajectory_sample_rate=100.0,
                  playback_rate=50.0, default_walk=REST_TO_REST)
    values.update(changes)
    return ServeSettings(**values)


def _answering(success: bool, calls: list | None = None, solution: Any = None) -> Any:
    """Return a planner that answers with ``solution`` (the initial walk) as told.

    The outcome's options are the request's (``resolve_options``), as ``plan`` gives them.
    """
    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        if calls is not None:
            calls.append(request)
        message = 'verified feasible gait (stub)' if success else 'no verified feasible gait'
        return PlanOutcome(success, message, solution if solution is not None else SOLUTION,
                           resolve_options(request, defaults))
    return planner


class CountingTransitions:
    """Synthetic transition planners that count their calls (and may fail or cancel)."""

    def __init__(self, fail: bool = False, cancel: threading.Event | None = None) -> None:
        self.calls: list[str] = []
        self._fail, self._cancel = fail, cancel
        self.cache = TransitionCache(self._planner('initiation', 0),
                                     self._planner('termination', 1))

    def _planner(self, name: str, index: int) -> Any:
        def planner(robot: Any, options: Any, cycle: Any) -> Any:
            self.calls.append(name)
            if self._cancel is not None:
                self._cancel.set()  # the node starts shutting down meanwhile
            if self._fail:
                raise PlanningError(f"phase {name!r}: torque violated by 0.5")
            return transitions()[index]
        return planner


def _walk_request(counting: CountingTransitions, **fields: Any) -> Any:
    """Serve a request whose planner answers with the solved cycle (synthetic transitions)."""
    return serve(PlanRequest(**fields), _settings(), ROBOT,
                 planner=_answering(True, solution=cyclic()), transitions=counting.cache)


# -- cyclic walks ----------------------------------------------------------------------------


def test_free_velocity_with_a_target_is_refused_naming_both_fields() -> None:
    served = serve(PlanRequest(constrain_velocity=False, target_velocity=0.5), _settings(),
                   ROBOT, planner=plan)
    outcome = served.outcome
    assert not outcome.success and outcome.solution is None
    assert 'target_velocity' in outcome.message and 'constrain_velocity' in outcome.message
    assert '0.5' in outcome.message
    assert served.walk is None and not served.publish
    assert served.record  # refused requests are recorded too
    constrained = serve(PlanRequest(constrain_velocity=True, target_velocity=0.5,
                                    max_iterations=1), _settings(), ROBOT, planner=plan)
    assert 'must be 0 when constrain_velocity' not in constrained.outcome.message


def test_a_cyclic_success_is_published_and_recorded_with_its_walks() -> None:
    served = serve(PlanRequest(publish=True, record=True, half_steps=2, walk=CYCLIC),
                   _settings(), ROBOT, planner=_answering(True))
    assert served.outcome.success and served.publish and served.record
    assert served.half_steps == 2 and isinstance(served.walk, Walk)
    samples = len(sample_times(SOLUTION.half_step.duration, 100.0))
    assert served.walk.times.size == 1 + 2 * (samples - 1)
    assert served.recorded_walk is not served.walk  # another rate: 50 Hz
    slow = len(sample_times(SOLUTION.half_step.duration, 50.0))
    assert served.recorded_walk.times.size == 1 + 2 * (slow - 1)
    # a loop goes on with the next two half steps, from where the walk ended
    following = served.following(served.recorded_walk)
    assert following.half_step_index[0] == 2
    np.testing.assert_allclose(following.pelvis[0], served.recorded_walk.pelvis[-1], atol=1e-12)
    same_rate = serve(PlanRequest(walk=CYCLIC), _settings(playback_rate=100.0), ROBOT,
                      planner=_answering(True))
    assert same_rate.recorded_walk is same_rate.walk
    assert same_rate.half_steps == 2  # the settings' default_half_steps


def test_what_a_failure_and_the_settings_allow() -> None:
    failed = serve(PlanRequest(publish=True, record=True), _settings(), ROBOT,
                   planner=_answering(False))
    assert not failed.publish and failed.record
    # recorded for review: the cyclic walk of the solution (no transitions of a failed gait)
    assert isinstance(failed.walk, Walk) and failed.walk.half_steps == 2
    unrecorded = serve(PlanRequest(publish=True, record=True), _settings(record=False),
                       ROBOT, planner=_answering(False))
    assert not unrecorded.record and unrecorded.walk is None  # nobody uses it
    quiet = serve(PlanRequest(publish=False, record=False, walk=CYCLIC), _settings(), ROBOT,
                  planner=_answering(True))
    assert quiet.outcome.success and not quiet.publish and not quiet.record
    broken = serve(PlanRequest(record=True), _settings(options=None, options_error='bad mu'),
                   ROBOT, planner=_answering(True))
    assert broken.outcome.message == 'invalid node parameters: bad mu' and broken.record


def test_the_settings_turn_the_simulation_on_and_serve_runs_it() -> None:
    calls: list = []
    lines: list = []
    served = serve(PlanRequest(walk=CYCLIC), _settings(validate_in_simulation=True), ROBOT,
                   planner=_answering(True, calls), log=lines.append)
    assert served.request.validate_in_simulation
    assert not calls[0].validate_in_simulation  # the planner solves; serve simulates
    assert served.outcome.simulation is not None
    assert served.outcome.simulation.half_steps == VALIDATION_HALF_STEPS
    assert served.outcome.message.startswith('verified feasible gait (stub); ')
    assert served.outcome.simulation.message in served.outcome.message
    assert len(lines) == 1 and 'simulation' in lines[0]


@pytest.mark.parametrize('stage', ['solve', 'transitions', 'simulation', 'walk simulation'])
def test_a_set_cancel_event_stops_the_solve_the_transitions_and_the_simulation(
        stage: str) -> None:
    """A shutdown during any stage answers the request as cancelled and keeps nothing.

    'simulation' walks the cyclic gait, 'walk simulation' the walk from rest (synthetic
    transitions).
    """
    cancel = threading.Event()
    steps: list = []
    counting = CountingTransitions(cancel=cancel if stage == 'transitions' else None)

    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        if stage == 'solve':
            cancel.set()
            progress(type('P', (), {'iteration': 1})())
            raise AssertionError('the progress callback must have raised')
        return PlanOutcome(True, 'verified feasible gait (stub)', cyclic(), defaults)

    def log(line: str) -> None:  # the simulation starts: the node begins shutting down
        steps.append(line)
        cancel.set()

    served = serve(PlanRequest(record=True, publish=True, validate_in_simulation=True,
                               walk=CYCLIC if stage == 'simulation' else ''),
                   _settings(), ROBOT, planner=planner, transitions=counting.cache,
                   cancel=cancel, log=log)
    assert served.cancelled == stage.removeprefix('walk ')
    assert served.outcome.message == CANCELLED_MESSAGE and not served.outcome.success
    assert served.outcome.solution is None and served.outcome.simulation is None
    assert not served.publish and not served.record and served.walk is None
    assert len(steps) == stage.endswith('simulation')
    planned = {'transitions': ['initiation'], 'walk simulation': ['initiation', 'termination']}
    assert counting.calls == planned.get(stage, [])
    assert counting.cache.planned == (stage == 'walk simulation')  # a cancelled one is not kept


# -- walks from rest to rest ----------------------------------------------------------------


def test_a_request_with_every_field_zero_gets_the_walk_from_rest_to_rest() -> None:
    counting = CountingTransitions()
    served = _walk_request(counting, publish=True)
    assert served.outcome.success and served.publish, served.outcome.message
    assert served.half_steps == 2  # the shortest walk from rest to rest
    assert 'walk from rest to rest: 2 half steps' in served.outcome.message
    walk, reference = served.walk, synthetic_walk(2)
    assert isinstance(walk, WalkPoints) and walk.half_steps == 2
    # the first point is the standing pose at rest: zero velocity and acceleration
    np.testing.assert_allclose(walk.position[0], standing().q, atol=1e-9)
    assert np.abs(walk.velocity[0]).max() == 0.0 and np.abs(walk.acceleration[0]).max() == 0.0
    # the last point: standing (the standing pose is its own mirror image) at rest
    np.testing.assert_allclose(walk.position[-1], standing().q, atol=1e-9)
    assert np.abs(walk.velocity[-1]).max() == 0.0
    assert walk.times[0] == 0.0 and walk.duration == pytest.approx(reference.duration)
    assert np.all(np.diff(walk.times) > 0.0)  # one point per impact instant
    assert walk.stance[0] == walk.stance[-1] == 'both' and walk.phase[0] == 'standing'
    # 100 Hz: every point on the 10 ms grid but the phase ends off it
    on_grid = np.isclose(walk.times * 100.0, np.round(walk.times * 100.0), atol=1e-6)
    assert on_grid.mean() > 0.95 and walk.times[-1] == pytest.approx(reference.duration)
    assert walk.times[1] == pytest.approx(0.01) and STAND_S in np.round(walk.times, 9)
    # both feet carry the robot's weight standing; the stance foot alone in single support
    weight = ROBOT.weight
    assert walk.right_wrench[0, 2] + walk.left_wrench[0, 2] == pytest.approx(weight, rel=1e-6)
    single = [i for i, s in enumerate(walk.stance) if s == 'r']
    assert single and np.abs(walk.left_wrench[single]).max() == 0.0
    assert served.recorded_walk.times.size < walk.times.size  # 50 Hz
    assert served.following is repeated_walk
    assert [p.name for p in walk.phases] == [
        'standing', 'weight_shift', 'initiation', 'termination', 'settle', 'standing']
    assert counting.calls == ['initiation', 'termination']


def test_the_transitions_of_one_gait_are_planned_once() -> None:
    counting = CountingTransitions()
    first = _walk_request(counting, half_steps=3)
    second = _walk_request(counting, half_steps=4)  # the same gait, a longer walk
    assert first.outcome.success and second.outcome.success
    assert counting.calls == ['initiation', 'termination'] and counting.cache.planned == 1
    assert first.outcome.message.endswith('(initiation and termination planned)')
    assert second.outcome.message.endswith('(initiation and termination reused)')
    assert second.walk.half_steps == 4 and second.walk.duration > first.walk.duration
    other = serve(PlanRequest(friction_coefficient=0.6), _settings(), ROBOT,
                  planner=_answering(True, solution=cyclic()), transitions=counting.cache)
    assert other.outcome.success  # other options: another gait, planned again
    assert counting.calls == ['initiation', 'termination'] * 2 and counting.cache.planned == 2


def test_too_few_half_steps_from_rest_are_refused_before_planning() -> None:
    calls: list = []
    for request, settings, named in (
            (PlanRequest(half_steps=1), _settings(), "request field 'half_steps'"),
            (PlanRequest(), _settings(default_half_steps=1), 'default_half_steps = 1'),
            (PlanRequest(walk='sideways'), _settings(), "request field 'walk'")):
        served = serve(request, settings, ROBOT, planner=_answering(True, calls))
        message = served.outcome.message
        assert message.startswith('invalid request: ') and named in message, message
        assert not served.outcome.success and served.walk is None and served.half_steps == 0
    assert '[2, 100]' in serve(PlanRequest(half_steps=1), _settings(), ROBOT).outcome.message
    assert calls == []  # refused at once, nothing planned
    cyclic_one = serve(PlanRequest(half_steps=1, walk=CYCLIC), _settings(), ROBOT,
                       planner=_answering(True, calls))
    assert cyclic_one.outcome.success and cyclic_one.walk.half_steps == 1


def test_a_transition_that_cannot_be_planned_fails_the_walk_naming_the_phase() -> None:
    counting = CountingTransitions(fail=True)
    for _ in range(2):
        served = _walk_request(counting, publish=True, record=True)
        outcome = served.outcome
        assert not outcome.success and not served.publish and served.record
        assert "no walk from rest to rest: phase 'initiation': torque" in outcome.message
        assert isinstance(served.walk, Walk)  # the cyclic walk, recorded for review
    assert counting.calls == ['initiation'] and counting.cache.planned == 1  # kept


@pytest.mark.slow
def test_a_validated_walk_from_rest_is_simulated_whole_and_ends_standing() -> None:
    """The real planner and transitions: the nominal walk of 2 half steps walks in MuJoCo."""
    served = serve(PlanRequest(validate_in_simulation=True), _settings(), ROBOT,
                   transitions=TransitionCache())
    outcome = served.outcome
    assert outcome.success, outcome.message
    verdict = outcome.simulation
    assert verdict.walked and verdict.half_steps == 2
    assert 'walks 2 half steps from rest to rest in simulation and ends standing' in (
        outcome.message)
    metrics = verdict.metrics
    assert metrics['ended_standing'] and not metrics['fell']
    # the simulated robot walks the planned distance and stays on its course
    assert metrics['distance_m'] == pytest.approx(metrics['planned_distance_m'], rel=0.05)
    assert abs(metrics['heading_drift_deg']) < 2.0 and abs(metrics['lateral_drift_m']) < 0.01
    assert len(metrics['impact_times_s']) == 2  # the cycle's impact and the landing
    assert metrics['walk_duration_s'] == pytest.approx(served.walk.duration, abs=1e-9)
