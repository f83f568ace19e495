"""ROS messages of a planned gait carry the core's numbers and a physically consistent walk."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from ros_helpers import guess_solution
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner import ros_messages as rm
from spejbl_gait_planner.config import load_robot_config
from spejbl_gait_planner.dynamics import inverse_dynamics_batch
from spejbl_gait_planner.frames import invert
from spejbl_gait_planner.kinematics import frame_placements
from spejbl_gait_planner.model import build_robot_model, JOINT_NAMES
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import PlanOutcome, PlanRequest
from spejbl_gait_planner.results import summary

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


def test_sample_times_include_both_ends_and_increase() -> None:
    times = rm.sample_times(0.58, 100.0)
    assert times[0] == 0.0 and times[-1] == 0.58 and times.size == 59
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    uneven = rm.sample_times(0.585, 100.0)  # 0, 0.01, ..., 0.58, then the end 0.585
    assert uneven.size == 60 and uneven[-2] == pytest.approx(0.58) and uneven[-1] == 0.585
    merged = rm.sample_times(0.5800004, 100.0)  # a sample 0.4 us before the end is the end
    assert merged.size == 59 and merged[-1] == 0.5800004
    assert np.all(np.diff(rm.sample_times(0.05, 3.0)) > 0)  # rate below 1 / duration
    for rate in (0.0, -5.0, math.nan, math.inf, 2e4):
        with pytest.raises(ValueError, match='rate'):
            rm.sample_times(0.58, rate)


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


def test_plan_request_message_round_trip_keeps_bad_values() -> None:
    request = PlanRequest(step_duration=math.nan, constrain_velocity=True, target_velocity=2.5,
                          friction_coefficient=-1.0, max_iterations=-5, max_solve_time=1e9,
                          publish=False, record=True)
    message = rm.plan_request_message(request)
    assert isinstance(message, PlanGait.Request)
    back = rm.plan_request_from_message(message)
    assert math.isnan(back.step_duration)
    assert back == PlanRequest(step_duration=back.step_duration, constrain_velocity=True,
                               target_velocity=2.5, friction_coefficient=-1.0,
                               max_iterations=-5, max_solve_time=1e9, publish=False,
                               record=True)
    with pytest.raises(ValueError, match='max_iterations'):
        rm.plan_request_message(PlanRequest(max_iterations=2.5))
    with pytest.raises(ValueError, match='int32'):
        rm.plan_request_message(PlanRequest(max_iterations=2**40))


# -- one half step ----------------------------------------------------------------------------


def test_joint_trajectory_holds_the_planned_half_step(solution) -> None:
    message = rm.joint_trajectory(solution, 'r_sole', STAMP_NS, sample_rate=100.0)
    step = solution.half_step
    assert message.header.frame_id == 'r_sole'
    assert rm.stamp_nanoseconds(message.header.stamp) == STAMP_NS
    assert list(message.joint_names) == list(JOINT_NAMES)
    times = _times(message)
    assert times[0] == 0.0 and abs(times[-1] - step.duration) < 1e-9
    assert np.all(np.diff(times) > 0) and len(times) == 59
    q, dq, ddq = step.sample(rm.sample_times(step.duration, 100.0))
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
    message = rm.joint_trajectory(solution, 'r_sole', 0, sample_rate=1000.0)
    np.testing.assert_allclose(_times(message), ev.times, atol=1e-9)
    efforts = np.array([p.effort for p in message.points])
    np.testing.assert_allclose(efforts, ev.torque, rtol=0, atol=1e-9)


def test_ground_reaction_profile_is_the_stance_wrench(solution) -> None:
    ev = solution.report.evaluation
    profile = rm.ground_reaction_profile(solution, STAMP_NS, 'r_sole', sample_rate=1000.0)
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
    assert fields == set(rm._FLOAT_METRICS)
    for name in fields:
        assert getattr(metrics, name) == pytest.approx(float(data[name]), rel=0, abs=0), name
    assert metrics.feasible is False and metrics.iterations == 0
    assert metrics.step_length == pytest.approx(solution.half_step.step_length)
    from_outcome = rm.gait_metrics(PlanOutcome(False, 'x', solution, solution.options), 0)
    assert from_outcome.step_length == metrics.step_length


def test_gait_metrics_of_a_rejected_request() -> None:
    metrics = rm.gait_metrics(PlanOutcome(False, 'invalid request', None, None), STAMP_NS)
    assert metrics.feasible is False and metrics.iterations == 0
    for name in rm._FLOAT_METRICS:
        assert math.isnan(getattr(metrics, name)), name
    options = load_gait_options().with_overrides(step_duration=0.4)
    resolved = rm.gait_metrics(PlanOutcome(False, 'solver crashed', None, options), 0)
    assert resolved.step_duration == 0.4 and math.isnan(resolved.cost)


# -- several half steps -----------------------------------------------------------------------


def test_playback_joint_states_are_continuous_and_mirrored(solution) -> None:
    steps, rate = 4, 200.0
    step = solution.half_step
    exchange = solution.robot.exchange
    states = rm.joint_states_for_playback(solution, steps, rate, start_ns=STAMP_NS)
    stamps = np.array([s for s, _ in states])
    assert stamps[0] == STAMP_NS and np.all(np.diff(stamps) > 0)
    assert stamps[-1] - STAMP_NS == round(steps * step.duration * 1e9)
    assert all(rm.stamp_nanoseconds(m.header.stamp) == s for s, m in states)
    assert all(list(m.name) == list(JOINT_NAMES) for _, m in states)
    position = np.array([m.position for _, m in states])
    velocity = np.array([m.velocity for _, m in states])
    effort = np.array([m.effort for _, m in states])
    assert position.shape == velocity.shape == effort.shape == (len(states), 12)

    # No jump anywhere, in particular not at the half-step boundaries.
    dt = 1.0 / rate
    assert np.abs(np.diff(position, axis=0)).max() <= 1.05 * np.abs(velocity).max() * dt
    times = (stamps - STAMP_NS) * 1e-9
    q_end, dq_end, _ = step.sample(np.array([step.duration]))
    for k in range(1, steps):
        i = int(np.argmin(np.abs(times - k * step.duration)))
        previous = q_end[0] if k % 2 == 1 else exchange @ q_end[0]  # end of half step k - 1
        np.testing.assert_allclose(position[i], previous, atol=1e-12)
        # Right after the impact the joints move with the impact map's velocities.
        after = step.impact.dq_after if k % 2 == 1 else exchange @ step.impact.dq_after
        np.testing.assert_allclose(velocity[i], after, atol=1e-12)
    # A left-stance half step is the mirror image: E q, E dq, E tau.
    i = int(np.argmin(np.abs(times - 1.3 * step.duration)))
    q, dq, ddq = step.sample(np.array([times[i] - step.duration]))
    tau, _ = inverse_dynamics_batch(solution.robot, q, dq, ddq)
    np.testing.assert_allclose(position[i], exchange @ q[0], atol=1e-12)
    np.testing.assert_allclose(velocity[i], exchange @ dq[0], atol=1e-12)
    np.testing.assert_allclose(effort[i], exchange @ tau[0], atol=1e-12)


def test_playback_pelvis_walks_forward_on_fixed_stance_feet(solution) -> None:
    steps, rate = 4, 100.0
    robot, step = solution.robot, solution.half_step
    states = rm.joint_states_for_playback(solution, steps, rate, start_ns=STAMP_NS)
    poses = rm.pelvis_poses_for_playback(solution, steps, rate, start_ns=STAMP_NS,
                                         odom_frame_id='odom', base_frame_id='pelvis')
    assert [s for s, _ in poses] == [s for s, _ in states]
    assert all(p.header.frame_id == 'odom' and p.child_frame_id == 'pelvis' for _, p in poses)
    pelvis = np.array([rm.transform_matrix(p.transform) for _, p in poses])
    times = np.array([(s - STAMP_NS) * 1e-9 for s, _ in poses])

    # One cycle (two half steps) moves the pelvis by twice the step length, forward, and
    # brings it back to the same height and orientation.
    for cycle in range(1, steps // 2 + 1):
        i = int(np.argmin(np.abs(times - 2 * cycle * step.duration)))
        displacement = pelvis[i][:3, 3] - pelvis[0][:3, 3]
        assert np.linalg.norm(displacement) == pytest.approx(
            2 * cycle * step.step_length, abs=1e-9)
        assert displacement[0] > 0.9 * np.linalg.norm(displacement)
        np.testing.assert_allclose(pelvis[i][:3, :3], pelvis[0][:3, :3], atol=1e-9)

    # What RViz would show (odom -> pelvis, then the joint states through the URDF): the
    # stance sole of each half step stays put, flat on the ground, and the swing sole lands
    # where the next half step stands.
    stance_positions = {}
    for i, (_, state) in enumerate(states):
        k = min(int(times[i] / step.duration + 1e-9), steps - 1)
        frames = frame_placements(robot, np.asarray(state.position),
                                  ['pelvis', 'r_sole', 'l_sole'])
        to_odom = pelvis[i] @ invert(frames['pelvis'])
        sole = to_odom @ frames['r_sole' if k % 2 == 0 else 'l_sole']
        assert abs(sole[2, 3]) < 1e-9 and np.allclose(sole[:3, 2], [0, 0, 1], atol=1e-9)
        stance_positions.setdefault(k, []).append(sole[:3, 3])
        if abs(times[i] - (k + 1) * step.duration) < 1e-9 and k + 1 < steps:
            landing = to_odom @ frames['l_sole' if k % 2 == 0 else 'r_sole']
            stance_positions.setdefault(k + 1, []).append(landing[:3, 3])
    for k, positions in stance_positions.items():
        spread = np.ptp(np.array(positions), axis=0).max()
        assert spread < 1e-9, f'stance sole of half step {k} moves by {spread} m'
    assert sorted(stance_positions) == list(range(steps))


def test_playback_validates_its_arguments(solution) -> None:
    with pytest.raises(ValueError, match='steps'):
        rm.playback_samples(solution, 0, 100.0)
    with pytest.raises(ValueError, match='rate'):
        rm.playback_samples(solution, 2, 0.0)
    with pytest.raises(ValueError, match='times'):
        rm.sample_half_step(solution, np.array([-0.1]))
