"""Shared pytest configuration of the spejbl_gait_planner tests."""

import os
import sys

import pytest

# fuzz_tools holds assertions of the fuzz tests: rewrite them as pytest does in test modules.
pytest.register_assert_rewrite('fuzz_tools')

# Defaults for running the tests straight from `.venv/bin/python -m pytest` (`make test` sets
# these already, see scripts/venv-env.sh): the venv is the ament prefix, and DDS discovery
# stays on this host so that tests do not talk to other ROS participants.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '57')
# Under pytest-xdist (``make test`` runs two workers), worker N works on ROS_DOMAIN_ID + 4 N
# (test/ros/test_node.py takes the three ids after it) so that the workers' nodes never meet;
# hardening_helpers.new_domain_id draws from ids of its own worker's residue class.
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
if _WORKER.startswith('gw') and _WORKER[2:].isdigit():
    os.environ['ROS_DOMAIN_ID'] = str(int(os.environ['ROS_DOMAIN_ID']) + 4 * int(_WORKER[2:]))


#: The test files that take longest (measured idle, longest first: the SQP-vs-SLSQP fixture,
#: the Dask studies, the hardening requests, the signal tries, the shared node, colcon, lint,
#: the walker acceptance, MuJoCo walks, the library runner); run first, so that with
#: pytest-xdist no worker starts one of them when the others are done (``make test`` keeps
#: this order: --no-loadscope-reorder). Order only: every file still runs.
HEAVY_FIRST = ('test/solve/test_sqp_robustness.py', 'test/studies/test_study_runner.py',
               'test/system/test_request_hardening.py', 'test/system/test_shutdown.py',
               'test/ros/test_node.py', 'test/ros/test_colcon_build.py',
               'test/system/test_lint.py', 'test/ros/test_walker_acceptance.py',
               'test/simulation/test_weight_shift_walk.py', 'test/library/test_runner.py')


def pytest_collection_modifyitems(config, items):
    """Move the files of ``HEAVY_FIRST`` to the front; the order inside a file is kept."""
    rank = {name: index for index, name in enumerate(HEAVY_FIRST)}

    def heaviness(item) -> int:
        path = item.nodeid.split('::', 1)[0]
        return rank.get(path, len(rank))
    items.sort(key=heaviness)


def pytest_configure(config):
    """Register the markers used by the suite."""
    config.addinivalue_line(
        'markers', 'slow: takes more than a few seconds (deselect with -m "not slow")')
