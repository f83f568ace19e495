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
from dataclasses import dataclass
import math
from pathlib import Path
import random
import re
import string
from typing import Any, Callable

import numpy as np
import pytest
import yaml

from spejbl_gait_planner.config import (
    load_robot_config, robot_config_from_mapping, RobotConfig, SEGMENT_NAMES)
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.resources import config_file

SEED = 20250611
MAPPING_CASES = 300
TEXT_CASES_PER_KIND = 25
TEXT_MUTATIONS = ("truncate", "garbage", "tabs", "lines")

_PACKAGED_TEXT = config_file("spejbl.yaml").read_text(encoding="utf-8")
_VALID: dict[str, Any] = yaml.safe_load(_PACKAGED_TEXT)


class _Index(int):
    """A list index inside a path (a plain value in a path is a mapping key)."""


#: A path in the mapping: mapping keys (any hashable) or _Index list positions.
KeyPath = tuple


def _path_text(path: KeyPath) -> str:
    """Spell a path as the loader does: ``segments.foot.com[2]``, ``geometry.7``."""
    text = ""
    for component in path:
        if isinstance(component, _Index):
            text += f"[{int(component)}]"
        else:
            text += f".{component}" if text else str(component)
    return text


def _walk(node: Any, path: KeyPath = ()) -> list[tuple[KeyPath, Any]]:
    """Every (path, node) below and including ``node``, depth first, in a stable order."""
    found = [(path, node)]
    if isinstance(node, dict):
        for key, child in node.items():
            found += _walk(child, path + (key,))
    elif isinstance(node, list):
        for index, child in enumerate(node):
            found += _walk(child, path + (_Index(index),))
    return found


def _get(data: Any, path: KeyPath) -> Any:
    for component in path:
        data = data[int(component) if isinstance(component, _Index) else component]
    return data


def _set(data: Any, path: KeyPath, value: Any) -> Any:
    """Set the node at ``path`` (returns the new root when ``path`` is the root)."""
    if not path:
        return value
    parent, last = _get(data, path[:-1]), path[-1]
    parent[int(last) if isinstance(last, _Index) else last] = value
    return data


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bad_value(rng: random.Random, old: Any) -> Any:
    """Draw a replacement: wrong type, non-finite, out of range, or another number."""
    magnitude = abs(old) if _is_number(old) and math.isfinite(old) and old != 0 else 1.0
    pool: list[Callable[[], Any]] = [
        lambda: "abc", lambda: "", lambda: "0.1", lambda: True, lambda: False,
        lambda: None, lambda: [], lambda: [1.0], lambda: [[0.1, 0.2], [0.3]],
        lambda: [[[old]]], lambda: {"value": old}, lambda: {},
        lambda: math.nan, lambda: math.inf, lambda: -math.inf,
        lambda: -magnitude, lambda: 0.0, lambda: 0, lambda: -1,
        lambda: 1e300, lambda: -1e300, lambda: 1e-300, lambda: 10 ** 6,
        lambda: rng.uniform(-2.0, 2.0) * magnitude,
    ]
    return rng.choice(pool)()


@dataclass
class _Case:
    """One fuzz case: the broken data, the mutated paths and a readable description."""

    data: Any
    paths: list[KeyPath]
    description: list[str]


def _mutate_once(rng: random.Random, data: Any, case: _Case) -> Any:
    """Apply one random mutation to ``data`` (in place when possible); return the root."""
    nodes = _walk(data)
    dicts = [(p, n) for p, n in nodes if isinstance(n, dict)]
    numbers = [(p, n) for p, n in nodes if _is_number(n)]
    inertias = [p for p, _ in nodes if p and p[-1] == "inertia"]
    joints = [p for p, n in nodes if len(p) == 2 and p[0] == "joints" and isinstance(n, dict)
              and "lower" in n and "upper" in n]
    kinds = ["delete", "delete", "unknown", "rename", "replace", "replace", "replace",
             "negate", "scale", "swap", "inertia_non_pd", "inertia_triangle",
             "inertia_asymmetric", "list_shape", "l1_off_sole", "root"]
    kind = rng.choice(kinds)

    def record(path: KeyPath, what: str) -> None:
        case.paths.append(path)
        case.description.append(f"{what} @ {_path_text(path) or '<root>'}")

    if kind == "delete" and len(nodes) > 1:
        path, _ = rng.choice(nodes[1:])
        parent, last = _get(data, path[:-1]), path[-1]
        del parent[int(last) if isinstance(last, _Index) else last]
        record(path, "delete")
    elif kind in ("unknown", "rename") and dicts:
        path, node = rng.choice(dicts)
        new_key = rng.choice(["bogus", "Mass", "d2", "extra_joint", "lower ", 7, None, True,
                              1.5, ""])
        if new_key in node:
            new_key = f"{new_key}_x"
        if kind == "rename" and node:
            old_key = rng.choice(list(node))
            node[new_key] = node.pop(old_key)
            record(path + (old_key,), "rename from")
        else:
            node[new_key] = _bad_value(rng, 1.0)
        record(path + (new_key,), "add unknown" if kind == "unknown" else "rename to")
    elif kind == "replace" and len(nodes) > 1:
        path, node = rng.choice(nodes[1:])
        value = _bad_value(rng, node)
        data = _set(data, path, value)
        record(path, f"replace by {value!r:.40}")
    elif kind in ("negate", "scale") and numbers:
        path, node = rng.choice(numbers)
        if kind == "negate":
            value = -node if node != 0 else -1e-3
        else:
            value = node * rng.choice([0.0, 1e-6, 1e6, -3.0, 100.0, 0.5])
        data = _set(data, path, value)
        record(path, f"{kind} to {value!r}")
    elif kind == "swap" and joints:
        path = rng.choice(joints)
        node = _get(data, path)
        node["lower"], node["upper"] = node["upper"], node["lower"]
        record(path, "swap lower/upper")
    elif kind.startswith("inertia") and inertias:
        path = rng.choice(inertias)
        node = _get(data, path)
        moments = ([float(v) for v in node] if isinstance(node, list) and len(node) == 3
                   and all(_is_number(v) for v in node) else [1e-4, 1e-4, 1e-4])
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
        data = _set(data, path, value)
        record(path, f"{kind} {value!r:.60}")
    elif kind == "list_shape":
        lists = [p for p, n in nodes if isinstance(n, list)]
        if lists:
            path = rng.choice(lists)
            node = _get(data, path)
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


def _mapping_case(index: int) -> _Case:
    """Build mapping case ``index`` (deterministic for a given SEED and index)."""
    rng = random.Random(SEED * 1000 + index)
    case = _Case(data=copy.deepcopy(_VALID), paths=[], description=[])
    count = rng.choices([1, 2, 3], weights=[6, 3, 1])[0]
    while not case.paths or len(case.description) < count:
        case.data = _mutate_once(rng, case.data, case)
    return case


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
    key = key.lstrip(".")  # config._check_keys spells root-level non-string keys '.7'
    for path in paths:
        if not path:
            return True  # the whole document was replaced
        for text in _related_keys(path):
            for longer, shorter in ((key, text), (text, key)):
                if longer == shorter or (longer.startswith(shorter)
                                         and longer[len(shorter)] in ".["):
                    return True
    return False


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


def _outcome(load: Callable[[], Any], description: str) -> tuple[str, Any]:
    """Run a loader: ('ok', config) or ('error', ConfigError); anything else fails."""
    try:
        return "ok", load()
    except ConfigError as error:
        assert isinstance(error.key, str), description  # '' names an empty-string key
        return "error", error
    except Exception as error:  # noqa: BLE001 - the point: nothing else may escape
        pytest.fail(f"{type(error).__name__} escaped the loader for {description}: {error}")


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Provide a directory for the YAML files of this module."""
    return tmp_path_factory.mktemp("config_fuzz")


@pytest.mark.parametrize("index", range(MAPPING_CASES), ids=lambda i: f"m{i:03d}")
def test_mutated_mapping(index: int, fuzz_dir: Path) -> None:
    case = _mapping_case(index)
    description = f"case {index}: {'; '.join(case.description)}"
    status, result = _outcome(lambda: robot_config_from_mapping(copy.deepcopy(case.data)),
                              description)
    if status == "ok":
        _assert_finite_config(result)
    else:
        assert _key_is_related(result.key, case.paths), (
            f"{result.key=} is unrelated to the mutations of {description} ({result})")

    # The same data written as a YAML file must give the same outcome through the file.
    path = fuzz_dir / f"mapping_{index:03d}.yaml"
    path.write_text(yaml.safe_dump(case.data, sort_keys=False, allow_unicode=True),
                    encoding="utf-8")
    file_status, file_result = _outcome(lambda: load_robot_config(path), description)
    assert file_status == status, f"{description}: mapping {status}, file {file_status}"
    if status == "error":
        assert file_result.key == result.key, description


def _text_case(kind: str, index: int) -> bytes:
    """YAML text case: the packaged file broken by ``kind``, deterministic per index."""
    rng = random.Random(f"{SEED}-{kind}-{index}")
    raw = _PACKAGED_TEXT.encode("utf-8")
    if kind == "truncate":
        return raw[:rng.randrange(len(raw))]
    if kind == "garbage":
        data = bytearray(raw)
        for _ in range(rng.randint(1, 6)):
            alphabet = rng.choice([bytes(range(256)), string.printable.encode("ascii")])
            chunk = bytes(rng.choice(alphabet) for _ in range(rng.randint(1, 4)))
            position = rng.randrange(len(data))
            data[position:position + rng.randint(0, 2)] = chunk
        return bytes(data)
    lines = _PACKAGED_TEXT.splitlines(keepends=True)
    if kind == "tabs":
        for _ in range(rng.randint(1, 3)):
            row = rng.randrange(len(lines))
            line = lines[row]
            if line.startswith(" ") and rng.random() < 0.6:
                lines[row] = "\t" + line.lstrip(" ")
            else:
                column = rng.randrange(len(line))
                lines[row] = line[:column] + "\t" + line[column:]
        return "".join(lines).encode("utf-8")
    for _ in range(rng.randint(1, 3)):  # "lines": delete, duplicate, indent or dedent
        row = rng.randrange(len(lines))
        edit = rng.choice(["delete", "duplicate", "indent", "dedent"])
        if edit == "delete":
            del lines[row]
        elif edit == "duplicate":
            lines.insert(row, lines[row])
        elif edit == "indent":
            lines[row] = "   " + lines[row]
        else:
            lines[row] = lines[row].lstrip(" ")
    return "".join(lines).encode("utf-8")


@pytest.mark.parametrize("index", range(TEXT_CASES_PER_KIND), ids=lambda i: f"t{i:02d}")
@pytest.mark.parametrize("kind", TEXT_MUTATIONS)
def test_mutated_yaml_text(kind: str, index: int, fuzz_dir: Path) -> None:
    path = fuzz_dir / f"text_{kind}_{index:02d}.yaml"
    path.write_bytes(_text_case(kind, index))
    status, result = _outcome(lambda: load_robot_config(path), f"{kind} text case {index}")
    if status == "ok":
        _assert_finite_config(result)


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
