"""Walk-file rows of double-support phases: joined end to start, impact pairs kept."""

from __future__ import annotations

import math

from double_support_helpers import landing, rule, standing
from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.gait.double_support_phase import sample_double_support
from spejbl_gait_planner.gait.standing_phases import settle_phase, shifted_pose
from spejbl_gait_planner.robot.double_support import double_support_dynamics
from spejbl_gait_planner.robot.double_support_impact import double_support_impact
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.walk.standing_walks import (join_tables, phase_rows, still_rows,
                                                     weight_shift_walk)
from spejbl_gait_planner.walk.walk_csv import (pose_quaternion, read_walk_csv,
                                               validate_walk_table, WalkFileError, WalkTable,
                                               write_walk_csv)


@pytest.fixture(scope="module")
def walk():
    """Standing, weight shift, hold and weight return as one walk table (and the reports)."""
    return weight_shift_walk(spejbl(), standing(), rule())


def test_the_walk_runs_from_rest_to_rest_through_its_phases(walk, tmp_path) -> None:
    table, reports = walk
    validate_walk_table(table)
    assert [r.phase for r in reports] == ["weight_shift", "weight_return"]
    assert all(r.feasible for r in reports)
    phases = list(dict.fromkeys(table.phase))
    assert phases == ["standing", "weight_shift", "hold", "weight_return"]
    assert set(table.stance) == {"both"} and table.impacts.size == 0
    np.testing.assert_allclose(np.diff(table.t), 1e-3, atol=1e-12)  # one 1 kHz grid
    assert table.t[-1] == pytest.approx(0.2 + 1.0 + 0.5 + 1.0, abs=1e-12)
    assert np.abs(table.dq[0]).max() <= 1e-9 and np.abs(table.dq[-1]).max() <= 1e-9
    np.testing.assert_allclose(table.q[0], standing().q, atol=1e-12)
    np.testing.assert_allclose(table.q[-1], standing().q, atol=1e-9)
    # what the file says is what it reads back
    back = read_walk_csv(write_walk_csv(table, tmp_path / "walk.csv"))
    assert back.phase == table.phase and np.array_equal(back.tau, table.tau)


def test_rows_carry_the_pelvis_pose_of_the_joints(walk) -> None:
    table, _ = walk
    robot = spejbl()
    data = robot.new_data()
    for row in range(0, len(table), 97):
        pelvis = frame_placements(robot, table.q[row], ["pelvis"], data)["pelvis"]
        np.testing.assert_allclose(table.pelvis_position[row], pelvis[:3, 3], atol=1e-10)
        np.testing.assert_allclose(table.pelvis_orientation[row],
                                   pose_quaternion(pelvis[:3, :3]), atol=1e-10)


def test_the_hold_carries_all_the_weight_on_the_right_foot(walk) -> None:
    table, _ = walk
    robot = spejbl()
    hold = [i for i, phase in enumerate(table.phase) if phase == "hold"]
    _, shifted = shifted_pose(robot, standing())
    np.testing.assert_allclose(table.q[hold], np.tile(shifted, (len(hold), 1)), atol=1e-9)
    zero = np.zeros(12)
    split = double_support_dynamics(robot, shifted, zero, zero, rule(),
                                    normal_force_limits=np.array([[math.inf, 0.0]]))
    np.testing.assert_allclose(table.tau[hold], np.tile(split.torque[0], (len(hold), 1)))
    assert split.normal_forces[0, 1] == pytest.approx(0.0, abs=1e-9)
    # the shift ends (t = 1.2 s, the row before the hold) in the hold's torques exactly
    np.testing.assert_allclose(table.tau[hold[0] - 1], table.tau[hold[0]], atol=1e-9)
    # and nowhere in the walk do the torques jump: < 20 mN m (0.8 % of a limit) per 1 ms row
    assert np.abs(np.diff(table.tau, axis=0)).max() < 2e-2


def _row(robot, q, dq, t, phase, stance):
    pelvis = frame_placements(robot, q, ["pelvis"])["pelvis"]
    return WalkTable(t=np.array([t]), phase=(phase,), stance=(stance,),
                     pelvis_position=pelvis[None, :3, 3],
                     pelvis_orientation=pose_quaternion(pelvis[:3, :3])[None],
                     q=q[None], dq=dq[None], tau=np.zeros((1, 12)))


def test_an_impact_then_the_settle_is_a_pre_and_post_impact_row_pair() -> None:
    robot = spejbl()
    q, dq, ddq = landing(0)
    impact = double_support_impact(robot, q, dq, ddq_before=ddq).check()
    settle = sample_double_support(robot, settle_phase(robot, q, impact.dq_after, standing()),
                                   rule())
    pre = _row(robot, q, dq, 0.5, "landing", "r")
    table = join_tables([pre, phase_rows(settle, 0.5)])
    validate_walk_table(table)
    assert table.impacts.tolist() == [0]
    assert table.stance[:2] == ("r", "both") and table.phase[1] == "settle"
    np.testing.assert_allclose(table.dq[1], impact.dq_after, atol=1e-9)
    assert len(table) == settle.times.size + 1


def test_phases_that_do_not_meet_are_refused_naming_them() -> None:
    robot = spejbl()
    stand = still_rows(robot, standing().q, "standing", 0.01, rule())
    later = still_rows(robot, standing().q, "hold", 0.01, rule(), start_time=0.5)
    with pytest.raises(WalkFileError, match="phase 'hold' does not start where 'standing' "
                       "ends: time gap"):
        join_tables([stand, later])
    joined = join_tables([stand, still_rows(robot, standing().q, "hold", 0.01, rule(),
                                            start_time=float(stand.t[-1]))])
    assert len(joined) == 2 * len(stand) - 1  # the shared row once
    with pytest.raises(WalkFileError, match="nothing to join"):
        join_tables([])
