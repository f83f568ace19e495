"""A small real gait library for the walker tests, built once and cached under build/.

The library (``WALKER_LIBRARY``): config/gait_robot.yaml, vx 0.3 and 0.5 m/s, vy 0, wz 0 and
0.3 rad/s, Ts free in [0.3, 0.8] s: 4 gaits and their 8 transitions, planned by the library
runner (``library.runner.run_library``) on 2 local Dask workers. It lives in
``build/walker_library/<fingerprint>/`` (the spec's fingerprint covers the grid and the gait
file's text); an fcntl lock on ``build/walker_library.lock`` lets parallel test processes
build it once, and a ``complete`` marker tells a finished library from an interrupted one
(resumed then).
"""

from __future__ import annotations

import fcntl
import functools
import io
from pathlib import Path
import time

from spejbl_gait_planner.library.runner import run_library
from spejbl_gait_planner.library.spec import LibrarySpec, spec_from_mapping

REPO = Path(__file__).resolve().parents[1]
CACHE = REPO / 'build' / 'walker_library'
#: The test library's YAML mapping (``library.spec.spec_from_mapping``).
WALKER_LIBRARY = {'name': 'walker-test', 'vx': [0.3, 0.5, 0.2], 'vy': [0.0, 0.0, 0.1],
                  'wz': [0.0, 0.3, 0.3], 'step_duration': [0.3, 0.8],
                  'gait_config': str(REPO / 'config' / 'gait_robot.yaml'),
                  'max_solve_time': 120.0}
COMPLETE = 'complete'


def walker_library_spec() -> LibrarySpec:
    """Return the validated spec of ``WALKER_LIBRARY``."""
    return spec_from_mapping(WALKER_LIBRARY)


@functools.lru_cache(maxsize=1)
def walker_library_dir() -> Path:
    """Return the test library's directory, building it first if the cache lacks it."""
    spec = walker_library_spec()
    directory = CACHE / spec.fingerprint
    marker = directory / COMPLETE
    if marker.exists():
        return directory
    CACHE.mkdir(parents=True, exist_ok=True)
    with open(CACHE.with_suffix('.lock'), 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not marker.exists():
            started = time.monotonic()
            run = run_library(spec, directory, workers=2, resume=directory.exists(),
                              progress=io.StringIO())
            elapsed = time.monotonic() - started
            marker.write_text(f'built in {elapsed:.1f} s; {run.planned} planned, '
                              f'{run.failed} failed\n')
    return directory


if __name__ == '__main__':
    print(walker_library_dir(), (walker_library_dir() / COMPLETE).read_text().strip())
