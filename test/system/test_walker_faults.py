"""Faults of the gait_walker node: a missing or corrupt library, SIGTERM mid-walk."""

from __future__ import annotations

import signal
import subprocess
import time

from fake_walker import LIBRARY_FILE, write_fake_library
from hardening_helpers import wait_for
import pytest
from walker_node_helpers import start_walker, twist, WalkClient


@pytest.mark.parametrize('fault', ['missing', 'corrupt'])
def test_a_bad_library_stops_the_node_at_start_up_naming_the_file(tmp_path, fault):
    library = tmp_path / 'library'
    if fault == 'corrupt':
        write_fake_library(library)
        (library / LIBRARY_FILE).write_text('gaits: [unclosed\n')
    process = start_walker(tmp_path, {'library': str(library)})
    try:
        code = process.process.wait(60.0)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail('the node kept running on a bad library')
    assert code != 0
    stderr = process.stderr
    assert str(library / LIBRARY_FILE) in stderr, stderr[-2000:]
    assert 'gait_walker: error: cannot load the gait library' in stderr
    assert 'Traceback' not in stderr


@pytest.mark.parametrize('name, value', [('stream_rate', 0.0), ('horizon', -1.0),
                                         ('cmd_vel_timeout', float('nan'))])
def test_a_bad_parameter_stops_the_node_at_start_up_naming_it(tmp_path, name, value):
    library = write_fake_library(tmp_path / 'library')
    process = start_walker(tmp_path, {'library': str(library), name: value})
    try:
        code = process.process.wait(60.0)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail(f'the node kept running with {name} = {value}')
    assert code == 1
    assert f'gait_walker: error: parameter {name} must be finite and > 0' in process.stderr
    assert 'Traceback' not in process.stderr


def test_sigterm_mid_walk_ends_within_2_s_and_says_so(tmp_path):
    library = write_fake_library(tmp_path / 'library')
    bags = tmp_path / 'bags'
    process = start_walker(tmp_path, {'library': str(library), 'record': True,
                                      'bag_directory': str(bags)})
    client = WalkClient(process)
    try:
        client.wait_ready()
        client.send(twist(0.3), 1.5)
        assert client.state_names()[-1] == 'walking'
        started = time.monotonic()
        process.process.send_signal(signal.SIGTERM)
        code = process.process.wait(5.0)
        elapsed = time.monotonic() - started
    finally:
        client.close()
    assert elapsed < 2.0, elapsed
    assert code == 0, process.stderr[-3000:]
    assert 'left mid-walk' in process.stderr
    wait_for(lambda: any(bags.glob('walk_*')), 1.0, 'the mid-walk bag')
