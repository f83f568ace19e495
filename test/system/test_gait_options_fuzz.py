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
from dataclasses import fields, is_dataclass, replace
import math
from pathlib import Path
import random
from typing import Any

import fuzz_tools
from fuzz_tools import Case
from hardening_helpers import record_figures
import pytest
from spejbl_gait_planner.robot.config import robot_config_from_mapping
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.options import (gait_options_from_mapping, gait_options_to_mapping,
                                         GaitOptions, load_gait_options,
                                         validate_gait_options)
from spejbl_gait_planner.resources import config_file
import test_config_fuzz as robot_fuzz
import yaml

SEED = 20250612
MAPPING_CASES = 160
TEXT_CASES_PER_KIND = 10
TEXT_MUTATIONS = fuzz_tools.TEXT_MUTATIONS

_PACKAGED_TEXT = config_file('gait.yaml').read_text(encoding='utf-8')
_VALID: dict[str, Any] = yaml.safe_load(_PACKAGED_TEXT)
_NEW_KEYS = ['bogus', 'Step_duration', 'max_iteration', 'tolerance ', 7, None, True, 1.5, '']


def _path_text(path: tuple) -> str:
    """Spell a path as the loader does: ``solver.max_iterations``."""
    return '.'.join(str(component) for component in path)


def _wrong_values(old: Any, magnitude: float) -> list[Any]:
    """Candidates of a replaced value: wrong types, non-finite, out of range, other numbers."""
    return ['abc', '', '0.1', 'exact', 'SLSQP', True, False, None, [], [1.0],
            {'value': old}, {}, math.nan, math.inf, -math.inf, -magnitude, 0.0, 0, -1, 1,
            1e300, -1e300, 1e-300, 10 ** 6, 10 ** 400, -10 ** 400, 2.5, 7,
            fuzz_tools.RANDOM_MULTIPLE]


def _mutate_once(rng: random.Random, data: Any, case: Case) -> Any:
    """Apply one random mutation to ``data`` (in place when possible); return the root."""
    nodes = fuzz_tools.walk(data, lists=False)
    kind = rng.choice(['delete', 'unknown', 'rename', 'replace', 'replace', 'replace',
                       'replace', 'negate', 'scale', 'section', 'root'])
    record = fuzz_tools.recorder(case, _path_text)

    if kind in fuzz_tools.GENERIC_KINDS:
        data = fuzz_tools.generic_mutation(rng, kind, data, nodes, record, _NEW_KEYS,
                                           _wrong_values)
    elif kind == 'section' and isinstance(data, dict):
        section = rng.choice(['constraints', 'solver', 'initial_guess'])
        value = rng.choice([None, [], 'fast', 3.0, [{'max_iterations': 5}], True])
        data[section] = value
        record((section,), f'section = {value!r:.30}')
    elif kind == 'root' and rng.random() < 0.2:  # rare: the whole document is wrong
        data = rng.choice([None, [], 'gait', 3.0, [copy.deepcopy(_VALID)], True])
        record((), f'root = {data!r:.30}')
    return data


def _mapping_case(index: int) -> Case:
    """Build mapping case ``index`` (deterministic for a given SEED and index)."""
    return fuzz_tools.mapping_case(SEED, index, _VALID, _mutate_once)


def _key_is_related(key: str, paths: list[tuple]) -> bool:
    """Whether ``key`` is an ancestor, equal or descendant of a mutated path."""
    return fuzz_tools.key_is_related(key, paths, lambda path: [_path_text(path)], '.')


def _numbers(options: Any) -> list[tuple[str, Any]]:
    """(name, value) of every numeric field of the options, nested sections included."""
    found = []
    for item in fields(options):
        value = getattr(options, item.name)
        if is_dataclass(value):
            found += [(f'{item.name}.{name}', v) for name, v in _numbers(value)]
        elif fuzz_tools.is_number(value):
            found.append((item.name, value))
    return found


def _assert_valid_options(options: Any) -> None:
    """Assert that loaded options validate and hold only finite numbers."""
    assert isinstance(options, GaitOptions)
    validate_gait_options(options)
    for name, value in _numbers(options):
        assert math.isfinite(value), (name, value)


@pytest.fixture(scope='module')
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Provide a directory for the YAML files of this module."""
    return tmp_path_factory.mktemp('gait_options_fuzz')


def _assert_quoted_key(error: ConfigError) -> None:
    """Assert that the message of a ConfigError quotes its key."""
    assert f"'{error.key}'" in str(error), str(error)


@pytest.mark.parametrize('index', range(MAPPING_CASES), ids=lambda i: f'm{i:03d}')
def test_mutated_gait_mapping(index: int, fuzz_dir: Path) -> None:
    fuzz_tools.check_mapping_case(index, _mapping_case(index), fuzz_dir,
                                  from_mapping=gait_options_from_mapping,
                                  from_file=load_gait_options,
                                  check_loaded=_assert_valid_options,
                                  is_related=_key_is_related,
                                  check_error=_assert_quoted_key)


def _text_case(kind: str, index: int) -> bytes:
    """YAML text case: the packaged file broken by ``kind``, deterministic per index."""
    return fuzz_tools.text_case(_PACKAGED_TEXT, SEED, kind, index, retab_indents=False)


@pytest.mark.parametrize('index', range(TEXT_CASES_PER_KIND), ids=lambda i: f't{i:02d}')
@pytest.mark.parametrize('kind', TEXT_MUTATIONS)
def test_mutated_gait_yaml_text(kind: str, index: int, fuzz_dir: Path) -> None:
    fuzz_tools.check_text_case(kind, index, _text_case(kind, index), fuzz_dir,
                               load_gait_options, _assert_valid_options)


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


def test_robot_config_fuzz_figures_are_what_its_cases_do() -> None:
    """Classify test_config_fuzz.py's robot config cases; record the README figures.

    Every case is refused naming a key related to what was mutated, or loads into a
    finite config; most are refused but not all (a fuzz whose cases all load, or all fail,
    would test nothing).
    """
    outcomes = []
    for index in range(robot_fuzz.MAPPING_CASES):
        case = robot_fuzz._mapping_case(index)
        try:
            config = robot_config_from_mapping(copy.deepcopy(case.data))
        except ConfigError as error:
            assert robot_fuzz._key_is_related(error.key, case.paths), (index, error.key,
                                                                       case.description)
            outcomes.append(False)
        else:
            robot_fuzz._assert_finite_config(config)
            outcomes.append(True)
    refused = outcomes.count(False)
    assert 0.7 * robot_fuzz.MAPPING_CASES < refused < robot_fuzz.MAPPING_CASES
    record_figures('robot_config_fuzz', mapping_cases=robot_fuzz.MAPPING_CASES,
                   text_cases=robot_fuzz.TEXT_CASES_PER_KIND * len(robot_fuzz.TEXT_MUTATIONS),
                   mapping_cases_refused=refused,
                   mapping_cases_loaded=robot_fuzz.MAPPING_CASES - refused)


@pytest.mark.parametrize('bounds', [None, (0.3, 0.8)])
def test_options_round_trip_through_their_mapping(bounds) -> None:
    """gait_options_to_mapping is read back by gait_options_from_mapping unchanged."""
    options = load_gait_options()
    if bounds is not None:
        options = options.with_step_duration_bounds(bounds)
    back = gait_options_from_mapping(gait_options_to_mapping(options))
    if bounds is not None:  # the initial Ts of a bounded one is not part of the file
        assert back.step_duration_bounds == bounds
        back = replace(back, step_duration=options.step_duration)
    assert back == options


@pytest.mark.parametrize('key, value', [
    ('verification_rate', 1e300), ('verification_rate', 2e5), ('target_velocity', 50.0),
    ('friction_coefficient', 20.0), ('solver.max_solve_time', 1e9),
    ('solver.tolerance', 5.0), ('solver.feasibility_tolerance', 2.0)])
def test_absurd_option_values_are_refused_naming_the_key(key: str, value: float) -> None:
    """Finite but absurd values (1e300 Hz used to end in a NumPy allocation error)."""
    data = gait_options_to_mapping(GaitOptions())
    section, _, name = key.rpartition('.')
    (data[section] if section else data)[name] = value
    with pytest.raises(ConfigError) as caught:
        gait_options_from_mapping(data)
    assert caught.value.key == key and 'plausible' in caught.value.reason
