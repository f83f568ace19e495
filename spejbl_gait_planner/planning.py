"""One planning request, ROS-free: validate the request, solve, and report the outcome.

The CLI and the ROS node both go through :func:`plan`, so they accept and reject the same
requests with the same messages and produce the same solutions. A request also names its walk
(:data:`WALKS`): :func:`resolve_walk` and :func:`resolve_half_steps` say which and how long;
:func:`validate_walk_in_simulation` checks a planned walk from rest to rest in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
from typing import Any, Callable

from spejbl_gait_planner.errors import GaitPlannerError, PlanningError, RequestError
from spejbl_gait_planner.ranges import check_number, Range, RANGES
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.solver import GaitSolution, Progress, solve
from spejbl_gait_planner.walk.plan_walk import MIN_HALF_STEPS, PlannedWalk


#: The numeric request fields and their quantities in :data:`~spejbl_gait_planner.ranges.RANGES`
#: (the one table of ranges; the node's parameter descriptors take theirs from it too).
REQUEST_QUANTITIES: dict[str, str] = {
    "step_duration": "step_duration", "step_duration_min": "step_duration",
    "step_duration_max": "step_duration", "target_velocity": "target_velocity",
    "friction_coefficient": "friction_coefficient", "max_iterations": "max_iterations",
    "max_solve_time": "request_solve_time", "half_steps": "half_steps"}


def request_range(name: str) -> Range:
    """Return the range of a numeric request field (besides 0, the default)."""
    return RANGES[REQUEST_QUANTITIES[name]]


@dataclass(frozen=True)
class PlanRequest:
    """The fields of a GaitRequest (0 = default), in SI units.

    ``step_duration_min`` and ``step_duration_max`` (both > 0) make Ts a variable in
    [min, max] (``step_duration``, when given, is then its initial value); a
    ``step_duration`` alone fixes Ts. ``validate_in_simulation`` walks a verified gait
    :data:`VALIDATION_HALF_STEPS` half steps in the physics simulation before it is
    accepted. ``half_steps`` is the length of the walk made of the plan (0 = the caller's
    default) and ``walk`` its kind (:data:`WALKS`; '' = the caller's default); neither
    changes the plan of the cyclic half step.
    """

    step_duration: float = 0.0
    step_duration_min: float = 0.0
    step_duration_max: float = 0.0
    constrain_velocity: bool = False
    target_velocity: float = 0.0
    friction_coefficient: float = 0.0
    max_iterations: int = 0
    max_solve_time: float = 0.0
    publish: bool = True
    record: bool = True
    half_steps: int = 0
    validate_in_simulation: bool = False
    walk: str = ""


#: The walks a request can ask for: from the standing pose at rest to the standing pose at
#: rest (the initiation and termination half steps around the cyclic ones), or the bare
#: cyclic half steps (from the cycle's post-impact state, at full speed at both ends).
REST_TO_REST, CYCLIC = "rest_to_rest", "cyclic"
WALKS = (REST_TO_REST, CYCLIC)
#: The fewest single-support half steps of each walk (from rest to rest: the initiation and
#: the termination).
FEWEST_HALF_STEPS = {REST_TO_REST: MIN_HALF_STEPS, CYCLIC: 1}


#: Half steps a verified gait is walked in the physics simulation when a request asks for it.
VALIDATION_HALF_STEPS = 6


@dataclass(frozen=True)
class SimulationVerdict:
    """A plan walked in the physics simulation (``simulation.py``, MuJoCo).

    Attributes:
        walked: it walked all ``half_steps`` without falling.
        half_steps: half steps simulated.
        message: one line saying what happened, with the figures that matter.
        metrics: the simulation's figures of merit (``SimulationResult.metrics``, SI units).
    """

    walked: bool
    half_steps: int
    message: str
    metrics: dict


@dataclass
class PlanOutcome:
    """Result of a request: a solution (possibly infeasible) or an error message.

    Attributes:
        success: a verified feasible gait was found.
        message: what happened, naming the offending field or constraints on failure.
        solution: the solution when the solver ran to an end, else None.
        options: the options the request resolved to (None for a rejected request).
        simulation: the simulation verdict when the request asked for one and the gait was
            verified feasible; a gait that falls there is not a success.
    """

    success: bool
    message: str
    solution: GaitSolution | None
    options: GaitOptions | None
    simulation: SimulationVerdict | None = None


def validate_in_simulation(solution: GaitSolution, half_steps: int = VALIDATION_HALF_STEPS,
                           settings: object | None = None,
                           cancel: threading.Event | None = None) -> SimulationVerdict:
    """Walk a solution ``half_steps`` half steps in MuJoCo (feedforward torques + joint PD).

    Args:
        solution: the verified solution.
        half_steps: half steps to walk, >= 1.
        settings: ``simulation.SimulationSettings`` (default: its documented defaults).
        cancel: checked at every simulation step; when set, :class:`Cancelled` is raised.
    """
    # MuJoCo is loaded only when asked for
    from spejbl_gait_planner.simulation.run import simulate_solution

    result = simulate_solution(solution, half_steps, settings, cancel=cancel)
    metrics = result.metrics
    if result.walked:
        message = (f"walks {half_steps} half steps in simulation: "
                   f"{metrics['distance_m']:.3f} m (planned "
                   f"{metrics['planned_distance_m']:.3f} m), impact peak "
                   f"{metrics['max_impact_peak_body_weights']:.1f} x body weight")
    else:
        message = (f"falls in simulation at {metrics['fell_at_s']:.2f} s, after "
                   f"{metrics['half_steps_completed']} of {half_steps} half steps")
    return SimulationVerdict(bool(result.walked), int(half_steps), message, dict(metrics))


def check_field(name: str, value: float) -> float | None:
    """Check one numeric request field against its range (:func:`request_range`).

    Returns:
        The value (an int for integer fields), or None for 0 (the default).

    Raises:
        RequestError: naming the field, the rule and the value.
    """
    number = check_number(value, name, REQUEST_QUANTITIES[name], error=RequestError,
                          zero_is_default=True)
    return None if number == 0 else number


def check_walk(value: Any) -> str:
    """Return ``value`` when it is '' or one of :data:`WALKS` (the request field ``walk``).

    Raises:
        RequestError: any other value, naming the field ``walk``.
    """
    if not isinstance(value, str) or value not in ("",) + WALKS:
        raise RequestError("walk", value, "must be '' (the default walk), "
                           + " or ".join(repr(walk) for walk in WALKS))
    return value


def resolve_walk(request: PlanRequest, default: str) -> str:
    """Return the request's walk (one of :data:`WALKS`), ``default`` when it is ''.

    Raises:
        RequestError: ``walk`` (or ``default``) is not a walk.
    """
    walk = check_walk(request.walk) or default
    if walk not in WALKS:
        raise RequestError("walk", request.walk, f"'' means the default walk {default!r}, "
                           "which is not " + " or ".join(repr(w) for w in WALKS))
    return walk


def resolve_half_steps(request: PlanRequest, default: int, walk: str = CYCLIC) -> int:
    """Return the request's number of half steps, ``default`` when it is 0.

    A walk from rest to rest needs at least :data:`FEWEST_HALF_STEPS` half steps (its
    initiation and termination); the range's upper end is that of ``RANGES``.

    Raises:
        RequestError: the field (or ``default``) is out of range, or too few for ``walk``.
    """
    fewest = FEWEST_HALF_STEPS[walk]
    high = int(request_range("half_steps").high)
    why = (f"a cyclic walk needs [{fewest}, {high}] half steps" if walk == CYCLIC else
           f"a walk from rest to rest needs [{fewest}, {high}] half steps (its initiation and "
           "termination count)")
    half_steps = check_field("half_steps", request.half_steps)
    if half_steps is not None and half_steps < fewest:
        raise RequestError("half_steps", request.half_steps, f"too few: {why}")
    if half_steps is None:
        half_steps = check_field("half_steps", default)
        if half_steps is None:
            raise RequestError("half_steps", default, "the default must not be 0")
        if half_steps < fewest:
            raise RequestError("half_steps", request.half_steps,
                               f"0 means default_half_steps = {default}, too few: {why}; "
                               "set half_steps or default_half_steps")
    return int(half_steps)


def _duration_bounds(request: PlanRequest) -> tuple[float, float] | None:
    """Return the requested Ts bounds [s], or None (Ts fixed or the configured bounds)."""
    lower = check_field("step_duration_min", request.step_duration_min)
    upper = check_field("step_duration_max", request.step_duration_max)
    if lower is None and upper is None:
        return None
    if lower is None or upper is None:
        missing = "step_duration_min" if lower is None else "step_duration_max"
        raise RequestError(missing, 0.0, "must be given with the other Ts bound (both > 0)")
    if not lower < upper:
        raise RequestError("step_duration_max", request.step_duration_max,
                           f"must be > step_duration_min = {lower:g}")
    return lower, upper


def resolve_options(request: PlanRequest, defaults: GaitOptions) -> GaitOptions:
    """Combine a request with the default options (after checking every field).

    Raises:
        RequestError: naming the first invalid field.
    """
    duration = check_field("step_duration", request.step_duration)
    friction = check_field("friction_coefficient", request.friction_coefficient)
    target = None
    if request.constrain_velocity:
        target = check_field("target_velocity", request.target_velocity)
        if target is None:
            raise RequestError("target_velocity", request.target_velocity,
                               "must be > 0 when constrain_velocity is true")
    elif check_field("target_velocity", request.target_velocity) is not None:
        raise RequestError("target_velocity", request.target_velocity,
                           "must be 0 when constrain_velocity is false (the velocity is "
                           "then free); set constrain_velocity true to prescribe it")
    iterations = check_field("max_iterations", request.max_iterations)
    solve_time = check_field("max_solve_time", request.max_solve_time)
    check_field("half_steps", request.half_steps)
    check_walk(request.walk)
    bounds = _duration_bounds(request)
    options = defaults.with_overrides(
        step_duration=duration if duration is not None else defaults.step_duration,
        step_duration_bounds=(None if duration is not None or bounds is not None
                              else defaults.step_duration_bounds),
        target_velocity=target,
        friction_coefficient=(friction if friction is not None
                              else defaults.friction_coefficient))
    if bounds is not None:
        if duration is not None and not bounds[0] <= duration <= bounds[1]:
            raise RequestError("step_duration", request.step_duration,
                               f"must lie in [step_duration_min, step_duration_max] = "
                               f"[{bounds[0]:g}, {bounds[1]:g}] when both are given")
        options = options.with_step_duration_bounds(bounds)
    return options.with_solver(
        max_iterations=int(iterations) if iterations is not None
        else defaults.solver.max_iterations,
        max_solve_time=solve_time if solve_time is not None else defaults.solver.max_solve_time)


def validate_walk_in_simulation(walk: PlannedWalk, settings: object | None = None,
                                cancel: threading.Event | None = None) -> SimulationVerdict:
    """Simulate a planned walk from rest in MuJoCo from its first row, then hold its last one.

    As ``spejbl-gait simulate DIR`` does with a walk directory
    (:func:`~spejbl_gait_planner.simulation.walk_file.simulate_walk_table`, a 1 s hold): the
    walk passes when the robot ends standing (it did not fall, both soles loaded, the pelvis
    still). ``metrics`` is the simulation's report (drifts, slip, impact peaks, torso
    attitude; SI units, ``*_deg`` in degrees, ``*_mm`` in millimetres).

    Raises:
        Cancelled: ``cancel`` was set during the simulation.
    """
    # MuJoCo is loaded only when asked for
    from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
    from spejbl_gait_planner.simulation.walk_file import simulate_walk_table

    robot = walk.cyclic.robot
    report = simulate_walk_table(robot, walk.table, robot_to_urdf(robot), settings,
                                 cancel=cancel).report
    peak = max(report.impact_peak_body_weights, default=0.0)
    if report.ended_standing:
        message = (f"walks {walk.half_steps} half steps from rest to rest in simulation and "
                   f"ends standing: {report.distance_m:.3f} m (planned "
                   f"{report.planned_distance_m:.3f} m), heading drift "
                   f"{report.heading_drift_deg:+.2f} deg, lateral drift "
                   f"{1e3 * report.lateral_drift_m:+.1f} mm, slip "
                   f"{report.max_walk_slip_mm:.2f} mm, impact peak {peak:.1f} x body weight, "
                   f"torso roll {report.max_torso_roll_deg:.1f} deg, pitch "
                   f"{report.max_torso_pitch_deg:.1f} deg")
    elif report.fell:
        message = (f"falls in simulation at {report.fell_at_s:.2f} s of the "
                   f"{report.walk_duration_s:.2f} s walk from rest to rest")
    else:
        message = (f"does not end standing in simulation: pelvis speed "
                   f"{report.final_max_pelvis_speed_m_s:.3f} m/s, sole loads "
                   + ", ".join(f"{f:.2f}" for f in report.final_normal_force_body_weights)
                   + " x body weight at the end")
    return SimulationVerdict(bool(report.ended_standing), int(walk.half_steps), message,
                             report.to_dict())


def simulate_outcome(outcome: PlanOutcome, cancel: threading.Event | None = None,
                     walk: PlannedWalk | None = None) -> PlanOutcome:
    """Return a successful outcome checked in the simulation (a fall is not a success).

    Args:
        outcome: a success of :func:`plan` (its solution verified feasible).
        cancel: checked at every simulation step.
        walk: the planned walk from rest to rest to simulate whole
            (:func:`validate_walk_in_simulation`); None: the cyclic gait is walked
            :data:`VALIDATION_HALF_STEPS` half steps (:func:`validate_in_simulation`).

    Raises:
        Cancelled: ``cancel`` was set during the simulation.
    """
    try:
        verdict = (validate_in_simulation(outcome.solution, cancel=cancel) if walk is None
                   else validate_walk_in_simulation(walk, cancel=cancel))
    except GaitPlannerError as error:
        return PlanOutcome(False, f"{outcome.message}; simulation failed: {error}",
                           outcome.solution, outcome.options)
    return PlanOutcome(verdict.walked, f"{outcome.message}; {verdict.message}",
                       outcome.solution, outcome.options, simulation=verdict)


def plan(robot: RobotModel, request: PlanRequest, defaults: GaitOptions,
         progress: Callable[[Progress], None] | None = None) -> PlanOutcome:
    """Validate and run one request; never raises for bad input or an infeasible target."""
    try:
        options = resolve_options(request, defaults)
    except GaitPlannerError as error:
        return PlanOutcome(False, f"invalid request: {error}", None, None)
    try:
        solution = solve(robot, options, progress=progress, raise_on_failure=False)
    except PlanningError as error:
        return PlanOutcome(False, f"planning failed: {error}", None, options)
    except GaitPlannerError as error:
        return PlanOutcome(False, f"planning failed: {error}", None, options)
    if solution.success:
        step = solution.half_step
        message = (f"verified feasible gait: step {step.step_length:.4f} m, "
                   f"{step.velocity:.4f} m/s, J = {solution.report.cost:.4g}, "
                   f"{solution.iterations} iterations in {solution.solve_time:.2f} s")
        outcome = PlanOutcome(True, message, solution, options)
        return simulate_outcome(outcome) if request.validate_in_simulation else outcome
    violations = solution.report.violations
    shown = violations[:5] + [item for item in violations[5:] if item[0] == "target_velocity"]
    details = ", ".join(f"{name} by {amount:.3g}" for name, amount in shown)
    message = f"no verified feasible gait ({solution.solver_message})"
    if details:
        message += f"; most violated constraints (scaled): {details}"
    if solution.report.cyclic_residual > 1e-8:
        message += f"; cyclic residual {solution.report.cyclic_residual:.2e}"
    return PlanOutcome(False, message, solution, options)
