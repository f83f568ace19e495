"""Run the real gait_walker node with the fake walker (``test/fake_walker.py``).

``python test/fake_walker_node.py --ros-args ...`` runs
:func:`spejbl_gait_planner.ros.walker_node.main` with ``FakeWalker.from_library`` as the
walker factory. Not collected by pytest (no ``test_`` prefix).
"""

from __future__ import annotations

from fake_walker import FakeWalker
from spejbl_gait_planner.ros.walker_node import main

if __name__ == '__main__':
    raise SystemExit(main(factory=FakeWalker.from_library))
