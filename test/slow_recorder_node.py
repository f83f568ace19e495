"""Run the real gait_planner node with a slowed-down recorder (for the SIGKILL fault test).

``python test/slow_recorder_node.py SECONDS --ros-args ...`` runs
:func:`spejbl_gait_planner.ros.node.main` with the real planner and the real bag writer
(:func:`~spejbl_gait_planner.ros.recording.write_plan_bag`), fed its records one at a time
with a pause of SECONDS after each, so that a test can kill the process in the middle of a
recording. Not collected by pytest (no ``test_`` prefix).
"""

from __future__ import annotations

from pathlib import Path
import sys
import time
from typing import Iterator, Sequence

from spejbl_gait_planner.ros.bag_records import Record
from spejbl_gait_planner.ros.node import main
from spejbl_gait_planner.ros.recording import write_plan_bag


def slow_recorder(pause: float):
    """Return a recorder that writes with ``write_plan_bag``, ``pause`` s after each record."""
    def slowly(records: Sequence[Record]) -> Iterator[Record]:
        for record in records:
            yield record
            time.sleep(pause)

    def recorder(bag_dir: Path, records: Sequence[Record], custom: dict[str, str]) -> Path:
        return write_plan_bag(bag_dir, slowly(records), custom)
    return recorder


if __name__ == '__main__':
    seconds = float(sys.argv[1])
    if not 0.0 < seconds <= 60.0:
        sys.exit(f'pause must be in (0, 60] s, got {sys.argv[1]!r}')
    sys.exit(main(args=[sys.argv[0]] + sys.argv[2:], recorder=slow_recorder(seconds)))
