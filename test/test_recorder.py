"""The bag recorder writes rosbag2 (MCAP) bags that independent readers read back unchanged."""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap
from typing import Any

from builtin_interfaces.msg import Duration, Time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg
from ros_helpers import assert_same, MSG_DEFS, REPO, typestore as jazzy_typestore
from sensor_msgs.msg import JointState
from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.recorder import (
    BagWriter, DefinitionLibrary, message_definition, read_bag_summary, ros_type_name,
    TopicQos)
from spejbl_gait_planner.recorder import bag_writer as bag_writer_module
from spejbl_gait_planner.recorder.definitions import (
    field_dependencies, SEPARATOR, TF_MESSAGE_HASH, TypeName)
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

T0 = 1_700_000_000_123_456_789  # a log time [ns]
JOINTS = ['r_ankle_roll', 'r_ankle_pitch', 'r_knee', 'r_hip_pitch', 'r_hip_roll', 'r_hip_yaw']


# -- fixtures and helpers ---------------------------------------------------------------------


@pytest.fixture(scope='module')
def typestore() -> Any:
    """Build a rosbags Jazzy typestore with the spejbl_gait_msgs types parsed from msg_defs/."""
    return jazzy_typestore()


@pytest.fixture()
def msg_defs_prefix(tmp_path: Path) -> Path:
    """Make an install prefix holding the msg_defs interface files (no build needed)."""
    share = tmp_path / 'prefix' / 'share' / 'spejbl_gait_msgs'
    shutil.copytree(MSG_DEFS / 'msg', share / 'msg')
    shutil.copytree(MSG_DEFS / 'srv', share / 'srv')
    return tmp_path / 'prefix'


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int, frame_id: str = 'r_sole') -> Header:
    return Header(stamp=_stamp(ns), frame_id=frame_id)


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


def _joint_state() -> JointState:
    return JointState(header=_header(T0 + 1000), name=JOINTS,
                      position=[0.01 * j for j in range(6)],
                      velocity=[-0.5 + 0.1 * j for j in range(6)],
                      effort=[0.25 * j for j in range(6)])


def _tf_message() -> dict[str, Any]:
    return {'transforms': [
        {'header': {'stamp': {'sec': 1_700_000_000, 'nanosec': 5}, 'frame_id': 'odom'},
         'child_frame_id': 'base_link',
         'transform': {'translation': {'x': 0.1, 'y': -0.2, 'z': 0.28},
                       'rotation': {'x': 0.0, 'y': 0.0, 'z': 0.38268343, 'w': 0.92387953}}},
        {'header': {'stamp': {'sec': 1_700_000_000, 'nanosec': 6}, 'frame_id': 'base_link'},
         'child_frame_id': 'r_sole',
         'transform': {'translation': {'x': 0.0, 'y': -0.07, 'z': -0.28},
                       'rotation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}},
    ]}


def _tree_digest(root: Path) -> dict[str, str]:
    """sha256 of every file under root, by relative path."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob('*')) if p.is_file()}


def _write_simple_bag(bag_dir: Path, count: int = 3) -> Path:
    with BagWriter(bag_dir) as bag:
        for i in range(count):
            bag.write('/chatter', 'std_msgs/msg/String', String(data=f'hello {i}'),
                      T0 + i * 1_000_000)
    return bag_dir


# -- definitions ------------------------------------------------------------------------------


def test_joint_trajectory_schema_holds_every_dependency_once() -> None:
    text = message_definition('trajectory_msgs/msg/JointTrajectory')
    lines = text.splitlines()
    assert lines[0].startswith('#') or lines[0].startswith('std_msgs/Header header')
    for block in ('std_msgs/Header', 'builtin_interfaces/Time',
                  'trajectory_msgs/JointTrajectoryPoint', 'builtin_interfaces/Duration'):
        assert lines.count(f'MSG: {block}') == 1, block
        assert lines[lines.index(f'MSG: {block}') - 1] == SEPARATOR
    assert len(SEPARATOR) == 80 and set(SEPARATOR) == {'='}
    assert lines.count(SEPARATOR) == 4
    assert 'JointTrajectoryPoint[] points' in text


def test_field_dependencies_resolve_header_package_and_builtins() -> None:
    text = textwrap.dedent("""\
        # a comment with geometry_msgs/Pose in it
        Header header
        string<=8 short_name
        string[<=3] names
        float64[36] covariance
        int32 LIMIT=3
        string TAG="#not/AComment"
        GroundReaction[] samples
        geometry_msgs/msg/Point[<=4] corners
        builtin_interfaces/Duration time_from_start
        GroundReaction again
        """)
    deps = field_dependencies(text, 'spejbl_gait_msgs')
    assert [d.full for d in deps] == [
        'std_msgs/msg/Header', 'spejbl_gait_msgs/msg/GroundReaction',
        'geometry_msgs/msg/Point', 'builtin_interfaces/msg/Duration']


def test_service_request_schema_is_the_request_part(msg_defs_prefix: Path) -> None:
    library = DefinitionLibrary([msg_defs_prefix, Path(sys.prefix)])
    request = library.schema_text('spejbl_gait_msgs/srv/PlanGait_Request')
    assert 'bool record' in request and 'float64 step_duration' in request
    assert 'bool success' not in request and '---' not in request
    response = library.schema_text('spejbl_gait_msgs/srv/PlanGait_Response')
    assert 'bool success' in response and 'bool record' not in response
    for block in ('trajectory_msgs/JointTrajectory', 'spejbl_gait_msgs/GroundReactionProfile',
                  'spejbl_gait_msgs/GroundReaction', 'spejbl_gait_msgs/GaitMetrics',
                  'geometry_msgs/Wrench', 'std_msgs/Header'):
        assert response.splitlines().count(f'MSG: {block}') == 1, block
    with pytest.raises(RecordingError, match='_Request'):
        TypeName.parse('spejbl_gait_msgs/srv/PlanGait')


def test_missing_definition_names_type_and_places_searched(tmp_path: Path) -> None:
    library = DefinitionLibrary([tmp_path], register_defaults=False)
    with pytest.raises(RecordingError, match=r'nosuch_msgs/msg/Thing.*nosuch_msgs'):
        library.schema_text('nosuch_msgs/msg/Thing')
    with pytest.raises(RecordingError, match='pkg/msg/Type'):
        library.schema_text('not a type')


def test_type_hashes_agree_with_rosbags(typestore: Any) -> None:
    library = DefinitionLibrary()
    assert TF_MESSAGE_HASH == typestore.hash_rihs01('tf2_msgs/msg/TFMessage')
    assert library.type_hash('tf2_msgs/msg/TFMessage') == TF_MESSAGE_HASH
    for name in ('trajectory_msgs/msg/JointTrajectory', 'sensor_msgs/msg/JointState',
                 'std_msgs/msg/String'):
        assert library.type_hash(name) == typestore.hash_rihs01(name), name


# -- round trip -------------------------------------------------------------------------------


def test_round_trip_standard_types(tmp_path: Path, typestore: Any) -> None:
    bag_dir = tmp_path / 'bags' / 'plan_0001'
    trajectory, state, tf = _trajectory(), _joint_state(), _tf_message()
    written = [
        ('/gait/status', 'std_msgs/msg/String', String(data='planned ✓'), T0 + 5, None),
        ('/joint_states', 'sensor_msgs/msg/JointState', state, T0 + 10, None),
        ('/gait/trajectory', 'trajectory_msgs/msg/JointTrajectory', trajectory, T0 + 20,
         'reliable_transient_local'),
        ('/tf', 'tf2_msgs/msg/TFMessage', tf, T0 + 30, None),
        ('/joint_states', 'sensor_msgs/msg/JointState', state, T0 + 2_000_000_000, None),
    ]
    with BagWriter(bag_dir) as bag:
        for topic, type_name, msg, stamp, qos in written:
            bag.write(topic, type_name, msg, stamp, qos=qos or 'reliable_volatile',
                      publish_time_ns=stamp - 3)
        assert not bag_dir.exists() and not bag.committed
    assert bag.committed and bag.close() == bag_dir  # closing again is harmless
    assert sorted(p.name for p in bag_dir.iterdir()) == ['metadata.yaml', 'plan_0001_0.mcap']
    umask = os.umask(0o022)
    os.umask(umask)
    assert bag_dir.stat().st_mode & 0o777 == 0o777 & ~umask
    assert sorted(p.name for p in bag_dir.parent.iterdir()) == ['plan_0001']

    # Independent reader 1: rosbags (its own typestore, not the schemas in the file).
    with Reader(bag_dir) as reader:
        assert reader.message_count == len(written)
        read = [(c.topic, c.msgtype, typestore.deserialize_cdr(raw, c.msgtype), ts)
                for c, ts, raw in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert [(t, n, s) for t, n, _, s in read] == [(t, n, s) for t, n, _, s, _ in written]
    for (_, _, msg, _, _), (topic, _, got, _) in zip(written, read):
        assert_same(msg, got, topic)
    latched = qos['/gait/trajectory'][0]
    assert latched.durability.name == 'TRANSIENT_LOCAL' and latched.depth == 1
    assert latched.reliability.name == 'RELIABLE'
    assert qos['/tf'][0].durability.name == 'VOLATILE'

    # Independent reader 2: mcap + mcap_ros2 decoding from the schema texts in the file.
    with open(bag_dir / 'plan_0001_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(written)
        assert summary.statistics.channel_count == 4 and summary.statistics.schema_count == 4
        assert summary.chunk_indexes and all(c.compression == 'zstd'
                                             for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {n for _, n, _, _, _ in written}
        assert all(s.encoding == 'ros2msg' for s in schemas.values())
        assert schemas['trajectory_msgs/msg/JointTrajectory'].data.decode() == \
            message_definition('trajectory_msgs/msg/JointTrajectory')
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert profiles[0]['reliability'] == 'reliable'
            assert profiles[0]['history'] == 'keep_last'
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        decoded = list(reader.iter_decoded_messages())
        assert [m.log_time for _, _, m, _ in decoded] == [s for _, _, _, s, _ in written]
        assert [m.publish_time for _, _, m, _ in decoded] == [s - 3 for *_, s, _ in written]
        tf_read = decoded[3][3]
        assert tf_read.transforms[1].child_frame_id == 'r_sole'
        assert tf_read.transforms[0].transform.rotation.w == pytest.approx(0.92387953)
        assert list(decoded[2][3].points[4].effort) == list(trajectory.points[4].effort)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert yaml.safe_load(metadata['rosbag2']['serialized_metadata'])['message_count'] == 5


def test_round_trip_custom_interfaces(tmp_path: Path, typestore: Any) -> None:
    msgs = pytest.importorskip('spejbl_gait_msgs.msg')
    srv = pytest.importorskip('spejbl_gait_msgs.srv')
    from geometry_msgs.msg import Point, Vector3, Wrench

    metrics = msgs.GaitMetrics(header=_header(T0), feasible=True, step_duration=0.58,
                               step_length=0.06, velocity=0.06 / 0.58, cost=12.5,
                               mean_normal_force=20.98, max_abs_torque=0.31,
                               max_abs_joint_velocity=2.5, min_torque_margin=0.12,
                               min_velocity_margin=0.3, min_joint_limit_margin=0.05,
                               min_cop_margin=0.004, min_friction_margin=1.5,
                               min_impact_friction_margin=0.02, min_clearance=0.003,
                               cyclic_residual=1e-9, iterations=42, solve_time_s=3.25)
    profile = msgs.GroundReactionProfile(header=_header(T0, 'r_sole'))
    for i in range(4):
        profile.samples.append(msgs.GroundReaction(
            time_from_start=Duration(sec=0, nanosec=145_000_000 * i), stance_frame_id='r_sole',
            wrench=Wrench(force=Vector3(x=0.3 * i, y=-0.1, z=20.9 + i),
                          torque=Vector3(x=0.01, y=-0.02 * i, z=0.003)),
            center_of_pressure=Point(x=0.05 + 0.01 * i, y=-0.002, z=0.0)))
    request = srv.PlanGait.Request(step_duration=0.58, constrain_velocity=True,
                                   target_velocity=0.1, friction_coefficient=0.7,
                                   max_iterations=200, max_solve_time=60.0, publish=True,
                                   record=True)
    assert ros_type_name(request) == 'spejbl_gait_msgs/srv/PlanGait_Request'
    written = [('/gait/metrics', 'spejbl_gait_msgs/msg/GaitMetrics', metrics),
               ('/gait/ground_reaction', 'spejbl_gait_msgs/msg/GroundReactionProfile', profile),
               ('/plan_gait/request', 'spejbl_gait_msgs/srv/PlanGait_Request', request)]
    bag_dir = tmp_path / 'custom'
    with BagWriter(bag_dir) as bag:
        for i, (topic, type_name, msg) in enumerate(written):
            bag.write(topic, type_name, msg, T0 + i, qos='reliable_transient_local')
    with Reader(bag_dir) as reader:
        read = [(c.topic, typestore.deserialize_cdr(raw, c.msgtype)) for c, _, raw in
                reader.messages()]
    assert [t for t, _ in read] == [t for t, _, _ in written]
    for (topic, _, msg), (_, got) in zip(written, read):
        assert_same(msg, got, topic)
    with open(bag_dir / 'custom_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    schemas = {s.name: s.data.decode() for s in summary.schemas.values()}
    request_schema = schemas['spejbl_gait_msgs/srv/PlanGait_Request']
    assert 'bool record' in request_schema and 'bool success' not in request_schema
    # The schema text alone is enough for a reader that knows nothing of spejbl_gait_msgs.
    for name, text in schemas.items():
        assert len(get_types_from_msg(text, name)) == 1 + text.count('\nMSG: '), name


def test_metadata_yaml_agrees_with_mcap(tmp_path: Path) -> None:
    bag_dir = tmp_path / 'meta'
    stamps = {'/a': [T0 + 7, T0 + 3_000_000_000], '/b': [T0 + 1_000, T0 + 2_000, T0 + 3]}
    with BagWriter(bag_dir, custom_data={'planner': 'spejbl'}) as bag:
        bag.add_topic('/never', 'std_msgs/msg/String', 'reliable_transient_local')
        for topic, times in stamps.items():
            for t in times:
                bag.write(topic, 'std_msgs/msg/String', String(data=topic), t)
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    start, end = T0 + 3, T0 + 3_000_000_000
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['meta_0.mcap']
    assert info['starting_time'] == {'nanoseconds_since_epoch': start}
    assert info['duration'] == {'nanoseconds': end - start}
    assert info['message_count'] == 5
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['custom_data'] == {'planner': 'spejbl'}
    assert info['files'] == [{'path': 'meta_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': start},
                              'duration': {'nanoseconds': end - start}, 'message_count': 5}]
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {n: t['message_count'] for n, t in topics.items()} == {'/never': 0, '/a': 2, '/b': 3}
    never = topics['/never']['topic_metadata']
    assert never['type'] == 'std_msgs/msg/String' and never['serialization_format'] == 'cdr'
    assert never['type_description_hash'].startswith('RIHS01_')
    assert never['offered_qos_profiles'] == [{
        'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
        'durability': 'transient_local', 'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807}, 'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False}]

    with open(bag_dir / 'meta_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    stats = summary.statistics
    assert stats.message_count == info['message_count']
    assert (stats.message_start_time, stats.message_end_time) == (start, end)
    by_topic = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
    assert by_topic == {'/a': 2, '/b': 3}
    assert {c.topic for c in summary.channels.values()} == set(topics)

    bag_summary = read_bag_summary(bag_dir)
    assert bag_summary.message_count == 5 and bag_summary.starting_time_ns == start
    assert bag_summary.files == [bag_dir / 'meta_0.mcap']
    assert {n: t.message_count for n, t in bag_summary.topics.items()} == {
        '/never': 0, '/a': 2, '/b': 3}


def test_read_bag_summary_detects_disagreement(tmp_path: Path) -> None:
    bag_dir = _write_simple_bag(tmp_path / 'bag', count=3)
    path = bag_dir / 'metadata.yaml'
    path.write_text(path.read_text().replace('message_count: 3', 'message_count: 4'))
    with pytest.raises(RecordingError, match='4'):
        read_bag_summary(bag_dir)


def test_empty_bag_is_valid(tmp_path: Path) -> None:
    bag_dir = tmp_path / 'empty'
    with BagWriter(bag_dir) as bag:
        bag.add_topic('/gait/trajectory', 'trajectory_msgs/msg/JointTrajectory')
    with Reader(bag_dir) as reader:
        assert reader.message_count == 0
        assert [c.topic for c in reader.connections] == ['/gait/trajectory']


def test_qos_from_rclpy_profile() -> None:
    profile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert TopicQos.from_rclpy(profile) == TopicQos(durability='transient_local', depth=1)
    with pytest.raises(RecordingError, match="'sometimes'"):
        TopicQos(reliability='sometimes')


# -- atomicity and failures -------------------------------------------------------------------


def test_exception_in_block_leaves_nothing_and_keeps_other_bags(tmp_path: Path) -> None:
    earlier = _write_simple_bag(tmp_path / 'earlier')
    before = _tree_digest(tmp_path)
    with pytest.raises(ZeroDivisionError):
        with BagWriter(tmp_path / 'failed') as bag:
            bag.write('/chatter', 'std_msgs/msg/String', String(data='x' * 100), T0)
            partials = [p for p in tmp_path.iterdir() if p.name.startswith('.failed.')]
            assert len(partials) == 1 and partials[0].is_dir()
            raise ZeroDivisionError('boom')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['earlier']
    assert _tree_digest(tmp_path) == before
    assert read_bag_summary(earlier).message_count == 3


def test_existing_bag_is_never_overwritten(tmp_path: Path) -> None:
    earlier = _write_simple_bag(tmp_path / 'same')
    before = _tree_digest(earlier)
    with pytest.raises(RecordingError, match=str(earlier)):
        BagWriter(earlier)
    assert _tree_digest(earlier) == before
    # A directory created by someone else while recording is not replaced either.
    bag = BagWriter(tmp_path / 'race')
    bag.write('/chatter', 'std_msgs/msg/String', String(data='x'), T0)
    (tmp_path / 'race').mkdir()
    with pytest.raises(RecordingError, match='appeared'):
        bag.close()
    assert list((tmp_path / 'race').iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ['race', 'same']


def test_unwritable_location_raises_with_path(tmp_path: Path) -> None:
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('a regular file')
    bag_dir = blocker / 'bags' / 'plan'
    with pytest.raises(RecordingError, match=str(bag_dir)):
        BagWriter(bag_dir)
    assert blocker.read_text() == 'a regular file'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['not_a_dir']


def test_failure_while_closing_aborts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    earlier = _write_simple_bag(tmp_path / 'earlier')
    before = _tree_digest(tmp_path)

    def broken(path: Path, data: bytes) -> None:
        raise OSError(28, 'No space left on device', str(path))

    monkeypatch.setattr(bag_writer_module, '_write_file', broken)
    with pytest.raises(RecordingError, match='No space left'):
        with BagWriter(tmp_path / 'late') as bag:
            bag.write('/chatter', 'std_msgs/msg/String', String(data='x'), T0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['earlier']
    assert _tree_digest(tmp_path) == before
    assert read_bag_summary(earlier).message_count == 3


def test_file_size_limit_midway_raises_and_keeps_earlier_bags(tmp_path: Path) -> None:
    earlier = _write_simple_bag(tmp_path / 'earlier')
    before = _tree_digest(tmp_path)
    script = textwrap.dedent("""
        import os, resource, signal, sys
        from pathlib import Path
        from std_msgs.msg import UInt8MultiArray
        from spejbl_gait_planner.errors import RecordingError
        from spejbl_gait_planner.recorder import BagWriter

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))
        written = 0
        try:
            with BagWriter(Path(sys.argv[1]), chunk_size=64 * 1024) as bag:
                for i in range(40):
                    msg = UInt8MultiArray(data=os.urandom(32 * 1024))
                    bag.write("/blob", "std_msgs/msg/UInt8MultiArray", msg, 10 + i)
                    written += 1
        except RecordingError as exc:
            print(f"RecordingError after {written}: {exc}")
            sys.exit(3)
        sys.exit(0)
        """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    result = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'big')], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 3, result.stdout + result.stderr
    assert 'Errno 27' in result.stdout and str(tmp_path / 'big') in result.stdout  # EFBIG
    written = int(result.stdout.split('after ')[1].split(':')[0])
    assert 0 < written < 40
    assert sorted(p.name for p in tmp_path.iterdir()) == ['earlier']
    assert _tree_digest(tmp_path) == before
    assert read_bag_summary(earlier).message_count == 3


@pytest.mark.parametrize('topic, type_name, message, stamp, match', [
    ('/t', 'std_msgs/msg/String', JointState(), T0, 'is a sensor_msgs/msg/JointState'),
    ('/t', 'tf2_msgs/msg/TFMessage', {'transform': []}, T0, "no field 'transform'"),
    ('/t', 'tf2_msgs/msg/TFMessage',
     {'transforms': [{'child_frame': 'x'}]}, T0, r"transforms\[0\].*'child_frame'"),
    ('/t', 'std_msgs/msg/String', String(), -1, 'stamp_ns.*-1'),
    ('/t', 'std_msgs/msg/String', String(), 1.5, 'stamp_ns.*1.5'),
    ('no_slash', 'std_msgs/msg/String', String(), T0, "'no_slash'"),
    ('/t', 'std_msgs/String/x', String(), T0, "'std_msgs/String/x'"),
    ('/t', 'std_msgs/msg/String', b'\x07\x07', T0, 'not CDR'),
    ('/t', 'nosuch_msgs/msg/Thing', b'\x00\x01\x00\x00', T0, 'nosuch_msgs/msg/Thing'),
])
def test_invalid_write_aborts_with_offending_value(tmp_path: Path, topic: str, type_name: str,
                                                   message: Any, stamp: Any,
                                                   match: str) -> None:
    bag = BagWriter(tmp_path / 'bad')
    with pytest.raises(RecordingError, match=match):
        bag.write(topic, type_name, message, stamp)
    assert list(tmp_path.iterdir()) == []
    assert bag.closed
    with pytest.raises(RecordingError, match='aborted'):
        bag.close()


def test_topic_keeps_its_type_and_qos(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match='std_msgs/msg/String'):
        with BagWriter(tmp_path / 'bag') as bag:
            bag.write('/t', 'std_msgs/msg/String', String(), T0)
            bag.write('/t', 'sensor_msgs/msg/JointState', JointState(), T0)
    with pytest.raises(RecordingError, match='transient_local'):
        with BagWriter(tmp_path / 'bag') as bag:
            bag.write('/t', 'std_msgs/msg/String', String(), T0, qos='reliable_transient_local')
            bag.write('/t', 'std_msgs/msg/String', String(), T0, qos='reliable_volatile')
    assert list(tmp_path.iterdir()) == []


def test_raw_cdr_bytes_are_recorded_verbatim(tmp_path: Path, typestore: Any) -> None:
    from rclpy.serialization import serialize_message

    data = serialize_message(_trajectory())
    with BagWriter(tmp_path / 'raw', compression='lz4') as bag:
        bag.write('/gait/trajectory', 'trajectory_msgs/msg/JointTrajectory', data, T0)
    with Reader(tmp_path / 'raw') as reader:
        (_, _, raw), = list(reader.messages())
    assert bytes(raw) == bytes(data)
