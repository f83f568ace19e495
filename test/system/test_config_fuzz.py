"""Fuzz the robot description loader with seeded, deterministic broken inputs.

Mapping cases take the valid packaged mapping and apply one to three random mutations
(delete a key or list item at any depth, add or rename keys, replace values by wrong types,
NaN, +-inf, negative, zero, huge or tiny numbers, strings, None or nested lists, swap joint
limits, make inertias non positive definite, asymmetric or violate the triangle inequality,
move the ankle off the sole). Each case either loads, and then every value of the
RobotConfig is finite, or raises ConfigError whose ``key`` is related to a mutated path: an
ancestor, the path itself or a descendant (plus the documented cross-field checks: the
sole length is checked through ``geometry.l1``, joint ``lower`` and ``upper`` against each
other). No other exception type may escape. Every mapping case is also written to a YAML
file and loaded from it, with the same outcome.

Text cases mutate the packaged YAML text (truncation, garbage bytes, tabs, line edits) and
load it from a file: ConfigError or a valid config, nothing else.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
import random
import re
from typing import Any

import fuzz_tools
from fuzz_tools import Case, Index, KeyPath
import numpy as np
import pytest
import yaml

from spejbl_gait_planner.robot.config import (
    load_robot_config, robot_config_from_mapping, RobotConfig, SEGMENT_NAMES)
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.resources import config_file

SEED = 20250611
MAPPING_CASES = 300
TEXT_CASES_PER_KIND = 25
TEXT_MUTATIONS = fuzz_tools.TEXT_MUTATIONS

_PACKAGED_TEXT = config_file("spejbl.yaml").read_text(encoding="utf-8")
_VALID: dict[str, Any] = yaml.safe_load(_PACKAGED_TEXT)
_NEW_KEYS = ["bogus", "Mass", "d2", "extra_joint", "lower ", 7, None, True, 1.5, ""]


def _path_text(path: KeyPath) -> str:
    """Spell a path as the loader does: ``segments.foot.com[2]``, ``geometry.7``."""
    text = ""
    for component in path:
        if isinstance(component, Index):
            text += f"[{int(component)}]"
        else:
            text += f".{component}" if text else str(component)
    return text


def _wrong_values(old: Any, magnitude: float) -> list[Any]:
    """Candidates of a replaced value: wrong types, non-finite, out of range, other numbers."""
    return ["abc", "", "0.1", True, False, None, [], [1.0], [[0.1, 0.2], [0.3]], [[[old]]],
            {"value": old}, {}, math.nan, math.inf, -math.inf, -magnitude, 0.0, 0, -1,
            1e300, -1e300, 1e-300, 10 ** 6, fuzz_tools.RANDOM_MULTIPLE]


def _mutate_once(rng: random.Random, data: Any, case: Case) -> Any:
    """Apply one random mutation to ``data`` (in place when possible); return the root."""
    nodes = fuzz_tools.walk(data, lists=True)
    inertias = [p for p, _ in nodes if p and p[-1] == "inertia"]
    joints = [p for p, n in nodes if len(p) == 2 and p[0] == "joints" and isinstance(n, dict)
              and "lower" in n and "upper" in n]
    kinds = ["delete", "delete", "unknown", "rename", "replace", "replace", "replace",
             "negate", "scale", "swap", "inertia_non_pd", "inertia_triangle",
             "inertia_asymmetric", "list_shape", "l1_off_sole", "root"]
    kind = rng.choice(kinds)
    record = fuzz_tools.recorder(case, _path_text)

    if kind in fuzz_tools.GENERIC_KINDS:
        data = fuzz_tools.generic_mutation(rng, kind, data, nodes, record, _NEW_KEYS,
                                           _wrong_values)
    elif kind == "swap" and joints:
        path = rng.choice(joints)
        node = fuzz_tools.get_node(data, path)
        node["lower"], node["upper"] = node["upper"], node["lower"]
        record(path, "swap lower/upper")
    elif kind.startswith("inertia") and inertias:
        path = rng.choice(inertias)
        node = fuzz_tools.get_node(data, path)
        moments = ([float(v) for v in node] if isinstance(node, list) and len(node) == 3
                   and all(fuzz_tools.is_number(v) for v in node) else [1e-4, 1e-4, 1e-4])
        axis = rng.randrange(3)
        if kind == "inertia_non_pd":
            moments[axis] *= rng.choice([-1.0, 0.0, -1e-9])
            value: Any = moments
        elif kind == "inertia_triangle":
            moments[axis] = (sum(moments) - moments[axis]) * rng.choice([1.5, 10.0, 1000.0])
            value = moments
        else:
            matrix = np.diag(moments).tolist()
            matrix[0][1] = rng.choice([1e-5, -3e-5, 1e-3])
            value = matrix
        data = fuzz_tools.set_node(data, path, value)
        record(path, f"{kind} {value!r:.60}")
    elif kind == "list_shape":
        lists = [p for p, n in nodes if isinstance(n, list)]
        if lists:
            path = rng.choice(lists)
            node = fuzz_tools.get_node(data, path)
            if node and rng.random() < 0.5:
                node.pop()
            else:
                node.append(rng.choice([0.0, 1.0, "x", None]))
            record(path, "change list length")
    elif kind == "l1_off_sole":
        geometry = data.get("geometry") if isinstance(data, dict) else None
        if isinstance(geometry, dict):
            geometry["l1"] = rng.choice([0.0, 0.02, -0.17, -0.5, 1e-9])
            record(("geometry", "l1"), f"l1 = {geometry['l1']!r}")
    elif kind == "root" and rng.random() < 0.2:  # rare: the whole document is wrong
        data = rng.choice([None, [], "spejbl", 3.0, [copy.deepcopy(_VALID)]])
        record((), f"root = {data!r:.30}")
    return data


def _mapping_case(index: int) -> Case:
    """Build mapping case ``index`` (deterministic for a given SEED and index)."""
    return fuzz_tools.mapping_case(SEED, index, _VALID, _mutate_once)


def _related_keys(path: KeyPath) -> list[str]:
    """Keys an error caused by mutating ``path`` may name besides the path's own line."""
    text = _path_text(path)
    related = [text]
    if text == "foot" or text.startswith("foot."):
        related.append("geometry.l1")  # the sole length bounds l1
    match = re.fullmatch(r"(joints\.[^.\[]+)\.(lower|upper)", text)
    if match:
        related += [f"{match.group(1)}.lower", f"{match.group(1)}.upper"]
    return related


def _key_is_related(key: str, paths: list[KeyPath]) -> bool:
    """Whether ``key`` is an ancestor, equal or descendant of a mutated path (or related)."""
    key = key.lstrip(".")  # config.check_keys spells root-level non-string keys '.7'
    return fuzz_tools.key_is_related(key, paths, _related_keys, ".[")


def _assert_finite_config(config: Any) -> None:
    """Assert that a loaded configuration is a RobotConfig whose every number is finite."""
    assert isinstance(config, RobotConfig)
    assert isinstance(config.name, str) and config.name
    scalars = [config.d1, config.d3, config.d4, config.d7, config.l1, config.l4,
               config.foot_width, config.foot_length, config.friction_coefficient,
               config.gravity, config.total_mass]
    assert all(isinstance(v, float) and math.isfinite(v) for v in scalars), scalars
    assert set(config.segments) == set(SEGMENT_NAMES)
    for name, segment in config.segments.items():
        assert math.isfinite(segment.mass) and segment.mass > 0.0, name
        assert segment.com.shape == (3,) and np.isfinite(segment.com).all(), name
        assert segment.inertia.shape == (3, 3) and np.isfinite(segment.inertia).all(), name
    for kind, limits in config.joints.items():
        values = [limits.lower, limits.upper, limits.torque_limit, limits.velocity_limit]
        assert all(math.isfinite(v) for v in values) and limits.lower < limits.upper, kind


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Provide a directory for the YAML files of this module."""
    return tmp_path_factory.mktemp("config_fuzz")


@pytest.mark.parametrize("index", range(MAPPING_CASES), ids=lambda i: f"m{i:03d}")
def test_mutated_mapping(index: int, fuzz_dir: Path) -> None:
    fuzz_tools.check_mapping_case(index, _mapping_case(index), fuzz_dir,
                                  from_mapping=robot_config_from_mapping,
                                  from_file=load_robot_config,
                                  check_loaded=_assert_finite_config,
                                  is_related=_key_is_related)


def _text_case(kind: str, index: int) -> bytes:
    """YAML text case: the packaged file broken by ``kind``, deterministic per index."""
    return fuzz_tools.text_case(_PACKAGED_TEXT, SEED, kind, index, retab_indents=True)


@pytest.mark.parametrize("index", range(TEXT_CASES_PER_KIND), ids=lambda i: f"t{i:02d}")
@pytest.mark.parametrize("kind", TEXT_MUTATIONS)
def test_mutated_yaml_text(kind: str, index: int, fuzz_dir: Path) -> None:
    fuzz_tools.check_text_case(kind, index, _text_case(kind, index), fuzz_dir,
                               load_robot_config, _assert_finite_config)


# ----------------------------------------------------------------------------- the fuzzer


def test_cases_are_deterministic() -> None:
    for index in (0, 17, MAPPING_CASES - 1):
        first, second = _mapping_case(index), _mapping_case(index)
        assert first.description == second.description
        assert yaml.safe_dump(first.data, sort_keys=False) == yaml.safe_dump(
            second.data, sort_keys=False)
    assert _text_case("garbage", 3) == _text_case("garbage", 3)


def test_cases_cover_every_mutation_and_mostly_fail() -> None:
    """The generator exercises every mutation kind, and most cases are really broken."""
    descriptions = [d for i in range(MAPPING_CASES) for d in _mapping_case(i).description]
    for what in ("delete", "add unknown", "rename to", "replace by", "negate", "scale",
                 "swap lower/upper", "inertia_non_pd", "inertia_triangle",
                 "inertia_asymmetric", "change list length", "l1 = ", "root = "):
        assert any(d.startswith(what) for d in descriptions), what
    failures = 0
    for index in range(MAPPING_CASES):
        try:
            robot_config_from_mapping(copy.deepcopy(_mapping_case(index).data))
        except ConfigError:
            failures += 1
    assert 0.7 * MAPPING_CASES < failures < MAPPING_CASES


def test_relation_rule_is_strict() -> None:
    """The key check rejects keys of unrelated entries (guards the fuzz assertion)."""
    thigh_mass = ("segments", "thigh", "mass")
    assert _key_is_related("segments.thigh.mass", [thigh_mass])
    assert _key_is_related("segments.thigh", [thigh_mass])
    assert not _key_is_related("segments.foot.mass", [thigh_mass])
    assert not _key_is_related("segments.thigh.massive", [thigh_mass])
    assert _key_is_related("segments.thigh.com[1]", [("segments", "thigh", "com")])
    assert _key_is_related("joints.knee.upper", [("joints", "knee", "lower")])
    assert not _key_is_related("joints.hip_yaw.upper", [("joints", "knee", "lower")])
    assert _key_is_related("geometry.l1", [("foot", "length")])
    assert _key_is_related("geometry.7", [("geometry", 7)])
    assert _key_is_related("anything", [()])
