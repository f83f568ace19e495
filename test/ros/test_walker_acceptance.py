"""Issue 23's acceptance script against the real walker on the test library (walker_helpers).

A client in this process publishes 0.3 m/s for 3 s, 0.3 m/s with 0.3 rad/s for 3 s, 0.5 m/s
for 2 s, then nothing; the node (another process) walks from rest, turns, speeds up and
stops at rest after the timeout. An emulated Jazzy joint_trajectory_controller
(``jtc_emulator.py``) fed the windows at their arrival times commands the planned walk
within 0.01 rad at every 100 Hz tick farther than 20 ms from an impact; consecutive windows
agree where they overlap (sampled as the controller samples them). Its recorded bag, turned
into walk.csv by walk-from-bag, walks in MuJoCo from rest to rest.
"""

from __future__ import annotations

import json
import time

from hardening_helpers import wait_for
from jtc_emulator import JazzyJtcEmulator, run, trajectory_from_message
from jtc_rules import ControllerConfig, rejection
import numpy as np
from ros_helpers import REPO
import pytest
from walker_helpers import walker_library_dir
from walker_node_helpers import applied_wz_integral, start_walker, twist, WalkClient, yaw

from spejbl_gait_planner.cli.main import main as cli
from spejbl_gait_planner.walk.walk_csv import read_walk_csv

CONTROLLERS = REPO / 'config' / 'walker_controllers.yaml'
pytestmark = pytest.mark.slow
#: The controller's update period [s]; the ticks nearer an impact than IMPACT_MARGIN [s] are
#: not compared (a spline through an impact's velocity jump cannot follow it).
PERIOD, IMPACT_MARGIN = 0.01, 0.02


def _stamp(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _planned_walk(walked, decisions):
    """Return (t [s of ROS time], q) of the rebuilt walk, and its impact times [s]."""
    table = read_walk_csv(walked / 'walk.csv')
    first = decisions[0]
    start = _stamp(first) * 1e-9  # the ROS time of its start (WalkDecision.msg)
    t = start + table.t - table.t[0]
    impacts = t[:-1][np.diff(table.t) == 0.0]
    return t, table.q, impacts


def _emulated_error(windows, planned, joints) -> tuple[float, int]:
    """Worst |command - plan| [rad] of the emulated controller, and the ticks compared."""
    t, q, impacts = planned
    emulator = JazzyJtcEmulator(joints, PERIOD, open_loop_control=True, initial_positions=q[0],
                                config=ControllerConfig.from_yaml(CONTROLLERS, 'leg_controller'))
    messages = [(arrival * 1e-9, message) for arrival, message in windows]
    ticks = np.arange(messages[0][0], t[-1], PERIOD)
    setpoints, commanded = run(emulator, messages, ticks)
    assert emulator.rejections == []
    keep = (setpoints >= _stamp(windows[0][1]) * 1e-9) & (setpoints <= t[-1])
    if impacts.size:
        nearest = np.abs(setpoints[:, None] - impacts[None, :]).min(axis=1)
        keep &= nearest > IMPACT_MARGIN
    plan = np.column_stack([np.interp(setpoints[keep], t, q[:, j]) for j in range(q.shape[1])])
    return float(np.abs(commanded[keep] - plan).max()), int(keep.sum())


def _overlap_error(windows, joints) -> float:
    """Worst position difference [rad] of a window's points and its predecessor sampled there."""
    worst = 0.0
    for (_, before), (_, after) in zip(windows, windows[1:]):
        earlier = trajectory_from_message(before, joints)
        later = trajectory_from_message(after, joints)
        end = earlier.start_ns + int(earlier.times_ns[-1])
        for time_ns, point in zip(later.start_ns + later.times_ns, later.points):
            if earlier.start_ns <= time_ns <= end:
                sampled, _ = earlier.sample(int(time_ns), 'splines')
                worst = max(worst, float(np.abs(sampled.positions - point.positions).max()))
    return worst


def test_the_acceptance_script_walks_turns_stops_and_simulates(tmp_path):
    library = walker_library_dir()
    bags = tmp_path / 'bags'
    # cmd_vel_timeout 2 s, not 0.5: on a loaded machine this client can stall for more than
    # 0.5 s between two commands, which ends the walk early (a timeout stop), as it should
    process = start_walker(tmp_path, {'library': str(library), 'record': True,
                                      'bag_directory': str(bags), 'cmd_vel_timeout': 2.0},
                           real=True)
    client = WalkClient(process)
    try:
        client.wait_ready(timeout=120.0)
        client.send(twist(0.3), 3.0, rate=20.0)
        client.send(twist(0.3, 0.0, 0.3), 3.0, rate=20.0)
        client.send(twist(0.5), 2.0, rate=20.0)
        client.wait_standing(timeout=60.0)
        time.sleep(0.3)
        with client.lock:
            windows, states = list(client.windows), list(client.states)
            odometry, decisions = list(client.odometry), list(client.decisions)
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
    joints = tuple(windows[0][1].joint_names)
    error, compared = _emulated_error(windows, _planned_walk(out, decisions), joints)
    overlap = _overlap_error(windows, joints)
    print(f'emulated Jazzy JTC: worst {error:.2e} rad over {compared} ticks; '
          f'overlaps agree to {overlap:.2e} rad')
    assert compared > 500
    assert error <= 0.01
    assert overlap <= 1e-6
