"""Options of the gait optimisation, loaded from ``config/gait.yaml`` and validated."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.ranges import check_number, RANGES
from spejbl_gait_planner.resources import config_file, load_yaml_file

DEFAULT_GAIT_CONFIG_NAME = "gait.yaml"
GRADIENT_MODES = ("exact", "finite-difference")
#: Optimisers: our SQP with DAQP (module ``sqp``) and scipy's SLSQP (the reference).
SOLVER_METHODS = ("sqp", "slsqp")
#: Start (and reset) of the SQP's BFGS estimate: the cost's Gauss-Newton Hessian, or I.
HESSIAN_STARTS = ("gauss-newton", "identity")


@dataclass(frozen=True)
class ConstraintOptions:
    """Margins and geometric bounds of the constraints (see config/gait.yaml) [SI]."""

    cop_margin: float = 0.005
    clearance_height: float = 0.010
    double_support_foot_gap: float = 0.060
    swing_foot_gap: float = 0.060
    leg_gap: float = 0.050
    max_hip_ankle_distance: float = 0.232
    min_normal_force: float = 0.5
    min_normal_impulse: float = 0.0
    min_forward_step: float = 0.02
    lift_off_velocity: float = 0.0
    # Hardware constraints (module hardware_constraints); None switches a family off.
    max_landing_angular_velocity: float | None = None   # [rad/s]
    max_landing_speed: float | None = None              # [m/s]
    max_torso_roll: float | None = None                 # [rad]
    max_torso_pitch: float | None = None                # [rad]
    max_post_impact_joint_speed: float | None = None    # [rad/s]


#: Options of the hardware families: None (off) or a number > 0; roll and pitch go together.
HARDWARE_CONSTRAINT_OPTIONS = ("max_landing_angular_velocity", "max_landing_speed",
                               "max_torso_roll", "max_torso_pitch",
                               "max_post_impact_joint_speed")


@dataclass(frozen=True)
class SolverOptions:
    """Optimiser settings: method (SOLVER_METHODS), limits, gradient mode, tolerances.

    ``tolerance`` 0 switches the convergence test off: the solve spends its whole budget
    and ends only on ``max_iterations`` or ``max_solve_time`` (our SQP also retries, from a
    reset Hessian, where it would give up; SLSQP still ends where its line search fails).
    It is meant for fixed-budget runs, e.g. checking that a limit binds.
    """

    method: str = "sqp"
    max_iterations: int = 400
    tolerance: float = 1e-8
    max_solve_time: float = 120.0
    gradient: str = "exact"
    feasibility_tolerance: float = 1e-6
    hessian: str = "gauss-newton"


@dataclass(frozen=True)
class InitialGuessOptions:
    """Shape of the deterministic initial walk [m, rad]."""

    step_length: float = 0.16
    pelvis_height: float = 0.215
    foot_lift: float = 0.035
    pelvis_pitch: float = 0.05
    pelvis_sway: float = 0.5


@dataclass(frozen=True)
class GaitOptions:
    """Everything the planner needs besides the robot.

    Attributes:
        step_duration: Ts [s]; with ``step_duration_bounds`` the initial Ts of the solve.
        step_duration_bounds: (lower, upper) Ts [s] when Ts is an optimisation variable
            (the 44th), or None for a fixed Ts. In YAML, ``step_duration: [0.3, 0.8]``.
        grid_intervals: intervals of the optimiser's time grid per half step.
        verification_rate: sampling rate of the dense verification [Hz].
        target_velocity: prescribed average velocity [m/s] or None (free).
        friction_coefficient: mu override, or None to use the robot's value.
    """

    step_duration: float = 0.58
    step_duration_bounds: tuple[float, float] | None = None
    grid_intervals: int = 40
    verification_rate: float = 1000.0
    target_velocity: float | None = None
    friction_coefficient: float | None = None
    constraints: ConstraintOptions = field(default_factory=ConstraintOptions)
    solver: SolverOptions = field(default_factory=SolverOptions)
    initial_guess: InitialGuessOptions = field(default_factory=InitialGuessOptions)

    def with_overrides(self, **changes: Any) -> "GaitOptions":
        """Copy with top-level fields replaced (validated)."""
        updated = replace(self, **changes)
        validate_gait_options(updated)
        return updated

    @property
    def free_step_duration(self) -> bool:
        """Tell whether Ts is an optimisation variable (bounds given)."""
        return self.step_duration_bounds is not None

    def with_step_duration_bounds(self, bounds: tuple[float, float] | None) -> "GaitOptions":
        """Copy with Ts free in ``bounds`` [s] (None: fixed); Ts starts clipped into them."""
        if bounds is None:
            return self.with_overrides(step_duration_bounds=None)
        bounds = _duration_bounds(bounds, "step_duration")
        start = min(max(self.step_duration, bounds[0]), bounds[1])
        return self.with_overrides(step_duration=start, step_duration_bounds=bounds)

    def with_solver(self, **changes: Any) -> "GaitOptions":
        """Copy with solver fields replaced (validated)."""
        updated = replace(self, solver=replace(self.solver, **changes))
        validate_gait_options(updated)
        return updated


def _duration_bounds(value: Any, key: str) -> tuple[float, float]:
    """Validate a (lower, upper) pair of step durations [s]."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(key, value, "must be a number or a pair [lower, upper] of numbers "
                                      f"{RANGES['step_duration'].interval()}")
    lower, upper = (check_number(v, f"{key}[{i}]", "step_duration") for i, v in enumerate(value))
    if not lower < upper:
        raise ConfigError(f"{key}[1]", value[1], f"must be greater than lower = {lower:g}")
    return lower, upper


def validate_gait_options(options: GaitOptions) -> None:
    """Raise ConfigError naming the first invalid option (ranges: :data:`RANGES`)."""
    check_number(options.step_duration, "step_duration", "step_duration")
    if options.step_duration_bounds is not None:
        lower, upper = _duration_bounds(options.step_duration_bounds, "step_duration")
        if not lower <= options.step_duration <= upper:
            raise ConfigError("step_duration", options.step_duration,
                              f"the initial Ts must lie in the bounds [{lower:g}, {upper:g}]")
    check_number(options.grid_intervals, "grid_intervals", "grid_intervals")
    check_number(options.verification_rate, "verification_rate", "verification_rate")
    for name in ("target_velocity", "friction_coefficient"):
        if getattr(options, name) is not None:
            check_number(getattr(options, name), name, name)
    for name in ConstraintOptions.__dataclass_fields__:
        value = getattr(options.constraints, name)
        if name not in HARDWARE_CONSTRAINT_OPTIONS:
            check_number(value, f"constraints.{name}", "margin")
        elif value is not None:
            check_number(value, f"constraints.{name}", "hardware_bound")
    roll, pitch = options.constraints.max_torso_roll, options.constraints.max_torso_pitch
    if (roll is None) != (pitch is None):
        raise ConfigError("constraints.max_torso_roll" if roll is None
                          else "constraints.max_torso_pitch", None,
                          "set both max_torso_roll and max_torso_pitch, or neither")
    solver = options.solver
    if solver.method not in SOLVER_METHODS:
        raise ConfigError("solver.method", solver.method, f"must be one of {SOLVER_METHODS}")
    for name, quantity in (("max_iterations", "max_iterations"),
                           ("tolerance", "convergence_tolerance"),
                           ("max_solve_time", "max_solve_time"),
                           ("feasibility_tolerance", "tolerance")):
        check_number(getattr(solver, name), f"solver.{name}", quantity)
    if solver.hessian not in HESSIAN_STARTS:
        raise ConfigError("solver.hessian", solver.hessian, f"must be one of {HESSIAN_STARTS}")
    if solver.gradient not in GRADIENT_MODES:
        raise ConfigError("solver.gradient", solver.gradient, f"must be one of {GRADIENT_MODES}")
    for name in InitialGuessOptions.__dataclass_fields__:
        check_number(getattr(options.initial_guess, name), f"initial_guess.{name}",
                     "guess_shape")


def _section(data: Mapping[str, Any], key: str, cls: type) -> Any:
    section = data.get(key, {})
    if not isinstance(section, Mapping):
        raise ConfigError(key, section, "must be a mapping")
    known = cls.__dataclass_fields__
    for name in section:
        if name not in known:
            raise ConfigError(f"{key}.{name}", section[name],
                              f"unknown key; expected one of {sorted(known)}")
    return cls(**section)


def gait_options_from_mapping(data: Any) -> GaitOptions:
    """Validate a parsed gait YAML mapping and build :class:`GaitOptions`."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError("<root>", data, "must be a mapping")
    top = {"step_duration", "grid_intervals", "verification_rate", "target_velocity",
           "friction_coefficient", "constraints", "solver", "initial_guess"}
    for name in data:
        if name not in top:
            raise ConfigError(str(name), data[name], f"unknown key; expected one of {sorted(top)}")
    simple = {k: data[k] for k in top - {"constraints", "solver", "initial_guess"} if k in data}
    if isinstance(simple.get("step_duration"), (list, tuple)):
        bounds = _duration_bounds(simple["step_duration"], "step_duration")
        simple["step_duration_bounds"] = bounds
        simple["step_duration"] = min(max(GaitOptions.step_duration, bounds[0]), bounds[1])
    options = GaitOptions(**simple, constraints=_section(data, "constraints", ConstraintOptions),
                          solver=_section(data, "solver", SolverOptions),
                          initial_guess=_section(data, "initial_guess", InitialGuessOptions))
    validate_gait_options(options)
    return options


def gait_options_to_mapping(options: GaitOptions) -> dict[str, Any]:
    """Return the gait-file mapping that :func:`gait_options_from_mapping` reads back.

    A bounded Ts is written as ``step_duration: [min, max]`` (its initial value is not kept).
    """
    data = asdict(options)
    bounds = data.pop("step_duration_bounds")
    if bounds is not None:
        data["step_duration"] = list(bounds)
    return data


def load_gait_options(path: str | Path | None = None) -> GaitOptions:
    """Load gait options (default: the packaged config/gait.yaml)."""
    source = path if path is not None else config_file(DEFAULT_GAIT_CONFIG_NAME)
    return gait_options_from_mapping(load_yaml_file(source))
