"""Study files: paths into the robot and gait files, designs, and refusal of bad studies."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.robot.config import robot_config_from_mapping
from spejbl_gait_planner.errors import ConfigError, EXIT_BAD_INPUT
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import plan, PlanRequest
from spejbl_gait_planner.resources import config_file, load_yaml_file
from spejbl_gait_planner.studies.paths import resolve_path
from spejbl_gait_planner.studies.study import load_study, SolverBudget, study_from_mapping
from spejbl_gait_planner.studies.tasks import make_task, solve_variant

REPO = Path(__file__).resolve().parents[2]


def _robot():
    return load_yaml_file(config_file('spejbl.yaml'))


def _study(parameters, design='one_at_a_time', **extra):
    return study_from_mapping({'name': 't', 'design': design, 'parameters': parameters,
                               'speeds': [0.3], **extra})


def test_paths_name_scalars_wildcards_and_indices():
    robot = _robot()
    [(parent, key, where)] = resolve_path(robot, 'segments.pelvis.com[2]', 'k')
    assert (parent[key], where) == (0.06, 'segments.pelvis.com[2]')
    speeds = resolve_path(robot, 'joints.*.velocity_limit', 'k')
    assert sorted(where for _, _, where in speeds) == sorted(
        f'joints.{j}.velocity_limit' for j in robot['joints'])
    assert [p[k] for p, k, _ in resolve_path(robot, 'segments.foot.inertia[*]', 'k')] == \
        robot['segments']['foot']['inertia']
    assert resolve_path(robot, 'foot.length', 'k')[0][2] == 'foot.length'


@pytest.mark.parametrize('path, words', [
    ('segments.pelvs.com[2]', ["unknown key 'pelvs' at 'segments'", 'pelvis']),
    ('segments.pelvis.com[3]', ["no item [3] at 'segments.pelvis.com'"]),
    ('segments.pelvis', ['must name numbers']),
    ('foot.length[0]', ['not a list']),
    ('foot..length', ['empty key']),
    ('foot.length]', ['is not a path']),
    ('name', ['must name numbers']),
])
def test_bad_paths_are_refused_naming_the_path(path, words):
    with pytest.raises(ConfigError) as error:
        resolve_path(_robot(), path, 'parameters[0].robot')
    text = str(error.value)
    assert 'parameters[0].robot' in text and repr(path) in text
    for word in words:
        assert word in text


def test_grid_is_the_product_of_the_levels_and_sets_every_matched_value():
    study = _study([{'robot': 'foot.length', 'values': [0.17, 0.178]},
                    {'robot': 'joints.*.velocity_limit', 'values': [7.0, 10.0]}], 'grid')
    assert len(study.variants) == 4
    seen = set()
    for variant in study.variants:
        config = robot_config_from_mapping(variant.robot)
        speeds = {j.velocity_limit for j in config.joints.values()}
        assert len(speeds) == 1
        seen.add((config.foot_length, speeds.pop()))
        assert variant.changes == {'foot.length': config.foot_length,
                                   'joints.*.velocity_limit': config.joints['knee']
                                   .velocity_limit}
    assert seen == {(0.17, 7.0), (0.17, 10.0), (0.178, 7.0), (0.178, 10.0)}


def test_one_at_a_time_changes_one_parameter_around_the_nominal():
    study = _study([{'robot': 'geometry.l1', 'values': [-0.11, -0.095, -0.08]},
                    {'robot': 'segments.foot.inertia[*]', 'scale': [0.5, 2.0]},
                    {'gait': 'constraints.cop_margin', 'values': [0.0]}])
    names = [v.name for v in study.variants]
    # the level equal to the nominal (-0.095) is the nominal variant itself
    assert names == ['nominal', 'geometry.l1=-0.11', 'geometry.l1=-0.08',
                     'segments.foot.inertia[*]*0.5', 'segments.foot.inertia[*]*2',
                     'constraints.cop_margin=0']
    nominal = study.variants[0]
    base = _robot()
    assert nominal.robot == base
    doubled = study.variants[4]
    assert doubled.robot['segments']['foot']['inertia'] == [
        2 * v for v in base['segments']['foot']['inertia']]
    assert doubled.robot['geometry'] == base['geometry']
    assert study.variants[5].gait['constraints']['cop_margin'] == 0.0
    assert study.variants[5].robot == base
    assert nominal.gait['constraints']['cop_margin'] == 0.005


def test_latin_hypercube_is_seeded_and_stratified():
    parameters = [{'robot': 'segments.pelvis.com[2]', 'range': [0.02, 0.12]},
                  {'robot': 'joints.*.torque_limit', 'scale_range': [0.5, 2.0]}]
    first = _study(parameters, 'latin_hypercube', samples=8, seed=3)
    again = _study(parameters, 'latin_hypercube', samples=8, seed=3)
    other = _study(parameters, 'latin_hypercube', samples=8, seed=4)
    assert [v.changes for v in first.variants] == [v.changes for v in again.variants]
    assert [v.changes for v in first.variants] != [v.changes for v in other.variants]
    samples = first.variants[1:]
    assert first.variants[0].name == 'nominal' and len(samples) == 8
    heights = np.array([v.robot['segments']['pelvis']['com'][2] for v in samples])
    torques = np.array([v.robot['joints']['knee']['torque_limit'] for v in samples])
    # one sample in each eighth of each range
    assert sorted(np.floor((heights - 0.02) / 0.1 * 8).astype(int)) == list(range(8))
    assert sorted(np.floor((torques / 2.5 - 0.5) / 1.5 * 8).astype(int)) == list(range(8))


@pytest.mark.parametrize('parameter, named', [
    ({'robot': 'geometry.l1', 'values': [-0.2]}, 'geometry.l1'),        # ankle off the sole
    ({'robot': 'foot.length', 'values': [0.05]}, 'foot.length'),        # shorter than l1
    ({'robot': 'joints.knee.upper', 'values': [-2.5]}, 'joints.knee.upper'),
    ({'robot': 'segments.shin.mass', 'values': [0.0]}, 'segments.shin.mass'),
    ({'robot': 'segments.foot.inertia[2]', 'values': [0.01]}, 'segments.foot.inertia[2]'),
    ({'gait': 'constraints.cop_margin', 'values': [-0.01]}, 'constraints.cop_margin'),
])
def test_a_value_that_makes_an_invalid_file_is_refused_naming_the_path(parameter, named):
    with pytest.raises(ConfigError) as error:
        _study([{'robot': 'foot.width', 'values': [0.1]}, parameter])
    assert error.value.key == named
    assert 'makes an invalid' in str(error.value)


@pytest.mark.parametrize('change, key', [
    ({'design': 'random'}, 'design'),
    ({'speeds': [0.3, -1]}, 'speeds[1]'),
    ({'step_durations': []}, 'step_durations'),
    ({'solver': {'max_iterations': 0}}, 'solver.max_iterations'),
    ({'solver': {'point_iteration_budget': 0}}, 'solver.point_iteration_budget'),
    ({'solver': {'point_iteration_budget': 2.5}}, 'solver.point_iteration_budget'),
    ({'solver': {'max_solve_time': 0}}, 'solver.max_solve_time'),
    ({'solver': {'budget': 3}}, 'solver.budget'),
    ({'step_durations': {'bounds': [0.8, 0.3]}}, 'step_durations.bounds'),
    ({'step_durations': {'bounds': [0.3, 9.0]}}, 'step_durations.bounds[1]'),
    ({'step_durations': {'range': [0.3, 0.8]}}, 'step_durations.range'),
    ({'colour': 'red'}, 'colour'),
    ({'parameters': [{'robot': 'foot.length'}]}, 'parameters[0]'),
    ({'parameters': [{'robot': 'foot.length', 'gait': 'step_duration', 'values': [1]}]},
     'parameters[0]'),
    ({'parameters': [{'robot': 'foot.length', 'range': [0.1, 0.2]}]}, 'parameters[0]'),
    ({'parameters': [{'robot': 'foot.length', 'scale': [-1]}]}, 'parameters[0].scale[0]'),
])
def test_malformed_studies_are_refused(change, key):
    data = {'parameters': [{'robot': 'foot.length', 'values': [0.178]}], 'speeds': [0.3],
            **change}
    with pytest.raises(ConfigError) as error:
        study_from_mapping(data)
    assert error.value.key == key


def test_a_wall_clock_point_budget_is_refused_naming_what_replaces_it():
    with pytest.raises(ConfigError) as error:
        _study([{'robot': 'foot.length', 'values': [0.178]}],
               solver={'max_iterations': 400, 'point_time_budget': 10.0})
    assert error.value.key == 'solver.point_time_budget'
    assert "replaced by 'point_iteration_budget'" in str(error.value)
    budget = _study([{'robot': 'foot.length', 'values': [0.178]}],
                    solver={'point_iteration_budget': 250}).budget
    assert budget == SolverBudget(max_iterations=400, point_iteration_budget=250,
                                  max_solve_time=600.0)


def test_step_durations_are_fixed_values_or_bounds_and_default_to_the_gait_file(tmp_path):
    data = {'parameters': [{'robot': 'foot.length', 'values': [0.178]}]}
    study = study_from_mapping({**data, 'step_durations': {'bounds': [0.4, 0.8]}})
    assert (study.step_durations, study.step_duration_bounds) == (None, (0.4, 0.8))
    study = study_from_mapping({**data, 'step_durations': [0.5, 0.58]})
    assert (study.step_durations, study.step_duration_bounds) == ((0.5, 0.58), None)
    assert study_from_mapping(data).step_durations == (0.58,)
    gait = yaml.safe_load(config_file('gait.yaml').read_text())
    (tmp_path / 'gait_free.yaml').write_text(yaml.safe_dump({**gait,
                                                             'step_duration': [0.3, 0.8]}))
    study = study_from_mapping({**data, 'gait_file': 'gait_free.yaml'}, tmp_path)
    assert (study.step_durations, study.step_duration_bounds) == (None, (0.3, 0.8))


def test_a_study_with_ts_bounded_optimises_ts_in_every_row():
    study = _study([{'robot': 'foot.length', 'values': [0.178]}], design='grid',
                   step_durations={'bounds': [0.3, 0.8]})
    rows = solve_variant(make_task(study, study.variants[0]))
    assert [(r['target_velocity'], r['step_duration_setting']) for r in rows] == [
        ('free', '[0.3, 0.8]'), ('0.3', '[0.3, 0.8]')]
    for row in rows:
        assert row['status'] == 'ok' and row['feasible'], row['message']
        assert 0.3 <= row['step_duration'] <= 0.8
        assert row['step_length'] == pytest.approx(row['velocity'] * row['step_duration'])
    free, prescribed = rows
    assert prescribed['velocity'] == pytest.approx(0.3, rel=1e-6)
    assert free['step_duration'] != prescribed['step_duration']  # each row its own Ts
    # the free row is the planner's own Ts-free optimum (not at the initial 0.58 s), or a
    # cheaper one that the re-solve from the 0.3 m/s gait found: never costlier than that gait
    robot = build_robot_model(robot_config_from_mapping(study.variants[0].robot))
    options = load_gait_options().with_step_duration_bounds((0.3, 0.8))
    reference = plan(robot, PlanRequest(), options).solution
    assert free['cost'] <= prescribed['cost']
    if free['restarted_from']:
        assert free['restarted_from'] == '0.3' and free['cost'] < reference.report.cost
        assert f'(from the initial walk: J = {reference.report.cost:.6g})' in free['message']
    else:
        assert free['cost'] == reference.report.cost
        assert free['step_duration'] == reference.half_step.duration
    assert free['step_duration'] != 0.58


def test_rows_ended_by_the_wall_clock_safety_net_say_so():
    study = _study([{'robot': 'foot.length', 'values': [0.178]}], design='grid',
                   solver={'max_solve_time': 1e-3})
    rows = solve_variant(make_task(study, study.variants[0]))
    assert [r['target_velocity'] for r in rows] == ['free', '0.3']
    for row in rows:
        assert row['status'] == 'time_limit' and not row['feasible']
        assert 'stopped at the time limit of 0.001 s' in row['message']
    # with the default safety net iterations, not time, end the solves of the same study
    study = _study([{'robot': 'foot.length', 'values': [0.178]}], design='grid')
    rows = solve_variant(make_task(study, study.variants[0]))
    assert [(r['status'], r['feasible']) for r in rows] == [('ok', True), ('ok', True)]


def test_paper_gap_study_covers_every_assumed_value():
    study = load_study(REPO / 'config' / 'studies' / 'paper_gap.yaml')
    assert study.design == 'one_at_a_time'
    robot_paths = {p for parameter in study.parameters if parameter.target == 'robot'
                   for p in parameter.paths}
    for segment in ('foot', 'ankle', 'shin', 'thigh', 'hip_pitch_roll', 'hip_roll_yaw',
                    'pelvis'):
        assert any(p.startswith(f'segments.{segment}.com') for p in robot_paths), segment
        assert any(p.startswith(f'segments.{segment}.inertia') for p in robot_paths), segment
    assert {'geometry.l1', 'joints.*.torque_limit', 'joints.*.velocity_limit'} <= robot_paths
    margins = {p for parameter in study.parameters if parameter.target == 'gait'
               for p in parameter.paths}
    assert margins == {f'constraints.{name}' for name in yaml.safe_load(
        config_file('gait.yaml').read_text())['constraints']}


def test_cli_refuses_a_bad_study_before_any_work(tmp_path, capsys):
    study = tmp_path / 'bad.yaml'
    study.write_text(yaml.safe_dump({'parameters': [
        {'robot': 'segments.pelvis.com[2]', 'values': [0.1]},
        {'robot': 'segments.torso.com[2]', 'values': [0.1]}]}))
    out = tmp_path / 'out'
    assert main(['study', str(study), '--out', str(out), '--scheduler',
                 'tcp://127.0.0.1:1']) == EXIT_BAD_INPUT
    assert 'segments.torso.com[2]' in capsys.readouterr().err
    assert not out.exists()


def test_base_changes_apply_to_every_variant_and_are_validated():
    study = _study([{'robot': 'foot.length', 'values': [0.178]}],
                   base={'robot': {'joints.*.torque_limit': 10.0},
                         'gait': {'constraints.max_hip_ankle_distance': 0.2399}})
    assert len(study.variants) == 2
    for variant in study.variants:
        assert {j['torque_limit'] for j in variant.robot['joints'].values()} == {10.0}
        assert variant.gait['constraints']['max_hip_ankle_distance'] == 0.2399
    with pytest.raises(ConfigError) as error:
        _study([{'robot': 'foot.length', 'values': [0.178]}],
               base={'robot': {'joints.*.torque': 10.0}})
    assert error.value.key == 'base.robot.joints.*.torque'
    with pytest.raises(ConfigError, match='makes an invalid robot file') as error:
        _study([{'robot': 'foot.length', 'values': [0.178]}],
               base={'robot': {'joints.*.torque_limit': -1.0}})
    assert error.value.key == 'base.robot.joints.*.torque_limit'
    assert str(error.value).count('-1.0') == 1, str(error.value)


@pytest.mark.parametrize('study, value', [
    ({'parameters': [{'robot': 'foot.length', 'values': [-0.05]}]}, '-0.05'),
    ({'parameters': [{'gait': 'constraints.cop_margin', 'values': [-0.01]}]}, '-0.01'),
    ({'parameters': [{'robot': 'foot.length', 'values': [0.178]}],
      'base': {'robot': {'foot.length': -0.05}}}, '-0.05'),
    ({'parameters': [{'robot': 'foot.length', 'values': [0.178]}],
      'base': {'gait': {'constraints.cop_margin': -0.01}}}, '-0.01'),
])
def test_an_invalid_level_is_named_once_with_its_value(study, value):
    with pytest.raises(ConfigError) as error:
        study_from_mapping({'name': 'x', **study})
    text = str(error.value)
    assert 'makes an invalid' in text and 'must be' in text
    assert text.count(value) == 1 and text.count('(got ') == 1, text
    # a level that breaks another key shows that key's value too, once
    with pytest.raises(ConfigError) as error:
        study_from_mapping({'name': 'x', 'parameters': [{'robot': 'foot.length',
                                                         'values': [0.05]}]})
    text = str(error.value)
    assert error.value.key == 'foot.length' and "'geometry.l1'" in text
    assert text.count('(got 0.05)') == 1 and text.count('-0.095') == 1, text
