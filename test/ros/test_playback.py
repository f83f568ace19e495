"""The playback schedule repeats a walk without a jump: half steps and stance soles go on."""

from __future__ import annotations

import numpy as np
import pytest
from ros_helpers import guess_solution
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.ros.playback import WalkPlayer
from spejbl_gait_planner.walk.chain import walk_samples

START_NS = 1_000_000_000_000


@pytest.fixture(scope='module')
def solution():
    """Make a complete (unsolved, deterministic) half step of the packaged robot."""
    return guess_solution(build_robot_model(load_robot_config()))


def test_samples_become_due_at_their_stamps_and_the_walk_ends(solution) -> None:
    player = WalkPlayer(solution, 2, 100.0, START_NS)
    walk = player.walk
    assert player.due(START_NS - 1, loop=False) == []
    first = player.due(START_NS + 50_000_000, loop=False)  # 50 ms: samples 0..5
    assert [i for _, _, i in first] == list(range(6))
    rest = player.due(START_NS + 10**10, loop=False)
    assert len(first) + len(rest) == walk.times.size and player.finished
    assert player.due(START_NS + 2 * 10**10, loop=False) == []


def test_a_looping_player_walks_on(solution) -> None:
    player = WalkPlayer(solution, 1, 100.0, START_NS)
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
