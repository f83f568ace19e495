"""A walk from standing to standing: phases chained in odom, rows at 1 kHz, rest at both ends."""

from __future__ import annotations

from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.errors import RequestError
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import contact_rule
from spejbl_gait_planner.robot.frames import invert, mirror_transform
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.walk.phase_chain import chain_phases, SingleSupportPhase
from spejbl_gait_planner.walk.plan_walk import check_walk_half_steps, plan_walk, walk_phases
from spejbl_gait_planner.walk.walk_csv import (cyclic_walk_table, read_walk_csv, WALK_RATE,
                                               write_walk_csv)
from walk_helpers import cyclic, synthetic_walk, transitions
from double_support_helpers import standing

#: Largest pelvis displacement [m] between two rows 1 ms apart (a pelvis below 3 m/s).
PELVIS_STEP = 3e-3


def _soles_in_odom(table) -> tuple[np.ndarray, np.ndarray]:
    """Right and left sole poses (N, 4, 4) in odom from each row's pelvis pose and joints."""
    robot, data = spejbl(), spejbl().new_data()
    pelvis = table.pelvis_poses()
    right, left = np.empty_like(pelvis), np.empty_like(pelvis)
    for i, q in enumerate(table.q):
        frames = frame_placements(robot, q, ["pelvis", "r_sole", "l_sole"], data)
        base = pelvis[i] @ invert(frames["pelvis"])
        right[i], left[i] = base @ frames["r_sole"], base @ frames["l_sole"]
    return right, left


def test_cyclic_half_steps_chain_into_the_cyclic_walk_file() -> None:
    robot, options = spejbl(), load_gait_options()
    chained = chain_phases(robot, [SingleSupportPhase("cyclic", cyclic().half_step)] * 4,
                           contact_rule(robot, options.constraints))
    reference = cyclic_walk_table(cyclic(), 4)
    assert chained.table.stance == reference.stance
    np.testing.assert_array_equal(chained.table.t, reference.t)
    for name in ("pelvis_position", "pelvis_orientation", "q", "dq", "tau"):
        np.testing.assert_allclose(getattr(chained.table, name), getattr(reference, name),
                                   rtol=0, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("half_steps", [3, 4])
def test_the_walk_chains_its_phases_from_rest_to_rest(half_steps, tmp_path) -> None:
    walk = synthetic_walk(half_steps)
    table = walk.table
    names = [phase.name for phase in walk.phases]
    assert names == (["standing", "weight_shift", "initiation"] + ["cyclic"] * (half_steps - 2)
                     + ["termination", "settle", "standing"])
    assert [p.stance for p in walk.phases if p.stance != "both"] == [
        "lr"[k % 2 == 0] for k in range(half_steps)]
    # at rest in the first and the last row
    assert np.abs(table.dq[0]).max() <= 1e-9 and np.abs(table.dq[-1]).max() <= 1e-9
    # 1 kHz rows; every impact (each half step's end) is a pre/post pair with the same t
    steps = np.diff(table.t)
    assert steps.max() <= 1.0 / WALK_RATE + 1e-12
    assert np.mean(np.isclose(steps, 1.0 / WALK_RATE, rtol=0, atol=1e-12)) > 0.99
    impacts = table.impacts
    assert impacts.size == half_steps
    for i in impacts:
        assert table.stance[i] != table.stance[i + 1]
        assert np.abs(table.dq[i + 1] - table.dq[i]).max() > 1e-3
        np.testing.assert_allclose(table.q[i + 1], table.q[i], atol=1e-12)
    # the pelvis path is continuous
    jumps = np.linalg.norm(np.diff(table.pelvis_position, axis=0), axis=1)
    assert jumps.max() <= PELVIS_STEP
    assert jumps[impacts].max() <= 1e-12
    assert walk.distance > 0.5 * half_steps * cyclic().half_step.step_length
    # the file round-trips
    write_walk_csv(table, tmp_path / "walk.csv")
    assert read_walk_csv(tmp_path / "walk.csv").t.size == len(table)


@pytest.mark.parametrize("half_steps", [3, 4])
def test_stance_soles_stay_put_flat_on_the_ground(half_steps) -> None:
    walk = synthetic_walk(half_steps)
    table = walk.table
    right, left = _soles_in_odom(table)
    for phase in walk.phases:
        rows = [i for i in range(len(table)) if phase.start_time - 1e-12 <= table.t[i]
                <= phase.start_time + phase.duration + 1e-12 and table.phase[i] == phase.name
                and table.stance[i] == phase.stance]
        held = {"r": [right], "l": [left], "both": [right, left]}[phase.stance]
        for sole in held:
            poses = sole[rows]
            assert np.abs(poses - poses[0]).max() <= 1e-9, phase
            assert abs(poses[0][2, 3]) <= 1e-9 and poses[0][2, 2] >= 1 - 1e-12, phase
    # it ends in the standing stance, mirrored when the termination has the left foot down
    stance = invert(right[-1]) @ left[-1]
    expected = standing().left_sole
    if half_steps % 2 == 0:
        stance, expected = invert(left[-1]) @ right[-1], mirror_transform(expected)
    np.testing.assert_allclose(stance, expected, atol=1e-9)
    np.testing.assert_allclose(right[0], np.eye(4), atol=1e-12)


def test_both_feet_carry_the_weight_standing_and_only_the_stance_foot_in_single_support(
) -> None:
    walk, robot = synthetic_walk(4), spejbl()
    table = walk.table
    total = walk.right_wrench[:, 2] + walk.left_wrench[:, 2]
    np.testing.assert_allclose(total[[0, -1]], robot.weight, rtol=1e-9)
    single = np.array([s != "both" for s in table.stance])
    swing = np.where(np.array(table.stance) == "r", walk.left_wrench[:, 2],
                     walk.right_wrench[:, 2])
    assert np.all(swing[single] == 0.0)


def test_phase_summaries_carry_margins_and_costs() -> None:
    walk = synthetic_walk(3)
    by_name = {phase.name: phase for phase in walk.phases}
    assert by_name["cyclic"].cost == pytest.approx(cyclic().report.cost)
    assert by_name["cyclic"].margins["margins"] == dict(cyclic().report.margins)
    assert by_name["initiation"].cost == 1.5 and by_name["termination"].cost == 2.5
    assert by_name["initiation"].margins == {"duration_s": 0.5, "margins": {"torque": 0.25},
                                             "synthetic": True}
    settle = by_name["settle"].margins  # verified here: the synthetic report has none
    assert set(settle) == set(by_name["cyclic"].margins)
    assert settle["feasible"] and settle["duration_s"] == pytest.approx(0.8)
    assert min(settle["margins"].values()) >= -1e-9
    assert {"torque", "joint speed", "right friction", "left CoP"} <= set(settle["margins"])
    assert by_name["standing"].margins is None
    summary = walk.summary()
    assert summary["duration_s"] == pytest.approx(walk.table.t[-1])
    assert summary["distance_m"] == pytest.approx(walk.distance)
    assert sum(p["duration"] for p in summary["phases"]) == pytest.approx(walk.duration)


@pytest.mark.parametrize("half_steps", [1, 0, -3, 2.0, True, "4"])
def test_fewer_than_two_half_steps_are_refused_naming_the_field(half_steps) -> None:
    with pytest.raises(RequestError, match="half_steps"):
        check_walk_half_steps(half_steps)
    initiation, termination = transitions()
    with pytest.raises(RequestError, match="half_steps"):
        walk_phases(spejbl(), cyclic(), initiation, termination, half_steps)
    with pytest.raises(RequestError, match="half_steps"):  # before anything is planned
        plan_walk(spejbl(), load_gait_options(), half_steps)


@pytest.mark.slow
def test_walk_from_rest_to_rest() -> None:
    robot = spejbl()
    walk = plan_walk(robot, load_gait_options(), 4, cyclic=cyclic())
    table = walk.table
    assert np.abs(table.dq[0]).max() <= 1e-9
    assert np.abs(table.dq[-1]).max() <= 1e-9
    assert table.impacts.size == 4
    assert np.diff(table.t).max() <= 1.0 / WALK_RATE + 1e-12
    jumps = np.linalg.norm(np.diff(table.pelvis_position, axis=0), axis=1)
    assert jumps.max() <= PELVIS_STEP
