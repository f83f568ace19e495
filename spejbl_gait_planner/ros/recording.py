"""Record a planning request and its outcome to a rosbag2 bag (MCAP storage) with rosbags.

rosbags' rosbag2 ``Writer`` (version 9, MCAP storage) writes zstd-compressed chunks with chunk
and message indexes, statistics and a summary, and ``metadata.yaml`` with each topic's
``offered_qos_profiles`` and ``type_description_hash``. Schemas and hashes come from a rosbags
typestore (the Jazzy types rosbags ships plus the installed ``spejbl_gait_msgs`` ``.msg``
files); rclpy messages are serialised by ``rclpy.serialization`` (the CDR of the middleware),
rosbags messages (``tf2_msgs/msg/TFMessage``, which has no rclpy package here) by the typestore.

A plan's bag (:func:`record_plan`) holds, at the plan's stamp, ``/robot_description`` (URDF),
``/gait_planner/plan_gait/request`` (``spejbl_gait_msgs/msg/GaitRequest``; volatile),
``/gait_planner/status`` (``std_msgs/msg/String``), ``/gait_planner/gait_metrics`` and, when
the outcome has a solution (also an infeasible one, for review), ``.../joint_trajectory`` and
``.../ground_reaction``; these are latched (reliable, transient local, depth 1). Volatile, along
the walk: ``/gait_planner/ground_reaction_samples`` at ``stamp + time_from_start``, and
``/joint_states`` with ``/tf`` (odom -> pelvis) along the recorded walk's half steps.

A bag is written in a hidden sibling ``.<name>.<random>.partial`` and renamed to ``<name>``
when complete; a failure removes the partial directory and raises ``RecordingError``. The
node's bag names and partial-directory clean-up are in
:mod:`spejbl_gait_planner.ros.bag_directory`.

The ``spejbl_gait_msgs`` definitions are found through the ament index when
``AMENT_PREFIX_PATH`` is set, else next to the imported ``spejbl_gait_msgs`` package (the
install prefix holding its ``share/spejbl_gait_msgs/msg``), so a node started without the
ROS environment (e.g. ``.venv/bin/gait_planner_node`` alone) records too.
"""

from __future__ import annotations

from contextlib import suppress
import ctypes
import errno
from functools import cache
import importlib.util
import os
from pathlib import Path
import shutil
import sys
import time
from typing import Any, Callable, Sequence

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import serialize_message
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from std_msgs.msg import String

from spejbl_gait_planner.ros.bag_directory import partial_path
from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.planning import PlanOutcome, PlanRequest
from spejbl_gait_planner.walk.chain import walk_samples
from spejbl_gait_planner.ros.bag_records import bag_records, LATCHED, Record, VOLATILE
from spejbl_gait_planner.ros.messages import gait_request_message, MessageSettings, plan_messages
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf

_INFINITE = QosTime(9223372036, 854775807)  # rmw's RMW_DURATION_INFINITE as rosbag2 writes it
#: Offered QoS recorded per topic: latched (TRANSIENT_LOCAL, depth 1) or reliable volatile.
QOS_PROFILES = {
    name: Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability, _INFINITE,
              _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)
    for name, depth, durability in ((LATCHED, 1, QosDurability.TRANSIENT_LOCAL),
                                    (VOLATILE, 10, QosDurability.VOLATILE))}

METADATA_FILE = 'metadata.yaml'
Recorder = Callable[[Path, list[Record], dict[str, str]], Path]
"""``recorder(bag_dir, records, custom_metadata) -> bag path`` (like :func:`write_plan_bag`)."""
_CUSTOM_PACKAGES = ('spejbl_gait_msgs',)
_RENAME_EXCHANGE = 2  # linux/fs.h


# -- types and serialisation ------------------------------------------------------------------


def package_share(package: str) -> Path:
    """Return the ``share/<package>`` directory of an installed interface package.

    The ament index answers when ``AMENT_PREFIX_PATH`` is set; without it (or when the index
    does not know the package) the share directory is looked for in the install prefixes
    above the imported Python package (``<prefix>/lib/python3.X/site-packages/<package>``),
    then in ``sys.prefix``. The first candidate is returned when none holds ``msg/``.
    """
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, LookupError, ValueError, OSError):  # no (usable) index
        pass
    candidates = []
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        candidates += [prefix / 'share' / package for prefix in Path(spec.origin).parents]
    candidates.append(Path(sys.prefix) / 'share' / package)
    for candidate in candidates:
        if (candidate / 'msg').is_dir():
            return candidate
    return candidates[-1]


@cache
def interface_typestore() -> Any:
    """Rosbags typestore: Jazzy's types plus ``spejbl_gait_msgs`` from its installed files.

    Raises:
        RecordingError: the interface files are not installed.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in _CUSTOM_PACKAGES:
        share = package_share(package)
        files = sorted((share / 'msg').glob('*.msg'))
        if not files:
            raise RecordingError(f'no .msg files of {package} in {share}')
        for path in files:
            types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
    store.register(types)
    return store


def tf_message(transforms: Sequence[TransformStamped]) -> Any:
    """``tf2_msgs/msg/TFMessage`` of rclpy transforms, as a rosbags message (exact copies)."""
    store = interface_typestore()
    return store.types['tf2_msgs/msg/TFMessage'](transforms=[
        store.deserialize_cdr(serialize_message(t), 'geometry_msgs/msg/TransformStamped')
        for t in transforms])


def serialized(message: Any) -> tuple[str, bytes]:
    """``pkg/msg/Type`` and CDR bytes of an rclpy message (as published) or a rosbags message.

    Raises:
        RecordingError: ``message`` is neither, e.g. a service's ``_Request`` (bags carry
            message types only, which every reader resolves).
    """
    cls = type(message)
    if hasattr(cls, '__msgtype__'):
        return cls.__msgtype__, bytes(interface_typestore().serialize_cdr(message,
                                                                          cls.__msgtype__))
    parts = cls.__module__.split('.')
    if len(parts) < 2 or parts[1] != 'msg' or not hasattr(cls, 'get_fields_and_field_types'):
        raise RecordingError(f'not a ROS 2 message (bags record pkg/msg types): '
                             f'{cls.__module__}.{cls.__qualname__} ({message!r:.80})')
    type_name, data = f'{parts[0]}/msg/{cls.__name__}', bytes(serialize_message(message))
    # rmw_fastrtps gives its size estimate as the length (after an empty float64 sequence, 8
    # bytes more than the message, not zeroed), and strict readers (rosbags) refuse the extra
    # bytes: keep those the message's definition decodes.
    msgdef = interface_typestore().get_msgdef(type_name)
    decode = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    _, end = decode(memoryview(data)[4:], 0, msgdef.cls, interface_typestore())
    return type_name, data[:4 + end]


# -- writing ----------------------------------------------------------------------------------


def write_plan_bag(bag_dir: Path, records: Sequence[Record], custom: dict[str, str]) -> Path:
    """Write ``records`` to the bag ``bag_dir`` atomically; return ``bag_dir``.

    An older bag at ``bag_dir`` (a directory with ``metadata.yaml``, or an empty one) is
    replaced by an atomic exchange of the two directories (where the file system cannot
    exchange: two renames that restore the old bag on failure).

    Args:
        bag_dir: the final bag directory; its parent is created.
        records: (stamp [ns], topic, rclpy or rosbags message, ``LATCHED`` or ``VOLATILE``);
            a topic's type and QoS are those of its first record.
        custom: ``custom_data`` of ``metadata.yaml``.

    Raises:
        RecordingError: a record is invalid, the bag cannot be written, or ``bag_dir`` exists
            and is not a bag; then nothing on disk has changed.
    """
    bag_dir = Path(bag_dir)
    replace = bag_dir.exists() or bag_dir.is_symlink()
    if replace:
        _check_replaceable(bag_dir)
    try:
        bag_dir.parent.mkdir(parents=True, exist_ok=True)
        partial = partial_path(bag_dir)
        partial.mkdir()
    except OSError as error:
        raise RecordingError(f'cannot create bag {bag_dir}: {error}') from error
    fresh = partial / f'{bag_dir.name}_0'  # rosbags names the MCAP file after its directory
    try:
        _write(fresh, records, custom)
        _sync(*fresh.iterdir(), fresh)
        if replace:
            _swap(fresh, bag_dir)  # the old bag ends up in the partial directory
        elif bag_dir.exists() or bag_dir.is_symlink():
            raise RecordingError('bag directory appeared while recording, not overwriting')
        else:
            os.rename(fresh, bag_dir)
    except RecordingError as error:
        raise RecordingError(f'bag {bag_dir} aborted: {error}') from error
    except Exception as error:  # noqa: BLE001 - any failure means no bag
        raise RecordingError(f'bag {bag_dir} aborted: {type(error).__name__}: {error}') from error
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    with suppress(OSError):  # the bag is complete; this only hastens its directory entry
        _sync(bag_dir.parent)
    return bag_dir


def _write(bag_dir: Path, records: Sequence[Record], custom: dict[str, str]) -> None:
    """Write a new bag with rosbags' rosbag2 Writer (MCAP storage, zstd chunks)."""
    writer = Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    with writer:
        connections: dict[str, Any] = {}
        for stamp, topic, message, qos in records:
            type_name, data = serialized(message)
            if topic not in connections:
                if qos not in QOS_PROFILES:
                    raise RecordingError(
                        f'{topic}: QoS must be one of {sorted(QOS_PROFILES)} (got {qos!r})')
                connections[topic] = writer.add_connection(
                    topic, type_name, typestore=interface_typestore(),
                    offered_qos_profiles=[QOS_PROFILES[qos]])
            if connections[topic].msgtype != type_name:
                raise RecordingError(
                    f'{topic} is recorded as {connections[topic].msgtype}, not {type_name}')
            if isinstance(stamp, bool) or not isinstance(stamp, int) or stamp < 0:
                raise RecordingError(f'{topic}: stamp must be an int >= 0 [ns] (got {stamp!r})')
            writer.write(connections[topic], stamp, data)


def _sync(*paths: Path) -> None:
    """Flush files and directories (their entries) to the disk."""
    for path in paths:
        descriptor = os.open(path, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def _check_replaceable(bag_dir: Path) -> None:
    """Raise unless ``bag_dir`` is a real directory holding a bag (or nothing)."""
    if bag_dir.is_symlink() or not bag_dir.is_dir():
        raise RecordingError(f'{bag_dir} exists and is not a bag directory; not replacing it')
    try:
        entries = [entry.name for entry in bag_dir.iterdir()]
    except OSError as error:
        raise RecordingError(f'cannot inspect {bag_dir}: {error}') from error
    if entries and METADATA_FILE not in entries:
        raise RecordingError(f'{bag_dir} exists and holds no {METADATA_FILE} (not a rosbag2 '
                             f'bag); not replacing it')


def _exchange(first: Path, second: Path) -> bool:
    """Atomically exchange two paths with renameat2(RENAME_EXCHANGE); False if unsupported."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    at_fdcwd = -100
    if renameat2(at_fdcwd, os.fsencode(first), at_fdcwd, os.fsencode(second),
                 _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def _swap(fresh: Path, bag_dir: Path) -> None:
    """Put the bag ``fresh`` at ``bag_dir`` and the old bag at ``fresh``."""
    if _exchange(fresh, bag_dir):
        return
    old = fresh.with_name('previous')
    os.rename(bag_dir, old)
    try:
        os.rename(fresh, bag_dir)
    except OSError:
        os.rename(old, bag_dir)
        raise


# -- a plan's bag -----------------------------------------------------------------------------


def record_plan(bag_dir: Path, request: PlanRequest, outcome: PlanOutcome, robot: RobotModel,
                stamp_ns: int | None = None, half_steps: int = 1, *,
                sample_rate: float = 100.0, playback_rate: float = 100.0,
                settings: MessageSettings = MessageSettings()) -> Path:
    """Write a request and its outcome to the bag ``bag_dir`` (see :func:`write_plan_bag`).

    The records are those of a node's plan bag (:func:`~.messages.bag_records`), built by
    the same code from the same walk (:func:`~spejbl_gait_planner.walk.chain.walk_samples`).

    Args:
        bag_dir: the final bag directory, e.g. ``out/bag``; an older bag there is replaced.
        request: the request as received.
        outcome: what :func:`~spejbl_gait_planner.planning.plan` returned for it.
        robot: the robot the plan was made for (its URDF is recorded).
        stamp_ns: stamp of the plan [ns since the epoch]; now if None.
        half_steps: half steps of the recorded walk (joint states and transforms), >= 1.
        sample_rate: sampling rate of the trajectory and the ground reaction [Hz].
        playback_rate: sampling rate of the joint states and transforms [Hz].
        settings: frames and trajectory options, as a node's parameters give them.

    Raises:
        RecordingError: the messages cannot be built or the bag cannot be written.
    """
    stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
    try:
        walk = recorded = None
        if outcome.solution is not None:
            walk = walk_samples(outcome.solution, half_steps, sample_rate)
            recorded = walk if playback_rate == sample_rate else walk_samples(
                outcome.solution, half_steps, playback_rate)
        messages = plan_messages(gait_request_message(request), outcome, stamp, settings,
                                 walk, recorded)
        records = bag_records(messages, String(data=robot_to_urdf(robot)), settings,
                              tf_message)
    except (ValueError, TypeError, AssertionError) as error:
        raise RecordingError(f'cannot build the messages of bag {bag_dir}: {error}') from error
    return write_plan_bag(Path(bag_dir), records, bag_metadata(outcome))


def bag_metadata(outcome: PlanOutcome) -> dict[str, str]:
    """Return the ``custom_data`` of a plan's bag: its success and its message."""
    return {'spejbl_gait_planner.success': str(bool(outcome.success)).lower(),
            'spejbl_gait_planner.message': outcome.message}
