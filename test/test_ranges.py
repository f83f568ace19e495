"""The one table of plausible ranges and the one number validator (``ranges.py``).

Every source of a number (robot file, gait file, study file, request, node parameter) refuses
through :func:`check_number`, naming the key and showing the value once; one quantity has one
range everywhere (Ts: the same bound for a gait file, a request and a study).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from spejbl_gait_planner.errors import ConfigError, RequestError
from spejbl_gait_planner.options import GaitOptions, gait_options_from_mapping
from spejbl_gait_planner.planning import check_field, PlanRequest, request_range
from spejbl_gait_planner.planning import resolve_options
from spejbl_gait_planner.ranges import check_number, Range, RANGES
from spejbl_gait_planner.studies.study import study_from_mapping


def test_every_range_is_a_non_empty_interval() -> None:
    for quantity, bounds in RANGES.items():
        assert bounds.low < bounds.high, quantity
        assert not math.isnan(bounds.low) and not math.isnan(bounds.high), quantity


@pytest.mark.parametrize('value', [True, 'abc', '0.5', None, [1.0], {'v': 1}, math.nan,
                                   math.inf, -math.inf, 10 ** 400, -1.0, 1e6],
                         ids=repr)
def test_refusals_name_the_key_and_show_the_value_once(value) -> None:
    with pytest.raises(ConfigError) as caught:
        check_number(value, 'segments.foot.mass', 'mass')
    error = caught.value
    assert (error.key, error.value) == ('segments.foot.mass', value)
    message = str(error)
    assert message.count("'segments.foot.mass'") == 1, message
    shown = message.rsplit('(got ', 1)[1]
    assert message.count(shown.rstrip(')')) == 1, message


def test_an_absurd_value_is_called_implausible_with_its_range() -> None:
    with pytest.raises(ConfigError) as caught:
        check_number(2e4, 'segments.pelvis.mass', 'mass')
    assert caught.value.reason == 'must be in (0, 10000] kg (the plausible range of a mass)'


@pytest.mark.parametrize('value', [2.5, 40.0, '40'])
def test_integer_quantities_take_only_integers(value) -> None:
    with pytest.raises(ConfigError) as caught:
        check_number(value, 'grid_intervals', 'grid_intervals')
    assert 'integer' in caught.value.reason
    assert check_number(40, 'grid_intervals', 'grid_intervals') == 40


def test_bounds_are_closed_or_open_as_declared() -> None:
    assert Range(0.0, 1.0, open_low=True).contains(1.0)
    assert not Range(0.0, 1.0, open_low=True).contains(0.0)
    assert Range(0.0, 1.0).contains(0.0)
    assert check_number(0.1, 'step_duration', 'step_duration') == 0.1
    with pytest.raises(ConfigError):
        check_number(0.0, 'gravity', 'gravity')


def test_a_request_field_takes_zero_as_the_default() -> None:
    assert check_field('step_duration', 0.0) is None
    assert check_field('max_iterations', 0) is None
    assert check_field('max_iterations', 7) == 7
    with pytest.raises(RequestError) as caught:
        check_field('friction_coefficient', -0.5)
    assert str(caught.value) == ("request field 'friction_coefficient': must be 0 (default) "
                                 'or in [0.01, 5] (got -0.5)')


def test_the_step_duration_has_one_range_for_every_source() -> None:
    """Ts: gait file (fixed or bounds), request, study; the decided bound [0.1, 3] s."""
    high = RANGES['step_duration'].high
    assert request_range('step_duration') is RANGES['step_duration']
    assert high == 3.0
    for ts in (high, RANGES['step_duration'].low):
        assert gait_options_from_mapping({'step_duration': ts}).step_duration == ts
        assert resolve_options(PlanRequest(step_duration=ts), GaitOptions()).step_duration == ts
    too_long = high + 0.5
    with pytest.raises(ConfigError) as caught:
        gait_options_from_mapping({'step_duration': too_long})
    assert caught.value.key == 'step_duration'
    with pytest.raises(ConfigError) as caught:
        gait_options_from_mapping({'step_duration': [0.3, too_long]})
    assert caught.value.key == 'step_duration[1]'
    with pytest.raises(RequestError) as caught:
        resolve_options(PlanRequest(step_duration=too_long), GaitOptions())
    assert caught.value.field == 'step_duration'
    for durations, key in (([0.58, too_long], 'step_durations[1]'),
                           ({'bounds': [0.3, too_long]}, 'step_durations.bounds[1]')):
        with pytest.raises(ConfigError) as caught:
            study_from_mapping({'parameters': [{'robot': 'foot.length', 'values': [0.178]}],
                                'step_durations': durations})
        assert caught.value.key == key


def test_every_validator_reads_the_one_table(monkeypatch: pytest.MonkeyPatch) -> None:
    """Narrow one entry of RANGES: the robot file, gait file and requests all follow it."""
    from spejbl_gait_planner.robot.config import load_robot_config
    monkeypatch.setitem(RANGES, 'friction_coefficient', dataclasses.replace(
        RANGES['friction_coefficient'], high=0.5))
    with pytest.raises(ConfigError) as caught:
        load_robot_config()  # the packaged SPEJBL has mu = 0.7
    assert caught.value.key == 'friction_coefficient'
    with pytest.raises(ConfigError):
        gait_options_from_mapping({'friction_coefficient': 0.7})
    with pytest.raises(RequestError):
        check_field('friction_coefficient', 0.7)
    assert check_field('friction_coefficient', 0.4) == 0.4
