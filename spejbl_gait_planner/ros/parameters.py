"""The parameters of the ``gait_planner`` node: declarations, checks and one snapshot.

The defaults of the request fields (``default_step_duration``, ``max_iterations``, ...) take
their ranges from :data:`spejbl_gait_planner.ranges.RANGES` (through
:func:`~spejbl_gait_planner.planning.request_range`), the table the request validation uses,
and are merged with the gait config by the same
:func:`~spejbl_gait_planner.planning.resolve_options` that merges a request.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from spejbl_gait_planner.errors import GaitPlannerError, RequestError
from spejbl_gait_planner.options import GaitOptions, GRADIENT_MODES
from spejbl_gait_planner.planning import (check_field, FEWEST_HALF_STEPS, PlanRequest,
                                          request_range, resolve_options, REST_TO_REST, WALKS)
from spejbl_gait_planner.walk.chain import MAX_SAMPLE_RATE
from spejbl_gait_planner.ros.messages import MessageSettings
from spejbl_gait_planner.serving import ServeSettings

DEFAULT_BAG_DIRECTORY = '~/.ros/spejbl_gait_planner/bags'


@dataclass(frozen=True)
class ParameterSpec:
    """A declared parameter: default, description, range, mutability, request field."""

    default: Any
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = False
    constraints: str = ''
    field: str = ''  # the request field whose range (request_range) the value follows


def _request_default(field: str, description: str, allow_zero: bool = True,
                     default: float | int | None = None) -> ParameterSpec:
    """Return the parameter of a request field's default (its range: request_range).

    Without ``allow_zero`` its default is ``default`` (None: the range's low end).
    """
    bounds = request_range(field)
    if not allow_zero:
        low = int(bounds.low) if bounds.integer else bounds.low
        return ParameterSpec(low if default is None else default, description, bounds.low,
                             bounds.high, field=field, constraints=bounds.interval())
    zero = 0 if bounds.integer else 0.0
    return ParameterSpec(zero, description, zero, bounds.high, field=field,
                         constraints=bounds.describe(zero_is_default=True))


def parameter_specs() -> dict[str, ParameterSpec]:
    """Return the node's parameters (name -> spec); config/planner.yaml lists the same."""
    spec = ParameterSpec
    return {
        'robot_config': spec('', "robot description YAML; '' = the packaged SPEJBL "
                                 '(config/spejbl.yaml)', read_only=True),
        'gait_config': spec('', "gait options YAML; '' = the packaged config/gait.yaml",
                            read_only=True),
        'default_step_duration': _request_default(
            'step_duration', 'Ts [s] of requests with step_duration 0; 0 = the gait config'),
        'friction_coefficient': _request_default(
            'friction_coefficient', "mu [1] of requests with friction_coefficient 0; 0 = the "
                                    "robot config's"),
        'max_iterations': _request_default(
            'max_iterations', 'SQP iteration limit of requests with max_iterations 0; 0 = '
                              'the gait config'),
        'max_solve_time': _request_default(
            'max_solve_time', 'wall-clock limit [s] of requests with max_solve_time 0; 0 = '
                              'the gait config'),
        'gradient': spec('', "derivatives of the SQP: exact | finite-difference; '' = the "
                             'gait config value',
                         constraints="'', 'exact' or 'finite-difference'"),
        'default_walk': spec(REST_TO_REST, "walk of requests with walk '': rest_to_rest "
                                           '(from the standing pose at rest to it) or cyclic '
                                           '(the bare cyclic half steps)',
                             constraints=' or '.join(repr(walk) for walk in WALKS)),
        'default_half_steps': _request_default(
            'half_steps', 'half steps of the walk of requests with half_steps 0 (from rest '
                          f'to rest at least {FEWEST_HALF_STEPS[REST_TO_REST]}: the '
                          'initiation and the termination count)',
            allow_zero=False, default=FEWEST_HALF_STEPS[REST_TO_REST]),
        'validate_in_simulation': spec(False, 'walk every verified gait in the physics '
                                              'simulation before it is published (as the '
                                              'request flag does)'),
        'trajectory_effort': spec(False, 'fill the effort fields of ~/joint_trajectory (for '
                                         'effort-commanded joints only)'),
        'trajectory_plan_stamp': spec(False, 'stamp ~/joint_trajectory with the plan time '
                                             '(false: 0, "start now")'),
        'bag_directory': spec(DEFAULT_BAG_DIRECTORY, 'directory of the recorded bags (~ is '
                                                     'expanded; created when needed)'),
        'record': spec(True, 'record plans whose request asks for it (false: never record)'),
        'stance_frame_id': spec('r_sole', 'frame of the trajectory, ground reaction and '
                                          'metrics (the first stance sole)'),
        'odom_frame_id': spec('odom', 'fixed frame of the playback pelvis pose'),
        'base_frame_id': spec('pelvis', 'child frame of the playback pelvis pose (URDF root '
                                        'link)'),
        'trajectory_sample_rate': spec(100.0, 'sampling rate of the trajectory and the '
                                              'ground reaction [Hz]', 1.0, MAX_SAMPLE_RATE),
        'playback': spec(False, 'play published walks back on /joint_states and the pelvis '
                                'pose topic (creates those publishers and ~/replay)',
                         read_only=True),
        'playback_loop': spec(False, 'repeat the last published walk until the next plan '
                                     '(set true: also restarts a walk that has ended)'),
        'playback_rate': spec(100.0, 'rate of the playback and of the recorded joint states '
                                     '[Hz]', 1.0, 1000.0, read_only=True),
    }


def descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
    """Return the descriptor of a parameter (description, range, read-only flag)."""
    descriptor = ParameterDescriptor(name=name, description=spec.description,
                                     read_only=spec.read_only,
                                     additional_constraints=spec.constraints)
    if isinstance(spec.default, bool) or spec.low is None:
        return descriptor
    if isinstance(spec.default, int):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low),
                                                 to_value=int(spec.high), step=1)]
    else:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def validate_parameter(name: str, value: Any) -> str | None:
    """Check one parameter value beyond its descriptor's range; the reason if invalid."""
    spec = parameter_specs().get(name)
    if spec is not None and spec.field:
        try:
            if check_field(spec.field, value) is None and spec.low != 0:
                return f'{name} must be {spec.constraints}, got {value!r}'
        except RequestError as error:
            return f'{name} must be {spec.constraints}, got {value!r} ({error.reason})'
    if name == 'default_walk' and value not in WALKS:
        return f"default_walk must be {' or '.join(repr(w) for w in WALKS)}, got {value!r}"
    if name == 'gradient' and value not in ('',) + GRADIENT_MODES:
        return f"gradient must be '', {' or '.join(repr(m) for m in GRADIENT_MODES)}, " \
               f'got {value!r}'
    if name in ('stance_frame_id', 'odom_frame_id', 'base_frame_id', 'bag_directory') and (
            not isinstance(value, str) or not value.strip()):
        return f'{name} must be a non-empty string, got {value!r}'
    if name == 'bag_directory' and '\0' in value:
        return f'{name} must not contain NUL characters, got {value!r}'
    if isinstance(value, float) and not math.isfinite(value):
        return f'{name} must be finite, got {value!r}'
    return None


@dataclass(frozen=True)
class Settings:
    """One snapshot of the node's parameters, taken when a request is served.

    Attributes:
        serve: what :func:`~spejbl_gait_planner.serving.serve` needs of it.
        bag_directory: where the bags go (the parameter's text).
        messages: frames and trajectory options of the messages.
    """

    serve: ServeSettings
    bag_directory: str
    messages: MessageSettings


def settings_from_values(values: dict[str, Any], gait_options: GaitOptions) -> Settings:
    """Make the snapshot of one set of parameter values (name -> value, all parameters)."""
    defaults = PlanRequest(step_duration=values['default_step_duration'],
                           friction_coefficient=values['friction_coefficient'],
                           max_iterations=values['max_iterations'],
                           max_solve_time=values['max_solve_time'])
    options, error = None, ''
    try:
        options = resolve_options(defaults, gait_options)
        if values['gradient']:
            options = options.with_solver(gradient=values['gradient'])
    except GaitPlannerError as failure:
        options, error = None, str(failure)
    return Settings(
        serve=ServeSettings(
            options=options, options_error=error,
            default_half_steps=int(values['default_half_steps']),
            validate_in_simulation=bool(values['validate_in_simulation']),
            record=bool(values['record']),
            trajectory_sample_rate=float(values['trajectory_sample_rate']),
            playback_rate=float(values['playback_rate']),
            default_walk=values['default_walk']),
        bag_directory=values['bag_directory'],
        messages=MessageSettings(
            stance_frame_id=values['stance_frame_id'],
            odom_frame_id=values['odom_frame_id'], base_frame_id=values['base_frame_id'],
            trajectory_effort=bool(values['trajectory_effort']),
            trajectory_plan_stamp=bool(values['trajectory_plan_stamp'])))
