"""The gait_walker node in a child process, walking the fake walker from cmd_vel.

One node process (the real node, ``test/fake_walker_node.py``: the fake walker of
``test/fake_walker.py`` behind the walker contract) serves the walks of this module one
after another; a client in this process publishes cmd_vel and records what the node sends.
"""

from __future__ import annotations

import math
import time

from fake_walker import write_fake_library
from hardening_helpers import NodeProcess, RosSide, wait_for
from jtc_rules import ControllerConfig, rejection
from ros_helpers import plan_gait_request, read_bag, REPO
import pytest
from std_srvs.srv import Trigger
from walker_node_helpers import applied_wz_integral, start_walker, twist, WalkClient, yaw

CONTROLLERS = REPO / 'config' / 'walker_controllers.yaml'
RATE = 20.0
GRID_NS = 10_000_000


@pytest.fixture(scope='module')
def walker(tmp_path_factory):
    root = tmp_path_factory.mktemp('walker_node')
    library = write_fake_library(root / 'library')
    process = start_walker(root, {'library': str(library), 'record': True,
                                  'bag_directory': str(root / 'bags'), 'stream_rate': RATE,
                                  'cmd_vel_timeout': 1.5})  # a loaded client may stall 0.5 s
    client = WalkClient(process)
    client.wait_ready()
    yield client, root
    client.close()
    process.assert_no_crash(process.stop())


def _stamp(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _points(window) -> dict[int, list[float]]:
    start = _stamp(window)
    return {start + p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec:
            list(p.positions) for p in window.points}


def _replanned_at(decisions, window) -> bool:
    start = _stamp(window)
    return any(start <= _stamp(d) < start + GRID_NS for d in decisions)


def _max_gap(windows) -> float:
    """Longest time between two windows' first points (the node's send ticks) [s]."""
    sent = [_stamp(window) for _, window in windows]
    return max((b - a) * 1e-9 for a, b in zip(sent, sent[1:]))


def test_walks_from_rest_turns_and_stops_at_rest(walker):
    client, root = walker
    client.send(twist(0.3), 1.2)
    client.send(twist(0.3, 0.0, 0.3), 1.6)
    client.wait_standing()
    time.sleep(0.3)
    with client.lock:
        windows, states = list(client.windows), list(client.states)
        decisions, odometry = list(client.decisions), list(client.odometry)
        poses = {_stamp(pose): pose for pose in client.poses}
    assert client.state_names() == ['standing', 'starting', 'walking', 'stopping', 'standing']
    # the venv has no tf2_msgs: the odom -> pelvis transform goes on ~/base_pose, as odom's pose
    matched = [(o, poses[_stamp(o)]) for o in odometry if _stamp(o) in poses]
    assert len(matched) > 0.9 * len(odometry)
    for odom, pose in matched:
        assert (pose.header.frame_id, pose.child_frame_id) == ('odom', 'pelvis')
        assert pose.transform.translation.x == odom.pose.pose.position.x
        assert pose.transform.rotation.z == odom.pose.pose.orientation.z
    assert len(windows) > 20 and _max_gap(windows) < 0.5
    rolling = ControllerConfig.from_yaml(CONTROLLERS, 'leg_controller')
    for arrival, window in windows:
        assert rejection(window, rolling, arrival) is None
    strict = ControllerConfig(rolling.joints, rolling.command_interfaces)
    assert rejection(windows[-1][1], strict, windows[-1][0]) is None
    assert all(v == 0.0 for v in windows[-1][1].points[-1].velocities)
    compared = 0
    for (_, first), (_, second) in zip(windows, windows[1:]):
        if _replanned_at(decisions, second):
            continue
        a, b = _points(first), _points(second)
        for at in set(a) & set(b):
            assert max(abs(x - y) for x, y in zip(a[at], b[at])) <= 1e-6
            compared += 1
    assert compared > 100
    turned = yaw(odometry[-1]) - yaw(odometry[0])
    integral = applied_wz_integral(states[1:], _stamp(states[-1]))
    assert integral > 0.2
    assert turned == pytest.approx(integral, rel=0.05)
    assert [d.index for d in decisions] == sorted(d.index for d in decisions)
    wait_for(lambda: any((root / 'bags').glob('walk_*')), 10.0, 'the walk bag')
    bag = read_bag(sorted((root / 'bags').glob('walk_*'))[0])
    namespace = client.process.namespace
    for topic in (f'{namespace}/cmd_vel', f'{namespace}/gait_walker/walk_state',
                  f'{namespace}/gait_walker/decisions', f'{namespace}/joint_trajectory',
                  f'{namespace}/odom', '/joint_states', '/tf'):
        assert bag.get(topic), topic
    assert len(bag[f'{namespace}/gait_walker/decisions']) == len(decisions)


def test_bad_commands_are_ignored_and_stop_ends_at_rest(walker):
    client, _ = walker
    client.clear()
    client.send(twist(0.3), 0.8)
    for bad in (twist(math.nan), twist(0.3, 0.0, math.inf), twist(1e9), twist(0.0, -1e9)):
        client.send(bad, 0.1)
        client.send(twist(0.3), 0.2)
    caller = client.side.node.create_client(Trigger, client.stop_service)
    assert caller.wait_for_service(timeout_sec=10.0)
    answer = RosSide.call(caller, Trigger.Request(), 10.0)
    assert answer.success, answer.message
    client.wait_standing()
    with client.lock:
        states, windows = list(client.states), list(client.windows)
    for state in states:
        command = (state.command.linear.x, state.command.linear.y, state.command.angular.z)
        assert all(math.isfinite(v) and abs(v) <= 10.0 for v in command), command
    assert client.state_names()[-2:] == ['stopping', 'standing']
    assert all(v == 0.0 for v in windows[-1][1].points[-1].velocities)
    assert 'cmd_vel ignored' in client.process.stderr


def test_a_1khz_command_flood_does_not_slow_the_stream(walker):
    client, _ = walker
    client.clear()
    started = time.monotonic()
    client.send(twist(0.3), 2.0, rate=1000.0)
    elapsed = time.monotonic() - started
    client.wait_standing()
    with client.lock:
        windows = list(client.windows)
    print(f'flood: longest gap between windows {_max_gap(windows):.3f} s, '
          f'{len(windows)} windows in {elapsed:.2f} s of flood and the stop')
    assert _max_gap(windows) < 0.5
    assert len(windows) >= 0.5 * RATE * elapsed


def test_a_plan_gait_request_during_a_walk_is_answered(walker, tmp_path):
    client, _ = walker
    planner = NodeProcess(tmp_path / 'planner', client.process.domain_id,
                          {'bag_directory': str(tmp_path / 'plan_bags')}, stub_planner=True)
    side = RosSide(planner)
    try:
        plan = side.client(wait=60.0)
        client.clear()
        answered = []
        sender = __import__('threading').Thread(target=client.send, args=(twist(0.3), 2.5))
        sender.start()
        time.sleep(0.8)
        answered.append(RosSide.call(plan, plan_gait_request(max_iterations=3), 60.0))
        sender.join()
        client.wait_standing()
        assert answered[0].message
        with client.lock:
            windows = list(client.windows)
        assert _max_gap(windows) < 0.5
    finally:
        side.close()
        planner.stop()
