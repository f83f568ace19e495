"""Serve one planning request, ROS-free: plan, check, build the walk, say what to do with it.

The ROS node (:mod:`spejbl_gait_planner.ros.node`) takes one snapshot of its parameters as
:class:`ServeSettings`, converts the request message to a
:class:`~spejbl_gait_planner.planning.PlanRequest`, calls :func:`serve`, and then only
converts, publishes and records what the returned :class:`ServedPlan` says.

A set ``cancel`` event stops the solve (at its next iteration) and the simulation check (at
its next time step): the request is then answered with :data:`CANCELLED_MESSAGE`, and nothing
is published or recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import threading
from typing import Callable

from spejbl_gait_planner.errors import Cancelled, RequestError
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.planning import (plan, PlanOutcome, PlanRequest, resolve_half_steps,
                                          simulate_outcome)
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import Progress
from spejbl_gait_planner.walk.chain import Walk, walk_samples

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
    """

    options: GaitOptions | None
    options_error: str
    default_half_steps: int
    validate_in_simulation: bool
    record: bool
    trajectory_sample_rate: float
    playback_rate: float


@dataclass
class ServedPlan:
    """A served request: the outcome, its walk, and what to do with them.

    Attributes:
        request: the request as served (``validate_in_simulation`` set by the settings).
        outcome: the planner's outcome, with the simulation verdict when one was asked for.
        half_steps: half steps of the walk; 0 without a solution.
        walk: the walk at the trajectory rate; None when nobody uses it.
        recorded_walk: the walk at the playback rate (``walk`` itself at equal rates).
        publish: latch the plan and play it back (a success whose request asks for it).
        record: record it (the request and the settings ask for it; not when cancelled).
        cancelled: '' or what the cancel event stopped ('solve' or 'simulation').
    """

    request: PlanRequest
    outcome: PlanOutcome
    half_steps: int = 0
    walk: Walk | None = None
    recorded_walk: Walk | None = None
    publish: bool = False
    record: bool = False
    cancelled: str = ''


def serve(request: PlanRequest, settings: ServeSettings, robot: RobotModel, *,
          planner: Planner = plan, cancel: threading.Event | None = None,
          progress: Callable[[Progress], None] | None = None,
          log: Callable[[str], None] | None = None) -> ServedPlan:
    """Serve one request (never raises for bad input; a planner's own error propagates).

    Args:
        request: the request as received (0 = default in every numeric field).
        settings: the snapshot to serve it with.
        robot: the robot to plan for.
        planner: solves the request (without the simulation check, which this function
            adds when asked for).
        cancel: when set, the solve and the simulation stop and the request is cancelled.
        progress: called at every solver iteration (after the cancel check).
        log: called with a line when the simulation check starts.
    """
    if settings.validate_in_simulation:
        request = replace(request, validate_in_simulation=True)
    served = ServedPlan(request, PlanOutcome(False, '', None, None))
    if settings.options is None:
        served.outcome = PlanOutcome(
            False, f'invalid node parameters: {settings.options_error}', None, None)
        served.record = request.record and settings.record
        return served

    def on_progress(state: Progress) -> None:
        if cancel is not None and cancel.is_set():
            raise Cancelled('solve cancelled')
        if progress is not None:
            progress(state)

    stage = 'solve'
    try:
        outcome = planner(robot, replace(request, validate_in_simulation=False),
                          settings.options, progress=on_progress)
        if request.validate_in_simulation and outcome.success:
            stage = 'simulation'
            if log is not None:
                log(f'plan_gait: walking the gait in simulation ({outcome.message})')
            outcome = simulate_outcome(outcome, cancel=cancel)
    except Cancelled:
        served.outcome = PlanOutcome(False, CANCELLED_MESSAGE, None, settings.options)
        served.cancelled = stage
        return served
    served.outcome = outcome
    served.record = request.record and settings.record
    if outcome.solution is None:
        return served
    try:
        served.half_steps = resolve_half_steps(request, settings.default_half_steps)
    except RequestError as error:
        served.outcome = PlanOutcome(False, f'invalid request: {error}', None, None)
        return served
    if outcome.success or served.record:  # someone will use the walk
        served.walk = walk_samples(outcome.solution, served.half_steps,
                                   settings.trajectory_sample_rate)
        served.recorded_walk = served.walk
        if settings.playback_rate != settings.trajectory_sample_rate:
            served.recorded_walk = walk_samples(outcome.solution, served.half_steps,
                                                settings.playback_rate)
    served.publish = bool(outcome.success and request.publish)
    return served
