"""One bag per walk of the cmd_vel walker node (rosbag2, MCAP storage).

A walk's records (commands received, walk states, decisions, windows, odometry,
``/joint_states`` and ``/tf``) are kept in memory while it runs and written, by
:func:`~spejbl_gait_planner.ros.recording.write_plan_bag` (atomic: a hidden partial directory
renamed when complete), to ``<bag_directory>/walk_<YYYYmmdd>_<HHMMSS>_<seq>`` when the walk
ends standing or the node shuts down. Writing happens in a thread of its own, so the
stream never waits for the disk.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import threading
import time
from typing import Any, Callable

from rosbags.rosbag2 import Reader

from spejbl_gait_planner.errors import GaitPlannerError, RecordingError
from spejbl_gait_planner.ros.bag_directory import resolve_bag_directory
from spejbl_gait_planner.ros.bag_records import LATCHED, Record, VOLATILE
from spejbl_gait_planner.ros.recording import interface_typestore, write_plan_bag
from spejbl_gait_planner.ros.walker_messages import decision_values

#: Names of the walk bags: ``walk_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC, seq >= 1).
WALK_BAG_NAME_RE = re.compile(r'walk_\d{8}_\d{6}_\d{4,9}')
#: Topics recorded latched (the last one delivered to late subscribers).
LATCHED_TOPICS = ('walk_state',)
DECISIONS_TOPIC_SUFFIX = '/decisions'
DECISION_TYPE = 'spejbl_gait_msgs/msg/WalkDecision'


class BagInputError(GaitPlannerError, ValueError):
    """A bag cannot be read or holds no decision log; names the bag."""


def read_decisions(bag: str | os.PathLike) -> list[dict[str, Any]]:
    """Return the decision log of a walk bag (``*/decisions`` topic) as plain values, in order.

    Raises:
        BagInputError: no such bag, an unreadable one, or no decisions in it.
    """
    store, found = interface_typestore(), []
    try:
        with Reader(Path(bag)) as reader:
            connections = [c for c in reader.connections if c.msgtype == DECISION_TYPE
                           and c.topic.endswith(DECISIONS_TOPIC_SUFFIX)]
            for _, _, raw in reader.messages(connections=connections):
                found.append(decision_values(store.deserialize_cdr(raw, DECISION_TYPE)))
    except Exception as error:  # noqa: BLE001 - rosbags raises several kinds
        raise BagInputError(f'cannot read the bag {bag}: {type(error).__name__}: {error}') \
            from error
    if not found:
        raise BagInputError(f'bag {bag} holds no {DECISION_TYPE} on a '
                            f"'*{DECISIONS_TOPIC_SUFFIX}' topic (not a gait_walker walk bag)")
    return sorted(found, key=lambda decision: decision['index'])


class WalkBag:
    """Collects one walk's records and writes them as one bag (module docstring).

    Args:
        directory: the bag directory (``~`` expanded, links resolved).
        log: called with a line when a bag is written or fails.
        writer: ``writer(bag_dir, records, custom) -> path`` (default ``write_plan_bag``).
    """

    def __init__(self, directory: str | os.PathLike, log: Callable[[str], None],
                 writer: Callable[..., Path] = write_plan_bag) -> None:
        self._root = resolve_bag_directory(directory)
        self._log, self._writer = log, writer
        self._lock = threading.Lock()
        self._records: list[Record] | None = None
        self._sequence = 0
        self._threads: list[threading.Thread] = []
        self.written: list[Path] = []

    @property
    def active(self) -> bool:
        """Whether a walk is being recorded."""
        return self._records is not None

    def start(self) -> None:
        """Begin the records of a new walk (a walk already recorded goes on)."""
        with self._lock:
            if self._records is None:
                self._records = []

    def add(self, stamp_ns: int, topic: str, message: Any) -> None:
        """Add one record to the walk being recorded (ignored when none is)."""
        qos = LATCHED if topic.rsplit('/', 1)[-1] in LATCHED_TOPICS else VOLATILE
        with self._lock:
            if self._records is not None:
                self._records.append((int(stamp_ns), topic, message, qos))

    def finish(self, status: str) -> threading.Thread | None:
        """End the walk's records and write them in a new thread (returned; None if empty)."""
        with self._lock:
            records, self._records = self._records, None
            if not records:
                return None
            self._sequence += 1
            path = self._root / (time.strftime('walk_%Y%m%d_%H%M%S', time.gmtime())
                                 + f'_{self._sequence:04d}')
        records.sort(key=lambda record: record[0])
        thread = threading.Thread(target=self._write, args=(path, records, status),
                                  name='walk-bag', daemon=True)
        thread.start()
        self._threads.append(thread)
        return thread

    def _write(self, path: Path, records: list[Record], status: str) -> None:
        try:
            written = self._writer(path, records, {'spejbl_gait_planner.walk': status})
        except RecordingError as error:
            self._log(f'walk bag failed: {error}')
            return
        self.written.append(written)
        self._log(f'recorded the walk to {written} ({len(records)} messages)')

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for the bags being written; True when all are."""
        deadline = time.monotonic() + timeout
        for thread in self._threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        return not any(thread.is_alive() for thread in self._threads)
