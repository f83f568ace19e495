"""Hardening of the running node: generated bad requests, time limits, load, memory, paths.

The node runs in a child process (see ``hardening_helpers``); the clients live in this
process. One "fast" node (a coarse gait config, so that a valid request with tiny solver
limits costs a fraction of a second) serves the request fuzz, the concurrent clients, the
memory measurement and the path checks, in this order; a node with the packaged gait config
but no convergence test serves the time-limit checks, and one with the packaged (default)
config the infeasibility check. Every figure the README's
"Reliability" section quotes is recorded in ``build/reliability.json``.
"""

from __future__ import annotations

import math
from pathlib import Path
import re
import threading
import time
from typing import Any

from hardening_helpers import (assert_bag_directory_sound, BAG_NAME, new_domain_id,
                               NodeProcess, record_figures, RosSide, wait_for,
                               write_fast_gait_config)
import pytest
from request_fuzz import generate, GeneratedRequest, invalid_fields
from ros_helpers import assert_same, FAST_GAIT_YAML, plan_gait_request, read_bag
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.options import (DEFAULT_GAIT_CONFIG_NAME, gait_options_from_mapping,
                                         load_gait_options)
from spejbl_gait_planner.ros.bag_directory import bag_path_in, plan_bag_name
from spejbl_gait_planner.planning import plan, PlanRequest
from spejbl_gait_planner.resources import config_file
from spejbl_gait_planner.ros.messages import gait_metrics
from spejbl_gait_planner.ros.parameters import validate_parameter
from spejbl_gait_planner.walk.plan_walk import cyclic_walk_phases
import yaml

FUZZ_REQUESTS = 1000
FUZZ_SEED = 20250613
#: Valid generated requests (each solved with tiny limits, about 0.1-0.8 s).
FUZZ_MAX_VALID = 60
#: Generated requests sent again with recording on (their bags are checked).
RECORDED_SAMPLE = 12
CLIENTS, REQUESTS_PER_CLIENT = 8, 5
WARM_UP_PLANS, MEASURED_PLANS = 10, 200
MAX_RSS_GROWTH = 20 * 1024 * 1024
#: A request of the fast node that solves in about 0.25 s (2 SQP iterations); a bare cyclic
#: walk, so that the answer is the core's plan and nothing else (no transitions).
GOOD_REQUEST = dict(max_iterations=2, walk='cyclic')
#: Half steps of the good request's walk: the node's default.
GOOD_HALF_STEPS = 2
#: Fields whose value differs between two identical plans (stamps, wall-clock time).
_UNSTABLE_METRICS = ('header', 'solve_time_s')
_FIELD_NAMED = re.compile(r"request field '(\w+)'")


# -- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def fast_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Provide the working directory of the fast node."""
    return tmp_path_factory.mktemp('fast_node')


@pytest.fixture(scope='module')
def fast_node(fast_dir: Path):
    """Start the fast node, recording off; its bag directory is given with '..' segments."""
    process = NodeProcess(fast_dir, new_domain_id(), {
        'gait_config': write_fast_gait_config(fast_dir),
        'bag_directory': f'{fast_dir}/not_created/../bags', 'record': False})
    yield process
    if process.alive():
        process.stop()


@pytest.fixture(scope='module')
def fast_side(fast_node: NodeProcess):
    """Open the test side on the fast node's domain: one helper node per client thread."""
    side = RosSide(fast_node, nodes=CLIENTS)
    yield side
    side.close()


@pytest.fixture(scope='module')
def core_reference() -> Any:
    """Plan GOOD_REQUEST with the core in this process (what the node must answer)."""
    robot = build_robot_model(load_robot_config())
    options = gait_options_from_mapping(yaml.safe_load(FAST_GAIT_YAML))
    return plan(robot, PlanRequest(**GOOD_REQUEST, publish=False, record=False), options)


def _stable_metrics(metrics: Any) -> dict[str, Any]:
    """Return the fields of a GaitMetrics message without stamps and timings."""
    return {name: getattr(metrics, name) for name in metrics.get_fields_and_field_types()
            if name not in _UNSTABLE_METRICS}


def _assert_same_phases(got: list, want: list, where: str) -> None:
    """Assert two PhaseMetrics lists agree: names and units exactly, numbers to rounding."""
    assert [p.name for p in got] == [p.name for p in want], where
    for a, b in zip(got, want):
        assert (a.stance, a.feasible, list(a.constraints), list(a.margin_units)) == (
            b.stance, b.feasible, list(b.constraints), list(b.margin_units)), where
        assert [a.start_time, a.duration, a.cost, *a.margins] == pytest.approx(
            [b.start_time, b.duration, b.cost, *b.margins], rel=1e-9, abs=1e-12), where


def _reference_metrics(outcome: Any) -> dict[str, Any]:
    """Return the stable metrics the node answers for GOOD_REQUEST (not recorded).

    A success describes its cyclic walk; a failure that is not recorded has no walk.
    """
    if not outcome.success:
        return _stable_metrics(gait_metrics(outcome, 0))
    return _stable_metrics(gait_metrics(
        outcome, 0, walk='cyclic', half_steps=GOOD_HALF_STEPS,
        phases=cyclic_walk_phases(outcome.solution, GOOD_HALF_STEPS)))


def _assert_same_metrics(got: dict[str, Any], want: dict[str, Any], where: str) -> None:
    assert got.keys() == want.keys(), where
    for name, value in want.items():
        other = got[name]
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(other), f'{where}: {name} {other!r} != NaN'
        elif name == 'phases':
            _assert_same_phases(other, value, f'{where}: phases')
        elif isinstance(value, (str, bool)):
            assert other == value, f'{where}: {name} {other!r} != {value!r}'
        else:
            assert other == pytest.approx(value, rel=1e-9, abs=1e-12), (
                f'{where}: {name} {other!r} != {value!r}')


def _assert_answer(case: GeneratedRequest, response: PlanGait.Response) -> str:
    """Check one answer against the oracle; return its kind (refused/solved/feasible)."""
    where = f'request {case.index} {case.fields}: {response.message!r}'
    assert 'internal error' not in response.message, where
    if case.invalid:
        assert not response.success, where
        assert response.message.startswith('invalid request: '), where
        named = _FIELD_NAMED.findall(response.message)
        assert len(named) == 1 and named[0] in case.invalid, where
        assert not response.trajectory.points and not response.ground_reaction.samples, where
        assert response.metrics.feasible is False, where
        return 'refused'
    assert response.message.startswith(
        ('verified feasible gait', 'no verified feasible gait (', 'planning failed: ')), where
    if response.success:
        assert response.trajectory.points and response.metrics.feasible, where
        return 'feasible'
    assert not response.trajectory.points, where
    return 'solved'


# -- generated requests -----------------------------------------------------------------------


def test_generator_oracle_is_sound() -> None:
    """The oracle flags what the documentation says, and the valid share is capped."""
    base = dict(step_duration=0.0, constrain_velocity=False, target_velocity=0.0,
                friction_coefficient=0.0, max_iterations=0, max_solve_time=0.0)
    assert invalid_fields(base) == []
    assert invalid_fields({**base, 'step_duration': math.nan}) == ['step_duration']
    assert invalid_fields({**base, 'constrain_velocity': True}) == ['target_velocity']
    assert invalid_fields({**base, 'max_solve_time': 0.04, 'max_iterations': -1}) == [
        'max_iterations', 'max_solve_time']
    assert invalid_fields({**base, 'friction_coefficient': 5.0, 'step_duration': 3.0}) == []
    requests = generate(FUZZ_REQUESTS, FUZZ_SEED, FUZZ_MAX_VALID)
    assert [r.fields for r in requests[:20]] == [
        r.fields for r in generate(20, FUZZ_SEED, FUZZ_MAX_VALID)]
    valid = [r for r in requests if not r.invalid]
    assert FUZZ_MAX_VALID // 2 <= len(valid) <= FUZZ_MAX_VALID
    for request in valid:  # every valid request has tiny solver limits
        fields = request.fields
        assert 1 <= fields['max_iterations'] <= 3 or 0.05 <= fields['max_solve_time'] <= 0.2
    for name in ('step_duration', 'target_velocity', 'friction_coefficient', 'max_iterations',
                 'max_solve_time'):
        assert any(name in r.invalid for r in requests), name
    values = [v for r in requests for v in r.fields.values() if isinstance(v, float)]
    assert any(math.isnan(v) for v in values) and math.inf in values and -math.inf in values
    for flag in ('constrain_velocity', 'publish', 'record'):
        assert {r.fields[flag] for r in requests} == {False, True}, flag


@pytest.mark.slow
def test_generated_requests_are_all_answered(fast_node: NodeProcess, fast_side: RosSide,
                                             fast_dir: Path, core_reference: Any) -> None:
    """1000 generated requests: every one answered, refusals name a bad field, no crash."""
    requests = generate(FUZZ_REQUESTS, FUZZ_SEED, FUZZ_MAX_VALID)
    client = fast_side.client()
    kinds: dict[str, int] = {}
    named: dict[str, int] = {}
    refusal_times: list[float] = []
    started = time.monotonic()
    slowest = 0.0
    for case in requests:
        sent = time.monotonic()
        response = fast_side.call(client, case.message(), timeout=30.0)
        took = time.monotonic() - sent
        slowest = max(slowest, took)
        kind = _assert_answer(case, response)
        if kind == 'refused':
            refusal_times.append(took)
        kinds[kind] = kinds.get(kind, 0) + 1
        if kind == 'refused':
            field = _FIELD_NAMED.findall(response.message)[0]
            named[field] = named.get(field, 0) + 1
        assert response.bag_path == ''  # the node's record parameter is false
        if case.index % 100 == 99:
            assert fast_node.alive(), fast_node.stderr[-3000:]
    elapsed = time.monotonic() - started
    assert sum(kinds.values()) == FUZZ_REQUESTS and fast_node.alive()
    assert not (fast_dir / 'bags').exists()

    # A few generated requests again with recording on: their bags hold what was sent.
    fast_side.set_parameters(record=True)
    sample = [r for r in requests if not r.invalid][:RECORDED_SAMPLE // 2]
    sample += [r for r in requests if r.invalid][:RECORDED_SAMPLE - len(sample)]
    for case in sample:
        message = case.message()
        message.request.record = True
        response = fast_side.call(client, message, timeout=30.0)
        _assert_answer(case, response)
        bag = Path(response.bag_path)
        assert bag.parent == fast_dir / 'bags' and BAG_NAME.fullmatch(bag.name), bag
        recorded = read_bag(bag)
        assert recorded['/gait_planner/status'][0][1].data == response.message
        assert_same(message.request, recorded['/gait_planner/plan_gait/request'][0][1],
                    'request')
    assert len(assert_bag_directory_sound(fast_dir / 'bags')) == len(sample)
    fast_side.set_parameters(record=False)

    # Then a good request is served correctly: exactly what the core answers in-process.
    response = fast_side.call(client, plan_gait_request(**GOOD_REQUEST), timeout=60.0)
    assert response.message == core_reference.message
    _assert_same_metrics(_stable_metrics(response.metrics), _reference_metrics(core_reference),
                         'good request after the fuzz')
    assert fast_node.alive()
    record_figures('request_fuzz', requests=FUZZ_REQUESTS, refused=kinds.get('refused', 0),
                   valid_solved=kinds.get('solved', 0) + kinds.get('feasible', 0),
                   refusals_by_field=named, recorded_and_checked=len(sample),
                   total_time_s=round(elapsed, 1), slowest_answer_s=round(slowest, 3),
                   mean_refusal_round_trip_ms=round(1e3 * sum(refusal_times)
                                                    / max(len(refusal_times), 1), 2))


# -- load -------------------------------------------------------------------------------------


def _client_requests(index: int) -> list[tuple[str, PlanGait.Request]]:
    """Return the 5 requests of client ``index``: good and refused ones, interleaved."""
    bad = [plan_gait_request(step_duration=-1.0),
           plan_gait_request(friction_coefficient=math.nan),
           plan_gait_request(max_solve_time=math.inf), plan_gait_request(max_iterations=-7)]
    requests = []
    for k in range(REQUESTS_PER_CLIENT):
        if (index + k) % 2 == 0:
            requests.append(('good', plan_gait_request(**GOOD_REQUEST)))
        else:
            requests.append(('bad', bad[(index + k) % len(bad)]))
    return requests


@pytest.mark.slow
def test_concurrent_clients_are_all_answered(fast_node: NodeProcess, fast_side: RosSide,
                                             core_reference: Any) -> None:
    """8 clients fire 5 requests each at once (40 waiting): all answered, good ones agree.

    The node solves one request at a time, so up to 39 requests wait in the service queue;
    with rclpy's default service QoS (keep last 10) most of them were silently dropped.
    """
    clients = [fast_side.client(i) for i in range(CLIENTS)]
    futures: list[tuple[str, Any]] = []
    lock = threading.Lock()
    barrier = threading.Barrier(CLIENTS)

    def fire(index: int) -> None:
        barrier.wait(10.0)
        for kind, request in _client_requests(index):
            future = clients[index].call_async(request)
            with lock:
                futures.append((kind, future))

    started = time.monotonic()
    threads = [threading.Thread(target=fire, args=(i,)) for i in range(CLIENTS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(20.0)
    total = CLIENTS * REQUESTS_PER_CLIENT
    assert len(futures) == total
    good = sum(kind == 'good' for kind, _ in futures)
    bound = 30.0 + 2.0 * good  # about 0.3 s per good plan; generous on a shared machine
    wait_for(lambda: all(f.done() for _, f in futures), bound,
             f'{sum(not f.done() for _, f in futures)} of {total} answers')
    elapsed = time.monotonic() - started
    reference = _reference_metrics(core_reference)
    for kind, future in futures:
        response = future.result()
        assert 'internal error' not in response.message
        if kind == 'good':
            assert response.message == core_reference.message
            _assert_same_metrics(_stable_metrics(response.metrics), reference,
                                 'concurrent good')
        else:
            assert not response.success and _FIELD_NAMED.search(response.message)
    assert fast_node.alive()
    record_figures('load', clients=CLIENTS, requests_per_client=REQUESTS_PER_CLIENT,
                   answered=total, good=good, all_answered_within_s=round(elapsed, 1))


@pytest.mark.slow
def test_memory_growth_over_consecutive_plans(fast_node: NodeProcess, fast_side: RosSide,
                                              fast_dir: Path) -> None:
    """RSS of the node over 200 plans after a warm-up of 10, recording on (into tmp)."""
    fast_side.set_parameters(record=True)
    client = fast_side.client()
    request = plan_gait_request(max_iterations=1, publish=True, record=True)
    bags_before = list((fast_dir / 'bags').glob('plan_*'))
    for _ in range(WARM_UP_PLANS):
        fast_side.call(client, request, timeout=30.0)
    rss_start = fast_node.rss_bytes()
    started = time.monotonic()
    peak = rss_start
    for index in range(MEASURED_PLANS):
        response = fast_side.call(client, request, timeout=30.0)
        assert response.bag_path and 'internal error' not in response.message
        if index % 20 == 19:
            peak = max(peak, fast_node.rss_bytes())
    elapsed = time.monotonic() - started
    rss_end = fast_node.rss_bytes()
    fast_side.set_parameters(record=False)
    growth = rss_end - rss_start
    bags = [p for p in (fast_dir / 'bags').iterdir() if not p.name.startswith('.')]
    assert len(bags) == len(bags_before) + WARM_UP_PLANS + MEASURED_PLANS
    assert not [p for p in (fast_dir / 'bags').iterdir() if p.name.startswith('.')]
    record_figures('memory', plans_measured=MEASURED_PLANS, warm_up_plans=WARM_UP_PLANS,
                   recording='on (bags into a temporary directory), publish on',
                   rss_after_warm_up_mb=round(rss_start / 2 ** 20, 1),
                   rss_after_plans_mb=round(rss_end / 2 ** 20, 1),
                   rss_peak_mb=round(max(peak, rss_end) / 2 ** 20, 1),
                   rss_growth_mb=round(growth / 2 ** 20, 2),
                   mean_plan_and_record_s=round(elapsed / MEASURED_PLANS, 3))
    assert growth <= MAX_RSS_GROWTH, f'RSS grew by {growth / 2 ** 20:.1f} MB'


# -- paths ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_every_write_stays_inside_the_resolved_bag_directory(fast_node: NodeProcess,
                                                             fast_side: RosSide,
                                                             fast_dir: Path) -> None:
    """The '..' of the bag_directory parameter is resolved: bags only in <dir>/bags."""
    fast_side.set_parameters(record=True)
    client = fast_side.client()
    response = fast_side.call(client, plan_gait_request(record=True, step_duration=-1.0), 30.0)
    fast_side.set_parameters(record=False)
    bag = Path(response.bag_path)
    assert bag.parent == fast_dir / 'bags' and BAG_NAME.fullmatch(bag.name), bag
    assert not (fast_dir / 'not_created').exists()  # no stray directory from the '..'
    expected = {'bags', 'gait_fast.yaml', 'node.stdout', 'node.stderr'}
    assert {p.name for p in fast_dir.iterdir()} == expected
    for entry in (fast_dir / 'bags').iterdir():
        assert entry.is_dir() and not entry.is_symlink() and BAG_NAME.fullmatch(entry.name)
    # A NUL cannot reach the file system: the parameter is refused.
    assert validate_parameter('bag_directory', f'{fast_dir}/a\0b') is not None
    assert bag_path_in(f'{fast_dir}/x/../bags', plan_bag_name(1, 0.0)) == (
        fast_dir / 'bags' / 'plan_19700101_000000_0001')


@pytest.mark.slow
def test_fast_node_exits_cleanly_after_the_load(fast_node: NodeProcess) -> None:
    fast_node.assert_no_crash(fast_node.stop())


# -- solver guard (default gait config) -------------------------------------------------------


@pytest.fixture(scope='module')
def default_node(tmp_path_factory: pytest.TempPathFactory):
    """Start a node with the packaged configs (record on into a temporary directory)."""
    directory = tmp_path_factory.mktemp('default_node')
    process = NodeProcess(directory, new_domain_id(), {'bag_directory': directory / 'bags'})
    side = RosSide(process)
    yield process, side
    side.close()
    if process.alive():
        process.stop()


@pytest.fixture(scope='module')
def budget_node(tmp_path_factory: pytest.TempPathFactory):
    """Start a node whose gait config is the packaged one with no convergence test.

    ``solver.tolerance: 0`` (documented in ``SolverOptions``) leaves only the limits to end
    a solve: with max_iterations 100000 (at least one evaluation of the 40-interval grid
    each, milliseconds), a solve cannot end before a limit of seconds on any machine.
    """
    directory = tmp_path_factory.mktemp('budget_node')
    data = yaml.safe_load(config_file(DEFAULT_GAIT_CONFIG_NAME).read_text())
    data['solver']['tolerance'] = 0.0
    config = directory / 'gait_no_convergence_test.yaml'
    config.write_text(yaml.safe_dump(data))
    assert load_gait_options(config).solver.tolerance == 0.0
    process = NodeProcess(directory, new_domain_id(), {'gait_config': config, 'record': False})
    side = RosSide(process)
    yield process, side
    side.close()
    if process.alive():
        process.stop()


@pytest.mark.slow
@pytest.mark.parametrize('limit', [0.5, 1.0, 2.0])
def test_max_solve_time_is_honoured_through_the_node(budget_node: tuple, limit: float) -> None:
    """The answer comes within 1.1 x max_solve_time + 1 s (measured as a service round trip).

    The node's solver has no convergence test and the request allows 100000 iterations, so
    the limit is what stops the solve, on any machine; the answer says so.
    """
    process, side = budget_node
    client = side.client()
    started = time.monotonic()
    response = side.call(client, plan_gait_request(max_solve_time=limit, max_iterations=100000),
                         timeout=120.0)
    round_trip = time.monotonic() - started
    stopped = f'(stopped at the time limit of {limit:g} s)' in response.message
    assert stopped, response.message
    assert round_trip >= limit, f'{round_trip:.2f} s: answered before the {limit} s limit'
    assert round_trip <= 1.1 * limit + 1.0, (
        f'{round_trip:.2f} s for a {limit} s limit (solve {response.metrics.solve_time_s:.2f} s)')
    assert not response.success and not response.trajectory.points
    assert limit <= response.metrics.solve_time_s <= round_trip
    assert process.alive()
    record_figures(f'time_limit_{limit:g}s', limit_s=limit, stopped_at_the_limit=stopped,
                   service_round_trip_s=round(round_trip, 3),
                   overshoot_s=round(round_trip - limit, 3),
                   reported_solve_time_s=round(response.metrics.solve_time_s, 3))


@pytest.mark.slow
def test_budget_node_exits_cleanly(budget_node: tuple) -> None:
    process, _ = budget_node
    process.assert_no_crash(process.stop())


@pytest.mark.slow
def test_infeasible_request_lists_the_violated_constraints(default_node: tuple) -> None:
    """An unreachable velocity ends with success false and the worst violations, quantified."""
    process, side = default_node
    request = plan_gait_request(constrain_velocity=True, target_velocity=2.5,
                                max_solve_time=3.0, record=True, publish=True)
    started = time.monotonic()
    response = side.call(side.client(), request, timeout=120.0)
    round_trip = time.monotonic() - started
    assert not response.success and not response.metrics.feasible
    # the limit bounds the solve; recording the failed plan for review comes after it
    assert response.metrics.solve_time_s <= 1.1 * 3.0 + 1.0, (
        f'solve {response.metrics.solve_time_s:.2f} s, round trip {round_trip:.2f} s')
    listed = re.findall(r'(\w+) by (-?\d+(?:\.\d+)?(?:e[-+]?\d+)?)',
                        response.message.split('most violated constraints')[-1])
    assert 'most violated constraints' in response.message, response.message
    assert listed and all(float(amount) > 0 for _, amount in listed), response.message
    assert 'target_velocity' in dict(listed), response.message
    bag = Path(response.bag_path)  # an infeasible plan is recorded for review
    messages = read_bag(bag)
    assert messages['/gait_planner/status'][0][1].data == response.message
    assert messages['/gait_planner/joint_trajectory']
    process.assert_no_crash(process.stop())
    record_figures('infeasible_request', target_velocity=2.5, max_solve_time_s=3.0,
                   service_round_trip_s=round(round_trip, 3),
                   violations_listed={name: float(amount) for name, amount in listed},
                   message=response.message)
