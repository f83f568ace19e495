"""Study summaries and figures from results rows (synthetic rows, no solving)."""

import math

from spejbl_gait_planner.studies.figures import (nominal_levels, plot_study, SIDE_COLOURS,
                                                 summarise, tornado_bars, tornado_data)
from spejbl_gait_planner.studies.study import study_from_mapping
from spejbl_gait_planner.studies.tasks import RESULT_FIELDS


def _row(variant, parameter, level, target, feasible, cost, velocity, step=0.2,
         setting='0.58'):
    row = {name: 'nan' for name in RESULT_FIELDS}
    row.update(variant=variant, parameter=parameter, level=repr(level), status='ok',
               target_velocity=target, step_duration_setting=setting,
               feasible=str(feasible), cost=repr(cost), velocity=repr(velocity),
               step_length=repr(step), step_duration='0.58', binding='cop')
    return row


ROWS = [
    _row('nominal', 'nominal', math.nan, 'free', True, 6.6, 0.37, 0.21),
    _row('nominal', 'nominal', math.nan, '0.5', False, math.nan, math.nan),
    _row('nominal', 'nominal', math.nan, '0.45', True, 7.3, 0.45),
    _row('a=1', 'a', 1.0, 'free', True, 6.0, 0.36, 0.20),
    _row('a=1', 'a', 1.0, '0.5', True, 6.5, 0.5),
    _row('a=1', 'a', 1.0, '0.45', True, 6.2, 0.45),
    _row('a=3', 'a', 3.0, 'free', False, 9.0, 0.40),
    _row('a=3', 'a', 3.0, '0.45', False, math.nan, math.nan),
    _row('b=2', 'b', 2.0, 'free', True, 6.5, 0.38, 0.22),
    _row('b=2', 'b', 2.0, 'free', True, 6.4, 0.39, 0.23, setting='0.6'),
    # the last attempt at 0.5 m/s stopped at 0.47 m/s without a verified gait
    _row('b=2', 'b', 2.0, '0.5', False, 9.5, 0.47, 0.27),
]


def test_summaries_take_the_best_feasible_rows():
    nominal, a1, a3, b2 = summarise(ROWS)
    assert (nominal.cost, nominal.highest_speed, nominal.curve) == (6.6, 0.45, ((0.45, 7.3),))
    assert a1.highest_speed == 0.5 and a1.curve == ((0.45, 6.2), (0.5, 6.5))
    # an infeasible free optimum has no headline, however cheap its J
    assert not a3.free_feasible and math.isnan(a3.cost) and math.isnan(a3.highest_speed)
    # of two Ts settings the cheaper verified free optimum is kept
    assert (b2.cost, b2.step_length) == (6.4, 0.23)


def test_summaries_keep_the_last_attempts_of_speeds_without_a_gait():
    nominal, a1, a3, b2 = summarise(ROWS)
    assert b2.attempts == ((0.5, 0.47, 9.5),) and b2.curve == ()
    # a speed whose solve returned nothing has no attempt to show
    assert a3.attempts == () and nominal.attempts == () and a1.attempts == ()


def test_tornado_bars_are_coloured_by_their_side_of_the_nominal_value():
    # paper_gap's single levels above the nominal: foot.length 0.178 (nominal 0.17) and a
    # pelvis mass x 1.3; and knee.lower, both of whose levels lie below the nominal -2.0
    study = study_from_mapping({'name': 'sides', 'parameters': [
        {'robot': 'foot.length', 'values': [0.178]},
        {'label': 'pelvis', 'robot': 'segments.pelvis.mass', 'scale': [1.3]},
        {'robot': 'joints.knee.lower', 'values': [-2.5, -2.2]},
        {'robot': 'segments.pelvis.com[2]', 'values': [0.02, 0.12]}]})
    rows = [_row('nominal', 'nominal', math.nan, 'free', True, 6.6, 0.37)]
    for index, variant in enumerate(study.variants[1:]):
        rows.append(_row(variant.name, variant.parameter, variant.level, 'free', True,
                         6.0 + 0.3 * index, 0.35))
    nominal, bars = tornado_bars(summarise(rows), 'cost', nominal_levels(study.parameters))
    assert nominal == 6.6
    sides = {(bar.parameter, bar.text): bar.side for bar in bars}
    assert sides == {('foot.length', '0.178'): 'higher', ('pelvis', '×1.3'): 'higher',
                     ('joints.knee.lower', '-2.5'): 'lower',
                     ('joints.knee.lower', '-2.2'): 'lower',
                     ('segments.pelvis.com[2]', '0.02'): 'lower',
                     ('segments.pelvis.com[2]', '0.12'): 'higher'}
    assert all(bar.colour == SIDE_COLOURS[bar.side] for bar in bars)
    # without the nominal values a scale level still has its side (nominal factor 1)
    _, bars = tornado_bars(summarise(rows), 'cost')
    assert {(b.parameter, b.side) for b in bars if b.parameter in ('pelvis', 'foot.length')} \
        == {('pelvis', 'higher'), ('foot.length', 'unknown')}


def test_tornado_orders_parameters_by_their_swing():
    nominal, groups = tornado_data(summarise(ROWS), 'cost')
    assert nominal == 6.6
    # a's infeasible level counts as an infinite swing, so a comes first
    assert [name for name, _ in groups] == ['a', 'b']
    assert groups[1][1] == [(2.0, 6.4)]
    _, speeds = tornado_data(summarise(ROWS), 'highest_speed')
    assert dict(speeds)['a'][0] == (1.0, 0.5)


def test_plot_study_writes_the_figures(tmp_path):
    paths = plot_study(ROWS, tmp_path)
    assert sorted(p.name for p in paths) == sorted([
        'summary.json', 'j_of_v.png', 'tornado_cost.png', 'tornado_step_length.png',
        'tornado_highest_speed.png'])
    for path in paths:
        assert path.stat().st_size > 100
