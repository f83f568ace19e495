"""Fuzz the gait options loader (``config/gait.yaml``) with seeded, deterministic broken inputs.

Mapping cases take the packaged mapping and apply one to three random mutations: delete a
key, add an unknown key (also non-string keys), rename a key, replace a value or a whole
section by a wrong type, NaN, +-inf, a negative, zero, huge (1e300, an int of 400 digits) or
tiny (1e-300) number, a string, None, a list or a mapping, negate or scale a number, or
replace the whole document. Each case either loads, and then the options validate and every
number is finite, or raises ConfigError whose ``key`` is the mutated path, an ancestor or a
descendant of it. No other exception type may escape. Every mapping case is also written to
a YAML file and loaded from it, with the same outcome.

Text cases break the packaged YAML text (truncation, garbage bytes, tabs, line edits) and
load it from a file: ConfigError or valid options, nothing else (YAML is loaded safely, so a
``!!python`` tag is an error, not code).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields, is_dataclass
import math
from pathlib import Path
import random
import string
from typing import Any, Callable

from hardening_helpers import record_figures
import pytest
from spejbl_gait_planner.config import robot_config_from_mapping
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.options import (gait_options_from_mapping, GaitOptions,
                                         load_gait_options, validate_gait_options)
from spejbl_gait_planner.resources import config_file
import test_config_fuzz as robot_fuzz
import yaml

SEED = 20250612
MAPPING_CASES = 160
TEXT_CASES_PER_KIND = 10
TEXT_MUTATIONS = ('truncate', 'garbage', 'tabs', 'lines')

_PACKAGED_TEXT = config_file('gait.yaml').read_text(encoding='utf-8')
_VALID: dict[str, Any] = yaml.safe_load(_PACKAGED_TEXT)


def _path_text(path: tuple) -> str:
    """Spell a path as the loader does: ``solver.max_iterations``."""
    return '.'.join(str(component) for component in path)


def _walk(node: Any, path: tuple = ()) -> list[tuple[tuple, Any]]:
    """Every (path, node) below and including ``node``, depth first, in a stable order."""
    found = [(path, node)]
    if isinstance(node, dict):
        for key, child in node.items():
            found += _walk(child, path + (key,))
    return found


def _get(data: Any, path: tuple) -> Any:
    for component in path:
        data = data[component]
    return data


def _set(data: Any, path: tuple, value: Any) -> Any:
    """Set the node at ``path`` (returns the new root when ``path`` is the root)."""
    if not path:
        return value
    _get(data, path[:-1])[path[-1]] = value
    return data


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bad_value(rng: random.Random, old: Any) -> Any:
    """Draw a replacement: wrong type, non-finite, out of range, or another number."""
    magnitude = abs(old) if _is_number(old) and math.isfinite(old) and old != 0 else 1.0
    pool: list[Callable[[], Any]] = [
        lambda: 'abc', lambda: '', lambda: '0.1', lambda: 'exact', lambda: 'SLSQP',
        lambda: True, lambda: False, lambda: None, lambda: [], lambda: [1.0],
        lambda: {'value': old}, lambda: {},
        lambda: math.nan, lambda: math.inf, lambda: -math.inf,
        lambda: -magnitude, lambda: 0.0, lambda: 0, lambda: -1, lambda: 1,
        lambda: 1e300, lambda: -1e300, lambda: 1e-300, lambda: 10 ** 6, lambda: 10 ** 400,
        lambda: -10 ** 400, lambda: 2.5, lambda: 7,
        lambda: rng.uniform(-2.0, 2.0) * magnitude,
    ]
    return rng.choice(pool)()


@dataclass
class _Case:
    """One fuzz case: the broken data, the mutated paths and a readable description."""

    data: Any
    paths: list[tuple]
    description: list[str]


def _mutate_once(rng: random.Random, data: Any, case: _Case) -> Any:
    """Apply one random mutation to ``data`` (in place when possible); return the root."""
    nodes = _walk(data)
    dicts = [(p, n) for p, n in nodes if isinstance(n, dict)]
    numbers = [(p, n) for p, n in nodes if _is_number(n)]
    kind = rng.choice(['delete', 'unknown', 'rename', 'replace', 'replace', 'replace',
                       'replace', 'negate', 'scale', 'section', 'root'])

    def record(path: tuple, what: str) -> None:
        case.paths.append(path)
        case.description.append(f"{what} @ {_path_text(path) or '<root>'}")

    if kind == 'delete' and len(nodes) > 1:
        path, _ = rng.choice(nodes[1:])
        del _get(data, path[:-1])[path[-1]]
        record(path, 'delete')
    elif kind in ('unknown', 'rename') and dicts:
        path, node = rng.choice(dicts)
        new_key = rng.choice(['bogus', 'Step_duration', 'max_iteration', 'tolerance ', 7,
                              None, True, 1.5, ''])
        if new_key in node:
            new_key = f'{new_key}_x'
        if kind == 'rename' and node:
            old_key = rng.choice(list(node))
            node[new_key] = node.pop(old_key)
            record(path + (old_key,), 'rename from')
        else:
            node[new_key] = _bad_value(rng, 1.0)
        record(path + (new_key,), 'add unknown' if kind == 'unknown' else 'rename to')
    elif kind == 'replace' and len(nodes) > 1:
        path, node = rng.choice(nodes[1:])
        value = _bad_value(rng, node)
        data = _set(data, path, value)
        record(path, f'replace by {value!r:.40}')
    elif kind in ('negate', 'scale') and numbers:
        path, node = rng.choice(numbers)
        if kind == 'negate':
            value = -node if node != 0 else -1e-3
        else:
            value = node * rng.choice([0.0, 1e-6, 1e6, -3.0, 100.0, 0.5])
        data = _set(data, path, value)
        record(path, f'{kind} to {value!r}')
    elif kind == 'section' and isinstance(data, dict):
        section = rng.choice(['constraints', 'solver', 'initial_guess'])
        value = rng.choice([None, [], 'fast', 3.0, [{'max_iterations': 5}], True])
        data[section] = value
        record((section,), f'section = {value!r:.30}')
    elif kind == 'root' and rng.random() < 0.2:  # rare: the whole document is wrong
        data = rng.choice([None, [], 'gait', 3.0, [copy.deepcopy(_VALID)], True])
        record((), f'root = {data!r:.30}')
    return data


def _mapping_case(index: int) -> _Case:
    """Build mapping case ``index`` (deterministic for a given SEED and index)."""
    rng = random.Random(SEED * 1000 + index)
    case = _Case(data=copy.deepcopy(_VALID), paths=[], description=[])
    count = rng.choices([1, 2, 3], weights=[6, 3, 1])[0]
    while not case.paths or len(case.description) < count:
        case.data = _mutate_once(rng, case.data, case)
    return case


def _key_is_related(key: str, paths: list[tuple]) -> bool:
    """Whether ``key`` is an ancestor, equal or descendant of a mutated path."""
    for path in paths:
        if not path:
            return True  # the whole document was replaced
        text = _path_text(path)
        for longer, shorter in ((key, text), (text, key)):
            if longer == shorter or (longer.startswith(shorter) and longer[len(shorter)] == '.'):
                return True
    return False


def _numbers(options: Any) -> list[tuple[str, Any]]:
    """(name, value) of every numeric field of the options, nested sections included."""
    found = []
    for item in fields(options):
        value = getattr(options, item.name)
        if is_dataclass(value):
            found += [(f'{item.name}.{name}', v) for name, v in _numbers(value)]
        elif _is_number(value):
            found.append((item.name, value))
    return found


def _assert_valid_options(options: Any) -> None:
    """Assert that loaded options validate and hold only finite numbers."""
    assert isinstance(options, GaitOptions)
    validate_gait_options(options)
    for name, value in _numbers(options):
        assert math.isfinite(value), (name, value)


def _outcome(load: Callable[[], Any], description: str) -> tuple[str, Any]:
    """Run a loader: ('ok', options) or ('error', ConfigError); anything else fails."""
    try:
        return 'ok', load()
    except ConfigError as error:
        assert isinstance(error.key, str), description
        return 'error', error
    except Exception as error:  # noqa: BLE001 - the point: nothing else may escape
        pytest.fail(f'{type(error).__name__} escaped the loader for {description}: {error}')


@pytest.fixture(scope='module')
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Provide a directory for the YAML files of this module."""
    return tmp_path_factory.mktemp('gait_options_fuzz')


@pytest.mark.parametrize('index', range(MAPPING_CASES), ids=lambda i: f'm{i:03d}')
def test_mutated_gait_mapping(index: int, fuzz_dir: Path) -> None:
    case = _mapping_case(index)
    description = f"case {index}: {'; '.join(case.description)}"
    status, result = _outcome(lambda: gait_options_from_mapping(copy.deepcopy(case.data)),
                              description)
    if status == 'ok':
        _assert_valid_options(result)
    else:
        assert _key_is_related(result.key, case.paths), (
            f'{result.key=} is unrelated to the mutations of {description} ({result})')
        assert f"'{result.key}'" in str(result), str(result)

    path = fuzz_dir / f'mapping_{index:03d}.yaml'
    path.write_text(yaml.safe_dump(case.data, sort_keys=False, allow_unicode=True),
                    encoding='utf-8')
    file_status, file_result = _outcome(lambda: load_gait_options(path), description)
    assert file_status == status, f'{description}: mapping {status}, file {file_status}'
    if status == 'error':
        assert file_result.key == result.key, description


def _text_case(kind: str, index: int) -> bytes:
    """YAML text case: the packaged file broken by ``kind``, deterministic per index."""
    rng = random.Random(f'{SEED}-{kind}-{index}')
    raw = _PACKAGED_TEXT.encode('utf-8')
    if kind == 'truncate':
        return raw[:rng.randrange(len(raw))]
    if kind == 'garbage':
        data = bytearray(raw)
        for _ in range(rng.randint(1, 6)):
            alphabet = rng.choice([bytes(range(256)), string.printable.encode('ascii')])
            chunk = bytes(rng.choice(alphabet) for _ in range(rng.randint(1, 4)))
            position = rng.randrange(len(data))
            data[position:position + rng.randint(0, 2)] = chunk
        return bytes(data)
    lines = _PACKAGED_TEXT.splitlines(keepends=True)
    if kind == 'tabs':
        for _ in range(rng.randint(1, 3)):
            row = rng.randrange(len(lines))
            line = lines[row]
            column = rng.randrange(len(line))
            lines[row] = line[:column] + '\t' + line[column:]
        return ''.join(lines).encode('utf-8')
    for _ in range(rng.randint(1, 3)):  # 'lines': delete, duplicate, indent or dedent
        row = rng.randrange(len(lines))
        edit = rng.choice(['delete', 'duplicate', 'indent', 'dedent'])
        if edit == 'delete':
            del lines[row]
        elif edit == 'duplicate':
            lines.insert(row, lines[row])
        elif edit == 'indent':
            lines[row] = '   ' + lines[row]
        else:
            lines[row] = lines[row].lstrip(' ')
    return ''.join(lines).encode('utf-8')


@pytest.mark.parametrize('index', range(TEXT_CASES_PER_KIND), ids=lambda i: f't{i:02d}')
@pytest.mark.parametrize('kind', TEXT_MUTATIONS)
def test_mutated_gait_yaml_text(kind: str, index: int, fuzz_dir: Path) -> None:
    path = fuzz_dir / f'text_{kind}_{index:02d}.yaml'
    path.write_bytes(_text_case(kind, index))
    status, result = _outcome(lambda: load_gait_options(path), f'{kind} text case {index}')
    if status == 'ok':
        _assert_valid_options(result)


def test_unsafe_yaml_tags_are_refused(tmp_path: Path) -> None:
    """YAML is loaded with safe_load: a python object tag is a ConfigError, not code."""
    marker = tmp_path / 'executed'
    path = tmp_path / 'evil.yaml'
    path.write_text(f"step_duration: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ConfigError) as caught:
        load_gait_options(path)
    assert caught.value.key == '<file>'
    assert not marker.exists()


def test_huge_integers_are_config_errors() -> None:
    """Regression: an int beyond the float range raised OverflowError (math.isfinite)."""
    for key, data in (('step_duration', {'step_duration': 10 ** 400}),
                      ('constraints.leg_gap', {'constraints': {'leg_gap': 10 ** 400}}),
                      ('solver.tolerance', {'solver': {'tolerance': -10 ** 400}}),
                      ('initial_guess.foot_lift', {'initial_guess': {'foot_lift': 10 ** 400}})):
        with pytest.raises(ConfigError) as caught:
            gait_options_from_mapping(data)
        assert caught.value.key == key


def test_gait_fuzz_cases_are_deterministic_cover_and_mostly_fail() -> None:
    """Same case for the same index; every mutation kind occurs; most cases are broken."""
    assert _mapping_case(11).description == _mapping_case(11).description
    descriptions = [d for i in range(MAPPING_CASES) for d in _mapping_case(i).description]
    for what in ('delete', 'add unknown', 'rename to', 'replace by', 'negate', 'scale',
                 'section = ', 'root = '):
        assert any(d.startswith(what) for d in descriptions), what
    failures = 0
    for index in range(MAPPING_CASES):
        try:
            gait_options_from_mapping(copy.deepcopy(_mapping_case(index).data))
        except ConfigError:
            failures += 1
    assert 0.6 * MAPPING_CASES < failures < MAPPING_CASES
    assert _key_is_related('solver', [('solver', 'tolerance')])
    assert _key_is_related('solver.tolerance', [('solver',)])
    assert not _key_is_related('solver.tolerance', [('solver', 'tol')])
    assert not _key_is_related('constraints.leg_gap', [('solver', 'tolerance')])
    record_figures('gait_options_fuzz', mapping_cases=MAPPING_CASES,
                   text_cases=TEXT_CASES_PER_KIND * len(TEXT_MUTATIONS),
                   mapping_cases_refused=failures,
                   mapping_cases_loaded=MAPPING_CASES - failures)


def test_record_robot_config_fuzz_figures() -> None:
    """Count what test_config_fuzz.py's robot config cases do (for the README figures)."""
    refused = 0
    for index in range(robot_fuzz.MAPPING_CASES):
        try:
            robot_config_from_mapping(copy.deepcopy(robot_fuzz._mapping_case(index).data))
        except ConfigError:
            refused += 1
    record_figures('robot_config_fuzz', mapping_cases=robot_fuzz.MAPPING_CASES,
                   text_cases=robot_fuzz.TEXT_CASES_PER_KIND * len(robot_fuzz.TEXT_MUTATIONS),
                   mapping_cases_refused=refused,
                   mapping_cases_loaded=robot_fuzz.MAPPING_CASES - refused)
