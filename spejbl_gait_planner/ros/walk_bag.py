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

from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.ros.bag_directory import resolve_bag_directory
from spejbl_gait_planner.ros.bag_records import LATCHED, Record, VOLATILE
from spejbl_gait_planner.ros.recording import write_plan_bag

#: Names of the walk bags: ``walk_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC, seq >= 1).
WALK_BAG_NAME_RE = re.compile(r'walk_\d{8}_\d{6}_\d{4,9}')
#: Topics recorded latched (the last one delivered to late subscribers).
LATCHED_TOPICS = ('walk_state',)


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
