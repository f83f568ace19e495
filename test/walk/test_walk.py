"""A walk chains the planned half step by the leg exchange: continuous, mirrored, forward."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import spejbl
from ros_helpers import guess_solution
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.dynamics import inverse_dynamics_batch
from spejbl_gait_planner.robot.frames import invert
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.robot.frames import mirror_transform
from spejbl_gait_planner.nlp.evaluation import GridEvaluator
from spejbl_gait_planner.walk.chain import (sample_half_step, sample_times, stance_sole_poses,
                                            walk_at_times, walk_samples)


@pytest.fixture(scope='module')
def solution():
    """Make a complete (unsolved, deterministic) half step of the packaged robot."""
    return guess_solution(build_robot_model(load_robot_config()))


def test_sample_times_include_both_ends_and_increase() -> None:
    times = sample_times(0.58, 100.0)
    assert times[0] == 0.0 and times[-1] == 0.58 and times.size == 59
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    uneven = sample_times(0.585, 100.0)  # 0, 0.01, ..., 0.58, then the end 0.585
    assert uneven.size == 60 and uneven[-2] == pytest.approx(0.58) and uneven[-1] == 0.585
    merged = sample_times(0.5800004, 100.0)  # a sample 0.4 us before the end is the end
    assert merged.size == 59 and merged[-1] == 0.5800004
    assert np.all(np.diff(sample_times(0.05, 3.0)) > 0)  # rate below 1 / duration
    for rate in (0.0, -5.0, math.nan, math.inf, 2e4):
        with pytest.raises(ValueError, match='rate'):
            sample_times(0.58, rate)


@pytest.mark.parametrize('rate', [100.0, 70.0])
def test_every_impact_instant_is_one_sample_with_the_pre_impact_state(
        solution, rate: float) -> None:
    steps = 6
    step = solution.half_step
    exchange = solution.robot.exchange
    walk = walk_samples(solution, steps, rate)
    local = sample_times(step.duration, rate)
    assert walk.times.size == 1 + steps * (local.size - 1)
    assert walk.times[0] == 0.0 and walk.times[-1] == pytest.approx(steps * step.duration)
    assert np.all(np.diff(walk.times) > 1e-6) and walk.half_steps == steps
    q_end, dq_end, ddq_end = step.sample(np.array([step.duration]))
    for k in range(1, steps + 1):
        hits = np.flatnonzero(np.abs(walk.times - k * step.duration) < 1e-9)
        assert hits.size == 1, f'impact {k} appears {hits.size} times'
        i = int(hits[0])
        assert walk.half_step_index[i] == k - 1  # it ends half step k - 1
        mirror = exchange if (k - 1) % 2 else np.eye(12)
        np.testing.assert_allclose(walk.position[i], mirror @ q_end[0], atol=1e-12)
        np.testing.assert_allclose(walk.velocity[i], mirror @ dq_end[0], atol=1e-12)
        np.testing.assert_allclose(walk.acceleration[i], mirror @ ddq_end[0], atol=1e-12)
        if k < steps:  # the next sample is half step k, right after its start
            q, dq, _ = step.sample(local[1:2])
            after = exchange @ mirror
            assert walk.half_step_index[i + 1] == k
            np.testing.assert_allclose(walk.position[i + 1], after @ q[0], atol=1e-12)
            np.testing.assert_allclose(walk.velocity[i + 1], after @ dq[0], atol=1e-12)


def test_walk_is_continuous_and_left_stance_is_the_mirror_image(solution) -> None:
    steps, rate = 4, 200.0
    step = solution.half_step
    exchange = solution.robot.exchange
    walk = walk_samples(solution, steps, rate)
    # No jump anywhere, in particular not across the impacts (positions are continuous).
    dt = np.diff(walk.times)[:, None]
    assert np.all(np.abs(np.diff(walk.position, axis=0)) <= 1.05 * np.abs(walk.velocity).max()
                  * dt)
    # The position at an impact is where the next half step starts (the cyclic condition).
    np.testing.assert_allclose(exchange @ step.q_final, step.q_initial, atol=1e-9)
    # A left-stance sample is E q, E dq, E ddq, E tau of the planned half step.
    i = int(np.argmin(np.abs(walk.times - 1.3 * step.duration)))
    local = walk.times[i] - step.duration
    q, dq, ddq = step.sample(np.array([local]))
    tau, _ = inverse_dynamics_batch(solution.robot, q, dq, ddq)
    assert walk.half_step_index[i] == 1
    for values, expected in ((walk.position, q), (walk.velocity, dq),
                             (walk.acceleration, ddq), (walk.effort, tau)):
        np.testing.assert_allclose(values[i], exchange @ expected[0], atol=1e-12)
    # Efforts are the Newton-Euler torques of the planned motion.
    right = walk.half_step_index == 0
    torque, _ = inverse_dynamics_batch(solution.robot, walk.position[right],
                                       walk.velocity[right], walk.acceleration[right])
    np.testing.assert_allclose(walk.effort[right], torque, atol=1e-9)


def test_pelvis_walks_forward_on_fixed_stance_feet(solution) -> None:
    steps, rate = 4, 100.0
    robot, step = solution.robot, solution.half_step
    walk = walk_samples(solution, steps, rate)
    # One cycle (two half steps) moves the pelvis by twice the step length, forward, and
    # brings it back to the same height and orientation.
    for cycle in range(1, steps // 2 + 1):
        i = int(np.argmin(np.abs(walk.times - 2 * cycle * step.duration)))
        displacement = walk.pelvis[i][:3, 3] - walk.pelvis[0][:3, 3]
        assert np.linalg.norm(displacement) == pytest.approx(
            2 * cycle * step.step_length, abs=1e-9)
        assert displacement[0] > 0.9 * np.linalg.norm(displacement)
        np.testing.assert_allclose(walk.pelvis[i][:3, :3], walk.pelvis[0][:3, :3], atol=1e-9)
    # Through the URDF (odom -> pelvis, then the joints): the stance sole of each half step
    # stays put, flat on the ground, where stance_sole says; the swing sole lands where the
    # next half step stands.
    for i, q in enumerate(walk.position):
        k = int(walk.half_step_index[i])
        frames = frame_placements(robot, q, ['pelvis', 'r_sole', 'l_sole'])
        to_odom = walk.pelvis[i] @ invert(frames['pelvis'])
        sole = to_odom @ frames['r_sole' if k % 2 == 0 else 'l_sole']
        np.testing.assert_allclose(sole, walk.stance_sole[i], atol=1e-9)
        assert abs(sole[2, 3]) < 1e-9 and np.allclose(sole[:3, 2], [0, 0, 1], atol=1e-9)
        if abs(walk.times[i] - (k + 1) * step.duration) < 1e-9:
            landing = to_odom @ frames['l_sole' if k % 2 == 0 else 'r_sole']
            expected = walk.end_sole if k + 1 == steps else walk.stance_sole[i + 1]
            np.testing.assert_allclose(landing, expected, atol=1e-9)


def test_a_continued_walk_is_the_longer_walk(solution) -> None:
    """Two walks of 3 half steps, the second continued from the first, are one walk of 6."""
    whole = walk_samples(solution, 6, 100.0)
    first = walk_samples(solution, 3, 100.0)
    second = walk_samples(solution, 3, 100.0, first_half_step=3, start_sole=first.end_sole)
    assert second.half_step_index[0] == 3
    for name in ('position', 'velocity', 'effort', 'pelvis', 'stance_sole'):
        joined = np.concatenate([getattr(first, name), getattr(second, name)[1:]])
        np.testing.assert_allclose(joined, getattr(whole, name), atol=1e-12, err_msg=name)
    np.testing.assert_allclose(second.end_sole, whole.end_sole, atol=1e-12)


def test_walk_validates_its_arguments(solution) -> None:
    for bad in (0, -1, 1.5, True, 10001):
        with pytest.raises(ValueError, match='half_steps'):
            walk_samples(solution, bad, 100.0)
    with pytest.raises(ValueError, match='rate'):
        walk_samples(solution, 2, 0.0)
    with pytest.raises(ValueError, match='first_half_step'):
        walk_samples(solution, 2, 100.0, first_half_step=-1)
    with pytest.raises(ValueError, match='start_sole'):
        walk_samples(solution, 2, 100.0, start_sole=np.eye(3))
    with pytest.raises(ValueError, match='times'):
        sample_half_step(solution, np.array([-0.1]))


# -- at a simulator's clock ---------------------------------------------------------------


@pytest.fixture(scope="module")
def half_step(solution):
    """Return a complete (unsolved, deterministic) half step of the packaged robot."""
    return solution.half_step


def test_stance_soles_compose_the_step_and_its_mirror(half_step):
    soles = stance_sole_poses(half_step.step, 3)
    assert np.array_equal(soles[0], np.eye(4))
    assert soles[1] == pytest.approx(half_step.step)
    assert soles[2] == pytest.approx(half_step.step @ mirror_transform(half_step.step))
    with pytest.raises(ValueError, match="steps"):
        stance_sole_poses(half_step.step, 0)


def test_walk_is_continuous_and_mirrored(half_step):
    """Positions and pelvis poses join up at the impacts; odd half steps are E q."""
    robot = spejbl()
    duration = half_step.duration
    times = np.array([0.3, duration - 1e-9, duration, duration + 0.3, 2 * duration])
    walk = walk_at_times(robot, half_step, 2, times)
    assert list(walk.half_step_index) == [0, 0, 1, 1, 1]
    q, dq, _ = half_step.sample(np.array([0.3]))
    assert walk.position[3] == pytest.approx(robot.exchange @ q[0])
    assert walk.velocity[3] == pytest.approx(robot.exchange @ dq[0])
    assert walk.position[2] == pytest.approx(walk.position[1], abs=1e-7)
    assert walk.pelvis[2] == pytest.approx(walk.pelvis[1], abs=1e-7)
    # the stance sole of the second half step is where the swing sole landed
    landed = frame_placements(robot, half_step.q_final, ["l_sole"])["l_sole"]
    assert walk.stance_sole[2] == pytest.approx(landed, abs=1e-12)
    with pytest.raises(ValueError, match="times"):
        walk_at_times(robot, half_step, 2, np.array([2.5 * duration]))


def test_walk_carries_the_planned_stance_normal_force(half_step):
    """The planned normal force is the half step's stance F_z, the same in every half step."""
    robot = spejbl()
    duration = half_step.duration
    local = np.array([0.05, 0.2, 0.4])
    walk = walk_at_times(robot, half_step, 3, np.concatenate([local, duration + local,
                                                             2 * duration + local]))
    direct = GridEvaluator(robot, duration, local).evaluate(half_step).wrench[:, 2]
    assert walk.normal_force == pytest.approx(np.tile(direct, 3), rel=1e-12)
    # over a half step the stance sole carries about the weight (the impact impulse, which
    # is not a force, supplies the rest of the momentum change)
    dense = walk_at_times(robot, half_step, 1, np.linspace(0.0, duration, 581))
    assert np.all(dense.normal_force > 0.0)
    assert dense.normal_force.mean() == pytest.approx(robot.weight, rel=0.2)


def test_walk_at_times_agrees_with_the_sampled_walk(solution, half_step):
    """The simulator's sampling and the published walk give the same motion.

    Both chain by the same rule; the sampled walk puts each impact instant before the
    impact, so compare away from the boundaries.
    """
    playback = walk_samples(solution, 3, 100.0)
    inside = np.abs(playback.times / half_step.duration
                    - np.round(playback.times / half_step.duration)) > 1e-6
    playback = type(playback)(**{**playback.__dict__, **{
        name: getattr(playback, name)[inside] for name in (
            'times', 'half_step_index', 'position', 'velocity', 'acceleration', 'effort',
            'pelvis', 'stance_sole')}})
    walk = walk_at_times(spejbl(), half_step, 3, playback.times)
    assert walk.position == pytest.approx(playback.position, abs=1e-12)
    assert walk.effort == pytest.approx(playback.effort, abs=1e-9)
    assert walk.pelvis == pytest.approx(playback.pelvis, abs=1e-12)
