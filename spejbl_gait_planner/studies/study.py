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

import copy
from dataclasses import asdict, dataclass, field
import hashlib
import itertools
import json
import math
from pathlib import Path
import re
from typing import Any, Iterator, Mapping, Sequence

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.options import (gait_options_from_mapping, gait_options_to_mapping,
                                         GaitOptions, load_gait_options)
from spejbl_gait_planner.ranges import check_number, RANGES
from spejbl_gait_planner.robot.config import (check_keys, load_yaml_file, require_mapping,
                                              robot_config_from_mapping)
from spejbl_gait_planner.resources import config_file

DESIGNS = ("grid", "one_at_a_time", "latin_hypercube")
TARGETS = ("robot", "gait")
_TOKEN = re.compile(r"([^.\[\]]+)|\[(\*|-?\d+)\]|(\.)")


@dataclass(frozen=True)
class StudyParameter:
    """One varied quantity: one or more scalar paths set together.

    Attributes:
        label: name shown in tables and figures (the first path unless given).
        target: ``robot`` (robot file) or ``gait`` (gait options).
        paths: the paths, as written in the study file.
        values: absolute levels (grid and one-at-a-time), or None.
        scale: factors of the nominal value(s) (grid and one-at-a-time), or None.
        bounds: (low, high) for the Latin hypercube (``range`` or ``scale_range``).
        relative: levels and bounds are factors of the base file's value(s).
        nominal: the base file's value at the first matched scalar.
    """

    label: str
    target: str
    paths: tuple[str, ...]
    values: tuple[float, ...] | None
    scale: tuple[float, ...] | None
    bounds: tuple[float, float] | None
    relative: bool
    nominal: float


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
class Variant:
    """One robot/gait variant of a study.

    Attributes:
        name: stable identifier (used as the resume key).
        parameter: label of the one parameter changed (one-at-a-time), ``nominal``, or ``*``.
        level: that parameter's level as written, a factor for ``scale`` parameters (nan for
            the nominal and multi-parameter variants).
        changes: the levels set, by parameter label (factors for ``scale`` parameters).
        robot: the full robot mapping of the variant (validated).
        gait: the full gait options mapping of the variant (validated).
    """

    name: str
    parameter: str
    level: float
    changes: dict[str, float]
    robot: dict[str, Any]
    gait: dict[str, Any]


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


def _tokens(path: str, key: str) -> list[str | int]:
    """Split a path into keys (str), indices (int) and wildcards ('*' or '[*]')."""
    if not isinstance(path, str) or not path.strip():
        raise ConfigError(key, path, "a path must be a non-empty string")
    tokens: list[str | int] = []
    position, expect_key = 0, True
    for match in _TOKEN.finditer(path):
        if match.start() != position:
            break
        position = match.end()
        name, index, dot = match.groups()
        if dot:
            if expect_key:
                raise ConfigError(key, path, "empty key in path")
            expect_key = True
        elif name is not None:
            if not expect_key:
                raise ConfigError(key, path, "a key must follow a '.'")
            tokens.append(name)
            expect_key = False
        else:
            if expect_key and tokens:
                raise ConfigError(key, path, "an index must follow a key")
            tokens.append("[*]" if index == "*" else int(index))
            expect_key = False
    if position != len(path) or expect_key:
        raise ConfigError(key, path, "is not a path like segments.pelvis.com[2]")
    return tokens


def resolve_path(data: Any, path: str, key: str) -> list[tuple[Any, str | int, str]]:
    """Return (container, key-or-index, concrete path) of every scalar the path names.

    Raises:
        ConfigError: naming ``key`` and the path when a key or an index does not exist or
            the path ends on a mapping or a list.
    """
    nodes: list[tuple[Any, str | int | None, str]] = [(data, None, "")]
    for token in _tokens(path, key):
        expanded: list[tuple[Any, str | int | None, str]] = []
        for parent, last, where in nodes:
            node = parent if last is None else parent[last]
            if token == "*" and isinstance(node, Mapping):
                expanded.extend((node, k, f"{where}.{k}" if where else k) for k in node)
            elif token == "[*]" and isinstance(node, list):
                expanded.extend((node, i, f"{where}[{i}]") for i in range(len(node)))
            elif token in ("*", "[*]"):
                raise ConfigError(key, path, f"'{token}' at '{where or '<root>'}' does not "
                                             "match a mapping (*) or a list ([*])")
            elif isinstance(token, int):
                if not isinstance(node, list) or not -len(node) <= token < len(node):
                    size = f"{len(node)} items" if isinstance(node, list) else "not a list"
                    raise ConfigError(key, path, f"no item [{token}] at '{where}' ({size})")
                expanded.append((node, token, f"{where}[{token}]"))
            else:
                if not isinstance(node, Mapping) or token not in node:
                    known = sorted(node) if isinstance(node, Mapping) else "not a mapping"
                    raise ConfigError(key, path, f"unknown key '{token}' at "
                                                 f"'{where or '<root>'}'; expected one of {known}")
                expanded.append((node, token, f"{where}.{token}" if where else token))
        nodes = expanded
    for parent, last, where in nodes:
        value = parent[last]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, path, f"must name numbers, but '{where}' is {value!r}")
    return [(parent, last, where) for parent, last, where in nodes]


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


def _set(base: Mapping[str, Any], parameter: StudyParameter, level: float,
         data: dict[str, Any]) -> list[str]:
    """Write one level of a parameter into ``data`` (a deep copy of ``base``).

    Returns:
        the concrete paths written.
    """
    written = []
    for path in parameter.paths:
        for (parent, last, where), (base_parent, _, _) in zip(
                resolve_path(data, path, parameter.label),
                resolve_path(base, path, parameter.label)):
            parent[last] = base_parent[last] * level if parameter.relative else level
            written.append(where)
    return written


def _levels(parameter: StudyParameter) -> tuple[float, ...]:
    """Levels of a parameter as written (factors of the nominal when ``relative``)."""
    return parameter.scale if parameter.scale is not None else parameter.values or ()


def _is_nominal(parameter: StudyParameter, level: float) -> bool:
    return level == (1.0 if parameter.relative else parameter.nominal)


def _culprit(error_key: str, written: Mapping[str, list[str]]) -> str:
    """Return the study parameter whose written paths the validation error points at."""
    for label, paths in written.items():
        if any(error_key == p or p.startswith(error_key + ".") or p.startswith(error_key + "[")
               or error_key.startswith(p + ".") for p in paths):
            return label
    return next(iter(written), "<base file>")


def _variant_name(settings: Sequence[tuple[StudyParameter, float]]) -> str:
    """``nominal``, or ``label=value`` (``label*factor`` for scale parameters) joined by ','."""
    if not settings:
        return "nominal"
    return ",".join(f"{p.label}{'*' if p.relative else '='}{value:.6g}" for p, value in settings)


def _make_variant(parameter: str, level: float,
                  settings: Sequence[tuple[StudyParameter, float]],
                  bases: Mapping[str, Any], name: str | None = None) -> Variant:
    """Apply the settings to copies of the base files and validate them as files are."""
    data = {target: copy.deepcopy(bases[target]) for target in TARGETS}
    changes: dict[str, float] = {}
    written: dict[str, dict[str, list[str]]] = {target: {} for target in TARGETS}
    for study_parameter, value in settings:
        written[study_parameter.target][study_parameter.label] = _set(
            bases[study_parameter.target], study_parameter, value, data[study_parameter.target])
        changes[study_parameter.label] = value
    for target, check in (("robot", robot_config_from_mapping),
                          ("gait", gait_options_from_mapping)):
        try:
            check(data[target])
        except ConfigError as error:
            label = _culprit(error.key, written[target])
            raise ConfigError(label, changes.get(label),
                              f"makes an invalid {target} file: {error}") from error
    return Variant(name=name or _variant_name(settings), parameter=parameter, level=level,
                   changes=changes, robot=data["robot"], gait=data["gait"])


def _design_variants(design: str, parameters: Sequence[StudyParameter], samples: int,
                     seed: int, bases: Mapping[str, Any]) -> Iterator[Variant]:
    if design == "grid":
        for combination in itertools.product(*(_levels(p) for p in parameters)):
            yield _make_variant("*", math.nan, list(zip(parameters, combination)), bases)
        return
    yield _make_variant("nominal", math.nan, [], bases)
    if design == "one_at_a_time":
        for parameter in parameters:
            for value in _levels(parameter):
                if not _is_nominal(parameter, value):
                    yield _make_variant(parameter.label, value, [(parameter, value)], bases)
        return
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=len(parameters), seed=seed).random(samples)
    for row, point in enumerate(unit):
        settings = [(p, p.bounds[0] + fraction * (p.bounds[1] - p.bounds[0]))
                    for p, fraction in zip(parameters, point)]
        yield _make_variant("*", math.nan, settings, bases, name=f"lhs{row:03d}")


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
        for path, value in changes.items():
            key = f"base.{target}.{path}"
            number = check_number(value, key, "level")
            for parent, last, _ in resolve_path(bases[target], path, key):
                parent[last] = number
        try:
            (robot_config_from_mapping if target == "robot" else gait_options_from_mapping)(
                bases[target])
        except ConfigError as error:
            raise ConfigError(f"base.{target}", dict(changes),
                              f"makes an invalid {target} file: {error}") from error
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
    variants = tuple(_design_variants(design, parameters, samples, seed, bases))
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
