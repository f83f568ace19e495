"""The gait_planner node, run in its own process, serves plans, latches them and records them.

The node runs as ``python -m spejbl_gait_planner.node`` in a child process with its own DDS
domain id (random per test run, so parallel runs do not talk to each other); the clients and
subscribers live in this process, in private rclpy contexts. A few tests construct the node
in this process instead (on yet another domain) to reach paths that need a fault injected.
"""

from __future__ import annotations

from concurrent.futures import Future
from dataclasses import dataclass
import math
import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from geometry_msgs.msg import TransformStamped
from hardening_helpers import stop_process, wait_for
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import (assert_same, guess_solution, read_bag, REPO, ros_subprocess_env,
                         typestore)
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner import node as node_module
from spejbl_gait_planner import ros_messages as rm
from spejbl_gait_planner.config import load_robot_config
from spejbl_gait_planner.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import plan, PlanOutcome, PlanRequest
from spejbl_gait_planner.results import summary
from spejbl_gait_planner.urdf_export import robot_to_urdf
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
import yaml

SERVICE = '/gait_planner/plan_gait'
#: Longest wait for one default plan [s] (about 30 s with finite-difference gradients).
PLAN_TIMEOUT = 300.0
PLAYBACK_STEPS, PLAYBACK_RATE = 2, 50.0
#: Three domain ids of this run: the shared node, the signal tests, the in-process node.
_BASE_DOMAIN = random.SystemRandom().randint(60, 98)
DOMAIN_NODE, DOMAIN_SIGNALS, DOMAIN_INPROCESS = _BASE_DOMAIN, _BASE_DOMAIN + 1, _BASE_DOMAIN + 2
#: Polling interval of the waits for messages and output [s].
POLL = 0.05
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


# -- helpers ----------------------------------------------------------------------------------


class RosSide:
    """A private rclpy context on one domain with a spinning helper node (the test's side)."""

    def __init__(self, domain_id: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f'test_node_{os.getpid()}_{domain_id}',
                                      context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def client(self) -> Any:
        """Create a new PlanGait service client; each one is a separate requester."""
        return self.node.create_client(PlanGait, SERVICE)

    def call(self, request: PlanGait.Request, timeout: float = PLAN_TIMEOUT,
             client: Any = None) -> PlanGait.Response:
        """Call the service and wait for the answer (fails the test on a timeout)."""
        client = client if client is not None else self.client()
        assert client.wait_for_service(timeout_sec=60.0), 'the service never appeared'
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'no answer within {timeout} s'
        return future.result()

    def collect(self, message_type: Any, topic: str, qos: Any = 100) -> list:
        """Subscribe and return the (growing) list of received messages."""
        received: list = []
        self.node.create_subscription(message_type, topic, received.append, qos)
        return received

    def wait_for_publisher(self, topic: str, timeout: float = 20.0) -> None:
        """Wait until someone publishes on ``topic`` (discovery done)."""
        deadline = time.monotonic() + timeout
        while not self.node.get_publishers_info_by_topic(topic):
            assert time.monotonic() < deadline, f'no publisher on {topic}'
            time.sleep(0.05)

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self.executor.shutdown(timeout_sec=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5.0)


class NodeProcess:
    """``python -m spejbl_gait_planner.node`` in a child process, output in files."""

    def __init__(self, directory: Path, domain_id: int, parameters: dict[str, Any],
                 console_script: bool = False) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.stdout_path = directory / 'node.stdout'
        self.stderr_path = directory / 'node.stderr'
        if console_script:  # the entry point installed by setup.py
            arguments = [str(Path(sys.executable).with_name('gait_planner_node')), '--ros-args']
        else:
            arguments = [sys.executable, '-m', 'spejbl_gait_planner.node', '--ros-args']
        for name, value in parameters.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            arguments += ['-p', f'{name}:={text}']
        with open(self.stdout_path, 'w') as out, open(self.stderr_path, 'w') as err:
            self.process = subprocess.Popen(arguments, cwd=REPO, stdout=out, stderr=err,
                                            env=ros_subprocess_env(domain_id))

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> int:
        """Send ``sig`` and wait for the exit code."""
        return stop_process(self.process, sig, timeout)

    @property
    def stderr(self) -> str:
        """Return what the node wrote to stderr so far."""
        return self.stderr_path.read_text()

    def assert_clean_exit(self, code: int) -> None:
        """Exit code 0 and nothing on stderr that looks like a crash."""
        stderr = self.stderr
        assert code == 0, stderr
        for bad in ('Traceback', 'never retrieved', '[ERROR]'):
            assert bad not in stderr, stderr


def _reference_outcome() -> PlanOutcome:
    """Plan a default request with the core and the node's default options."""
    robot = build_robot_model(load_robot_config())
    return plan(robot, PlanRequest(publish=True, record=True), load_gait_options(),
                progress=lambda progress: None)


@dataclass
class DefaultPlan:
    """A default request served by the shared node, and what its playback streamed."""

    request: PlanGait.Request
    response: PlanGait.Response
    joint_states: list
    base_poses: list


# -- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def reference() -> Future:
    """Compute the core's solution of a default request in a thread of this process."""
    future: Future = Future()

    def run() -> None:
        try:
            future.set_result(_reference_outcome())
        except BaseException as error:  # noqa: BLE001 - reported by the test
            future.set_exception(error)

    threading.Thread(target=run, daemon=True).start()
    return future


@pytest.fixture(scope='module')
def ros():
    """Open the test side on the shared node's domain."""
    side = RosSide(DOMAIN_NODE)
    yield side
    side.close()


@pytest.fixture(scope='module')
def planner(tmp_path_factory: pytest.TempPathFactory):
    """Start the shared node: packaged configs and defaults, playback on, temp bag dir."""
    directory = tmp_path_factory.mktemp('planner')
    process = NodeProcess(directory, DOMAIN_NODE, {
        'bag_directory': directory / 'bags', 'playback': True,
        'playback_steps': PLAYBACK_STEPS, 'playback_rate': PLAYBACK_RATE})
    process.bag_directory = directory / 'bags'
    yield process
    if process.process.poll() is None:
        process.stop(signal.SIGINT)


@pytest.fixture(scope='module')
def default_plan(reference: Future, ros: RosSide, planner: NodeProcess) -> DefaultPlan:
    """Send a default request (publish and record) while listening to the playback."""
    states = ros.collect(JointState, '/joint_states')
    poses = ros.collect(TransformStamped, '/gait_planner/base_pose')
    ros.wait_for_publisher('/joint_states')
    ros.wait_for_publisher('/gait_planner/base_pose')
    request = PlanGait.Request(publish=True, record=True)
    response = ros.call(request)
    expected = len(rm.sample_times(PLAYBACK_STEPS * 0.58, PLAYBACK_RATE))
    if response.success:
        wait_for(lambda: len(states) >= expected and len(poses) >= expected, 20.0,
                 'the playback', POLL)
    return DefaultPlan(request, response, states, poses)


# -- the shared node --------------------------------------------------------------------------


@pytest.mark.slow
def test_default_request_returns_the_cores_solution(default_plan: DefaultPlan,
                                                    reference: Future) -> None:
    response = default_plan.response
    assert response.success, response.message
    assert response.message.startswith('verified feasible gait')
    outcome = reference.result(timeout=PLAN_TIMEOUT)
    assert outcome.success, outcome.message
    solution = outcome.solution
    trajectory = response.trajectory
    assert list(trajectory.joint_names) == list(JOINT_NAMES)
    assert trajectory.header.frame_id == 'r_sole'
    expected = rm.joint_trajectory(solution, 'r_sole', trajectory.header.stamp, 100.0)
    assert len(trajectory.points) == len(expected.points) == 59
    for got, want in zip(trajectory.points, expected.points):
        assert got.time_from_start == want.time_from_start
        for field in ('positions', 'velocities', 'accelerations', 'effort'):
            np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=0,
                                       atol=1e-9, err_msg=field)
    data = summary(solution)
    metrics = response.metrics
    assert metrics.feasible is True
    for name in ('step_duration', 'step_length', 'velocity', 'cost', 'mean_normal_force',
                 'max_abs_torque', 'min_torque_margin', 'min_cop_margin', 'min_clearance'):
        assert getattr(metrics, name) == pytest.approx(data[name], rel=1e-9, abs=1e-12), name
    assert metrics.iterations == solution.iterations
    profile = response.ground_reaction
    want = rm.ground_reaction_profile(solution, profile.header.stamp)
    assert len(profile.samples) == len(want.samples)
    got_force = [s.wrench.force.z for s in profile.samples]
    np.testing.assert_allclose(got_force, [s.wrench.force.z for s in want.samples], atol=1e-9)
    assert min(got_force) > 0.0  # the stance foot is pressed on the ground throughout


@pytest.mark.slow
def test_late_subscriber_receives_the_latched_plan(default_plan: DefaultPlan,
                                                   ros: RosSide) -> None:
    response = default_plan.response
    assert response.success, response.message
    late = {
        'trajectory': ros.collect(JointTrajectory, '/gait_planner/joint_trajectory', LATCHED),
        'ground_reaction': ros.collect(GroundReactionProfile, '/gait_planner/ground_reaction',
                                       LATCHED),
        'metrics': ros.collect(GaitMetrics, '/gait_planner/gait_metrics', LATCHED),
        'description': ros.collect(String, '/robot_description', LATCHED),
    }
    wait_for(lambda: all(late.values()), 20.0, 'the latched messages', POLL)
    assert response.trajectory == late['trajectory'][0]
    assert response.ground_reaction == late['ground_reaction'][0]
    assert response.metrics == late['metrics'][0]
    robot = build_robot_model(load_robot_config())
    assert late['description'][0].data == robot_to_urdf(robot)
    time.sleep(0.5)
    assert [len(items) for items in late.values()] == [1, 1, 1, 1]  # depth 1: the last only


@pytest.mark.slow
def test_playback_streams_joint_states_and_pelvis_pose(default_plan: DefaultPlan) -> None:
    assert default_plan.response.success, default_plan.response.message
    states, poses = default_plan.joint_states, default_plan.base_poses
    expected = len(rm.sample_times(PLAYBACK_STEPS * 0.58, PLAYBACK_RATE))
    assert len(states) == len(poses) == expected
    stamps = np.array([rm.stamp_nanoseconds(s.header.stamp) for s in states])
    np.testing.assert_allclose(np.diff(stamps), 1e9 / PLAYBACK_RATE, atol=1.0)
    assert [rm.stamp_nanoseconds(p.header.stamp) for p in poses] == stamps.tolist()
    trajectory = default_plan.response.trajectory
    first = np.asarray(trajectory.points[0].positions)
    for state in states:
        assert list(state.name) == list(JOINT_NAMES)
        assert len(state.position) == len(state.velocity) == len(state.effort) == 12
    np.testing.assert_allclose(states[0].position, first, atol=1e-12)
    np.testing.assert_allclose(states[0].effort, trajectory.points[0].effort, atol=1e-12)
    assert all(p.header.frame_id == 'odom' and p.child_frame_id == 'pelvis' for p in poses)
    start = rm.transform_matrix(poses[0].transform)
    end = rm.transform_matrix(poses[-1].transform)
    travelled = end[:3, 3] - start[:3, 3]
    step_length = default_plan.response.metrics.step_length
    assert np.linalg.norm(travelled) == pytest.approx(2 * step_length, abs=1e-9)
    assert travelled[0] > 0.9 * np.linalg.norm(travelled)


BAD_REQUESTS = {
    'negative_step_duration': (dict(step_duration=-0.3), 'step_duration'),
    'nan_step_duration': (dict(step_duration=math.nan), 'step_duration'),
    'unreachable_velocity': (dict(constrain_velocity=True, target_velocity=2.5,
                                  max_solve_time=1.0), 'target_velocity'),
    'negative_friction': (dict(friction_coefficient=-0.5), 'friction_coefficient'),
    'negative_iterations': (dict(max_iterations=-5), 'max_iterations'),
    'huge_solve_time': (dict(max_solve_time=1e9), 'max_solve_time'),
    'nan_solve_time': (dict(max_solve_time=math.nan), 'max_solve_time'),
}


@pytest.mark.slow
@pytest.mark.parametrize('case', sorted(BAD_REQUESTS))
def test_bad_request_is_refused_naming_the_field(case: str, ros: RosSide,
                                                 planner: NodeProcess) -> None:
    fields, name = BAD_REQUESTS[case]
    request = PlanGait.Request(publish=True, record=True, **fields)
    started = time.monotonic()
    response = ros.call(request, timeout=120.0)
    assert not response.success
    assert name in response.message, response.message
    assert time.monotonic() - started < 60.0
    assert len(response.trajectory.points) == 0 and not response.ground_reaction.samples
    assert response.metrics.feasible is False
    # Failed plans are recorded too: the request as sent and the outcome's message.
    bag = Path(response.bag_path)
    assert bag.parent == planner.bag_directory, response.bag_path
    messages = read_bag(bag, typestore())
    assert messages['/gait_planner/status'][0][1].data == response.message
    assert_same(request, messages['/gait_planner/plan_gait/request'][0][1], 'request')


@pytest.mark.slow
def test_failed_requests_leave_the_latched_plan(default_plan: DefaultPlan,
                                                ros: RosSide) -> None:
    """Runs after the bad requests: the latched topics still hold the default plan."""
    trajectory = ros.collect(JointTrajectory, '/gait_planner/joint_trajectory', LATCHED)
    metrics = ros.collect(GaitMetrics, '/gait_planner/gait_metrics', LATCHED)
    wait_for(lambda: trajectory and metrics, 20.0, 'the latched plan', POLL)
    assert trajectory[0] == default_plan.response.trajectory
    assert metrics[0] == default_plan.response.metrics and metrics[0].feasible


@pytest.mark.slow
def test_requests_are_queued_and_all_answered(default_plan: DefaultPlan, ros: RosSide,
                                              reference: Future) -> None:
    """Two clients at once: both answered, one after the other; the good one is correct.

    It also runs after the bad requests: the node still serves a good request correctly.
    """
    answers: dict[str, tuple[float, PlanGait.Response]] = {}
    clients = {'good': ros.client(), 'short': ros.client()}
    requests = {'good': PlanGait.Request(), 'short': PlanGait.Request(max_iterations=1)}

    def ask(name: str) -> None:
        response = ros.call(requests[name], client=clients[name])
        answers[name] = (time.monotonic(), response)

    threads = {name: threading.Thread(target=ask, args=(name,)) for name in requests}
    threads['good'].start()
    time.sleep(1.0)
    threads['short'].start()
    for thread in threads.values():
        thread.join(PLAN_TIMEOUT)
    assert set(answers) == {'good', 'short'}
    (good_time, good), (short_time, short) = answers['good'], answers['short']
    assert not short.success and 'Iteration limit' in short.message, short.message
    assert short_time >= good_time  # queued behind the running solve, not run alongside
    assert good.success, good.message
    assert good.bag_path == ''  # record false in the request
    solution = reference.result(timeout=PLAN_TIMEOUT).solution
    expected = rm.joint_trajectory(solution, 'r_sole', 0)
    for got, want in zip(good.trajectory.points, expected.points, strict=True):
        np.testing.assert_allclose(got.positions, want.positions, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.velocities, want.velocities, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_bag_of_the_default_plan_holds_what_was_returned(default_plan: DefaultPlan,
                                                         planner: NodeProcess) -> None:
    response = default_plan.response
    assert response.success, response.message
    bag = Path(response.bag_path)
    assert bag.parent == planner.bag_directory
    assert re.fullmatch(r'plan_\d{8}_\d{6}_\d{4}', bag.name), bag.name
    messages = read_bag(bag, typestore())
    assert_same(response.trajectory, messages['/gait_planner/joint_trajectory'][0][1],
                'trajectory')
    assert_same(response.ground_reaction, messages['/gait_planner/ground_reaction'][0][1],
                'ground_reaction')
    assert_same(response.metrics, messages['/gait_planner/gait_metrics'][0][1], 'metrics')
    assert_same(default_plan.request, messages['/gait_planner/plan_gait/request'][0][1],
                'request')
    assert messages['/gait_planner/status'][0][1].data == response.message
    stamp = rm.stamp_nanoseconds(response.trajectory.header.stamp)
    assert [s for s, _ in messages['/gait_planner/joint_trajectory']] == [stamp]
    states = messages['/joint_states']
    assert len(states) == len(default_plan.joint_states)
    for (log_time, recorded), streamed in zip(states, default_plan.joint_states):
        np.testing.assert_array_equal(recorded.position, streamed.position)
        np.testing.assert_array_equal(recorded.effort, streamed.effort)
    assert len(messages['/tf']) == len(states)
    assert len(messages['/gait_planner/ground_reaction_samples']) == len(
        response.ground_reaction.samples)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {topic: len(items) for topic, items in messages.items()}
    assert info['message_count'] == sum(counts.values())
    assert info['starting_time']['nanoseconds_since_epoch'] == stamp


@pytest.mark.slow
def test_shared_node_exits_cleanly_on_sigint(default_plan: DefaultPlan,
                                             planner: NodeProcess) -> None:
    planner.assert_clean_exit(planner.stop(signal.SIGINT))


# -- shutdown ---------------------------------------------------------------------------------


@pytest.fixture()
def signals_side():
    """Open the test side on the signal tests' domain."""
    side = RosSide(DOMAIN_SIGNALS)
    yield side
    side.close()


@pytest.mark.slow
def test_idle_node_exits_cleanly_on_sigint(tmp_path: Path, signals_side: RosSide) -> None:
    process = NodeProcess(tmp_path, DOMAIN_SIGNALS, {'bag_directory': tmp_path / 'bags'},
                          console_script=True)
    try:
        assert signals_side.client().wait_for_service(timeout_sec=60.0)
    finally:
        code = process.stop(signal.SIGINT, timeout=20.0)
    process.assert_clean_exit(code)
    assert 'ready: service /gait_planner/plan_gait' in process.stderr


@pytest.mark.slow
def test_node_stops_a_running_solve_on_sigterm(tmp_path: Path, signals_side: RosSide) -> None:
    # a solve of many seconds (the default SQP plans in about 0.2 s): SLSQP on a fine grid
    slow = tmp_path / 'gait_slow.yaml'
    slow.write_text('grid_intervals: 120\nsolver:\n  method: slsqp\n')
    process = NodeProcess(tmp_path, DOMAIN_SIGNALS, {'bag_directory': tmp_path / 'bags',
                                                     'gait_config': slow})
    try:
        client = signals_side.client()
        assert client.wait_for_service(timeout_sec=60.0)
        client.call_async(PlanGait.Request(record=True))
        wait_for(lambda: 'plan_gait: PlanRequest' in process.stderr, 20.0, 'the solve',
                 POLL)
        time.sleep(1.0)
    finally:
        started = time.monotonic()
        code = process.stop(signal.SIGTERM, timeout=25.0)
    process.assert_clean_exit(code)
    assert time.monotonic() - started < 15.0  # far less than the ~30 s solve
    assert 'solve cancelled' in process.stderr
    assert not (tmp_path / 'bags').exists()  # a cancelled plan is not recorded


@pytest.mark.slow
def test_bad_configuration_stops_the_node_with_a_message(tmp_path: Path) -> None:
    missing = tmp_path / 'no_such_gait.yaml'
    process = NodeProcess(tmp_path, DOMAIN_SIGNALS, {'gait_config': missing})
    try:
        code = process.process.wait(60)
    finally:
        process.stop(signal.SIGKILL)
    assert code == 1
    assert str(missing) in process.stderr and 'cannot be read' in process.stderr
    assert 'Traceback' not in process.stderr


# -- in-process node (fault injection) --------------------------------------------------------


@pytest.fixture()
def inprocess():
    """Make nodes in this process, in a context on a domain of its own."""
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_INPROCESS)
    nodes: list = []

    def make(**overrides: Any) -> node_module.GaitPlannerNode:
        parameters = [Parameter(name, value=value) for name, value in overrides.items()]
        created = node_module.GaitPlannerNode(context=context, parameter_overrides=parameters)
        nodes.append(created)
        return created

    yield make
    for created in nodes:
        created.destroy_node()
    rclpy.try_shutdown(context=context)


def test_parameters_have_descriptors_and_match_planner_yaml(inprocess) -> None:
    node = inprocess()
    configured = yaml.safe_load((REPO / 'config' / 'planner.yaml').read_text())
    values = configured['gait_planner']['ros__parameters']
    names = set(node_module._parameter_specs())
    assert set(values) == names
    for name in sorted(names):
        assert node.get_parameter(name).value == values[name], name
        (descriptor,) = node.describe_parameters([name])
        assert descriptor.description, name
        value = values[name]
        if isinstance(value, float):
            (bounds,) = descriptor.floating_point_range
            assert bounds.from_value <= value <= bounds.to_value, name
        elif isinstance(value, int) and not isinstance(value, bool):
            (bounds,) = descriptor.integer_range
            assert bounds.from_value <= value <= bounds.to_value, name
    read_only = {n for n in names if node.describe_parameters([n])[0].read_only}
    assert read_only == {'robot_config', 'gait_config', 'playback_rate'}
    assert not node.set_parameters([Parameter('gradient', value='bogus')])[0].successful
    assert not node.set_parameters([Parameter('default_step_duration',
                                              value=0.05)])[0].successful
    assert not node.set_parameters([Parameter('max_iterations', value=-5)])[0].successful
    assert node.set_parameters([Parameter('max_iterations', value=50)])[0].successful
    assert node.default_options().solver.max_iterations == 50


def test_invalid_parameter_override_is_refused_at_start(inprocess) -> None:
    with pytest.raises(ParameterException):
        inprocess(friction_coefficient=0.001)
    with pytest.raises(ParameterException):
        inprocess(playback_rate=0.0)


def test_node_parameters_set_the_request_defaults(inprocess) -> None:
    node = inprocess(default_step_duration=0.5, friction_coefficient=0.9, max_iterations=77,
                     max_solve_time=12.0, gradient='exact')
    options = node.default_options()
    assert options.step_duration == 0.5 and options.friction_coefficient == 0.9
    assert options.solver.max_iterations == 77 and options.solver.max_solve_time == 12.0
    assert options.solver.gradient == 'exact'
    packaged = inprocess().default_options()
    assert packaged == load_gait_options()


def test_exception_in_the_handler_becomes_a_failure(inprocess,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: Any, **kwargs: Any) -> PlanOutcome:
        raise RuntimeError('solver exploded')

    monkeypatch.setattr(node_module, 'plan', broken)
    node = inprocess(record=False)
    response = node._on_plan_gait(PlanGait.Request(), PlanGait.Response())
    assert not response.success
    assert response.message == 'internal error: RuntimeError: solver exploded'


def test_recording_failure_does_not_fail_the_plan(inprocess, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    node = inprocess(bag_directory=str(blocker / 'bags'))
    solution = guess_solution(node.robot)
    outcome = PlanOutcome(True, 'verified feasible gait (stub)', solution, solution.options)
    monkeypatch.setattr(node_module, 'plan', lambda *args, **kwargs: outcome)
    response = node._on_plan_gait(PlanGait.Request(record=True, publish=True),
                                  PlanGait.Response())
    assert response.success
    assert response.message.startswith('verified feasible gait (stub); recording failed: ')
    assert response.bag_path == ''
    assert len(response.trajectory.points) == 59
    assert blocker.read_text() == 'not a directory'
    node.set_parameters([Parameter('bag_directory', value=str(tmp_path / 'bags'))])
    recorded = node._on_plan_gait(PlanGait.Request(record=True), PlanGait.Response())
    assert recorded.success and Path(recorded.bag_path).parent == tmp_path / 'bags'
    assert recorded.message == outcome.message
