"""Half steps chained by E: mirrored joints, composed stance soles, a continuous walk."""

from __future__ import annotations

from helpers import spejbl
import numpy as np
import pytest
from ros_helpers import guess_solution
from spejbl_gait_planner.frames import mirror_transform
from spejbl_gait_planner.kinematics import frame_placements
from spejbl_gait_planner.walk import stance_sole_poses, walk_samples


@pytest.fixture(scope="module")
def half_step():
    """Return a complete (unsolved, deterministic) half step of the packaged robot."""
    return guess_solution(spejbl()).half_step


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
    walk = walk_samples(robot, half_step, 2, times)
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
        walk_samples(robot, half_step, 2, np.array([2.5 * duration]))


def test_walk_agrees_with_the_ros_playback(half_step):
    """The ROS playback (ros_messages) and the core walk give the same motion."""
    from spejbl_gait_planner import ros_messages

    solution = guess_solution(spejbl())
    playback = ros_messages.playback_samples(solution, 3, 100.0)
    walk = walk_samples(spejbl(), half_step, 3, playback.times)
    assert walk.position == pytest.approx(playback.position, abs=1e-12)
    assert walk.effort == pytest.approx(playback.effort, abs=1e-9)
    assert walk.pelvis == pytest.approx(playback.pelvis, abs=1e-12)
