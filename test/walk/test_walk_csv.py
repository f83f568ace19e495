"""walk.csv: round trip, pelvis pose from the URDF, impacts as row pairs, torques by RNEA."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest
from helpers import spejbl
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import contact_rule, double_support_dynamics
from spejbl_gait_planner.robot.dynamics import inverse_dynamics_batch
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.robot.standing import standing_pose_for_gait
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
from spejbl_gait_planner.solve.solver import solve
from spejbl_gait_planner.walk.walk_csv import (cyclic_walk_table, pose_quaternion,
                                               read_walk_csv, walk_columns, WalkFileError,
                                               WalkTable, write_cyclic_walk, write_walk_csv)

HALF_STEPS = 4


@functools.lru_cache(maxsize=1)
def solution():
    """Return the solved nominal cyclic gait."""
    return solve(spejbl(), load_gait_options())


@pytest.fixture(scope='module')
def table():
    """Tabulate four half steps of the nominal gait at 1 kHz."""
    return cyclic_walk_table(solution(), HALF_STEPS)


def test_header_is_the_documented_one() -> None:
    columns = walk_columns()
    assert columns[:10] == ['t', 'phase', 'stance', 'pelvis_x', 'pelvis_y', 'pelvis_z',
                            'pelvis_qx', 'pelvis_qy', 'pelvis_qz', 'pelvis_qw']
    assert columns[10:] == ([f'q_{n}' for n in JOINT_NAMES] + [f'dq_{n}' for n in JOINT_NAMES]
                            + [f'tau_{n}' for n in JOINT_NAMES])


def test_round_trip_gives_back_every_value(tmp_path, table) -> None:
    path = tmp_path / 'walk.csv'
    written = write_cyclic_walk(solution(), HALF_STEPS, path)
    assert path.read_text().splitlines()[0] == ','.join(walk_columns())
    read = read_walk_csv(path)
    for field in dataclasses.fields(read):
        np.testing.assert_array_equal(getattr(read, field.name), getattr(written, field.name),
                                      err_msg=field.name)
        np.testing.assert_array_equal(getattr(read, field.name), getattr(table, field.name),
                                      err_msg=field.name)
    assert set(read.phase) == {'cyclic'} and set(read.stance) == {'r', 'l'}


def test_the_rows_are_1_khz_with_each_impact_as_a_pre_and_post_row(table) -> None:
    step = solution().half_step
    exchange = spejbl().exchange
    impacts = table.impacts
    assert impacts.size == HALF_STEPS - 1
    np.testing.assert_allclose(table.t[impacts], step.duration * np.arange(1, HALF_STEPS),
                               atol=1e-12)
    steps = np.diff(table.t)
    steps = np.delete(steps, impacts)
    np.testing.assert_allclose(steps, 1e-3, atol=1e-9)
    assert table.t[0] == 0.0 and table.t[-1] == pytest.approx(HALF_STEPS * step.duration)
    for k, row in enumerate(impacts, start=1):
        mirror = exchange if (k - 1) % 2 else np.eye(12)  # half step k - 1 ends here
        np.testing.assert_array_equal(table.q[row], table.q[row + 1])
        np.testing.assert_allclose(table.dq[row], mirror @ step.dq_before_impact, atol=1e-12)
        np.testing.assert_allclose(table.dq[row + 1], mirror @ step.impact.dq_after,
                                   atol=1e-12)
        assert (table.stance[row], table.stance[row + 1]) == (('r', 'l') if k % 2 else
                                                              ('l', 'r'))
    # the walk starts on the cycle's post-impact state, at full speed (no standing start)
    np.testing.assert_allclose(table.dq[0], step.dq_initial, atol=1e-12)


def _urdf_sole_in_pelvis(q: np.ndarray, model: pin.Model, data: pin.Data) -> dict:
    configuration = np.zeros(model.nq)
    for name, value in zip(JOINT_NAMES, q):
        configuration[model.joints[model.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(model, data, configuration)
    return {side: data.oMf[model.getFrameId(f'{side}_sole')].homogeneous.copy()
            for side in ('r', 'l')}


def test_the_pelvis_pose_puts_the_urdf_stance_sole_still_and_flat_on_the_ground(table) -> None:
    """Pelvis row @ URDF FK (pelvis -> stance sole) stays put per half step, at z = 0."""
    model = pin.buildModelFromXML(robot_to_urdf(spejbl()))
    data = model.createData()
    pelvis = table.pelvis_poses()
    boundaries = np.concatenate([[-1], table.impacts, [len(table) - 1]])
    previous_swing = np.eye(4)  # odom is the first stance (right) sole
    for start, end in zip(boundaries[:-1] + 1, boundaries[1:]):
        stance = table.stance[start]
        swing = 'l' if stance == 'r' else 'r'
        rows = list(range(start, end + 1, 37)) + [end]
        soles = [_urdf_sole_in_pelvis(table.q[i], model, data) for i in rows]
        in_odom = np.array([pelvis[i] @ s[stance] for i, s in zip(rows, soles)])
        np.testing.assert_allclose(in_odom, np.broadcast_to(in_odom[0], in_odom.shape),
                                   atol=1e-9)
        np.testing.assert_allclose(in_odom[0], previous_swing, atol=1e-9)
        assert abs(in_odom[0][2, 3]) < 1e-9 and in_odom[0][2, 2] == pytest.approx(1.0)
        previous_swing = pelvis[end] @ soles[-1][swing]  # lands where the next stance is


def test_torques_are_the_newton_euler_torques_of_the_planned_splines(table) -> None:
    robot, step = spejbl(), solution().half_step
    exchange = robot.exchange
    half_step = np.cumsum(np.isin(np.arange(len(table)), table.impacts + 1))
    local = table.t - half_step * step.duration
    q, dq, ddq = step.sample(np.clip(local, 0.0, step.duration))
    torque, _ = inverse_dynamics_batch(robot, q, dq, ddq)
    odd = (half_step % 2 == 1)[:, None]
    for name, planned in (('q', q), ('dq', dq), ('tau', torque)):
        physical = np.where(odd, planned @ exchange.T, planned)
        np.testing.assert_allclose(getattr(table, name), physical, atol=1e-9, err_msg=name)
    assert [s for s, k in zip(table.stance, half_step) if s != ('l' if k % 2 else 'r')] == []


def test_bad_tables_and_files_are_rejected_naming_row_and_column(tmp_path, table) -> None:
    path = tmp_path / 'walk.csv'
    write_walk_csv(table, path)
    before = path.read_bytes()
    stance = list(table.stance)
    stance[5] = 'x'
    with pytest.raises(WalkFileError, match=r"row 6 \(file line 7\), column stance: 'x'"):
        write_walk_csv(dataclasses.replace(table, stance=tuple(stance)), path)
    t = table.t.copy()
    t[10] = t[8]
    with pytest.raises(WalkFileError, match='row 11.*time goes back'):
        write_walk_csv(dataclasses.replace(table, t=t), path)
    t = table.t.copy()
    t[11] = t[10] = t[9]
    with pytest.raises(WalkFileError, match='three rows'):
        write_walk_csv(dataclasses.replace(table, t=t), path)
    t = table.t.copy()
    t[21] = t[20]
    with pytest.raises(WalkFileError, match='row 22.*jump'):
        write_walk_csv(dataclasses.replace(table, t=t), path)
    tau = table.tau.copy()
    tau[3, 2] = np.nan
    with pytest.raises(WalkFileError, match=f'row 4.*column tau_{JOINT_NAMES[2]}'):
        write_walk_csv(dataclasses.replace(table, tau=tau), path)
    assert path.read_bytes() == before  # nothing lost
    lines = before.decode().splitlines()
    broken = tmp_path / 'broken.csv'
    broken.write_text('\n'.join([lines[0].replace('pelvis_qw', 'pelvis_w')] + lines[1:]))
    with pytest.raises(WalkFileError, match="header column 10 is 'pelvis_w', expected "
                       "'pelvis_qw'"):
        read_walk_csv(broken)
    fields = lines[3].split(',')
    fields[12] = 'fast'
    broken.write_text('\n'.join(lines[:3] + [','.join(fields)] + lines[4:]) + '\n')
    with pytest.raises(WalkFileError, match=f"file line 4\\), column {walk_columns()[12]}: "
                       "'fast' is not a number"):
        read_walk_csv(broken)
    broken.write_text('\n'.join(lines[:3] + [','.join(fields[:-1])]) + '\n')
    with pytest.raises(WalkFileError, match='has 45 fields, expected 46'):
        read_walk_csv(broken)


def test_a_standing_phase_with_both_feet_round_trips(tmp_path) -> None:
    """Rows with stance 'both' (double support) at rest, torques of the load split."""
    robot, step = spejbl(), solution().half_step
    pose = standing_pose_for_gait(robot, step.parameters.pose)
    zero = np.zeros(12)
    held = double_support_dynamics(robot, pose.q, zero, zero,
                                   contact_rule(robot, solution().options.constraints))
    pelvis = frame_placements(robot, pose.q, ['pelvis'])['pelvis']
    count = 5
    table = WalkTable(
        t=np.arange(count) * 1e-3, phase=('standing',) * count, stance=('both',) * count,
        pelvis_position=np.tile(pelvis[:3, 3], (count, 1)),
        pelvis_orientation=np.tile(pose_quaternion(pelvis[:3, :3]), (count, 1)),
        q=np.tile(pose.q, (count, 1)), dq=np.zeros((count, 12)),
        tau=np.tile(held.torque[0], (count, 1)))
    path = write_walk_csv(table, tmp_path / 'walk.csv')
    read = read_walk_csv(path)
    assert read.stance == ('both',) * count and read.impacts.size == 0
    np.testing.assert_array_equal(read.tau, table.tau)
    np.testing.assert_allclose(read.pelvis_poses()[0], pelvis, atol=1e-15)
