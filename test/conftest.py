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


def pytest_configure(config):
    """Register the markers used by the suite."""
    config.addinivalue_line(
        'markers', 'slow: takes more than a few seconds (deselect with -m "not slow")')
