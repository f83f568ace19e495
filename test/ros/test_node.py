"""The gait_planner node, run in its own process, serves plans, latches them and records them.

The node runs as ``python -m spejbl_gait_planner.ros.node`` in a child process with its own
DDS domain id (the run's ``ROS_DOMAIN_ID`` + 1, i.e. ``make test TEST_ROS_DOMAIN_ID=N`` uses
N + 1 .. N + 3, so parallel runs given ids at least 4 apart do not talk to each other; the
node uses the root namespace, so a shared domain would mix their topics); the clients
and subscribers live in this process, in private rclpy contexts. A few tests construct the
node in this process instead (on yet another domain), with an injected planner and recorder,
to reach paths that need a fault or a given outcome.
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
from jtc_rules import ControllerConfig, rejection
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import (assert_same, guess_solution, plan_gait_request, read_bag, REPO,
                         ros_subprocess_env)
from sensor_msgs.msg import JointState
from spejbl_gait_msgs.msg import GaitMetrics, GroundReactionProfile
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.ros import bag_records as br
from spejbl_gait_planner.ros import messages as rm
from spejbl_gait_planner.ros import node as node_module
from spejbl_gait_planner.ros.parameters import parameter_specs
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import (plan, PlanOutcome, PlanRequest, resolve_options,
                                          VALIDATION_HALF_STEPS)
from spejbl_gait_planner.walk.results import summary
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.serving import CANCELLED_MESSAGE
from spejbl_gait_planner.walk.chain import sample_times
from spejbl_gait_planner.walk.plan_walk import plan_walk, PlannedWalk
from spejbl_gait_planner.walk.transition_cache import TransitionCache
from spejbl_gait_planner.walk.walk_points import walk_points
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from walk_helpers import cyclic, synthetic_walk, transitions
import yaml

SERVICE = '/gait_planner/plan_gait'
#: Longest wait for one default plan [s] (about 30 s with finite-difference gradients).
PLAN_TIMEOUT = 300.0
#: The shared node loops its playback; the test collects two repetitions of the walk.
PLAYBACK_REPETITIONS, PLAYBACK_RATE = 2, 50.0
#: Half steps of a default request: the shortest walk from rest to rest.
DEFAULT_HALF_STEPS = 2
#: Three domain ids of this run: the shared node, the signal tests, the in-process node.


def _base_domain() -> int:
    """Return ROS_DOMAIN_ID + 1 (make test sets it), or a random id in 66..96 without one."""
    configured = os.environ.get('ROS_DOMAIN_ID', '')
    if configured.isdigit() and int(configured) + 3 <= 101:
        return int(configured) + 1
    return random.SystemRandom().randint(66, 96)


_BASE_DOMAIN = _base_domain()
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
                 console_script: bool = False, env: dict[str, str] | None = None) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.stdout_path = directory / 'node.stdout'
        self.stderr_path = directory / 'node.stderr'
        if console_script:  # the entry point installed by setup.py
            arguments = [str(Path(sys.executable).with_name('gait_planner_node')), '--ros-args']
        else:
            arguments = [sys.executable, '-m', 'spejbl_gait_planner.ros.node', '--ros-args']
        for name, value in parameters.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            arguments += ['-p', f'{name}:={text}']
        with open(self.stdout_path, 'w') as out, open(self.stderr_path, 'w') as err:
            self.process = subprocess.Popen(arguments, cwd=REPO, stdout=out, stderr=err,
                                            env=env or ros_subprocess_env(domain_id))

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


def _playback_length(samples: int, repetitions: int) -> int:
    """Return the sample count of a walk of ``samples`` played ``repetitions`` times."""
    return 1 + repetitions * (samples - 1)


@dataclass
class Reference:
    """What the core plans for a default request: the cyclic gait and the walk from rest."""

    outcome: PlanOutcome
    walk: PlannedWalk


def _reference() -> Reference:
    """Plan a default request with the core and the node's default options."""
    robot, options = build_robot_model(load_robot_config()), load_gait_options()
    outcome = plan(robot, PlanRequest(publish=True, record=True), options,
                   progress=lambda progress: None)
    return Reference(outcome, plan_walk(robot, options, DEFAULT_HALF_STEPS, outcome.solution))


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
            future.set_result(_reference())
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
    """Start the shared node: packaged configs and defaults, looping playback, temp bags."""
    directory = tmp_path_factory.mktemp('planner')
    process = NodeProcess(directory, DOMAIN_NODE, {
        'bag_directory': directory / 'bags', 'playback': True, 'playback_loop': True,
        'playback_rate': PLAYBACK_RATE})
    process.bag_directory = directory / 'bags'
    yield process
    if process.process.poll() is None:
        process.stop(signal.SIGINT)


@pytest.fixture(scope='module')
def default_plan(reference: Future, ros: RosSide, planner: NodeProcess) -> DefaultPlan:
    """Send a default request (publish and record) while listening to the playback.

    The walk is the node's default: from rest to rest, 2 half steps; the looping playback
    repeats it from where it stopped, and the first two repetitions played are kept.
    """
    states = ros.collect(JointState, '/joint_states')
    poses = ros.collect(TransformStamped, '/gait_planner/base_pose')
    ros.wait_for_publisher('/joint_states')
    ros.wait_for_publisher('/gait_planner/base_pose')
    request = plan_gait_request(publish=True, record=True)
    response = ros.call(request)
    played = walk_points(reference.result(timeout=PLAN_TIMEOUT).walk, PLAYBACK_RATE)
    expected = _playback_length(played.times.size, PLAYBACK_REPETITIONS)
    if response.success:
        wait_for(lambda: len(states) >= expected and len(poses) >= expected, 20.0,
                 'the playback', POLL)
    return DefaultPlan(request, response, states[:expected], poses[:expected])


# -- the shared node --------------------------------------------------------------------------


@pytest.mark.slow
def test_default_request_returns_the_cores_walk_from_rest(default_plan: DefaultPlan,
                                                          reference: Future) -> None:
    """A request with every field 0 gets the core's walk from rest to rest, 2 half steps."""
    response = default_plan.response
    assert response.success, response.message
    assert response.message.startswith('verified feasible gait')
    assert 'walk from rest to rest: 2 half steps' in response.message
    core = reference.result(timeout=PLAN_TIMEOUT)
    assert core.outcome.success, core.outcome.message
    solution, points = core.outcome.solution, walk_points(core.walk, 100.0)
    trajectory = response.trajectory
    assert list(trajectory.joint_names) == list(JOINT_NAMES)
    assert trajectory.header.frame_id == 'r_sole'
    expected = rm.joint_trajectory(points, 'r_sole')
    assert len(trajectory.points) == len(expected.points) == points.times.size
    assert rm.stamp_nanoseconds(trajectory.header.stamp) == 0
    for got, want in zip(trajectory.points, expected.points):
        assert got.time_from_start == want.time_from_start
        for field in ('positions', 'velocities', 'accelerations', 'effort'):
            # two solves in two processes agree to rounding (cycle and transitions); q''
            # (up to ~200 rad/s^2, the spline's second derivative) amplifies it
            np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=0,
                                       atol=1e-7 if field == 'accelerations' else 1e-9,
                                       err_msg=field)
    # the standing pose at rest at both ends
    first, last = trajectory.points[0], trajectory.points[-1]
    assert not any(first.velocities) and not any(first.accelerations)
    assert not any(last.velocities)
    data = summary(solution)
    metrics = response.metrics
    assert metrics.feasible is True
    for name in ('step_duration', 'step_length', 'velocity', 'cost', 'mean_normal_force',
                 'max_abs_torque', 'min_torque_margin', 'min_cop_margin', 'min_clearance'):
        assert getattr(metrics, name) == pytest.approx(data[name], rel=1e-9, abs=1e-12), name
    assert metrics.iterations == solution.iterations
    assert (metrics.walk, metrics.half_steps) == ('rest_to_rest', DEFAULT_HALF_STEPS)
    assert [p.name for p in metrics.phases] == [
        'standing', 'weight_shift', 'initiation', 'termination', 'landing_impact', 'settle',
        'standing']
    assert all(p.feasible for p in metrics.phases)
    for phase, want in zip(metrics.phases, points.phases):
        assert (phase.start_time, phase.duration) == pytest.approx(
            (want.start_time, want.duration), abs=1e-12)
    profile = response.ground_reaction
    want = rm.ground_reaction_profile(points, profile.header.stamp)
    assert [s.stance_frame_id for s in profile.samples] == [
        s.stance_frame_id for s in want.samples]
    got_force = [s.wrench.force.z for s in profile.samples]
    np.testing.assert_allclose(got_force, [s.wrench.force.z for s in want.samples], atol=1e-6)
    assert min(got_force) > -1e-6  # the ground pushes, never pulls
    # standing, the two feet carry the weight between them
    weight = build_robot_model(load_robot_config()).weight
    assert got_force[0] + got_force[1] == pytest.approx(weight, rel=1e-6)
    assert got_force[-2] + got_force[-1] == pytest.approx(weight, rel=1e-6)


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
    received = time.time_ns()
    assert rm.without_effort(response.trajectory) == late['trajectory'][0]
    # A position-commanded joint_trajectory_controller accepts it, also 10 s later (the
    # controller of config/controllers.yaml wants the joints still at the end).
    controller = ControllerConfig.from_yaml(REPO / 'config' / 'controllers.yaml',
                                            'leg_controller')
    assert not controller.allow_nonzero_velocity_at_trajectory_end
    assert rejection(late['trajectory'][0], controller, received + 10 * 10**9) is None
    # field by field, NaN equal to NaN (the CoP of an unloaded foot, J of a standing phase)
    assert_same(response.ground_reaction, late['ground_reaction'][0], 'ground_reaction')
    assert_same(response.metrics, late['metrics'][0], 'metrics')
    robot = build_robot_model(load_robot_config())
    assert late['description'][0].data == robot_to_urdf(robot)
    time.sleep(0.5)
    assert [len(items) for items in late.values()] == [1, 1, 1, 1]  # depth 1: the last only


@pytest.mark.slow
def test_playback_streams_the_walk_and_repeats_it_from_where_it_stopped(
        default_plan: DefaultPlan, reference: Future) -> None:
    assert default_plan.response.success, default_plan.response.message
    states, poses = default_plan.joint_states, default_plan.base_poses
    core = reference.result(timeout=PLAN_TIMEOUT)
    played = walk_points(core.walk, PLAYBACK_RATE)
    expected = _playback_length(played.times.size, PLAYBACK_REPETITIONS)
    assert len(states) == len(poses) == expected
    stamps = np.array([rm.stamp_nanoseconds(s.header.stamp) for s in states])
    assert np.all(np.diff(stamps) > 0)
    np.testing.assert_allclose(stamps - stamps[0], np.concatenate(
        [played.times, played.times[-1] + played.times[1:]]) * 1e9, atol=1.0)
    assert [rm.stamp_nanoseconds(p.header.stamp) for p in poses] == stamps.tolist()
    trajectory = default_plan.response.trajectory
    first = np.asarray(trajectory.points[0].positions)
    for state in states:
        assert list(state.name) == list(JOINT_NAMES)
        assert len(state.position) == len(state.velocity) == len(state.effort) == 12
    np.testing.assert_allclose(states[0].position, first, atol=1e-12)
    np.testing.assert_allclose(states[0].effort, trajectory.points[0].effort, atol=1e-12)
    join = played.times.size - 1  # the first walk's end, the second's start: standing still
    assert not any(states[join].velocity) and not any(states[-1].velocity)
    np.testing.assert_allclose(states[join].position, first, atol=1e-9)
    assert all(p.header.frame_id == 'odom' and p.child_frame_id == 'pelvis' for p in poses)
    start = rm.transform_matrix(poses[0].transform)
    middle = rm.transform_matrix(poses[join].transform)
    end = rm.transform_matrix(poses[-1].transform)
    travelled = end[:3, 3] - start[:3, 3]
    # each repetition walks the planned distance on from where the last one stopped
    first_walk = np.linalg.norm(middle[:2, 3] - start[:2, 3])
    assert first_walk == pytest.approx(core.walk.distance, rel=1e-6)
    assert np.linalg.norm(travelled[:2]) == pytest.approx(2 * core.walk.distance, rel=1e-3)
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
    'negative_half_steps': (dict(half_steps=-2), 'half_steps'),
    'too_many_half_steps': (dict(half_steps=101), 'half_steps'),
    'too_few_half_steps_from_rest': (dict(half_steps=1), 'half_steps'),
    'unknown_walk': (dict(walk='sideways'), 'walk'),
    'one_step_duration_bound': (dict(step_duration_min=0.3), 'step_duration_max'),
    'crossed_step_duration_bounds': (dict(step_duration_min=0.7, step_duration_max=0.3),
                                     'step_duration_max'),
    'target_of_a_free_velocity': (dict(constrain_velocity=False, target_velocity=0.5),
                                  'target_velocity'),
}


@pytest.mark.slow
@pytest.mark.parametrize('case', sorted(BAD_REQUESTS))
def test_bad_request_is_refused_naming_the_field(case: str, ros: RosSide,
                                                 planner: NodeProcess) -> None:
    fields, name = BAD_REQUESTS[case]
    request = plan_gait_request(publish=True, record=True, **fields)
    started = time.monotonic()
    response = ros.call(request, timeout=120.0)
    assert not response.success
    assert name in response.message, response.message
    if name == 'target_velocity' and not fields.get('constrain_velocity'):
        assert 'constrain_velocity' in response.message, response.message
    assert time.monotonic() - started < 60.0
    assert len(response.trajectory.points) == 0 and not response.ground_reaction.samples
    assert response.metrics.feasible is False
    # Failed plans are recorded too (read with the bag's own types): the request as sent and
    # the outcome's message.
    bag = Path(response.bag_path)
    assert bag.parent == planner.bag_directory, response.bag_path
    messages = read_bag(bag)
    assert messages['/gait_planner/status'][0][1].data == response.message
    assert_same(request.request, messages['/gait_planner/plan_gait/request'][0][1], 'request')


@pytest.mark.slow
def test_validated_plan_carries_the_simulation_verdict(ros: RosSide,
                                                       planner: NodeProcess) -> None:
    """validate_in_simulation: the walk from rest is simulated whole and ends standing.

    A cyclic gait is walked VALIDATION_HALF_STEPS half steps instead; metrics and bag say so.
    """
    response = ros.call(plan_gait_request(validate_in_simulation=True, publish=False,
                                          record=True), timeout=PLAN_TIMEOUT)
    assert response.success, response.message
    assert ('walks 2 half steps from rest to rest in simulation and ends standing'
            in response.message)
    metrics = response.metrics
    assert metrics.simulated and metrics.simulation_walked and metrics.feasible
    assert metrics.simulation_message in response.message
    recorded = read_bag(Path(response.bag_path))['/gait_planner/gait_metrics'][0][1]
    assert recorded.simulated and recorded.simulation_walked
    assert recorded.simulation_message == metrics.simulation_message
    cyclic = ros.call(plan_gait_request(validate_in_simulation=True, walk='cyclic'),
                      timeout=PLAN_TIMEOUT)
    assert cyclic.success, cyclic.message
    assert f'walks {VALIDATION_HALF_STEPS} half steps in simulation' in cyclic.message
    assert cyclic.metrics.simulation_walked
    plain = ros.call(plan_gait_request(publish=False, record=False), timeout=PLAN_TIMEOUT)
    assert plain.success and not plain.metrics.simulated
    assert plain.metrics.simulation_message == ''


@pytest.mark.slow
def test_failed_requests_leave_the_latched_plan(default_plan: DefaultPlan,
                                                ros: RosSide) -> None:
    """Runs after the bad requests: the latched topics still hold the default plan."""
    trajectory = ros.collect(JointTrajectory, '/gait_planner/joint_trajectory', LATCHED)
    metrics = ros.collect(GaitMetrics, '/gait_planner/gait_metrics', LATCHED)
    wait_for(lambda: trajectory and metrics, 20.0, 'the latched plan', POLL)
    assert trajectory[0] == rm.without_effort(default_plan.response.trajectory)
    assert_same(default_plan.response.metrics, metrics[0], 'metrics')
    assert metrics[0].feasible


@pytest.mark.slow
def test_requests_are_queued_and_all_answered(default_plan: DefaultPlan, ros: RosSide,
                                              reference: Future) -> None:
    """Two clients at once: both answered, one after the other; the good one is correct.

    It also runs after the bad requests: the node still serves a good request correctly, and
    as it asks for the gait of the default plan again, its transitions come from the cache.
    """
    answers: dict[str, tuple[float, PlanGait.Response]] = {}
    clients = {'good': ros.client(), 'short': ros.client()}
    requests = {'good': plan_gait_request(), 'short': plan_gait_request(max_iterations=1)}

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
    # one SQP iteration: no verified gait (why the solve stopped is not asserted: it may stall)
    assert not short.success and short.message.startswith('no verified feasible gait ('), \
        short.message
    assert short_time >= good_time  # queued behind the running solve, not run alongside
    assert good.success, good.message
    assert good.message.endswith('(initiation and termination reused)'), good.message
    assert good.bag_path == ''  # record false in the request
    points = walk_points(reference.result(timeout=PLAN_TIMEOUT).walk, 100.0)
    expected = rm.joint_trajectory(points, 'r_sole')
    for got, want in zip(good.trajectory.points, expected.points, strict=True):
        np.testing.assert_allclose(got.positions, want.positions, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.velocities, want.velocities, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_bag_of_the_default_plan_holds_what_was_returned(default_plan: DefaultPlan,
                                                         planner: NodeProcess,
                                                         reference: Future) -> None:
    response = default_plan.response
    assert response.success, response.message
    bag = Path(response.bag_path)
    assert bag.parent == planner.bag_directory
    assert re.fullmatch(r'plan_\d{8}_\d{6}_\d{4}', bag.name), bag.name
    messages = read_bag(bag)  # the bag's own types, no registration by hand
    # The bag holds the trajectory as published (no efforts: trajectory_effort is off); the
    # planned torques are in the response and in the bag's /joint_states.
    assert_same(rm.without_effort(response.trajectory),
                messages['/gait_planner/joint_trajectory'][0][1], 'trajectory')
    assert_same(response.ground_reaction, messages['/gait_planner/ground_reaction'][0][1],
                'ground_reaction')
    assert_same(response.metrics, messages['/gait_planner/gait_metrics'][0][1], 'metrics')
    assert_same(default_plan.request.request,
                messages['/gait_planner/plan_gait/request'][0][1], 'request')
    assert messages['/gait_planner/status'][0][1].data == response.message
    stamp = rm.stamp_nanoseconds(response.metrics.header.stamp)  # the plan time
    assert [s for s, _ in messages['/gait_planner/joint_trajectory']] == [stamp]
    states = messages['/joint_states']  # the whole walk of the request, at the playback rate
    recorded_walk = walk_points(reference.result(timeout=PLAN_TIMEOUT).walk, PLAYBACK_RATE)
    assert len(states) == _playback_length(recorded_walk.times.size, 1)
    assert not any(states[0][1].velocity) and not any(states[-1][1].velocity)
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


# SIGINT and SIGTERM, idle and mid-solve: test/system/test_shutdown.py.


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


#: What scripts/venv-env.sh sets for ROS; a user who runs the console script alone has none.
ROS_SETUP_VARIABLES = ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'LD_LIBRARY_PATH',
                       '_ROS_WHEELS_BOOTSTRAP_COMPLETE')


@pytest.mark.slow
def test_console_script_without_the_ros_environment_records_its_bags(tmp_path: Path) -> None:
    """``.venv/bin/gait_planner_node`` started without ``scripts/venv-env.sh`` records.

    The interface definitions the bags carry are found without ``AMENT_PREFIX_PATH``.
    """
    env = {name: value for name, value in ros_subprocess_env(DOMAIN_SIGNALS).items()
           if name not in ROS_SETUP_VARIABLES}
    process = NodeProcess(tmp_path, DOMAIN_SIGNALS, {'bag_directory': tmp_path / 'bags'},
                          console_script=True, env=env)
    side = RosSide(DOMAIN_SIGNALS)
    try:
        refused = side.call(plan_gait_request(record=True, step_duration=-1.0), 60.0)
    finally:
        side.close()
        code = process.stop(signal.SIGINT)
    assert not refused.success and 'step_duration' in refused.message, refused.message
    assert 'recording failed' not in refused.message, refused.message
    bag = Path(refused.bag_path)
    assert bag.parent == tmp_path / 'bags', refused.message
    messages = read_bag(bag)
    assert messages['/gait_planner/status'][0][1].data == refused.message
    assert messages['/gait_planner/plan_gait/request'][0][1].step_duration == -1.0
    process.assert_clean_exit(code)


# -- in-process node (injected planner and recorder) ------------------------------------------


@pytest.fixture()
def inprocess():
    """Make nodes in this process, in a context on a domain of its own, spun in a thread.

    The tests reach them through their services and topics, as any client does.
    """
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_INPROCESS)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    nodes: list = []

    def make(planner: Any = plan, recorder: Any = None, transitions: Any = None,
             **overrides: Any) -> node_module.GaitPlannerNode:
        parameters = [Parameter(name, value=value) for name, value in overrides.items()]
        extra = {} if recorder is None else {'recorder': recorder}
        created = node_module.GaitPlannerNode(planner=planner, context=context,
                                              transitions=transitions,
                                              parameter_overrides=parameters, **extra)
        nodes.append(created)
        executor.add_node(created)
        return created

    make.executor = executor
    make.nodes = nodes  # destroyed after the executor stopped
    yield make
    for created in nodes:
        if isinstance(created, node_module.GaitPlannerNode):
            created.stop(timeout=5.0)  # the playback timer first: no tick after destruction
    executor.shutdown(timeout_sec=5.0)
    spinner.join(timeout=5.0)
    for created in nodes:
        for key in [key for key in _CLIENTS if key[0] == id(created)]:
            del _CLIENTS[key]
        created.destroy_node()
    rclpy.try_shutdown(context=context)


_CLIENTS: dict[tuple[int, str], Any] = {}


def _call(node: Any, service_type: Any, name: str, request: Any,
          timeout: float = 60.0) -> Any:
    """Call the service ``~/<name>`` of a spinning in-process node through a client.

    The client stays with the node (destroyed with it, once the executor has stopped).
    """
    key = (id(node), name)
    if key not in _CLIENTS:
        _CLIENTS[key] = node.create_client(service_type, f'~/{name}')
    client = _CLIENTS[key]
    assert client.wait_for_service(timeout_sec=20.0), f'no service ~/{name}'
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout), f'no answer from ~/{name} within {timeout} s'
    return future.result()


def _serve(node: node_module.GaitPlannerNode, **fields: Any) -> PlanGait.Response:
    """Send a PlanGait request holding ``fields`` to the node's ~/plan_gait."""
    return _call(node, PlanGait, 'plan_gait', plan_gait_request(**fields))


def _replay(node: node_module.GaitPlannerNode) -> Trigger.Response:
    """Call the node's ~/replay."""
    return _call(node, Trigger, 'replay', Trigger.Request())


def _succeeding(robot: Any, calls: list | None = None) -> Any:
    """Return a planner that answers every request with the initial walk as a success."""
    solution = guess_solution(robot)

    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        if calls is not None:
            calls.append(request)
        return PlanOutcome(True, 'verified feasible gait (stub)', solution, solution.options)
    return planner


ROBOT = build_robot_model(load_robot_config())


def test_parameters_have_descriptors_and_match_planner_yaml(inprocess) -> None:
    node = inprocess()
    configured = yaml.safe_load((REPO / 'config' / 'planner.yaml').read_text())
    values = configured['gait_planner']['ros__parameters']
    names = set(parameter_specs())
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
    assert read_only == {'robot_config', 'gait_config', 'playback', 'playback_rate'}
    for name, bad in (('gradient', 'bogus'), ('default_step_duration', 0.05),
                      ('max_iterations', -5), ('default_half_steps', 0),
                      ('default_half_steps', 101), ('friction_coefficient', math.nan),
                      ('default_walk', 'sideways'), ('default_walk', '')):
        assert not node.set_parameters([Parameter(name, value=bad)])[0].successful, name
    assert node.set_parameters([Parameter('max_iterations', value=50)])[0].successful
    assert node.default_options().solver.max_iterations == 50


def test_request_ranges_and_parameter_ranges_are_one_table(inprocess) -> None:
    """The descriptors' ranges and the refusal messages come from the one table of ranges."""
    from spejbl_gait_planner.planning import request_range
    node = inprocess()
    for parameter, field in (('default_step_duration', 'step_duration'),
                             ('friction_coefficient', 'friction_coefficient'),
                             ('max_iterations', 'max_iterations'),
                             ('max_solve_time', 'max_solve_time'),
                             ('default_half_steps', 'half_steps')):
        (descriptor,) = node.describe_parameters([parameter])
        (bounds,) = descriptor.integer_range or descriptor.floating_point_range
        assert bounds.to_value == request_range(field).high, parameter
        too_big = request_range(field).high * 2
        value = int(too_big) if descriptor.integer_range else float(too_big)
        result = node.set_parameters([Parameter(parameter, value=value)])[0]
        assert not result.successful
        assert request_range(field).interval() in result.reason + \
            descriptor.additional_constraints, parameter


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


def test_exception_in_the_handler_becomes_a_failure(inprocess) -> None:
    def broken(*args: Any, **kwargs: Any) -> PlanOutcome:
        raise RuntimeError('solver exploded')

    node = inprocess(planner=broken, record=False)
    response = _serve(node)
    assert not response.success
    assert response.message == 'internal error: RuntimeError: solver exploded'
    assert math.isnan(response.metrics.cost) and response.metrics.header.stamp.sec > 0


def test_recording_failure_does_not_fail_the_plan(inprocess, tmp_path: Path) -> None:
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    node = inprocess(planner=_succeeding(ROBOT), bag_directory=str(blocker / 'bags'))
    response = _serve(node, record=True, publish=True, walk='cyclic', half_steps=1)
    assert response.success
    assert response.message.startswith('verified feasible gait (stub); recording failed: ')
    assert response.bag_path == ''
    assert len(response.trajectory.points) == 59
    assert blocker.read_text() == 'not a directory'
    node.set_parameters([Parameter('bag_directory', value=str(tmp_path / 'bags'))])
    recorded = _serve(node, record=True, walk='cyclic')
    assert recorded.success and Path(recorded.bag_path).parent == tmp_path / 'bags'
    assert recorded.message == 'verified feasible gait (stub)'


def test_one_settings_snapshot_and_one_set_of_messages_per_request(
        inprocess, tmp_path: Path) -> None:
    """A parameter set during the solve changes neither the answer nor the bag.

    The bag gets the very messages of the answer.
    """
    bags: list = []

    def recorder(bag_dir: Path, records: list, custom: dict) -> Path:
        bags.append((bag_dir, records, custom))
        return bag_dir

    solution = guess_solution(ROBOT)
    holder: dict[str, Any] = {}

    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        holder['node'].set_parameters([Parameter('stance_frame_id', value='changed'),
                                       Parameter('trajectory_effort', value=True),
                                       Parameter('default_half_steps', value=3)])
        return PlanOutcome(True, 'verified feasible gait (stub)', solution, solution.options)

    node = holder['node'] = inprocess(planner=planner, recorder=recorder,
                                      bag_directory=str(tmp_path / 'bags'))
    response = _serve(node, record=True, publish=True, walk='cyclic')
    assert response.success and len(response.trajectory.points) == 1 + 2 * 58  # default 2
    (bag_dir, records, custom), = bags
    assert custom == {'spejbl_gait_planner.success': 'true',
                      'spejbl_gait_planner.message': 'verified feasible gait (stub)'}
    by_topic = {topic: message for _, topic, message, _ in records}
    # The client gets a copy of the answer (the service serialises it): field for field
    # equal, header stamps included, to what the bag got.
    assert by_topic[br.TOPIC_METRICS] == response.metrics
    assert by_topic[br.TOPIC_GROUND_REACTION] == response.ground_reaction
    recorded = by_topic[br.TOPIC_TRAJECTORY]
    assert recorded.header.frame_id == response.trajectory.header.frame_id == 'r_sole'
    assert all(not p.effort for p in recorded.points)  # trajectory_effort was off
    assert rm.without_effort(response.trajectory) == recorded
    assert response.bag_path == str(bag_dir)
    after = _serve(node, record=True, walk='cyclic')  # the next one sees the new values
    assert after.trajectory.header.frame_id == 'changed'
    assert len(after.trajectory.points) == 1 + 3 * 58


def test_cancelled_request_is_answered_like_a_failure(inprocess, tmp_path: Path) -> None:
    def planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                ) -> PlanOutcome:
        node.stop(timeout=0.0)  # the node starts shutting down during the solve
        progress(type('P', (), {'iteration': 1})())
        raise AssertionError('the progress callback must have raised')

    node = inprocess(planner=planner, bag_directory=str(tmp_path / 'bags'))
    response = _serve(node, record=True, publish=True)
    assert not response.success
    assert response.message == CANCELLED_MESSAGE
    assert math.isnan(response.metrics.cost) and not response.metrics.feasible
    assert response.bag_path == '' and not (tmp_path / 'bags').exists()


def _cycle_planner(robot: Any, request: PlanRequest, defaults: Any, progress: Any = None
                   ) -> PlanOutcome:
    """Answer with the solved nominal cycle (walk_helpers), options resolved as plan does."""
    return PlanOutcome(True, 'verified feasible gait (solved cycle)', cyclic(),
                       resolve_options(request, defaults))


def _synthetic_transitions(calls: list) -> TransitionCache:
    """Return a cache whose planners hand out walk_helpers' synthetic transitions (counted)."""
    def planner(index: int) -> Any:
        def planned(robot: Any, options: Any, cycle: Any) -> Any:
            calls.append(('initiation', 'termination')[index])
            return transitions()[index]
        return planned
    return TransitionCache(planner(0), planner(1))


def test_a_walk_from_rest_is_served_whole_with_its_transitions_planned_once(
        inprocess, tmp_path: Path) -> None:
    """A request with every field 0 gets the walk from rest to rest; the node keeps serving."""
    bags: list = []
    calls: list = []

    def recorder(bag_dir: Path, records: list, custom: dict) -> Path:
        bags.append(records)
        return bag_dir

    node = inprocess(planner=_cycle_planner, recorder=recorder,
                     transitions=_synthetic_transitions(calls),
                     bag_directory=str(tmp_path / 'bags'))
    response = _serve(node, publish=True, record=True)
    assert response.success, response.message
    assert response.message.endswith('(initiation and termination planned)')
    points = walk_points(synthetic_walk(2), 100.0)
    trajectory = response.trajectory
    assert len(trajectory.points) == points.times.size
    first, last = trajectory.points[0], trajectory.points[-1]
    assert not any(first.velocities) and not any(first.accelerations)
    assert not any(last.velocities)
    np.testing.assert_array_equal(first.positions, points.position[0])
    metrics = response.metrics
    assert (metrics.walk, metrics.half_steps) == ('rest_to_rest', 2)
    assert [p.name for p in metrics.phases] == [p.name for p in points.phases]
    frames = [s.stance_frame_id for s in response.ground_reaction.samples]
    assert frames[:2] == ['r_sole', 'l_sole'] and 'l_sole' in frames[2:]  # both feet
    (records,) = bags
    states = [m for _, topic, m, _ in records if topic == br.TOPIC_JOINT_STATES]
    assert len(states) == points.times.size  # the whole walk (playback_rate 100 Hz)
    assert not any(states[0].velocity) and not any(states[-1].velocity)
    again = _serve(node, half_steps=3)  # the same gait: only the walk is built
    assert again.success and again.message.endswith('(initiation and termination reused)')
    assert again.metrics.half_steps == 3
    assert calls == ['initiation', 'termination']
    refused = _serve(node, half_steps=1)
    assert not refused.success and "request field 'half_steps'" in refused.message
    assert '[2, 100]' in refused.message and not refused.trajectory.points
    assert _serve(node).success  # still serving
    node.set_parameters([Parameter('default_walk', value='cyclic')])
    bare = _serve(node)
    assert bare.success and bare.metrics.walk == 'cyclic'
    assert any(bare.trajectory.points[-1].velocities)  # ends at full speed, at an impact
    assert calls == ['initiation', 'termination']


def _topics_of(node: Any) -> set[str]:
    return {name for name, _ in node.get_publisher_names_and_types_by_node(
        node.get_name(), node.get_namespace())}


def test_playback_interfaces_exist_only_when_enabled(inprocess) -> None:
    quiet = inprocess(planner=_succeeding(ROBOT))
    assert not {'/joint_states', '/gait_planner/base_pose', '/tf'} & _topics_of(quiet)
    assert not [n for n, _ in quiet.get_service_names_and_types_by_node(
        quiet.get_name(), quiet.get_namespace()) if n.endswith('/replay')]
    playing = inprocess(planner=_succeeding(ROBOT), playback=True)
    assert '/joint_states' in _topics_of(playing)
    services = {n for n, _ in playing.get_service_names_and_types_by_node(
        playing.get_name(), playing.get_namespace())}
    assert '/gait_planner/replay' in services


def _playback_listener(node: Any, inprocess: Any) -> tuple[Any, list]:
    """Subscribe to /joint_states in the node's context; (listener node, received list)."""
    listener = rclpy.create_node(f'playback_listener_{len(inprocess.executor.get_nodes())}',
                                 context=node.context)
    streamed: list = []
    listener.create_subscription(JointState, '/joint_states', streamed.append, 1000)
    inprocess.nodes.append(listener)
    inprocess.executor.add_node(listener)
    wait_for(lambda: listener.count_publishers('/joint_states'), 10.0, 'the playback', POLL)
    return listener, streamed


def _settle(streamed: list, count: int, seconds: float = 20.0) -> None:
    """Wait until ``count`` samples arrived, then a little more for extra ones."""
    wait_for(lambda: len(streamed) >= count, seconds, f'{count} joint states', POLL)
    time.sleep(0.3)


def test_replay_and_loop_play_the_last_published_walk(inprocess) -> None:
    node = inprocess(planner=_succeeding(ROBOT), playback=True, playback_rate=200.0)
    _, streamed = _playback_listener(node, inprocess)
    walk_length = 1 + (len(sample_times(0.58, 200.0)) - 1)
    assert not _replay(node).success
    _serve(node, publish=True, walk='cyclic', half_steps=1)  # played once
    _settle(streamed, walk_length)
    assert len(streamed) == walk_length
    reply = _replay(node)
    assert reply.success and '1 half steps' in reply.message
    _settle(streamed, 2 * walk_length)
    assert len(streamed) == 2 * walk_length
    node.set_parameters([Parameter('playback_loop', value=True)])
    assert _replay(node).success
    wait_for(lambda: len(streamed) >= 5 * walk_length, 20.0, 'five walks', POLL)
    assert len(streamed) >= 5 * walk_length  # it goes on: three walks and more
    looped = streamed[2 * walk_length:]
    stamps = [rm.stamp_nanoseconds(m.header.stamp) for m in looped]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_setting_playback_loop_restarts_a_walk_that_has_ended(inprocess) -> None:
    """``ros2 param set ... playback_loop true`` after the walk ended starts the loop."""
    node = inprocess(planner=_succeeding(ROBOT), playback=True, playback_rate=200.0)
    _, streamed = _playback_listener(node, inprocess)
    walk_length = 1 + (len(sample_times(0.58, 200.0)) - 1)
    node.set_parameters([Parameter('playback_loop', value=True)])  # nothing to play yet
    node.set_parameters([Parameter('playback_loop', value=False)])
    time.sleep(0.3)
    assert streamed == []
    _serve(node, publish=True, walk='cyclic', half_steps=1)
    _settle(streamed, walk_length)
    assert len(streamed) == walk_length  # played once, then the playback stopped
    result = node.set_parameters([Parameter('playback_loop', value=True)])[0]
    assert result.successful
    wait_for(lambda: len(streamed) >= 3 * walk_length, 20.0, 'the loop', POLL)
    stamps = [rm.stamp_nanoseconds(m.header.stamp) for m in streamed[walk_length:]]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    restart_ns = stamps[0]
    assert restart_ns > rm.stamp_nanoseconds(streamed[walk_length - 1].header.stamp)
    node.set_parameters([Parameter('playback_loop', value=False)])  # ends after this walk
    deadline = time.monotonic() + 20.0
    while True:  # quiet for longer than one walk (0.58 s): the loop has ended
        count = len(streamed)
        time.sleep(0.8)
        if len(streamed) == count:
            break
        assert time.monotonic() < deadline, 'the playback went on after playback_loop false'
    # it ended on a whole walk: the last sample lies a whole number (>= 2) of walks after the
    # restart. Judged by the stamps, not by the count: a listener spun by this process's
    # executor can fall more than the publisher's queue (100 samples) behind on a busy
    # machine and miss samples in the middle, never the last one (nothing comes after it).
    walks = (rm.stamp_nanoseconds(streamed[-1].header.stamp) - restart_ns) / 0.58e9
    assert walks >= 2 - 1e-6 and abs(walks - round(walks)) < 1e-6, walks
