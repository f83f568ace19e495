"""Issue 23's acceptance script against the real walker on the test library (walker_helpers).

A client in this process publishes 0.3 m/s for 3 s, 0.3 m/s with 0.3 rad/s for 3 s, 0.5 m/s
for 2 s, then nothing; the node (another process) walks from rest, turns, speeds up and
stops at rest after the timeout. Its recorded bag, turned into walk.csv by walk-from-bag,
walks in MuJoCo from rest to rest.
"""

from __future__ import annotations

import json
import time

from hardening_helpers import wait_for
from jtc_rules import ControllerConfig, rejection
from ros_helpers import REPO
import pytest
from walker_helpers import walker_library_dir
from walker_node_helpers import applied_wz_integral, start_walker, twist, WalkClient, yaw

from spejbl_gait_planner.cli.main import main as cli

CONTROLLERS = REPO / 'config' / 'walker_controllers.yaml'
pytestmark = pytest.mark.slow


def _stamp(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def test_the_acceptance_script_walks_turns_stops_and_simulates(tmp_path):
    library = walker_library_dir()
    bags = tmp_path / 'bags'
    process = start_walker(tmp_path, {'library': str(library), 'record': True,
                                      'bag_directory': str(bags)}, real=True)
    client = WalkClient(process)
    try:
        client.wait_ready(timeout=120.0)
        client.send(twist(0.3), 3.0, rate=10.0)
        client.send(twist(0.3, 0.0, 0.3), 3.0, rate=10.0)
        client.send(twist(0.5), 2.0, rate=10.0)
        client.wait_standing(timeout=60.0)
        time.sleep(0.3)
        with client.lock:
            windows, states = list(client.windows), list(client.states)
            odometry = list(client.odometry)
        wait_for(lambda: any(bags.glob('walk_*')), 90.0, 'the walk bag')
    finally:
        client.close()
        code = process.stop()
    process.assert_no_crash(code)
    assert client.state_names() == ['standing', 'starting', 'walking', 'stopping', 'standing']
    rolling = ControllerConfig.from_yaml(CONTROLLERS, 'leg_controller')
    for arrival, window in windows:
        assert rejection(window, rolling, arrival) is None
    strict = ControllerConfig(rolling.joints, rolling.command_interfaces)
    assert rejection(windows[-1][1], strict, windows[-1][0]) is None
    turned = yaw(odometry[-1]) - yaw(odometry[0])
    integral = applied_wz_integral(states[1:], _stamp(states[-1]))
    print(f'heading change {turned:.4f} rad, integral of applied wz {integral:.4f} rad; '
          f'{len(windows)} windows')
    assert integral > 0.3
    assert turned == pytest.approx(integral, rel=0.05)
    bag = sorted(bags.glob('walk_*'))[0]
    out = tmp_path / 'walked'
    assert cli(['walk-from-bag', str(bag), '--library', str(library), '--out', str(out)]) == 0
    assert cli(['simulate', str(out), '--no-figures']) == 0
    report = json.loads((out / 'simulation' / 'summary.json').read_text())
    assert report['ended_standing'] is True
