"""Recorded plans read back with rosbags hold what was planned.

Every bag is read with ``rosbags.highlevel.AnyReader`` and the types the bag itself carries
(no registration by hand): a plan bag, a failed-plan bag and the CLI's bag.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from hardening_helpers import no_space_left, tree_digest
from mcap.reader import make_reader
from ros_helpers import (assert_same, bag_connections, FAST_GAIT_YAML, guess_solution,
                         read_bag, REPO)
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.robot.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.planning import PlanOutcome, PlanRequest
from spejbl_gait_planner.ros import recording
from spejbl_gait_planner.ros import messages as rm
from spejbl_gait_planner.ros.messages import gait_request_message
from spejbl_gait_planner.ros.recording import record_plan
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.walk.chain import sample_times, walk_samples
from spejbl_gait_planner.walk.plan_walk import cyclic_walk_phases
import yaml

STAMP_NS = 1_700_000_123_000_000_000
REQUEST = PlanRequest(step_duration=0.58, constrain_velocity=False, target_velocity=0.0,
                      friction_coefficient=0.7, max_iterations=300, max_solve_time=60.0,
                      publish=True, record=True)
LATCHED_TOPICS = {'/robot_description', '/gait_planner/status', '/gait_planner/gait_metrics',
                  '/gait_planner/joint_trajectory', '/gait_planner/ground_reaction'}


@pytest.fixture(scope='module')
def robot():
    """Build the packaged SPEJBL model."""
    return build_robot_model(load_robot_config())


@pytest.fixture(scope='module')
def solution(robot):
    """Make a complete (unsolved) half step."""
    return guess_solution(robot)


def _metadata(bag_dir: Path) -> dict:
    return yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _check_metadata_agrees(bag_dir: Path, messages: dict[str, list]) -> dict:
    """metadata.yaml agrees with what the reader found, topic by topic, and with MCAP stats."""
    info = _metadata(bag_dir)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {topic: len(items) for topic, items in messages.items()}
    assert info['message_count'] == sum(counts.values())
    stamps = [stamp for items in messages.values() for stamp, _ in items]
    assert info['starting_time']['nanoseconds_since_epoch'] == min(stamps)
    assert info['duration']['nanoseconds'] == max(stamps) - min(stamps)
    assert info['relative_file_paths'] == [f'{bag_dir.name}_0.mcap']
    assert sorted(p.name for p in bag_dir.iterdir()) == sorted(
        ['metadata.yaml', f'{bag_dir.name}_0.mcap'])
    with open(bag_dir / f'{bag_dir.name}_0.mcap', 'rb') as stream:
        statistics = make_reader(stream).get_summary().statistics
    assert statistics.message_count == info['message_count']
    assert (statistics.message_start_time, statistics.message_end_time) == (
        min(stamps), max(stamps))
    connections = bag_connections(bag_dir)
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert connections[meta['name']].msgtype == meta['type']
        durability = meta['offered_qos_profiles'][0]['durability']
        assert durability == ('transient_local' if meta['name'] in LATCHED_TOPICS
                              else 'volatile'), meta['name']
    return info


def test_recorded_plan_reads_back_with_its_own_types(tmp_path: Path, robot, solution) -> None:
    outcome = PlanOutcome(True, 'verified feasible gait (test)', solution, solution.options)
    bag_dir = tmp_path / 'out' / 'bag'
    assert record_plan(bag_dir, REQUEST, outcome, robot, stamp_ns=STAMP_NS,
                       half_steps=3) == bag_dir
    messages = read_bag(bag_dir)
    info = _check_metadata_agrees(bag_dir, messages)
    assert info['custom_data'] == {'spejbl_gait_planner.success': 'true',
                                   'spejbl_gait_planner.message': outcome.message}
    types = {topic: connection.msgtype for topic, connection in bag_connections(bag_dir).items()}
    assert types['/gait_planner/plan_gait/request'] == 'spejbl_gait_msgs/msg/GaitRequest'
    assert types['/tf'] == 'tf2_msgs/msg/TFMessage'
    assert all('/srv/' not in name for name in types.values())
    step = solution.half_step

    expected_single = {
        '/robot_description': robot_to_urdf(robot),
        '/gait_planner/status': outcome.message,
    }
    for topic, text in expected_single.items():
        ((stamp, message),) = messages[topic]
        assert stamp == STAMP_NS and message.data == text
    ((stamp, request),) = messages['/gait_planner/plan_gait/request']
    assert stamp == STAMP_NS
    assert_same(gait_request_message(REQUEST), request, 'request')
    walk = walk_samples(solution, 3, 100.0)
    for topic, expected in (
            # as a controller gets it by default: no efforts, stamped 0 ("start now")
            ('/gait_planner/joint_trajectory', rm.joint_trajectory(walk, 'r_sole', 0,
                                                                   effort=False)),
            ('/gait_planner/ground_reaction', rm.ground_reaction_profile(walk.half_step,
                                                                         STAMP_NS)),
            # the metrics describe the recorded walk: 3 bare cyclic half steps
            ('/gait_planner/gait_metrics', rm.gait_metrics(
                outcome, STAMP_NS, walk='cyclic', half_steps=3,
                phases=cyclic_walk_phases(solution, 3)))):
        ((stamp, message),) = messages[topic]
        assert stamp == STAMP_NS
        assert_same(expected, message, topic)
    ((_, trajectory),) = messages['/gait_planner/joint_trajectory']
    assert list(trajectory.joint_names) == list(JOINT_NAMES)
    np.testing.assert_array_equal(trajectory.points[0].positions, step.q_initial)
    assert rm.duration_seconds(trajectory.points[-1].time_from_start) == pytest.approx(
        3 * step.duration)

    samples = messages['/gait_planner/ground_reaction_samples']
    expected_samples = rm.ground_reactions(walk.half_step)
    assert len(samples) == len(expected_samples) == 59
    for (stamp, message), expected in zip(samples, expected_samples):
        offset = round(rm.duration_seconds(expected.time_from_start) * 1e9)
        assert stamp == STAMP_NS + offset
        assert_same(expected, message, 'ground_reaction_sample')

    states = messages['/joint_states']
    stamps = rm.walk_stamps(walk, STAMP_NS)
    assert len(states) == len(stamps) == 175
    for index, ((stamp, message), expected_stamp) in enumerate(zip(states, stamps)):
        assert stamp == expected_stamp
        assert_same(rm.joint_state(walk, index, stamp), message, 'joint_state')
    transforms = messages['/tf']
    expected_poses = [(stamp, rm.pelvis_pose(walk, index, stamp))
                      for index, stamp in enumerate(stamps)]
    assert [s for s, _ in transforms] == [s for s, _ in expected_poses]
    for (_, message), (_, expected) in zip(transforms, expected_poses):
        (transform,) = message.transforms
        assert_same(expected, transform, 'tf')
    # Log times run along the walk: 3 half steps after the plan's stamp.
    assert info['duration']['nanoseconds'] == round(3 * step.duration * 1e9)


def test_failed_request_is_recorded_without_trajectory(tmp_path: Path, robot) -> None:
    request = PlanRequest(friction_coefficient=-1.0, record=True)
    outcome = PlanOutcome(False, "invalid request: request field 'friction_coefficient'",
                          None, None)
    bag_dir = record_plan(tmp_path / 'failed', request, outcome, robot, stamp_ns=STAMP_NS)
    messages = read_bag(bag_dir)
    _check_metadata_agrees(bag_dir, messages)
    assert set(messages) == {'/robot_description', '/gait_planner/plan_gait/request',
                             '/gait_planner/status', '/gait_planner/gait_metrics'}
    assert messages['/gait_planner/status'][0][1].data == outcome.message
    assert messages['/gait_planner/plan_gait/request'][0][1].friction_coefficient == -1.0
    metrics = messages['/gait_planner/gait_metrics'][0][1]
    assert metrics.feasible is False and math.isnan(metrics.step_length)
    assert _metadata(bag_dir)['custom_data']['spejbl_gait_planner.success'] == 'false'


def test_existing_bag_is_replaced_atomically(tmp_path: Path, robot, solution) -> None:
    outcome = PlanOutcome(False, 'first', solution, solution.options)
    bag_dir = record_plan(tmp_path / 'bag', REQUEST, outcome, robot, stamp_ns=STAMP_NS,
                          half_steps=1)
    record_plan(bag_dir, REQUEST, PlanOutcome(False, 'second', None, None), robot,
                stamp_ns=STAMP_NS + 5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']  # no temporary left
    messages = read_bag(bag_dir)
    _check_metadata_agrees(bag_dir, messages)
    assert messages['/gait_planner/status'] == [(STAMP_NS + 5, messages['/gait_planner/status']
                                                 [0][1])]
    assert messages['/gait_planner/status'][0][1].data == 'second'
    assert '/joint_states' not in messages


def test_replacement_without_atomic_exchange(tmp_path: Path, robot,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(recording, '_exchange', lambda first, second: False)
    bag_dir = record_plan(tmp_path / 'bag', REQUEST, PlanOutcome(False, 'one', None, None),
                          robot, stamp_ns=STAMP_NS)
    record_plan(bag_dir, REQUEST, PlanOutcome(False, 'two', None, None), robot,
                stamp_ns=STAMP_NS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    assert read_bag(bag_dir)['/gait_planner/status'][0][1].data == 'two'


def test_failed_replacement_keeps_the_previous_bag(tmp_path: Path, robot,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    bag_dir = record_plan(tmp_path / 'bag', REQUEST, PlanOutcome(False, 'kept', None, None),
                          robot, stamp_ns=STAMP_NS)
    before = tree_digest(tmp_path)

    monkeypatch.setattr(recording, '_sync', no_space_left)
    with pytest.raises(RecordingError, match='No space left'):
        record_plan(bag_dir, REQUEST, PlanOutcome(False, 'lost', None, None), robot)
    assert tree_digest(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']


def test_directory_that_is_not_a_bag_is_never_replaced(tmp_path: Path, robot) -> None:
    precious = tmp_path / 'bag'
    precious.mkdir()
    (precious / 'notes.txt').write_text('not a bag')
    with pytest.raises(RecordingError, match='not a rosbag2 bag'):
        record_plan(precious, REQUEST, PlanOutcome(False, 'x', None, None), robot)
    assert (precious / 'notes.txt').read_text() == 'not a bag'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    (tmp_path / 'file').write_text('a file')
    with pytest.raises(RecordingError, match='not a bag directory'):
        record_plan(tmp_path / 'file', REQUEST, PlanOutcome(False, 'x', None, None), robot)
    assert (tmp_path / 'file').read_text() == 'a file'


def test_invalid_arguments_raise_recording_error(tmp_path: Path, robot, solution) -> None:
    outcome = PlanOutcome(False, 'x', solution, solution.options)
    with pytest.raises(RecordingError, match='half_steps'):
        record_plan(tmp_path / 'bag', REQUEST, outcome, robot, half_steps=0)
    with pytest.raises(RecordingError, match='rate'):
        record_plan(tmp_path / 'bag', REQUEST, outcome, robot, sample_rate=-1.0)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_cli_plan_bag_matches_its_csv_and_summary(tmp_path: Path) -> None:
    gait = tmp_path / 'fast_gait.yaml'
    gait.write_text(FAST_GAIT_YAML)
    out = tmp_path / 'plan'
    env = dict(os.environ)
    command = [str(Path(sys.executable).with_name('spejbl-gait')), 'plan', '--out', str(out),
               '--gait-config', str(gait), '--no-figures', '--quiet']
    result = subprocess.run(command, env=env, cwd=REPO, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode in (0, 1), result.stdout + result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    bag_dir = out / 'bag'
    assert f'bag: {bag_dir}' in result.stderr
    messages = read_bag(bag_dir)
    _check_metadata_agrees(bag_dir, messages)
    data = json.loads((out / 'summary.json').read_text())
    assert data['success'] == (result.returncode == 0)

    ((_, trajectory),) = messages['/gait_planner/joint_trajectory']
    with open(out / 'trajectory.csv', newline='') as stream:
        rows = list(csv.reader(stream))
    columns = rows[0]
    table = np.array(rows[1:], dtype=float)
    by_time = {round(t * 1000): i for i, t in enumerate(table[:, 0])}
    q_cols = [columns.index(f'q_{name}') for name in JOINT_NAMES]
    dq_cols = [columns.index(f'dq_{name}') for name in JOINT_NAMES]
    tau_cols = [columns.index(f'tau_{name}') for name in JOINT_NAMES]
    assert len(trajectory.points) == 59
    for point in trajectory.points:
        row = table[by_time[round(rm.duration_seconds(point.time_from_start) * 1000)]]
        np.testing.assert_allclose(point.positions, row[q_cols], rtol=0, atol=1e-9)
        np.testing.assert_allclose(point.velocities, row[dq_cols], rtol=0, atol=1e-9)
        np.testing.assert_allclose(point.effort, row[tau_cols], rtol=0, atol=1e-9)
    ((_, metrics),) = messages['/gait_planner/gait_metrics']
    for name in ('step_length', 'velocity', 'cost', 'max_abs_torque', 'cyclic_residual',
                 'min_cop_margin', 'solve_time_s'):
        assert getattr(metrics, name) == data[name], name
    assert metrics.iterations == data['iterations'] and metrics.feasible == data['success']
    ((_, status),) = messages['/gait_planner/status']
    assert status.data in result.stderr  # the message the CLI printed
    assert len(messages['/joint_states']) == len(sample_times(0.58, 100.0))  # one half step
