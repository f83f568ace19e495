"""Read back what a bag holds: its ``metadata.yaml``, checked against the MCAP summary."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
import yaml

from ..errors import RecordingError
from .bag_writer import METADATA_FILE


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic.

    Attributes:
        name: topic name.
        type_name: ``pkg/msg/Type``.
        message_count: messages recorded on it.
        offered_qos_profiles: QoS entries from ``metadata.yaml``.
    """

    name: str
    type_name: str
    message_count: int
    offered_qos_profiles: list[dict[str, Any]]


@dataclass(frozen=True)
class BagSummary:
    """Contents of a bag.

    Attributes:
        bag_dir: the bag directory.
        files: paths of its storage files.
        message_count: messages in the bag.
        starting_time_ns: log time of the earliest message [ns] (0 for an empty bag).
        duration_ns: last minus first log time [ns].
        topics: recorded topics by name.
        ros_distro: ``ros_distro`` from the metadata.
    """

    bag_dir: Path
    files: list[Path]
    message_count: int
    starting_time_ns: int
    duration_ns: int
    topics: dict[str, TopicSummary]
    ros_distro: str


def read_bag_summary(bag_dir: Path | str) -> BagSummary:
    """Summarise a bag from ``metadata.yaml`` and check it against each MCAP file's statistics.

    Args:
        bag_dir: a rosbag2 bag directory with MCAP storage.

    Raises:
        RecordingError: the metadata is missing or malformed, a file is missing, or the
            metadata and the MCAP statistics disagree (names the values that differ).
    """
    bag_dir = Path(bag_dir)
    path = bag_dir / METADATA_FILE
    try:
        info = yaml.safe_load(path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        topics = {
            entry['topic_metadata']['name']: TopicSummary(
                entry['topic_metadata']['name'], entry['topic_metadata']['type'],
                int(entry['message_count']), list(entry['topic_metadata']['offered_qos_profiles']))
            for entry in info['topics_with_message_count']
        }
        files = [bag_dir / name for name in info['relative_file_paths']]
        summary = BagSummary(bag_dir, files, int(info['message_count']),
                             int(info['starting_time']['nanoseconds_since_epoch']),
                             int(info['duration']['nanoseconds']), topics,
                             str(info.get('ros_distro', '')))
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f'cannot read bag metadata {path}: {exc!r}') from exc

    counts: dict[str, int] = {}
    total = 0
    for file in files:
        try:
            with open(file, 'rb') as stream:
                mcap_summary = make_reader(stream).get_summary()
        except Exception as exc:  # noqa: BLE001 - any reader failure means a bad bag
            raise RecordingError(f'cannot read MCAP summary of {file}: {exc!r}') from exc
        if mcap_summary is None or mcap_summary.statistics is None:
            raise RecordingError(f'MCAP file {file} has no summary statistics')
        stats = mcap_summary.statistics
        total += stats.message_count
        for channel_id, count in stats.channel_message_counts.items():
            topic = mcap_summary.channels[channel_id].topic
            counts[topic] = counts.get(topic, 0) + count
    if total != summary.message_count:
        raise RecordingError(
            f'bag {bag_dir}: metadata message_count {summary.message_count} != {total} in MCAP')
    for name, topic in topics.items():
        if counts.get(name, 0) != topic.message_count:
            raise RecordingError(
                f'bag {bag_dir}: topic {name} has {topic.message_count} messages in metadata, '
                f'{counts.get(name, 0)} in MCAP')
    return summary
