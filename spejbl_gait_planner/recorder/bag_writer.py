"""Write rosbag2 bags (MCAP storage) without a ROS graph, atomically.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` (rosbag2 format version 9, as ROS 2
Jazzy writes it) and ``<name>_0.mcap`` (profile ``ros2``; schemas ``pkg/msg/Type`` of encoding
``ros2msg`` with the full dependent definitions; message encoding ``cdr``; channel metadata
``offered_qos_profiles`` and ``topic_type_hash``; chunked, compressed, with chunk and message
indexes, a Statistics record and a summary).

The bag is written into a hidden sibling directory and renamed to ``<name>`` only when it is
complete, so a reader never sees a partial bag: a failure removes the partial directory and
raises :class:`~spejbl_gait_planner.errors.RecordingError`; other bags are never touched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import operator
import os
from pathlib import Path
import re
import secrets
import shutil
import threading
from types import TracebackType
from typing import Any, Callable, Mapping

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer
import yaml

from ..errors import RecordingError
from .definitions import DefinitionLibrary, TypeName, default_library

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
LIBRARY = f'spejbl_gait_planner recorder; {LIBRARY_IDENTIFIER}'

# rmw's RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_DURATION = (9223372036, 854775807)

_RELIABILITY = ('reliable', 'best_effort', 'system_default', 'best_available')
_DURABILITY = ('volatile', 'transient_local', 'system_default', 'best_available')
_HISTORY = ('keep_last', 'keep_all', 'system_default')
_LIVELINESS = ('automatic', 'manual_by_topic', 'system_default', 'best_available')
_TOPIC_RE = re.compile(r'^(/[A-Za-z_][A-Za-z0-9_]*)+$')
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
_CDR_HEADERS = (b'\x00\x00', b'\x00\x01')  # big- and little-endian plain CDR encapsulation


@dataclass(frozen=True)
class TopicQos:
    """QoS profile a topic was offered with, as rosbag2 records it.

    Attributes:
        reliability: ``reliable`` or ``best_effort`` (or ``system_default``).
        durability: ``volatile`` or ``transient_local`` (latched) (or ``system_default``).
        history: ``keep_last`` or ``keep_all`` (or ``system_default``).
        depth: history depth [messages].
        deadline: (sec, nsec); rmw's infinite duration by default.
        lifespan: (sec, nsec); infinite by default.
        liveliness: ``automatic`` or ``manual_by_topic``.
        liveliness_lease_duration: (sec, nsec); infinite by default.
        avoid_ros_namespace_conventions: rmw flag, False for ROS topics.
    """

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'keep_last'
    depth: int = 10
    deadline: tuple[int, int] = INFINITE_DURATION
    lifespan: tuple[int, int] = INFINITE_DURATION
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple[int, int] = INFINITE_DURATION
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        """Check every policy value; raise RecordingError naming the offending one."""
        for name, allowed in (('reliability', _RELIABILITY), ('durability', _DURABILITY),
                              ('history', _HISTORY), ('liveliness', _LIVELINESS)):
            value = getattr(self, name)
            if value not in allowed:
                raise RecordingError(f'QoS {name} must be one of {allowed} (got {value!r})')
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise RecordingError(f'QoS depth must be an int >= 0 (got {self.depth!r})')
        for name in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            value = getattr(self, name)
            if (not isinstance(value, tuple) or len(value) != 2
                    or not all(isinstance(v, int) and v >= 0 for v in value)):
                raise RecordingError(f'QoS {name} must be (sec, nsec) ints >= 0 (got {value!r})')

    @classmethod
    def from_rclpy(cls, profile: Any) -> TopicQos:
        """Offered profile of an rclpy publisher, with defaults resolved as Fast DDS reports them.

        ``SYSTEM_DEFAULT`` reliability, durability and liveliness become ``reliable``,
        ``volatile`` and ``automatic``; zero (unspecified) durations become infinite.

        Args:
            profile: an ``rclpy.qos.QoSProfile``.
        """
        def policy(value: Any, default: str) -> str:
            name = str(getattr(value, 'name', value)).lower()
            return default if name == 'system_default' else name

        def duration(value: Any) -> tuple[int, int]:
            nanoseconds = int(getattr(value, 'nanoseconds', value))
            if nanoseconds <= 0:
                return INFINITE_DURATION
            return divmod(nanoseconds, 1_000_000_000)

        return cls(
            reliability=policy(profile.reliability, 'reliable'),
            durability=policy(profile.durability, 'volatile'),
            history=policy(profile.history, 'keep_last'),
            depth=int(profile.depth),
            deadline=duration(profile.deadline),
            lifespan=duration(profile.lifespan),
            liveliness=policy(profile.liveliness, 'automatic'),
            liveliness_lease_duration=duration(profile.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
        )

    def to_dict(self) -> dict[str, Any]:
        """One entry of rosbag2's ``offered_qos_profiles`` list (version 9: policies by name)."""
        def time(value: tuple[int, int]) -> dict[str, int]:
            return {'sec': value[0], 'nsec': value[1]}

        return {
            'history': self.history,
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': time(self.deadline),
            'lifespan': time(self.lifespan),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': time(self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }


QOS_PRESETS: dict[str, TopicQos] = {
    'reliable_transient_local': TopicQos(durability='transient_local', depth=1),
    'reliable_volatile': TopicQos(durability='volatile', depth=10),
}
"""Named profiles: latched (TRANSIENT_LOCAL, depth 1) and ordinary reliable topics."""


def resolve_qos(qos: str | TopicQos) -> TopicQos:
    """Return ``qos`` itself or the preset of that name.

    Raises:
        RecordingError: an unknown preset name or another type.
    """
    if isinstance(qos, TopicQos):
        return qos
    if isinstance(qos, str) and qos in QOS_PRESETS:
        return QOS_PRESETS[qos]
    raise RecordingError(
        f'qos must be a TopicQos or one of {sorted(QOS_PRESETS)} (got {qos!r})')


def qos_profiles_yaml(profiles: list[TopicQos]) -> str:
    """YAML text of a list of profiles, as rosbag2 stores it in MCAP channel metadata."""
    return yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False,
                          default_flow_style=False).rstrip('\n')


def ros_type_name(message: Any) -> str:
    """``pkg/msg/Type`` (or ``pkg/srv/Type_Request``) of an rclpy message instance.

    Raises:
        RecordingError: ``message`` is not an instance of a generated ROS 2 interface class.
    """
    cls = type(message)
    parts = cls.__module__.split('.')
    generated = hasattr(cls, 'get_fields_and_field_types')
    if len(parts) < 2 or parts[1] not in ('msg', 'srv') or not generated:
        raise RecordingError(
            f'not a ROS 2 message instance: {cls.__module__}.{cls.__qualname__} '
            f'({message!r:.80})')
    return f'{parts[0]}/{parts[1]}/{cls.__name__}'


def _make_partial_dir(bag_dir: Path) -> Path:
    """Create a new hidden sibling ``.<name>.<random>.partial`` of ``bag_dir`` (umask applies)."""
    for _ in range(100):
        candidate = bag_dir.with_name(f'.{bag_dir.name}.{secrets.token_hex(4)}.partial')
        try:
            candidate.mkdir(mode=0o777)
        except FileExistsError:
            continue
        return candidate
    raise FileExistsError(f'no free partial directory name next to {bag_dir}')


def _write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to a new file and flush it to the disk."""
    with open(path, 'xb') as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())


def _fsync_dir(path: Path) -> None:
    """Flush a directory entry to the disk (best effort where unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@dataclass
class _Topic:
    """State of one recorded topic (one MCAP channel)."""

    name: str
    type_name: TypeName
    qos: TopicQos
    channel_id: int
    type_hash: str
    count: int = 0
    encoder: Callable[[Any], bytes] | None = field(default=None, repr=False)


class BagWriter:
    """Context manager that writes one rosbag2 bag (MCAP storage) atomically.

    Example::

        with BagWriter(Path('bags') / 'plan_0001') as bag:
            bag.write('/gait/trajectory', 'trajectory_msgs/msg/JointTrajectory', msg,
                      stamp_ns, qos='reliable_transient_local')

    The methods may be called from several threads (they hold a lock).

    Args:
        bag_dir: final bag directory; must not exist yet. Its parent is created if needed.
        library: where definitions are found; the process-wide default if None.
        compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
        chunk_size: uncompressed chunk size [bytes] before a chunk is written out.
        custom_data: string key/values for ``custom_data`` in ``metadata.yaml``.

    Raises:
        RecordingError: ``bag_dir`` exists, or its partial directory cannot be created.
    """

    def __init__(self, bag_dir: Path | str, *, library: DefinitionLibrary | None = None,
                 compression: str = 'zstd', chunk_size: int = 1024 * 1024,
                 custom_data: Mapping[str, str] | None = None) -> None:
        self._bag_dir = Path(bag_dir)
        self._library = library if library is not None else default_library()
        if compression not in _COMPRESSION:
            raise RecordingError(
                f'compression must be one of {sorted(_COMPRESSION)} (got {compression!r})')
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise RecordingError(f'chunk_size must be a positive int [bytes] (got {chunk_size!r})')
        self._custom_data = dict(custom_data or {})
        for key, value in self._custom_data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise RecordingError(
                    f'custom_data keys and values must be strings (got {key!r}: {value!r})')
        name = self._bag_dir.name
        if not name or name in ('.', '..'):
            raise RecordingError(f'bag directory needs a name (got {str(bag_dir)!r})')
        if self._bag_dir.exists() or self._bag_dir.is_symlink():
            raise RecordingError(f'bag directory already exists, not overwriting: {self._bag_dir}')
        self._file_name = f'{name}_0.mcap'
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[TypeName, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._closed = False
        self._committed = False
        self._stream: Any = None
        self._partial: Path | None = None
        self._lock = threading.RLock()
        try:
            self._bag_dir.parent.mkdir(parents=True, exist_ok=True)
            self._partial = _make_partial_dir(self._bag_dir)
            self._stream = open(self._partial / self._file_name, 'wb')
            self._writer = Writer(self._stream, chunk_size=chunk_size,
                                  compression=_COMPRESSION[compression])
            self._writer.start(profile='ros2', library=LIBRARY)
        except Exception as exc:  # noqa: BLE001 - anything here means no bag
            self._discard()
            raise RecordingError(f'cannot create bag {self._bag_dir}: {exc}') from exc

    # -- properties ---------------------------------------------------------------------------

    @property
    def bag_dir(self) -> Path:
        """Return the final bag directory (it exists only after a successful :meth:`close`)."""
        return self._bag_dir

    @property
    def file_name(self) -> str:
        """Name of the MCAP file inside the bag directory, ``<name>_0.mcap``."""
        return self._file_name

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    @property
    def closed(self) -> bool:
        """Whether the bag was closed or aborted."""
        return self._closed

    @property
    def committed(self) -> bool:
        """Whether the bag was closed successfully (it is then at :attr:`bag_dir`)."""
        return self._committed

    # -- writing ------------------------------------------------------------------------------

    def add_topic(self, topic: str, type_name: str, qos: str | TopicQos = 'reliable_volatile'
                  ) -> None:
        """Declare a topic (it appears in the bag even if no message is written on it).

        Args:
            topic: absolute topic name, e.g. ``/gait/trajectory``.
            type_name: ``pkg/msg/Type`` or ``pkg/srv/Type_Request``/``_Response``.
            qos: a :class:`TopicQos` or a name in :data:`QOS_PRESETS`.

        Raises:
            RecordingError: invalid arguments, a topic re-declared with another type or QoS, or
                a missing definition; the bag is aborted.
        """
        self._guarded(lambda: self._topic(topic, type_name, qos))

    def write(self, topic: str, type_name: str, message: Any, stamp_ns: int,
              qos: str | TopicQos = 'reliable_volatile', publish_time_ns: int | None = None
              ) -> None:
        """Record one message.

        Args:
            topic: absolute topic name, e.g. ``/gait/trajectory``.
            type_name: ``pkg/msg/Type`` or ``pkg/srv/Type_Request``/``_Response``.
            message: an rclpy message instance of ``type_name`` (serialized with
                ``rclpy.serialization``), a mapping of field names to values (encoded from the
                definition; for types registered from text, e.g. ``tf2_msgs/msg/TFMessage``),
                or already serialized CDR bytes.
            stamp_ns: receive (log) time [ns since the epoch].
            qos: a :class:`TopicQos` or a name in :data:`QOS_PRESETS`; fixed by the first
                message of the topic.
            publish_time_ns: publish time [ns]; ``stamp_ns`` if None.

        Raises:
            RecordingError: invalid arguments, a message that cannot be serialized, or an I/O
                failure; the bag is aborted (its partial directory removed).
        """
        def run() -> None:
            entry = self._topic(topic, type_name, qos)
            log_time = self._stamp('stamp_ns', stamp_ns)
            publish_time = log_time if publish_time_ns is None else self._stamp(
                'publish_time_ns', publish_time_ns)
            data = self._serialize(entry, message)
            entry.count += 1
            self._writer.add_message(entry.channel_id, log_time=log_time, data=data,
                                     publish_time=publish_time, sequence=entry.count)
            self._count += 1
            self._start_ns = log_time if self._start_ns is None else min(self._start_ns,
                                                                         log_time)
            self._end_ns = log_time if self._end_ns is None else max(self._end_ns, log_time)

        self._guarded(run)

    def close(self) -> Path:
        """Finish the MCAP file, write ``metadata.yaml`` and move the bag to its final name.

        Returns:
            The bag directory.

        Raises:
            RecordingError: the bag was aborted, or finishing it failed (then it is aborted).
        """
        if self._committed:
            return self._bag_dir
        if self._closed:
            raise RecordingError(f'bag {self._bag_dir} was aborted; nothing to close')

        def run() -> None:
            assert self._partial is not None
            info = self.metadata()
            text = yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False,
                                  default_flow_style=False)
            self._writer.add_metadata('rosbag2', {
                'serialized_metadata': yaml.safe_dump(info, sort_keys=False,
                                                      default_flow_style=False),
                'ROS_DISTRO': ROS_DISTRO,
            })
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
            self._stream.close()
            _write_file(self._partial / METADATA_FILE, text.encode('utf-8'))
            _fsync_dir(self._partial)
            if self._bag_dir.exists() or self._bag_dir.is_symlink():
                raise RecordingError(
                    f'bag directory appeared while recording, not overwriting: {self._bag_dir}')
            os.rename(self._partial, self._bag_dir)
            self._partial = None
            self._committed = True
            self._closed = True
            _fsync_dir(self._bag_dir.parent)

        self._guarded(run)
        return self._bag_dir

    def abort(self) -> None:
        """Drop the bag: close the file and remove the partial directory. Idempotent."""
        with self._lock:
            self._closed = True
            self._discard()

    def metadata(self) -> dict[str, Any]:
        """Return the ``rosbag2_bagfile_information`` mapping of the messages written so far."""
        start = self._start_ns if self._start_ns is not None else 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': t.name,
                        'type': t.type_name.full,
                        'serialization_format': MessageEncoding.CDR,
                        'offered_qos_profiles': [t.qos.to_dict()],
                        'type_description_hash': t.type_hash,
                    },
                    'message_count': t.count,
                }
                for t in self._topics.values()
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self._file_name],
            'files': [{
                'path': self._file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self._count,
            }],
            'custom_data': dict(self._custom_data) or None,
            'ros_distro': ROS_DISTRO,
        }

    def __enter__(self) -> BagWriter:
        """Return self; the bag is already open."""
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        """Close the bag, or abort it when the block raised (the exception propagates)."""
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # -- internals ----------------------------------------------------------------------------

    def _guarded(self, action: Callable[[], None]) -> None:
        """Run ``action``; on any failure abort the bag and raise RecordingError."""
        with self._lock:
            if self._closed:
                raise RecordingError(f'bag {self._bag_dir} is already closed or aborted')
            try:
                action()
            except RecordingError as exc:
                self.abort()
                raise RecordingError(f'bag {self._bag_dir} aborted: {exc}') from exc
            except Exception as exc:  # noqa: BLE001 - every failure aborts the bag
                self.abort()
                raise RecordingError(
                    f'bag {self._bag_dir} aborted: {type(exc).__name__}: {exc}') from exc

    def _discard(self) -> None:
        """Close the stream and remove the partial directory, if any."""
        if self._stream is not None:
            try:
                self._stream.close()
            except OSError:
                pass
        if self._partial is not None:
            shutil.rmtree(self._partial, ignore_errors=True)
            self._partial = None

    @staticmethod
    def _stamp(name: str, value: Any) -> int:
        """Validate a nanosecond timestamp."""
        try:
            if isinstance(value, bool):
                raise TypeError
            stamp = operator.index(value)
        except TypeError:
            raise RecordingError(f'{name} must be an int [ns] (got {value!r})') from None
        if not 0 <= stamp < 2**64:
            raise RecordingError(f'{name} must be in [0, 2**64) ns (got {stamp})')
        return stamp

    def _topic(self, topic: str, type_name: str, qos: str | TopicQos) -> _Topic:
        """Return the topic's state, registering schema and channel on first use."""
        if not isinstance(topic, str) or not _TOPIC_RE.match(topic):
            raise RecordingError(f"topic must be an absolute ROS name like '/a/b' (got {topic!r})")
        parsed = TypeName.parse(type_name)
        profile = resolve_qos(qos)
        entry = self._topics.get(topic)
        if entry is not None:
            if entry.type_name != parsed:
                raise RecordingError(
                    f'topic {topic} is recorded with type {entry.type_name.full}, '
                    f'not {type_name!r}')
            if entry.qos != profile:
                raise RecordingError(
                    f'topic {topic} is recorded with QoS {entry.qos}, not {profile}')
            return entry
        schema_id = self._schemas.get(parsed)
        if schema_id is None:
            text = self._library.schema_text(parsed.full)
            schema_id = self._writer.register_schema(
                name=parsed.full, encoding=SchemaEncoding.ROS2, data=text.encode('utf-8'))
            self._schemas[parsed] = schema_id
        type_hash = self._library.type_hash(parsed.full)
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.CDR, schema_id=schema_id,
            metadata={'offered_qos_profiles': qos_profiles_yaml([profile]),
                      'topic_type_hash': type_hash})
        entry = _Topic(topic, parsed, profile, channel_id, type_hash)
        self._topics[topic] = entry
        return entry

    def _serialize(self, entry: _Topic, message: Any) -> bytes:
        """CDR bytes of ``message`` for the topic's type."""
        if isinstance(message, (bytes, bytearray, memoryview)):
            data = bytes(message)
            if len(data) < 4 or data[:2] not in _CDR_HEADERS:
                raise RecordingError(
                    f'bytes for {entry.name} are not CDR (encapsulation header '
                    f'{data[:4]!r}, {len(data)} bytes)')
            return data
        if isinstance(message, Mapping):
            self._check_mapping(entry.type_name, message, entry.type_name.full)
            if entry.encoder is None:
                from mcap_ros2._dynamic import serialize_dynamic

                encoders = serialize_dynamic(entry.type_name.full,
                                             self._library.schema_text(entry.type_name.full))
                entry.encoder = encoders[entry.type_name.full]
            return entry.encoder(message)
        actual = ros_type_name(message)
        if actual != entry.type_name.full:
            raise RecordingError(
                f'message for {entry.name} is a {actual}, not a {entry.type_name.full}')
        from rclpy.serialization import serialize_message

        return bytes(serialize_message(message))

    def _check_mapping(self, type_name: TypeName, value: Mapping[str, Any], where: str) -> None:
        """Reject keys that are not fields of ``type_name`` (they would be silently dropped)."""
        fields = {f.name: f for f in self._library.fields(type_name.full)}
        for key, item in value.items():
            spec = fields.get(key)
            if spec is None:
                raise RecordingError(
                    f'{where}: {type_name.full} has no field {key!r} (fields: {sorted(fields)})')
            if spec.nested is None:
                continue
            items = item if spec.is_array and isinstance(item, (list, tuple)) else [item]
            for index, element in enumerate(items):
                if isinstance(element, Mapping):
                    suffix = f'[{index}]' if spec.is_array else ''
                    self._check_mapping(spec.nested, element, f'{where}.{key}{suffix}')


__all__ = ['BagWriter', 'QOS_PRESETS', 'TopicQos', 'qos_profiles_yaml', 'resolve_qos',
           'ros_type_name']
