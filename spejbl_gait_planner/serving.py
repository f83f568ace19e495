"""Serve one planning request, ROS-free: plan, check, build the walk, say what to do with it.

The ROS node (:mod:`spejbl_gait_planner.ros.node`) takes one snapshot of its parameters as
:class:`ServeSettings`, converts the request message to a
:class:`~spejbl_gait_planner.planning.PlanRequest`, calls :func:`serve`, and then only
converts, publishes and records what the returned :class:`ServedPlan` says.

The walk (:data:`~spejbl_gait_planner.planning.WALKS`; the settings' ``default_walk`` for a
request's ''): the cyclic half step is planned, and from rest to rest its initiation and
termination are taken from a :class:`~spejbl_gait_planner.walk.transition_cache.TransitionCache`
(planned once per cyclic gait), the whole walk is chained
(:func:`~spejbl_gait_planner.walk.plan_walk.assemble_walk`) and taken at the trajectory and
playback rates (:func:`~spejbl_gait_planner.walk.walk_points.walk_points`); a cyclic walk is
the half step chained with itself (:func:`~spejbl_gait_planner.walk.chain.walk_samples`). A
plan that fails is recorded (when asked) with the cyclic walk of its solution, for review.

A set ``cancel`` event stops the solve (at its next iteration), the transitions (before each
is planned) and the simulation check (at its next time step): the request is then answered
with :data:`CANCELLED_MESSAGE`, and nothing is published or recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial
import threading
from typing import Any, Callable

from spejbl_gait_planner.errors import Cancelled, GaitPlannerError, RequestError
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.planning import (plan, PlanOutcome, PlanRequest, resolve_half_steps,
                                          resolve_walk, REST_TO_REST, simulate_outcome)
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import Progress
from spejbl_gait_planner.walk.chain import next_walk, Walk, walk_samples
from spejbl_gait_planner.walk.plan_walk import assemble_walk, PlannedWalk
from spejbl_gait_planner.walk.transition_cache import TransitionCache
from spejbl_gait_planner.walk.walk_points import repeated_walk, walk_points, WalkPoints

CANCELLED_MESSAGE = 'cancelled: the node is shutting down'

Planner = Callable[..., PlanOutcome]
"""``planner(robot, request, defaults, progress=...) -> PlanOutcome`` (like ``plan``)."""


@dataclass(frozen=True)
class ServeSettings:
    """What a request is served with (one snapshot of the node's parameters).

    Attributes:
        options: the request defaults (gait config + parameters), or None when invalid.
        options_error: why ``options`` is None.
        default_half_steps: half steps of the walk of a request with ``half_steps`` 0.
        validate_in_simulation: check every verified gait in the simulation (as the
            request flag does).
        record: recording allowed (a request still has to ask for it).
        trajectory_sample_rate: sampling rate of the trajectory [Hz].
        playback_rate: sampling rate of the recorded (played back) walk [Hz].
        default_walk: the walk of a request with ``walk`` '' (``rest_to_rest`` or
            ``cyclic``).
    """

    options: GaitOptions | None
    options_error: str
    default_half_steps: int
    validate_in_simulation: bool
    record: bool
    trajectory_sample_rate: float
    playback_rate: float
    default_walk: str = REST_TO_REST


@dataclass
class ServedPlan:
    """A served request: the outcome, its walk, and what to do with them.

    Attributes:
        request: the request as served (``validate_in_simulation`` set by the settings).
        outcome: the planner's outcome, with the simulation verdict when one was asked for
            (a walk from rest to rest: also with its transitions).
        half_steps: half steps of the walk; 0 for a refused request.
        walk: the walk at the trajectory rate (a :class:`WalkPoints` from rest to rest, a
            :class:`Walk` of cyclic half steps); None when nobody uses it.
        recorded_walk: the walk at the playback rate (``walk`` itself at equal rates).
        following: ``following(recorded_walk)`` is the walk a looping playback plays next
            (where the walk ended: the next half steps, or the walk again from the standing
            pose where it stopped); None without a walk.
        publish: latch the plan and play it back (a success whose request asks for it).
        record: record it (the request and the settings ask for it; not when cancelled).
        cancelled: '' or what the cancel event stopped ('solve' or 'simulation').
    """

    request: PlanRequest
    outcome: PlanOutcome
    half_steps: int = 0
    walk: Walk | WalkPoints | None = None
    recorded_walk: Walk | WalkPoints | None = None
    following: Callable[[Any], Any] | None = None
    publish: bool = False
    record: bool = False
    cancelled: str = ''


def serve(request: PlanRequest, settings: ServeSettings, robot: RobotModel, *,
          planner: Planner = plan, transitions: TransitionCache | None = None,
          cancel: threading.Event | None = None,
          progress: Callable[[Progress], None] | None = None,
          log: Callable[[str], None] | None = None) -> ServedPlan:
    """Serve one request (never raises for bad input; a planner's own error propagates).

    Args:
        request: the request as received (0 = default in every numeric field).
        settings: the snapshot to serve it with.
        robot: the robot to plan for.
        planner: solves the request (without the simulation check, which this function
            adds when asked for).
        transitions: the transitions of walks from rest to rest (default: a new cache, so
            nothing is reused).
        cancel: when set, the solve, the transitions and the simulation stop and the
            request is cancelled.
        progress: called at every solver iteration (after the cancel check).
        log: called with a line when the simulation check starts.
    """
    if settings.validate_in_simulation:
        request = replace(request, validate_in_simulation=True)
    served = ServedPlan(request, PlanOutcome(False, '', None, None),
                        record=request.record and settings.record)
    if settings.options is None:
        served.outcome = PlanOutcome(
            False, f'invalid node parameters: {settings.options_error}', None, None)
        return served
    try:
        walk = resolve_walk(request, settings.default_walk)
        half_steps = resolve_half_steps(request, settings.default_half_steps, walk)
    except RequestError as error:
        served.outcome = PlanOutcome(False, f'invalid request: {error}', None, None)
        return served

    def on_progress(state: Progress) -> None:
        if cancel is not None and cancel.is_set():
            raise Cancelled('solve cancelled')
        if progress is not None:
            progress(state)

    stage, planned = 'solve', None
    try:
        outcome = planner(robot, replace(request, validate_in_simulation=False),
                          settings.options, progress=on_progress)
        if walk == REST_TO_REST and outcome.success:
            stage = 'transitions'
            outcome, planned = walk_from_rest(
                robot, outcome, half_steps,
                transitions if transitions is not None else TransitionCache(), cancel)
        if request.validate_in_simulation and outcome.success:
            stage = 'simulation'
            if log is not None:
                log(f'plan_gait: walking the gait in simulation ({outcome.message})')
            outcome = simulate_outcome(outcome, cancel=cancel, walk=planned)
    except Cancelled:
        served.outcome = PlanOutcome(False, CANCELLED_MESSAGE, None, settings.options)
        served.cancelled, served.record = stage, False
        return served
    served.outcome, served.half_steps = outcome, half_steps
    if outcome.solution is not None and (outcome.success or served.record):
        _sample(served, planned, settings)  # someone will use the walk
    served.publish = bool(outcome.success and request.publish)
    return served


def walk_from_rest(robot: RobotModel, outcome: PlanOutcome, half_steps: int,
                   transitions: TransitionCache, cancel: threading.Event | None = None
                   ) -> tuple[PlanOutcome, PlannedWalk | None]:
    """Chain a verified cyclic gait with its transitions into a walk from rest to rest.

    Returns:
        The outcome (a failure naming the phase and the constraint when a transition cannot
        be planned or the phases do not meet) and the walk (None on failure).

    Raises:
        Cancelled: ``cancel`` was set.
    """
    solution, options = outcome.solution, outcome.options
    try:
        found = transitions.transitions(robot, options, solution, cancel)
        if cancel is not None and cancel.is_set():
            raise Cancelled('walk building cancelled')
        walk = assemble_walk(robot, options, solution, found.initiation, found.termination,
                             half_steps)
    except GaitPlannerError as error:
        return PlanOutcome(False, f'{outcome.message}; no walk from rest to rest: {error}',
                           solution, options), None
    reused = 'reused' if found.reused else 'planned'
    message = (f'{outcome.message}; walk from rest to rest: {half_steps} half steps, '
               f'{walk.distance:.3f} m in {walk.duration:.2f} s (initiation and termination '
               f'{reused})')
    return PlanOutcome(True, message, solution, options), walk


def _sample(served: ServedPlan, planned: PlannedWalk | None, settings: ServeSettings) -> None:
    """Set the served plan's walk at the trajectory and playback rates and its follower."""
    rates = (settings.trajectory_sample_rate, settings.playback_rate)
    solution = served.outcome.solution
    if planned is not None:
        walks = [walk_points(planned, rate) for rate in dict.fromkeys(rates)]
        served.following = repeated_walk
    else:  # a cyclic walk, or the review walk of a failed plan
        walks = [walk_samples(solution, served.half_steps, rate)
                 for rate in dict.fromkeys(rates)]
        served.following = partial(next_walk, solution, rate=rates[1])
    served.walk, served.recorded_walk = walks[0], walks[-1]
