"""serve() decides, without ROS, what a request gets: plan, simulation, walk, publish, record."""

from __future__ import annotations

import threading
from typing import Any

import pytest
from ros_helpers import guess_solution
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import plan, PlanOutcome, PlanRequest, VALIDATION_HALF_STEPS
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.serving import CANCELLED_MESSAGE, serve, ServeSettings
from spejbl_gait_planner.walk.chain import sample_times

ROBOT = build_robot_model(load_robot_config())
OPTIONS = load_gait_options()
SOLUTION = guess_solution(ROBOT, OPTIONS)


def _settings(**changes: Any) -> ServeSettings:
    values = dict(options=OPTIONS, options_error='', default_half_steps=1,
                  validate_in_simulation=False, record=True, trajectory_sample_rate=100.0,
                  playback_rate=50.0)
    values.update(changes)
    return ServeSettings(**values)


def _answering(success: bool, calls: list | None = None) -> Any:
    """Return a planner that answers with the initial walk (as a success or a failure)."""
    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        if calls is not None:
            calls.append(request)
        message = 'verified feasible gait (stub)' if success else 'no verified feasible gait'
        return PlanOutcome(success, message, SOLUTION, defaults)
    return planner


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


def test_a_success_is_published_and_recorded_with_its_walks() -> None:
    served = serve(PlanRequest(publish=True, record=True, half_steps=2), _settings(), ROBOT,
                   planner=_answering(True))
    assert served.outcome.success and served.publish and served.record
    assert served.half_steps == 2
    samples = len(sample_times(SOLUTION.half_step.duration, 100.0))
    assert served.walk.times.size == 1 + 2 * (samples - 1)
    assert served.recorded_walk is not served.walk  # another rate: 50 Hz
    slow = len(sample_times(SOLUTION.half_step.duration, 50.0))
    assert served.recorded_walk.times.size == 1 + 2 * (slow - 1)
    same_rate = serve(PlanRequest(), _settings(playback_rate=100.0), ROBOT,
                      planner=_answering(True))
    assert same_rate.recorded_walk is same_rate.walk


def test_what_a_failure_and_the_settings_allow() -> None:
    failed = serve(PlanRequest(publish=True, record=True), _settings(), ROBOT,
                   planner=_answering(False))
    assert not failed.publish and failed.record and failed.walk is not None  # for review
    unrecorded = serve(PlanRequest(publish=True, record=True), _settings(record=False),
                       ROBOT, planner=_answering(False))
    assert not unrecorded.record and unrecorded.walk is None  # nobody uses it
    quiet = serve(PlanRequest(publish=False, record=False), _settings(), ROBOT,
                  planner=_answering(True))
    assert quiet.outcome.success and not quiet.publish and not quiet.record
    broken = serve(PlanRequest(record=True), _settings(options=None, options_error='bad mu'),
                   ROBOT, planner=_answering(True))
    assert broken.outcome.message == 'invalid node parameters: bad mu' and broken.record


def test_the_settings_turn_the_simulation_on_and_serve_runs_it() -> None:
    calls: list = []
    lines: list = []
    served = serve(PlanRequest(), _settings(validate_in_simulation=True), ROBOT,
                   planner=_answering(True, calls), log=lines.append)
    assert served.request.validate_in_simulation
    assert not calls[0].validate_in_simulation  # the planner solves; serve simulates
    assert served.outcome.simulation is not None
    assert served.outcome.simulation.half_steps == VALIDATION_HALF_STEPS
    assert served.outcome.message.startswith('verified feasible gait (stub); ')
    assert served.outcome.simulation.message in served.outcome.message
    assert len(lines) == 1 and 'simulation' in lines[0]


@pytest.mark.parametrize('stage', ['solve', 'simulation'])
def test_a_set_cancel_event_stops_the_solve_and_the_simulation(stage: str) -> None:
    cancel = threading.Event()
    steps: list = []

    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        if stage == 'solve':
            cancel.set()
            progress(type('P', (), {'iteration': 1})())
            raise AssertionError('the progress callback must have raised')
        return PlanOutcome(True, 'verified feasible gait (stub)', SOLUTION, defaults)

    def log(line: str) -> None:  # the simulation starts: the node begins shutting down
        steps.append(line)
        cancel.set()

    served = serve(PlanRequest(record=True, publish=True, validate_in_simulation=True),
                   _settings(), ROBOT, planner=planner, cancel=cancel, log=log)
    assert served.cancelled == stage
    assert served.outcome.message == CANCELLED_MESSAGE and not served.outcome.success
    assert served.outcome.solution is None and served.outcome.simulation is None
    assert not served.publish and not served.record and served.walk is None
    assert len(steps) == (stage == 'simulation')
