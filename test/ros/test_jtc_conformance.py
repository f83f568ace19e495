"""A joint_trajectory_controller accepts the walk that a real gait_planner process publishes.

The node runs in a child process, started as the README says (the console script with
``--params-file config/planner.yaml``, plus a namespace and a temporary bag directory), with
the real planner. Its latched ``~/joint_trajectory`` is received by a subscriber that exists
before the plan and by a late one created after it, and checked against the rules of
ros2_controllers' ``JointTrajectoryController::validate_trajectory_msg`` (Jazzy;
``jtc_rules.py``) for the controller of ``config/controllers.yaml`` (its parameters read from
the file, ``allow_nonzero_velocity_at_trajectory_end: false`` included) in three
configurations: command interface ``position``, ``position`` + ``velocity``, and ``effort``
(for which the node's ``trajectory_effort`` is on). The node's default walk, from rest to
rest, is accepted as it is; a bare cyclic half step (``walk: cyclic``) ends at full speed and
needs ``allow_nonzero_velocity_at_trajectory_end: true``. The rules, in JTC's order:

1. without ``allow_partial_joints_goal``, the message names as many joints as the controller;
2. the joint names are not empty;
3. there is at least one point;
4. every joint name is one of the controller's joints;
5. without ``allow_nonzero_velocity_at_trajectory_end``, every velocity of the last point is
   zero (|v| <= float epsilon);
6. a trajectory with a non-zero header stamp must not end in the past: stamp +
   time_from_start of the last point >= the controller's now;
7. time_from_start is strictly increasing from point to point (the first may be 0);
8. every point has as many positions as joint names; velocities and accelerations are empty
   or have as many (with ``allow_integration_in_goal_trajectories``: at least one of the
   three is given, and each given one has the right size);
9. points carry efforts only if the controller has the ``effort`` command interface (and
   then as many as joint names).

The late subscriber stands for a controller started 10 s after the plan: rule 6 is evaluated
against the time of reception + 10 s instead of waiting 10 s (the only rule that depends on
the clock), and the same stamped copy of the message is shown to fail it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
import sys
import time
from typing import Any

from hardening_helpers import new_domain_id, NodeProcess, RosSide, wait_for
from jtc_rules import ControllerConfig, rejection
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import plan_gait_request, REPO
from spejbl_gait_planner.robot.model import JOINT_NAMES
from trajectory_msgs.msg import JointTrajectory

CONTROLLERS = REPO / 'config' / 'controllers.yaml'
#: Time of a late controller's subscription after the plan [s].
LATE = 10.0
#: Longest wait for one default plan [s].
PLAN_TIMEOUT = 300.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CONFIGURATIONS = {
    'position': ('position',),
    'position_velocity': ('position', 'velocity'),
    'effort': ('effort',),
}
_NS_PER_S = 1_000_000_000


def controller(name: str) -> ControllerConfig:
    """Return the controller of config/controllers.yaml with the named command interfaces."""
    return ControllerConfig.from_yaml(CONTROLLERS, 'leg_controller', CONFIGURATIONS[name])


@dataclasses.dataclass
class Received:
    """A plan's answer and its trajectory as an early and a late subscriber got it."""

    response: Any
    early: JointTrajectory
    early_ns: int
    late: JointTrajectory
    late_ns: int


@pytest.fixture(scope='module')
def node(tmp_path_factory: pytest.TempPathFactory):
    """Start the node as the README says, with the real planner."""
    directory = tmp_path_factory.mktemp('jtc_node')
    command = [str(Path(sys.executable).with_name('gait_planner_node')), '--ros-args',
               '--params-file', str(REPO / 'config' / 'planner.yaml')]
    process = NodeProcess(directory, new_domain_id(), {'bag_directory': directory / 'bags',
                                                       'record': False}, command=command)
    side = RosSide(process)
    yield process, side
    side.close()
    if process.alive():
        process.stop()


def _plan(node: tuple, **fields: Any) -> Received:
    process, side = node
    topic = f'{process.node_name}/joint_trajectory'
    early: list = []
    side.node.create_subscription(JointTrajectory, topic, early.append, LATCHED)
    wait_for(lambda: side.node.get_publishers_info_by_topic(topic), 20.0, 'the publisher')
    response = side.call(side.client(), plan_gait_request(publish=True, **fields), PLAN_TIMEOUT)
    assert response.success, response.message

    def this_plan(message: JointTrajectory) -> bool:  # not the previous plan's (latched)
        points = response.trajectory.points
        return len(message.points) == len(points) and all(
            a.positions == b.positions for a, b in zip(message.points, points))

    wait_for(lambda: early and this_plan(early[-1]), 20.0, 'the published trajectory')
    early_ns = time.time_ns()
    late: list = []
    side.node.create_subscription(JointTrajectory, topic, late.append, LATCHED)
    wait_for(lambda: late, 20.0, 'the latched trajectory')
    return Received(response, early[-1], early_ns, late[-1], time.time_ns())


@pytest.fixture(scope='module')
def walk_of_six(node: tuple) -> Received:
    """Plan a walk of 6 half steps (from rest to rest, the default), trajectory_effort off."""
    return _plan(node, half_steps=6)


@pytest.fixture(scope='module')
def half_step_with_efforts(node: tuple, walk_of_six: Received) -> Received:
    """Then plan 1 cyclic half step with trajectory_effort on (effort-commanded joints)."""
    node[1].set_parameters(trajectory_effort=True)
    try:
        return _plan(node, half_steps=1, walk='cyclic')
    finally:
        node[1].set_parameters(trajectory_effort=False)


def _assert_accepted(received: Received, configuration: str, moving_end: bool = False) -> None:
    """Both subscribers' messages are accepted (``moving_end``: a nonzero end velocity)."""
    config = dataclasses.replace(controller(configuration),
                                 allow_nonzero_velocity_at_trajectory_end=moving_end)
    assert rejection(received.early, config, received.early_ns) is None
    late_now = received.late_ns + int(LATE * _NS_PER_S)
    assert rejection(received.late, config, late_now) is None
    assert received.late == received.early  # the latched message, unchanged


def test_the_controller_file_wants_the_joints_still_at_the_end() -> None:
    for configuration in CONFIGURATIONS:
        assert not controller(configuration).allow_nonzero_velocity_at_trajectory_end


@pytest.mark.slow
@pytest.mark.parametrize('configuration', sorted(CONFIGURATIONS))
def test_walk_of_six_half_steps_is_accepted(walk_of_six: Received, configuration: str) -> None:
    _assert_accepted(walk_of_six, configuration)
    trajectory = walk_of_six.early
    metrics = walk_of_six.response.metrics
    assert (metrics.walk, metrics.half_steps) == ('rest_to_rest', 6)
    assert sum(p.name in ('initiation', 'cyclic', 'termination') for p in metrics.phases) == 6
    last = trajectory.points[-1].time_from_start
    end = metrics.phases[-1].start_time + metrics.phases[-1].duration
    assert abs(last.sec * _NS_PER_S + last.nanosec - end * _NS_PER_S) <= 1.0
    # from the standing pose at rest to the standing pose at rest
    first = trajectory.points[0]
    assert first.time_from_start.sec == first.time_from_start.nanosec == 0
    assert not any(first.velocities) and not any(first.accelerations)
    assert not any(trajectory.points[-1].velocities)
    assert trajectory.points[-1].positions == pytest.approx(first.positions, abs=1e-9)
    assert list(trajectory.joint_names) == list(JOINT_NAMES) == list(controller('effort').joints)
    assert all(len(p.accelerations) == 12 and not p.effort for p in trajectory.points)
    assert trajectory.header.stamp.sec == trajectory.header.stamp.nanosec == 0
    # The response keeps the full data: the same walk with the planned torques.
    full = walk_of_six.response.trajectory
    assert len(full.points) == len(trajectory.points)
    assert all(len(p.effort) == 12 for p in full.points)
    assert [p.positions for p in full.points] == [p.positions for p in trajectory.points]


@pytest.mark.slow
def test_the_rules_that_the_defaults_avoid_do_reject(walk_of_six: Received) -> None:
    """The checks can fail: a plan-time stamp seen 10 s late, a walk that ends moving."""
    stamped = JointTrajectory(header=walk_of_six.early.header,
                              joint_names=walk_of_six.early.joint_names,
                              points=walk_of_six.early.points)
    stamped.header.stamp = walk_of_six.response.metrics.header.stamp  # the plan time
    config = controller('position')
    assert rejection(stamped, config, walk_of_six.early_ns) is None  # just in time
    late_now = walk_of_six.late_ns + int(LATE * _NS_PER_S)
    assert 'ends in the past' in rejection(stamped, config, late_now)
    cut = JointTrajectory(header=walk_of_six.early.header,
                          joint_names=walk_of_six.early.joint_names,
                          points=walk_of_six.early.points[:len(walk_of_six.early.points) // 2])
    assert 'is not zero' in rejection(cut, config, walk_of_six.early_ns)  # stopped mid-walk


@pytest.mark.slow
def test_half_step_with_efforts_suits_only_the_effort_interface(
        half_step_with_efforts: Received) -> None:
    received = half_step_with_efforts
    _assert_accepted(received, 'effort', moving_end=True)
    # a cyclic half step ends at full speed: the controller of the file refuses it
    assert 'is not zero' in rejection(received.early, controller('effort'), received.early_ns)
    trajectory = received.early
    step_duration = received.response.metrics.step_duration
    last = trajectory.points[-1].time_from_start
    assert last.sec * _NS_PER_S + last.nanosec == round(step_duration * _NS_PER_S)
    assert all(len(p.effort) == 12 for p in trajectory.points)
    for configuration in ('position', 'position_velocity'):
        moving = dataclasses.replace(controller(configuration),
                                     allow_nonzero_velocity_at_trajectory_end=True)
        assert 'effort fields' in rejection(trajectory, moving, received.early_ns)


@pytest.mark.slow
def test_node_exits_cleanly_after_the_plans(node: tuple, half_step_with_efforts: Received
                                            ) -> None:
    process, _ = node
    process.assert_no_crash(process.stop())
