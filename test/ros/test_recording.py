"""write_plan_bag writes rosbag2 (MCAP) bags that independent readers read back unchanged."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import subprocess
import sys
import textwrap
from typing import Any, Iterator

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, TransformStamped, Vector3, Wrench
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from hardening_helpers import no_space_left, tree_digest
import pytest
from ros_helpers import assert_same, read_bag, REPO, typestore
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GaitRequest, GroundReaction, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.ros import recording
from spejbl_gait_planner.ros.bag_records import LATCHED, VOLATILE
from spejbl_gait_planner.ros.recording import serialized, tf_message, write_plan_bag
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

T0 = 1_700_000_000_123_456_789  # a log time [ns]
JOINTS = ['r_ankle_roll', 'r_ankle_pitch', 'r_knee', 'r_hip_pitch', 'r_hip_roll', 'r_hip_yaw']
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def _header(ns: int, frame_id: str = 'r_sole') -> Header:
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                  frame_id=frame_id)


def _trajectory() -> JointTrajectory:
    msg = JointTrajectory(header=_header(T0, 'base_link'), joint_names=JOINTS)
    for k in range(5):
        t = 0.58 * k / 4
        msg.points.append(JointTrajectoryPoint(
            positions=[0.1 * math.sin(t + j) for j in range(6)],
            velocities=[0.2 * math.cos(t + j) for j in range(6)],
            accelerations=[-0.3 * j * t for j in range(6)],
            effort=[1e-3 * (j - 2.5) * (k + 1) for j in range(6)],
            time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
    return msg


def _transform(child: str, x: float, qz: float, qw: float) -> TransformStamped:
    msg = TransformStamped(header=_header(T0 + 5, 'odom'), child_frame_id=child)
    msg.transform.translation = Vector3(x=x, y=-0.2, z=0.28)
    msg.transform.rotation.z, msg.transform.rotation.w = qz, qw
    return msg


def _profile() -> GroundReactionProfile:
    profile = GroundReactionProfile(header=_header(T0, 'r_sole'))
    for i in range(4):
        profile.samples.append(GroundReaction(
            time_from_start=Duration(sec=0, nanosec=145_000_000 * i), stance_frame_id='r_sole',
            wrench=Wrench(force=Vector3(x=0.3 * i, y=-0.1, z=20.9 + i),
                          torque=Vector3(x=0.01, y=-0.02 * i, z=0.003)),
            center_of_pressure=Point(x=0.05 + 0.01 * i, y=-0.002, z=0.0)))
    return profile


TRANSFORMS = [_transform('pelvis', 0.1, 0.38268343, 0.92387953),
              _transform('r_sole', 0.0, 0.0, 1.0)]
#: (stamp, topic, message, qos) of every type a plan bag holds, with two messages on a topic.
RECORDS = [
    (T0, '/robot_description', String(data='<robot name="spejbl"/> ✓'), LATCHED),
    (T0, '/gait_planner/plan_gait/request',
     GaitRequest(step_duration=0.58, constrain_velocity=True, target_velocity=0.1,
                 friction_coefficient=0.7, max_iterations=200, max_solve_time=60.0,
                 publish=True, record=True), VOLATILE),
    (T0, '/gait_planner/gait_metrics',
     GaitMetrics(header=_header(T0), feasible=False, step_length=float('nan'), cost=12.5,
                 iterations=42, solve_time_s=3.25), LATCHED),
    (T0, '/gait_planner/joint_trajectory', _trajectory(), LATCHED),
    (T0, '/gait_planner/ground_reaction', _profile(), LATCHED),
    (T0 + 10, '/joint_states', JointState(header=_header(T0 + 10), name=JOINTS,
                                          position=[0.01 * j for j in range(6)],
                                          effort=[0.25 * j for j in range(6)]), VOLATILE),
    (T0 + 10, '/tf', tf_message(TRANSFORMS), VOLATILE),
    (T0 + 2_000_000_000, '/joint_states',
     JointState(name=JOINTS[:1], position=[1.5], velocity=[-0.5], effort=[1e-3]), VOLATILE),
]


def _earlier_bag(root: Path) -> str:
    """Write a small bag ``root/earlier``; return the digest of everything in ``root``."""
    write_plan_bag(root / 'earlier', [(T0 + i, '/chatter', String(data=f'hello {i}'), VOLATILE)
                                      for i in range(3)], {})
    return tree_digest(root)


def _assert_only_earlier(root: Path, digest: str) -> None:
    """Nothing but the earlier bag, byte-identical and readable to the end."""
    assert sorted(p.name for p in root.iterdir()) == ['earlier']
    assert tree_digest(root) == digest
    assert len(read_bag(root / 'earlier')['/chatter']) == 3


def _metadata(bag_dir: Path) -> dict[str, Any]:
    return yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


@pytest.fixture(scope='module')
def bag_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Write RECORDS to a bag once for the read-back tests."""
    root = tmp_path_factory.mktemp('bags')
    bag = root / 'plan_0001'
    assert write_plan_bag(bag, RECORDS, {'planner': 'spejbl'}) == bag
    assert sorted(p.name for p in root.iterdir()) == ['plan_0001']  # nothing else left
    return bag


# -- round trip -------------------------------------------------------------------------------


def _assert_read_back(messages: dict[str, list[tuple[int, Any]]]) -> None:
    """Messages read back (topic -> [(stamp, message)]) equal RECORDS, in log-time order."""
    records = sorted(((s, t, m) for t, items in messages.items() for s, m in items),
                     key=lambda record: record[0])
    expected = sorted(RECORDS, key=lambda record: record[0])
    assert [(s, t) for s, t, _ in records] == [(s, t) for s, t, _, _ in expected]
    for (_, topic, got), (_, _, written, _) in zip(records, expected):
        if topic == '/tf':
            assert [t.child_frame_id for t in got.transforms] == ['pelvis', 'r_sole']
            for index, transform in enumerate(TRANSFORMS):
                assert_same(transform, got.transforms[index], f'/tf[{index}]')
        else:
            assert_same(written, got, topic)


def test_any_reader_reads_every_message_with_the_bags_own_types(bag_dir: Path) -> None:
    _assert_read_back(read_bag(bag_dir))  # AnyReader: the definitions in the bag, nothing else


def test_an_independent_typestore_reads_the_same(bag_dir: Path) -> None:
    _assert_read_back(read_bag(bag_dir, typestore()))  # types from msg_defs/, not the bag


def test_mcap_reader_decodes_from_the_schemas_alone(bag_dir: Path) -> None:
    with open(bag_dir / 'plan_0001_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        decoded = [(m.log_time, c.topic, msg) for _, c, m, msg in reader.iter_decoded_messages()]
        rosbag2 = {m.name: m.metadata for m in reader.iter_metadata()}['rosbag2']
    stats = summary.statistics
    assert stats.message_count == len(RECORDS) and stats.channel_count == 7
    assert (stats.message_start_time, stats.message_end_time) == (T0, T0 + 2_000_000_000)
    assert summary.chunk_indexes and all(c.compression == 'zstd' for c in summary.chunk_indexes)
    assert all(c.message_index_offsets for c in summary.chunk_indexes)
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {serialized(m)[0] for _, _, m, _ in RECORDS}
    assert all(s.encoding == 'ros2msg' for s in schemas.values())
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        (profile,) = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert profile['reliability'] == 'reliable' and profile['history'] == 'keep_last'
    assert yaml.safe_load(rosbag2['serialized_metadata'])['message_count'] == len(RECORDS)
    by_topic = {topic: msg for _, topic, msg in decoded}
    assert by_topic['/tf'].transforms[0].transform.rotation.w == pytest.approx(0.92387953)
    assert list(by_topic['/gait_planner/joint_trajectory'].points[4].effort) == list(
        _trajectory().points[4].effort)


def test_metadata_yaml_is_rosbag2_version_9(bag_dir: Path) -> None:
    info = _metadata(bag_dir)
    start, end = T0, T0 + 2_000_000_000
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['plan_0001_0.mcap']
    assert info['starting_time'] == {'nanoseconds_since_epoch': start}
    assert info['duration'] == {'nanoseconds': end - start}
    assert info['message_count'] == len(RECORDS) and info['custom_data'] == {'planner': 'spejbl'}
    assert info['files'] == [{'path': 'plan_0001_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': start},
                              'duration': {'nanoseconds': end - start},
                              'message_count': len(RECORDS)}]
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {n: t['message_count'] for n, t in topics.items()} == {
        t: sum(1 for r in RECORDS if r[1] == t) for _, t, _, _ in RECORDS}
    for _, topic, _, qos in RECORDS:
        meta = topics[topic]['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['offered_qos_profiles'] == [{
            'history': 'keep_last', 'depth': 1 if qos == LATCHED else 10,
            'reliability': 'reliable',
            'durability': 'transient_local' if qos == LATCHED else 'volatile',
            'deadline': INFINITE, 'lifespan': INFINITE, 'liveliness': 'automatic',
            'liveliness_lease_duration': INFINITE, 'avoid_ros_namespace_conventions': False}]


def test_type_hashes_are_those_rosidl_generated(bag_dir: Path) -> None:
    """Each topic's type_description_hash equals the hash in the installed <Type>.json.

    The installed package is the one the recorder reads its definitions from
    (``recording.package_share``: the ament index, else next to the imported package).
    """
    checked = 0
    for entry in _metadata(bag_dir)['topics_with_message_count']:
        meta = entry['topic_metadata']
        package, _, name = meta['type'].split('/')
        generated = recording.package_share(package) / 'msg' / f'{name}.json'
        if not generated.exists():  # tf2_msgs has no package here; rosbags' hash only
            assert meta['type_description_hash'].startswith('RIHS01_'), meta
            continue
        hashes = json.loads(generated.read_text())['type_hashes']
        assert meta['type_description_hash'] == hashes[0]['hash_string'], meta['type']
        checked += 1
    assert checked == 6


def test_rclpy_reads_the_recorded_bytes_back(bag_dir: Path) -> None:
    from rclpy.serialization import deserialize_message

    with open(bag_dir / 'plan_0001_0.mcap', 'rb') as stream:
        raw = {c.topic: m.data for _, c, m in make_reader(stream).iter_messages()}
    for _, topic, message, _ in RECORDS[:5]:  # the rclpy messages on single-message topics
        assert deserialize_message(raw[topic], type(message)) == message or topic.endswith(
            'gait_metrics'), topic  # NaN != NaN: the metrics are compared field by field below
    metrics = deserialize_message(raw['/gait_planner/gait_metrics'], GaitMetrics)
    assert_same(RECORDS[2][2], metrics, 'metrics')


def test_only_the_message_bytes_are_recorded() -> None:
    """rmw_fastrtps pads its buffer after an empty float64 sequence; the pad is not recorded."""
    from rclpy.serialization import serialize_message

    state = RECORDS[5][2]
    assert len(state.velocity) == 0
    published = bytes(serialize_message(state))
    type_name, data = serialized(state)
    assert len(published) == len(data) + 8 and published.startswith(data)
    store = typestore()  # rosbags' own encoding of the same message has the same length
    assert len(store.serialize_cdr(store.deserialize_cdr(data, type_name), type_name)) == len(data)


# -- invalid records --------------------------------------------------------------------------


@pytest.mark.parametrize('record, match', [
    ((T0, '/t', PlanGait.Request(), VOLATILE), 'not a ROS 2 message.*PlanGait_Request'),
    ((T0, '/t', {'data': 'x'}, VOLATILE), 'not a ROS 2 message.*dict'),
    ((T0, '/t', String(), 'sometimes'), "'sometimes'"),
    ((-1, '/t', String(), VOLATILE), r'stamp.*\(got -1\)'),
    ((1.5, '/t', String(), VOLATILE), r'stamp.*\(got 1.5\)'),
])
def test_invalid_record_aborts_with_offending_value(tmp_path: Path, record: tuple,
                                                    match: str) -> None:
    digest = _earlier_bag(tmp_path)
    with pytest.raises(RecordingError, match=match):
        write_plan_bag(tmp_path / 'bad', [(T0, '/ok', String(), VOLATILE), record], {})
    _assert_only_earlier(tmp_path, digest)


def test_topic_keeps_its_type(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match='/t is recorded as std_msgs/msg/String, not sensor'):
        write_plan_bag(tmp_path / 'bag', [(T0, '/t', String(), VOLATILE),
                                          (T0, '/t', JointState(), VOLATILE)], {})
    assert list(tmp_path.iterdir()) == []


def test_custom_data_must_be_strings(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match='3'):
        write_plan_bag(tmp_path / 'bag', RECORDS[:1], {'count': 3})  # type: ignore[dict-item]
    assert list(tmp_path.iterdir()) == []


# -- atomicity and failures -------------------------------------------------------------------


def test_failure_midway_leaves_nothing_and_keeps_other_bags(tmp_path: Path) -> None:
    digest = _earlier_bag(tmp_path)

    def records() -> Iterator[tuple[int, str, Any, str]]:
        yield from RECORDS[:3]
        partials = [p for p in tmp_path.iterdir() if p.name.startswith('.failed.')]
        assert len(partials) == 1 and list(partials[0].rglob('*.mcap'))
        raise ZeroDivisionError('boom')

    with pytest.raises(RecordingError, match='ZeroDivisionError: boom'):
        write_plan_bag(tmp_path / 'failed', records(), {})
    _assert_only_earlier(tmp_path, digest)


def test_a_directory_appearing_while_recording_is_not_replaced(tmp_path: Path) -> None:
    def records() -> Iterator[tuple[int, str, Any, str]]:
        yield from RECORDS[:2]
        (tmp_path / 'race').mkdir()
        (tmp_path / 'race' / 'theirs').write_text('keep')

    with pytest.raises(RecordingError, match='appeared'):
        write_plan_bag(tmp_path / 'race', records(), {})
    assert sorted(p.name for p in tmp_path.iterdir()) == ['race']
    assert [p.name for p in (tmp_path / 'race').iterdir()] == ['theirs']


def test_unwritable_location_raises_with_path(tmp_path: Path) -> None:
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('a regular file')
    bag_dir = blocker / 'bags' / 'plan'
    with pytest.raises(RecordingError, match=f'cannot create bag {bag_dir}'):
        write_plan_bag(bag_dir, RECORDS, {})
    assert blocker.read_text() == 'a regular file'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['not_a_dir']


def test_failure_while_flushing_aborts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    digest = _earlier_bag(tmp_path)

    monkeypatch.setattr(recording, '_sync', no_space_left)
    with pytest.raises(RecordingError, match='No space left'):
        write_plan_bag(tmp_path / 'late', RECORDS, {})
    _assert_only_earlier(tmp_path, digest)


def test_file_size_limit_midway_raises_and_keeps_earlier_bags(tmp_path: Path) -> None:
    digest = _earlier_bag(tmp_path)
    script = textwrap.dedent("""
        import os, resource, signal, sys
        from pathlib import Path
        from std_msgs.msg import UInt8MultiArray
        from spejbl_gait_planner.errors import RecordingError
        from spejbl_gait_planner.ros.bag_records import VOLATILE
        from spejbl_gait_planner.ros.recording import write_plan_bag

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))
        written = 0

        def records():
            global written
            for i in range(60):
                yield (10 + i, "/blob", UInt8MultiArray(data=os.urandom(32 * 1024)), VOLATILE)
                written += 1

        try:
            write_plan_bag(Path(sys.argv[1]), records(), {})
        except RecordingError as exc:
            print(f"RecordingError after {written}: {exc}")
            sys.exit(3)
        """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    result = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'big')], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 3, result.stdout + result.stderr
    assert 'Errno 27' in result.stdout and str(tmp_path / 'big') in result.stdout  # EFBIG
    written = int(result.stdout.split('after ')[1].split(':')[0])
    assert 0 < written < 60  # failed in the middle, when the first 1 MiB chunk went to disk
    _assert_only_earlier(tmp_path, digest)
