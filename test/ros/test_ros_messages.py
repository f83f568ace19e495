"""ROS messages of a planned gait carry the core's numbers; a plan's bag records are complete."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from helpers import spejbl
from jtc_rules import ControllerConfig, rejection
import numpy as np
import pytest
from ros_helpers import assert_same, guess_solution, REPO
from spejbl_gait_msgs.msg import GaitRequest
from spejbl_gait_planner.ros import bag_records as br
from spejbl_gait_planner.ros import messages as rm
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.dynamics import inverse_dynamics_batch
from spejbl_gait_planner.robot.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import PlanOutcome, PlanRequest
from spejbl_gait_planner.walk.results import summary
from spejbl_gait_planner.walk.chain import sample_times, walk_samples
from spejbl_gait_planner.walk.walk_points import walk_points
from std_msgs.msg import String
from walk_helpers import cyclic, synthetic_walk

STAMP_NS = 1_700_000_000_250_000_000


@pytest.fixture(scope='module')
def solution():
    """Make a complete (unsolved, deterministic) half step of the packaged robot."""
    return guess_solution(build_robot_model(load_robot_config()))


def _times(message) -> np.ndarray:
    return np.array([rm.duration_seconds(p.time_from_start) for p in message.points])


# -- time helpers -----------------------------------------------------------------------------


def test_time_and_duration_conversions() -> None:
    assert rm.time_message(STAMP_NS) == Time(sec=1_700_000_000, nanosec=250_000_000)
    assert rm.stamp_nanoseconds(rm.time_message(STAMP_NS)) == STAMP_NS
    assert rm.stamp_nanoseconds(Time(sec=3, nanosec=7)) == 3_000_000_007
    duration = rm.duration_message(1.2345678915)
    assert (duration.sec, duration.nanosec) == (1, 234567892)  # rounded to the nanosecond
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match='stamp'):
            rm.time_message(bad)
    with pytest.raises(ValueError, match='>= 0'):
        rm.duration_message(-0.1)


def test_transform_round_trip_and_unit_quaternions() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-math.pi, math.pi)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        pose = np.eye(4)
        pose[:3, :3] = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        pose[:3, 3] = rng.normal(size=3)
        message = rm.transform_message(pose)
        q = message.rotation
        assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, abs_tol=1e-12)
        assert q.w >= 0.0
        np.testing.assert_allclose(rm.transform_matrix(message), pose, atol=1e-12)


def test_gait_request_message_round_trip_keeps_bad_values() -> None:
    request = PlanRequest(step_duration=math.nan, constrain_velocity=True, target_velocity=2.5,
                          friction_coefficient=-1.0, max_iterations=-5, max_solve_time=1e9,
                          publish=False, record=True, half_steps=-3, step_duration_min=0.2,
                          step_duration_max=0.9, validate_in_simulation=True, walk='sideways')
    message = rm.gait_request_message(request)
    assert isinstance(message, GaitRequest)
    back = rm.plan_request_from_message(message)
    assert math.isnan(back.step_duration)
    assert back == PlanRequest(step_duration=back.step_duration, constrain_velocity=True,
                               target_velocity=2.5, friction_coefficient=-1.0,
                               max_iterations=-5, max_solve_time=1e9, publish=False,
                               record=True, half_steps=-3, step_duration_min=0.2,
                               step_duration_max=0.9, validate_in_simulation=True,
                               walk='sideways')
    assert set(GaitRequest.get_fields_and_field_types()) == set(PlanRequest.__dataclass_fields__)
    with pytest.raises(ValueError, match='max_iterations'):
        rm.gait_request_message(PlanRequest(max_iterations=2.5))
    with pytest.raises(ValueError, match='int32'):
        rm.gait_request_message(PlanRequest(half_steps=2**40))


# -- one half step ----------------------------------------------------------------------------


def test_joint_trajectory_holds_the_planned_half_step(solution) -> None:
    message = rm.joint_trajectory(walk_samples(solution, 1, 100.0), 'r_sole', STAMP_NS)
    step = solution.half_step
    assert message.header.frame_id == 'r_sole'
    assert rm.stamp_nanoseconds(message.header.stamp) == STAMP_NS
    assert list(message.joint_names) == list(JOINT_NAMES)
    times = _times(message)
    assert times[0] == 0.0 and abs(times[-1] - step.duration) < 1e-9
    assert np.all(np.diff(times) > 0) and len(times) == 59
    q, dq, ddq = step.sample(sample_times(step.duration, 100.0))
    torque, _ = inverse_dynamics_batch(solution.robot, q, dq, ddq)
    for i, point in enumerate(message.points):
        for field, expected in (('positions', q), ('velocities', dq),
                                ('accelerations', ddq), ('effort', torque)):
            values = np.asarray(getattr(point, field))
            assert values.shape == (12,), field
            np.testing.assert_allclose(values, expected[i], rtol=0, atol=1e-12, err_msg=field)
    # The ends are the cyclic double-support configurations of the plan.
    np.testing.assert_allclose(message.points[0].positions, step.q_initial, atol=1e-12)
    np.testing.assert_allclose(message.points[-1].positions, step.q_final, atol=1e-12)
    np.testing.assert_allclose(message.points[-1].velocities, step.dq_before_impact,
                               atol=1e-12)


def test_trajectory_efforts_equal_the_verified_torques(solution) -> None:
    ev = solution.report.evaluation  # the 1 kHz verification grid
    message = rm.joint_trajectory(walk_samples(solution, 1, 1000.0), 'r_sole')
    assert rm.stamp_nanoseconds(message.header.stamp) == 0  # "start now"
    np.testing.assert_allclose(_times(message), ev.times, atol=1e-9)
    efforts = np.array([p.effort for p in message.points])
    np.testing.assert_allclose(efforts, ev.torque, rtol=0, atol=1e-9)
    bare = rm.without_effort(message)
    assert all(len(p.effort) == 0 and len(p.accelerations) == 12 for p in bare.points)
    assert [p.positions for p in bare.points] == [p.positions for p in message.points]
    assert all(len(p.effort) == 12 for p in message.points)  # the original keeps them


def test_walk_trajectory_of_six_half_steps(solution) -> None:
    walk = walk_samples(solution, 6, 100.0)
    message = rm.joint_trajectory(walk, 'r_sole', effort=False)
    times = _times(message)
    assert len(message.points) == walk.times.size == 1 + 6 * 58
    assert times[-1] == pytest.approx(6 * solution.half_step.duration, abs=1e-9)
    assert np.all(np.diff([rm.duration_nanoseconds(p.time_from_start)
                           for p in message.points]) > 0)
    np.testing.assert_allclose([p.velocities for p in message.points], walk.velocity,
                               rtol=0, atol=0)
    assert all(not p.effort for p in message.points)


def test_ground_reaction_profile_is_the_stance_wrench(solution) -> None:
    ev = solution.report.evaluation
    profile = rm.ground_reaction_profile(walk_samples(solution, 1, 1000.0).half_step, STAMP_NS,
                                         'r_sole')
    assert profile.header.frame_id == 'r_sole' and len(profile.samples) == ev.times.size
    wrench = np.array([[s.wrench.force.x, s.wrench.force.y, s.wrench.force.z,
                        s.wrench.torque.x, s.wrench.torque.y, s.wrench.torque.z]
                       for s in profile.samples])
    np.testing.assert_allclose(wrench, ev.wrench, rtol=0, atol=1e-9)
    for sample in profile.samples:
        assert sample.stance_frame_id == 'r_sole' and sample.center_of_pressure.z == 0.0
        f, m, c = sample.wrench.force, sample.wrench.torque, sample.center_of_pressure
        # The moment at the sole origin is the normal force acting at the CoP.
        assert m.x == pytest.approx(f.z * c.y, abs=1e-12)
        assert m.y == pytest.approx(-f.z * c.x, abs=1e-12)
    # The robot stands on the foot: the mean normal force is about its weight.
    mean = np.trapezoid(wrench[:, 2], ev.times) / solution.half_step.duration
    assert mean == pytest.approx(summary(solution)['mean_normal_force'], rel=1e-9)


def test_gait_metrics_fill_every_field_from_the_summary(solution) -> None:
    data = summary(solution)
    metrics = rm.gait_metrics(solution, STAMP_NS)
    assert metrics.header.frame_id == 'r_sole'
    fields = set(metrics.get_fields_and_field_types()) - {'header', 'feasible', 'iterations'}
    assert fields == set(rm.FLOAT_METRICS) | {'simulated', 'simulation_walked',
                                              'simulation_message', 'walk', 'half_steps',
                                              'phases'}
    assert metrics.simulated is False and metrics.simulation_message == ''
    assert metrics.walk == '' and metrics.half_steps == 0 and not metrics.phases  # no walk
    fields = set(rm.FLOAT_METRICS)
    for name in fields:
        assert getattr(metrics, name) == pytest.approx(float(data[name]), rel=0, abs=0), name
    assert metrics.feasible is False and metrics.iterations == 0
    assert metrics.step_length == pytest.approx(solution.half_step.step_length)
    from_outcome = rm.gait_metrics(PlanOutcome(False, 'x', solution, solution.options), 0)
    assert from_outcome.step_length == metrics.step_length


def test_gait_metrics_of_a_rejected_request() -> None:
    metrics = rm.gait_metrics(PlanOutcome(False, 'invalid request', None, None), STAMP_NS)
    assert metrics.feasible is False and metrics.iterations == 0
    for name in rm.FLOAT_METRICS:
        assert math.isnan(getattr(metrics, name)), name
    options = load_gait_options().with_overrides(step_duration=0.4)
    resolved = rm.gait_metrics(PlanOutcome(False, 'solver crashed', None, options), 0)
    assert resolved.step_duration == 0.4 and math.isnan(resolved.cost)


# -- the messages of one plan -----------------------------------------------------------------


def _tf(transforms):
    return {'transforms': list(transforms)}


@pytest.mark.parametrize('effort', [False, True])
def test_plan_messages_are_built_once_and_recorded_as_built(solution, effort: bool) -> None:
    settings = rm.MessageSettings(trajectory_effort=effort)
    outcome = PlanOutcome(True, 'verified feasible gait (test)', solution, solution.options)
    walk = walk_samples(solution, 2, 100.0)
    request = GaitRequest(half_steps=2, publish=True, record=True)
    messages = rm.plan_messages(request, outcome, STAMP_NS, settings, walk, walk)
    assert messages.request is request and messages.status.data == outcome.message
    assert rm.stamp_nanoseconds(messages.metrics.header.stamp) == STAMP_NS
    assert all(len(p.effort) == 12 for p in messages.trajectory.points)  # the response's
    assert (messages.published_trajectory is messages.trajectory) is effort
    assert all(bool(p.effort) is effort for p in messages.published_trajectory.points)
    assert rm.stamp_nanoseconds(messages.published_trajectory.header.stamp) == 0
    description = String(data='<robot/>')
    records = br.bag_records(messages, description, settings, _tf)
    stamps = [stamp for stamp, *_ in records]
    assert stamps == sorted(stamps) and stamps[0] == STAMP_NS
    by_topic: dict[str, list] = {}
    for stamp, topic, message, qos in records:
        by_topic.setdefault(topic, []).append((stamp, message, qos))
    for topic, built in ((br.TOPIC_ROBOT_DESCRIPTION, description),
                         (br.TOPIC_REQUEST, request), (br.TOPIC_METRICS, messages.metrics),
                         (br.TOPIC_TRAJECTORY, messages.published_trajectory),
                         (br.TOPIC_GROUND_REACTION, messages.ground_reaction)):
        (entry,) = by_topic[topic]
        assert entry[1] is built, topic  # the very object, not a rebuilt one
    assert {topic: entries[0][2] for topic, entries in by_topic.items()} == {
        br.TOPIC_ROBOT_DESCRIPTION: br.LATCHED, br.TOPIC_REQUEST: br.VOLATILE,
        br.TOPIC_STATUS: br.LATCHED, br.TOPIC_METRICS: br.LATCHED,
        br.TOPIC_TRAJECTORY: br.LATCHED, br.TOPIC_GROUND_REACTION: br.LATCHED,
        br.TOPIC_GROUND_REACTION_SAMPLES: br.VOLATILE, br.TOPIC_JOINT_STATES: br.VOLATILE,
        br.TOPIC_TF: br.VOLATILE}
    states = by_topic[br.TOPIC_JOINT_STATES]
    assert len(states) == len(by_topic[br.TOPIC_TF]) == walk.times.size
    assert [s for s, _, _ in states] == rm.walk_stamps(walk, STAMP_NS)
    np.testing.assert_array_equal([m.effort for _, m, _ in states], walk.effort)
    (pose,) = by_topic[br.TOPIC_TF][-1][1]['transforms']
    np.testing.assert_allclose(rm.transform_matrix(pose.transform), walk.pelvis[-1], atol=1e-12)
    samples = by_topic[br.TOPIC_GROUND_REACTION_SAMPLES]
    assert [m for _, m, _ in samples] == list(messages.ground_reaction.samples)
    assert samples[-1][0] == STAMP_NS + round(solution.half_step.duration * 1e9)
    # the metrics describe the walk: two cyclic half steps, right then left stance
    metrics = messages.metrics
    assert (metrics.walk, metrics.half_steps) == ('cyclic', 2)
    assert [(p.name, p.stance) for p in metrics.phases] == [('cyclic', 'r'), ('cyclic', 'l')]
    step = solution.half_step.duration
    assert [(p.start_time, p.duration) for p in metrics.phases] == [(0.0, step), (step, step)]
    margins = dict(zip(metrics.phases[1].constraints, metrics.phases[1].margins))
    assert margins == solution.report.margins and metrics.phases[1].cost == metrics.cost


def test_plan_messages_of_a_refused_request() -> None:
    outcome = PlanOutcome(False, 'invalid request: x', None, None)
    messages = rm.plan_messages(GaitRequest(), outcome, STAMP_NS, rm.MessageSettings())
    assert messages.trajectory is None and messages.ground_reaction is None
    assert math.isnan(messages.metrics.cost)
    records = br.bag_records(messages, String(data=''), rm.MessageSettings(), _tf)
    assert [topic for _, topic, _, _ in records] == [
        br.TOPIC_ROBOT_DESCRIPTION, br.TOPIC_REQUEST, br.TOPIC_STATUS, br.TOPIC_METRICS]


# -- a walk from rest to rest -----------------------------------------------------------------

CONTROLLERS = REPO / 'config' / 'controllers.yaml'


@pytest.fixture(scope='module')
def walk_from_rest():
    """Return a synthetic walk of 3 half steps from rest to rest and its points at 100 Hz."""
    walk = synthetic_walk(3)
    return walk, walk_points(walk, 100.0)


def _wrench(sample) -> np.ndarray:
    f, m = sample.wrench.force, sample.wrench.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z])


def test_the_trajectory_from_rest_starts_and_ends_standing_still(walk_from_rest) -> None:
    walk, points = walk_from_rest
    message = rm.joint_trajectory(points, 'r_sole', effort=False)
    first, last = message.points[0], message.points[-1]
    assert rm.duration_nanoseconds(first.time_from_start) == 0
    assert not any(first.velocities) and not any(first.accelerations)
    assert not any(last.velocities)
    np.testing.assert_array_equal(first.positions, walk.table.q[0])
    np.testing.assert_array_equal(last.positions, walk.table.q[-1])
    assert _times(message)[-1] == pytest.approx(walk.duration, abs=1e-9)
    # a controller that wants the joints still at the end accepts it, unlike a cyclic walk
    still = ControllerConfig.from_yaml(CONTROLLERS, 'leg_controller')
    assert not still.allow_nonzero_velocity_at_trajectory_end
    assert rejection(message, still, 0) is None
    cyclic_walk = rm.joint_trajectory(walk_samples(cyclic(), 3, 100.0), 'r_sole', effort=False)
    assert 'is not zero' in rejection(cyclic_walk, still, 0)
    # one point per impact instant (the pre-impact row): the velocities jump after it
    nanoseconds = [rm.duration_nanoseconds(p.time_from_start) for p in message.points]
    assert np.all(np.diff(nanoseconds) > 0)
    for row in walk.table.impacts:
        at = np.flatnonzero(np.isclose(points.times, walk.table.t[row] - walk.table.t[0],
                                       atol=1e-12))
        assert at.size == 1, row
        np.testing.assert_array_equal(points.velocity[at[0]], walk.table.dq[row])


def test_the_ground_reaction_from_rest_has_each_foot_in_contact(walk_from_rest) -> None:
    _, points = walk_from_rest
    profile = rm.ground_reaction_profile(points, STAMP_NS, 'r_sole')
    samples = profile.samples
    assert profile.header.frame_id == 'r_sole'
    times = [rm.duration_nanoseconds(s.time_from_start) for s in samples]
    assert times == sorted(times)
    expected = sum(2 if s == 'both' else 1 for s in points.stance)
    assert len(samples) == expected
    weight = spejbl().weight
    index = 0
    for i, stance in enumerate(points.stance):
        feet = {'r': ['r_sole'], 'l': ['l_sole'], 'both': ['r_sole', 'l_sole']}[stance]
        mine = samples[index:index + len(feet)]
        index += len(feet)
        assert [s.stance_frame_id for s in mine] == feet
        assert len({rm.duration_nanoseconds(s.time_from_start) for s in mine}) == 1
        for sample, wrench in zip(mine, (points.right_wrench[i] if f == 'r_sole'
                                         else points.left_wrench[i] for f in feet)):
            np.testing.assert_array_equal(_wrench(sample), wrench)
            f, m, c = sample.wrench.force, sample.wrench.torque, sample.center_of_pressure
            if f.z > 1e-6:  # the moment at the sole origin is the normal force at the CoP
                assert m.x == pytest.approx(f.z * c.y, abs=1e-9)
                assert m.y == pytest.approx(-f.z * c.x, abs=1e-9)
    # the foot that lifts off after the weight shift carries nothing: it has no CoP
    unloaded = [s for s in samples if abs(s.wrench.force.z) <= rm.COP_MIN_FORCE]
    assert unloaded and all(math.isnan(s.center_of_pressure.x) for s in unloaded)
    assert {s.stance_frame_id for s in unloaded} == {'l_sole'}
    # standing still at both ends: the two soles carry the weight together
    for k in (0, -1):
        assert points.stance[k] == 'both'
    assert samples[0].wrench.force.z + samples[1].wrench.force.z == pytest.approx(
        weight, rel=1e-6)
    assert samples[-1].wrench.force.z + samples[-2].wrench.force.z == pytest.approx(
        weight, rel=1e-6)


def test_the_messages_of_a_walk_from_rest_describe_the_whole_walk(walk_from_rest) -> None:
    walk, points = walk_from_rest
    outcome = PlanOutcome(True, 'verified feasible gait (test)', walk.cyclic,
                          walk.cyclic.options)
    messages = rm.plan_messages(GaitRequest(), outcome, STAMP_NS, rm.MessageSettings(),
                                points, points)
    metrics = messages.metrics
    assert (metrics.walk, metrics.half_steps) == ('rest_to_rest', 3)
    assert [p.name for p in metrics.phases] == [p.name for p in points.phases]
    assert len(metrics.phases) == len(walk.phases)  # the synthetic walk has no landing report
    for message, phase in zip(metrics.phases, walk.phases):
        assert (message.stance, message.start_time, message.duration) == (
            phase.stance, phase.start_time, phase.duration)
        report = phase.margins or {}
        assert dict(zip(message.constraints, message.margins)) == report.get('margins', {})
        assert len(message.margin_units) == len(message.margins)
        assert (math.isnan(message.cost) if phase.cost is None else message.cost == phase.cost)
        assert message.feasible is bool(report.get('feasible', True))
    assert sum(p.duration for p in metrics.phases) == pytest.approx(walk.duration)
    assert_same(rm.ground_reaction_profile(points, STAMP_NS), messages.ground_reaction)
    records = br.bag_records(messages, String(data='<robot/>'), rm.MessageSettings(), _tf)
    states = [m for _, topic, m, _ in records if topic == br.TOPIC_JOINT_STATES]
    assert len(states) == points.times.size  # the whole walk is recorded
    assert not any(states[0].velocity) and not any(states[-1].velocity)
    grounds = [m for _, topic, m, _ in records if topic == br.TOPIC_GROUND_REACTION_SAMPLES]
    assert grounds == list(messages.ground_reaction.samples)
