"""Variants of a study: the levels of its parameters written into copies of the base files.

A :class:`StudyParameter` is one varied quantity (one or more paths set together); a
:class:`Variant` is one robot file and gait options mapping made from the base files by
setting some parameters to some levels, validated as those files are. The designs (full grid,
one at a time around the nominal, seeded Latin hypercube) are in :func:`design_variants`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
import itertools
import math
from typing import Any, Iterator, Mapping, Sequence

from spejbl_gait_planner.errors import ConfigError, show_value
from spejbl_gait_planner.options import gait_options_from_mapping
from spejbl_gait_planner.robot.config import robot_config_from_mapping
from spejbl_gait_planner.studies.paths import resolve_path

TARGETS = ("robot", "gait")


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


def invalid_file_reason(target: str, error: ConfigError, value: Any) -> str:
    """Reason of an error that a variant's (or the base's) ``target`` file is invalid.

    The inner error's key and reason, and its value only when it is not ``value`` (the one
    the outer error shows), so that no value is printed twice.
    """
    reason = f"makes an invalid {target} file: '{error.key}' {error.reason}"
    if show_value(error.value) != show_value(value):
        reason += f" ({error.key} = {show_value(error.value)})"
    return reason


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
                              invalid_file_reason(target, error, changes.get(label))) from error
    return Variant(name=name or _variant_name(settings), parameter=parameter, level=level,
                   changes=changes, robot=data["robot"], gait=data["gait"])


def design_variants(design: str, parameters: Sequence[StudyParameter], samples: int,
                    seed: int, bases: Mapping[str, Any]) -> Iterator[Variant]:
    """Yield the variants of a design (the nominal first, except in a grid)."""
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
