"""Design studies: the study file model, its validation and the robot variants it defines.

A study file (YAML, see ``config/studies/paper_gap.yaml``) names the robot and gait files it
starts from, the parameters to vary (by their path into those files), the design that turns
the parameters' levels into variants (full grid, one-at-a-time around the nominal values or a
seeded Latin hypercube), the prescribed speeds and step durations, and the solver budget of
each plan. :func:`load_study` validates all of it, and every variant as a robot file and gait
file are validated, so a bad path or a value that makes an invalid robot raises
:class:`~spejbl_gait_planner.errors.ConfigError` naming the path before any plan runs.

Paths: keys separated by dots, list items by ``[i]``; ``*`` (a key) or ``[*]`` (an index)
stands for every entry, e.g. ``segments.pelvis.com[2]``, ``foot.length``,
``joints.*.velocity_limit``, ``segments.foot.inertia[*]``. Robot paths go into the robot
file, gait paths into the gait options (``constraints.cop_margin``). A ``base`` section sets
values for every variant (the nominal included) before the parameters are varied.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import hashlib
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.options import (gait_options_from_mapping, gait_options_to_mapping,
                                         GaitOptions, load_gait_options)
from spejbl_gait_planner.ranges import check_number, RANGES
from spejbl_gait_planner.robot.config import (check_keys, require_mapping,
                                              robot_config_from_mapping)
from spejbl_gait_planner.resources import config_file, load_yaml_file
from spejbl_gait_planner.studies.paths import resolve_path
from spejbl_gait_planner.studies.variants import (design_variants, invalid_file_reason,
                                                  StudyParameter, TARGETS, Variant)

DESIGNS = ("grid", "one_at_a_time", "latin_hypercube")


@dataclass(frozen=True)
class SolverBudget:
    """Limits of every plan of a study: iterations, so that the results do not depend on time.

    Attributes:
        max_iterations: SQP iterations of one solve (a warm-started solve of a prescribed
            speed stops at ``sweep.POINT_MAX_ITERATIONS`` when that is fewer).
        point_iteration_budget: SQP iterations of one prescribed speed, continuation
            included (``sweep.solve_point``).
        max_solve_time: wall-clock limit of one solve [s], only a safety net: a row that
            ends on it has ``status`` ``time_limit`` (its result depends on the machine).
    """

    max_iterations: int = 400
    point_iteration_budget: int = 1000
    max_solve_time: float = 600.0


#: Keys of older study files, refused with what replaces them.
RETIRED_SOLVER_KEYS = {
    "point_time_budget": "replaced by 'point_iteration_budget' (SQP iterations of one "
                         "prescribed speed, continuation included): a wall-clock budget "
                         "made the rows depend on the machine's load",
}


@dataclass(frozen=True)
class Study:
    """A validated study.

    Attributes:
        name: study name.
        design: one of ``DESIGNS``.
        parameters: the varied quantities.
        speeds: prescribed average velocities [m/s] (may be empty: free optimum only).
        step_durations: fixed Ts values [s], each solved (None with bounds).
        step_duration_bounds: (low, high) of Ts as a variable [s], or None.
        budget: solver limits.
        variants: every variant, nominal first where the design has it.
        fingerprint: hash of everything that determines the results (resume check).
    """

    name: str
    design: str
    parameters: tuple[StudyParameter, ...]
    speeds: tuple[float, ...]
    step_durations: tuple[float, ...] | None
    step_duration_bounds: tuple[float, float] | None
    budget: SolverBudget
    variants: tuple[Variant, ...] = field(repr=False)
    fingerprint: str = ""


def _numbers(value: Any, key: str, quantity: str = "level", size: int | None = None
             ) -> tuple[float, ...]:
    """Check a non-empty list of numbers, each in the range of ``quantity`` (RANGES)."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(key, value, "must be a non-empty list of numbers")
    if size is not None and len(value) != size:
        raise ConfigError(key, value, f"must be a list of {size} numbers")
    return tuple(check_number(v, f"{key}[{i}]", quantity) for i, v in enumerate(value))


def _check_keys(mapping: Mapping[str, Any], key: str, allowed: Sequence[str]) -> None:
    check_keys(mapping, key, (), tuple(allowed))


def _parameter(entry: Any, key: str, bases: Mapping[str, Any], design: str) -> StudyParameter:
    entry = require_mapping(entry, key)
    _check_keys(entry, key, ("robot", "gait", "label", "values", "scale", "range",
                             "scale_range"))
    targets = [t for t in TARGETS if t in entry]
    if len(targets) != 1:
        raise ConfigError(key, dict(entry), "give exactly one of 'robot: PATH' or 'gait: PATH'")
    target = targets[0]
    raw = entry[target]
    paths = tuple(raw) if isinstance(raw, list) else (raw,)
    if not paths:
        raise ConfigError(f"{key}.{target}", raw, "must be a path or a list of paths")
    nominal = None
    for index, path in enumerate(paths):
        where = f"{key}.{target}" + (f"[{index}]" if isinstance(raw, list) else "")
        scalars = resolve_path(bases[target], path, where)
        if nominal is None:
            parent, last, _ = scalars[0]
            nominal = float(parent[last])
    label = entry.get("label", paths[0])
    if not isinstance(label, str) or not label:
        raise ConfigError(f"{key}.label", label, "must be a non-empty string")
    kinds = [k for k in ("values", "scale", "range", "scale_range") if k in entry]
    allowed = ("range", "scale_range") if design == "latin_hypercube" else ("values", "scale")
    if len(kinds) != 1 or kinds[0] not in allowed:
        raise ConfigError(key, dict(entry), f"the {design} design needs exactly one of "
                                            f"{list(allowed)}")
    kind = kinds[0]
    numbers = _numbers(entry[kind], f"{key}.{kind}",
                       "scale" if kind.startswith("scale") else "level",
                       size=2 if kind.endswith("range") else None)
    bounds = None
    if kind.endswith("range"):
        if not numbers[0] < numbers[1]:
            raise ConfigError(f"{key}.{kind}", entry[kind], "must be [low, high], low < high")
        bounds = (numbers[0], numbers[1])
    return StudyParameter(label=label, target=target, paths=paths,
                          values=numbers if kind == "values" else None,
                          scale=numbers if kind == "scale" else None,
                          bounds=bounds, relative=kind.startswith("scale"), nominal=nominal)


def _base_file(value: Any, key: str, directory: Path, default: str) -> Path:
    if value is None:
        return config_file(default)
    if not isinstance(value, str) or not value:
        raise ConfigError(key, value, "must be a file name")
    candidate = Path(value)
    if not candidate.is_absolute():
        relative = directory / candidate
        candidate = relative if relative.exists() else Path(value)
    if not candidate.exists():
        try:
            candidate = config_file(value)
        except FileNotFoundError:
            raise ConfigError(key, value, "no such file (looked beside the study file, in "
                                          "the working directory and in config/)") from None
    return candidate


def _step_durations(value: Any) -> tuple[tuple[float, ...] | None, tuple[float, float] | None]:
    """Return the fixed Ts values, or the bounds of Ts as a variable (``{bounds: [lo, hi]}``)."""
    if isinstance(value, Mapping):
        _check_keys(value, "step_durations", ("bounds",))
        low, high = _numbers(value.get("bounds"), "step_durations.bounds", "step_duration",
                             size=2)
        try:
            GaitOptions().with_step_duration_bounds((low, high))
        except ConfigError as error:
            raise ConfigError("step_durations.bounds", value["bounds"],
                              "must be [low, high] with low < high, both "
                              f"{RANGES['step_duration'].interval()}") from error
        return None, (low, high)
    return _numbers(value, "step_durations", "step_duration"), None


def _solver_budget(section: Any) -> SolverBudget:
    section = require_mapping(section, "solver")
    for key, reason in RETIRED_SOLVER_KEYS.items():
        if key in section:
            raise ConfigError(f"solver.{key}", section[key], reason)
    _check_keys(section, "solver", tuple(SolverBudget.__dataclass_fields__))
    budget = SolverBudget(**section)
    for key in ("max_iterations", "point_iteration_budget"):
        check_number(getattr(budget, key), f"solver.{key}", "max_iterations")
    check_number(budget.max_solve_time, "solver.max_solve_time", "max_solve_time")
    return budget


def _apply_base(section: Any, bases: dict[str, Any]) -> dict[str, Any]:
    """Set the study's fixed changes (``base: {robot: {PATH: value}, gait: {...}}``)."""
    section = require_mapping(section, "base")
    _check_keys(section, "base", TARGETS)
    for target in TARGETS:
        changes = require_mapping(section.get(target, {}), f"base.{target}")
        written: dict[str, tuple[str, float]] = {}
        for path, value in changes.items():
            key = f"base.{target}.{path}"
            number = check_number(value, key, "level")
            for parent, last, where in resolve_path(bases[target], path, key):
                parent[last] = number
                written[where] = (key, number)
        try:
            (robot_config_from_mapping if target == "robot" else gait_options_from_mapping)(
                bases[target])
        except ConfigError as error:
            key, value = written.get(error.key, (f"base.{target}", dict(changes)))
            raise ConfigError(key, value, invalid_file_reason(target, error, value)) from error
    return bases


def study_from_mapping(data: Any, directory: Path = Path(".")) -> Study:
    """Validate a parsed study mapping and build every variant (see the module docstring).

    Args:
        data: the parsed YAML.
        directory: folder of the study file (relative robot/gait files are looked up there).
    """
    root = require_mapping(data, "<root>")
    _check_keys(root, "", ("name", "robot_file", "gait_file", "design", "samples", "seed",
                           "base", "parameters", "speeds", "step_durations", "solver"))
    name = root.get("name", "study")
    if not isinstance(name, str) or not name:
        raise ConfigError("name", name, "must be a non-empty string")
    design = root.get("design", "one_at_a_time")
    if design not in DESIGNS:
        raise ConfigError("design", design, f"must be one of {list(DESIGNS)}")
    robot_path = _base_file(root.get("robot_file"), "robot_file", directory, "spejbl.yaml")
    robot_base = load_yaml_file(robot_path)
    robot_config_from_mapping(robot_base)
    gait_path = _base_file(root.get("gait_file"), "gait_file", directory, "gait.yaml")
    gait_base = gait_options_to_mapping(load_gait_options(gait_path))
    bases = _apply_base(root.get("base", {}), {"robot": robot_base, "gait": gait_base})
    entries = root.get("parameters")
    if not isinstance(entries, list) or not entries:
        raise ConfigError("parameters", entries, "must be a non-empty list")
    parameters = tuple(_parameter(entry, f"parameters[{i}]", bases, design)
                       for i, entry in enumerate(entries))
    labels = [p.label for p in parameters]
    duplicate = next((label for label in labels if labels.count(label) > 1), None)
    if duplicate is not None:
        raise ConfigError("parameters", duplicate, "two parameters share this label")
    samples = int(check_number(root.get("samples", 10), "samples", "samples"))
    seed = int(check_number(root.get("seed", 0), "seed", "seed"))
    speeds = (_numbers(root["speeds"], "speeds", "target_velocity") if root.get("speeds")
              else ())
    # default: the gait file's Ts, fixed, or bounded when it gives [min, max]
    default = gait_base["step_duration"]
    durations, duration_bounds = _step_durations(root.get(
        "step_durations", {"bounds": default} if isinstance(default, list) else [default]))
    budget = _solver_budget(root.get("solver", {}))
    variants = tuple(design_variants(design, parameters, samples, seed, bases))
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ConfigError("parameters", twice, "two variants have the same values")
    fingerprint = hashlib.sha256(json.dumps({
        "variants": [[v.name, v.robot, v.gait] for v in variants], "speeds": speeds,
        "durations": durations, "bounds": duration_bounds, "budget": asdict(budget)},
        sort_keys=True, default=str).encode()).hexdigest()[:16]
    return Study(name=name, design=design, parameters=parameters, speeds=speeds,
                 step_durations=durations, step_duration_bounds=duration_bounds,
                 budget=budget, variants=variants, fingerprint=fingerprint)


def load_study(path: str | Path) -> Study:
    """Load and validate a study file (robot and gait files relative to its folder)."""
    path = Path(path)
    return study_from_mapping(load_yaml_file(path), path.parent)
