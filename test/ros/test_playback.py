"""The playback schedule repeats a walk without a jump: half steps and stance soles go on."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from ros_helpers import guess_solution
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.ros.playback import WalkPlayer
from spejbl_gait_planner.walk.chain import next_walk, walk_samples
from spejbl_gait_planner.walk.walk_points import repeated_walk, walk_points
from walk_helpers import synthetic_walk

START_NS = 1_000_000_000_000


@pytest.fixture(scope='module')
def solution():
    """Make a complete (unsolved, deterministic) half step of the packaged robot."""
    return guess_solution(build_robot_model(load_robot_config()))


def _cyclic_player(solution, half_steps: int) -> WalkPlayer:
    return WalkPlayer(walk_samples(solution, half_steps, 100.0), START_NS,
                      partial(next_walk, solution, rate=100.0))


def test_samples_become_due_at_their_stamps_and_the_walk_ends(solution) -> None:
    player = _cyclic_player(solution, 2)
    walk = player.walk
    assert player.due(START_NS - 1, loop=False) == []
    first = player.due(START_NS + 50_000_000, loop=False)  # 50 ms: samples 0..5
    assert [i for _, _, i in first] == list(range(6))
    rest = player.due(START_NS + 10**10, loop=False)
    assert len(first) + len(rest) == walk.times.size and player.finished
    assert player.due(START_NS + 2 * 10**10, loop=False) == []


def test_a_looping_player_walks_on(solution) -> None:
    player = _cyclic_player(solution, 1)
    duration_ns = round(solution.half_step.duration * 1e9)
    due = player.due(START_NS + 4 * duration_ns, loop=True)
    assert player.repetitions == 5  # four half steps done, the fifth begun
    stamps = [stamp for stamp, _, _ in due]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    index = [int(walk.half_step_index[i]) for _, walk, i in due]
    assert index == sorted(index) and index[-1] == 3
    # The same as one walk of 4 half steps: positions and poses continue, no jump back.
    whole = walk_samples(solution, 4, 100.0)
    position = np.array([walk.position[i] for _, walk, i in due])
    pelvis = np.array([walk.pelvis[i] for _, walk, i in due])
    np.testing.assert_allclose(position, whole.position, atol=1e-12)
    np.testing.assert_allclose(pelvis, whole.pelvis, atol=1e-12)
    np.testing.assert_array_equal(np.array(stamps) - START_NS,
                                  np.round(whole.times * 1e9).astype(int))


def test_a_looping_walk_from_rest_starts_again_where_it_stopped() -> None:
    planned = synthetic_walk(3)
    walk = walk_points(planned, 50.0)
    player = WalkPlayer(walk, START_NS, repeated_walk)
    duration_ns = round(walk.duration * 1e9)
    due = player.due(START_NS + 3 * duration_ns, loop=True)
    assert player.repetitions == 4  # three walks done, the fourth begun
    stamps = [stamp for stamp, _, _ in due]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert len(due) == 1 + 3 * (walk.times.size - 1)  # each join instant once
    pelvis = np.array([w.pelvis[i] for _, w, i in due])
    position = np.array([w.position[i] for _, w, i in due])
    velocity = np.array([w.velocity[i] for _, w, i in due])
    # the robot stands still at each join and walks on from there: no jump in any value
    steps = np.abs(np.diff(pelvis[:, :3, 3], axis=0)).max(axis=1)
    within = np.abs(np.diff(walk.pelvis[:, :3, 3], axis=0)).max(axis=1)
    np.testing.assert_allclose(steps, np.tile(within, 3), atol=1e-9)  # repetitions alike
    joins = [k * (walk.times.size - 1) for k in (1, 2, 3)]
    for row in joins:
        assert np.abs(velocity[row]).max() == 0.0
        np.testing.assert_allclose(position[row], walk.position[0], atol=1e-9)
        assert steps[row - 1] < 1e-9  # standing still on both sides of the join
    # every repetition goes as far forward again, along the same course
    advance = [pelvis[row, :3, 3] - pelvis[row - (walk.times.size - 1), :3, 3]
               for row in joins]
    np.testing.assert_allclose(advance, [advance[0]] * 3, atol=1e-6)
    assert advance[0][0] == pytest.approx(planned.distance, rel=1e-3)
