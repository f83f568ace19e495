"""The walking state machine on the test library (4 gaits, 8 transitions)."""

import numpy as np
import pytest

from conftest import drive
from spejbl_gait_planner.walk.walk_csv import validate_walk_table
from spejbl_gait_planner.walker.commands import CommandError, VelocityCommand
from spejbl_gait_planner.walker.walker import Walker, WalkState


def _states(run):
    states = []
    for _, _, status in run.ticks:
        if not states or states[-1] != status.state:
            states.append(status.state)
    return states


def test_the_states_run_standing_starting_walking_stopping_standing(scripted):
    assert _states(scripted) == [WalkState.STARTING, WalkState.WALKING, WalkState.STOPPING,
                                 WalkState.STANDING]
    walker = scripted.walker
    assert walker.status(-1.0).state == WalkState.STANDING
    walked = {status.gait for _, _, status in scripted.ticks}
    assert {'gait_vx0.30_vy+0.00_wz+0.30', 'gait_vx0.50_vy+0.00_wz+0.00'} <= walked
    counts = [status.half_step_index for _, _, status in scripted.ticks]
    walking = [c for c, (_, _, s) in zip(counts, scripted.ticks) if s.state != WalkState.STANDING]
    assert walking[0] == 0 and np.all(np.diff(walking) >= 0) and walking[-1] > 20
    last = scripted.ticks[-1][2]
    assert last.applied == VelocityCommand() and last.gait == '' and last.half_step_index == 0


def test_gaits_change_at_stride_boundaries_one_grid_step_per_transition(scripted):
    phases = scripted.walker.phases
    for planned in phases:
        if planned.name in ('gait_transition', 'initiation', 'termination'):
            assert not planned.placement.mirrored, planned  # right stance
        if planned.name == 'gait_transition':
            source = scripted.walker.prepared.commands[planned.source]
            target = scripted.walker.prepared.commands[planned.target]
            steps = np.abs(np.subtract(source, target)) > 1e-9
            assert steps.sum() == 1, (planned.source, planned.target)
            assert planned.gait == planned.target
    # 0.3+0.3 -> 0.5+0 is two grid steps: two transitions, via a neighbour
    names = [(p.source, p.target) for p in phases if p.name == 'gait_transition']
    assert len(names) >= 4
    # single-support phases alternate right, left
    singles = [p.placement.mirrored for p in phases if p.single]
    assert singles == [k % 2 == 1 for k in range(len(singles))]


def test_a_walk_from_rest_ends_at_rest_standing_in_the_standing_pose(scripted):
    walker = scripted.walker
    table = walker.table()
    validate_walk_table(table)
    assert np.abs(table.dq[0]).max() <= 1e-9 and np.abs(table.dq[-1]).max() <= 1e-9
    standing = walker.standing_positions()
    assert np.abs(table.q[0] - standing).max() <= 1e-9
    assert np.abs(table.q[-1] - standing).max() <= 1e-9
    assert walker.prepared.restart_error <= 1e-9
    assert table.phase[-1] == 'standing' and 'termination' in table.phase
    assert walker.window(scripted.ticks[-1][0]) is None  # standing idle


def test_the_plan_covers_the_horizon_while_walking(scripted):
    walker = scripted.walker
    end = walker.phases[-1].end
    for now, window, status in scripted.ticks:
        if status.state != WalkState.STANDING:
            assert window is not None
            assert window.t0 + window.times[-1] >= min(now + walker.horizon, end) - 1e-9


def test_a_stop_mid_walk_ends_with_the_termination_at_rest(prepared):
    walker = Walker(prepared)
    script = ((0.0, VelocityCommand(0.5, 0.0, 0.3)), (2.0, None))  # a timeout during start
    run = drive(walker, script, 14.0)
    assert run.ticks[-1][2].state == WalkState.STANDING
    names = [p.name for p in walker.phases]
    assert names[-3:] == ['termination', 'settle', 'standing']
    assert walker.phases[-4].gait == walker.prepared.start_gait.name
    table = walker.table()
    assert np.abs(table.dq[-1]).max() <= 1e-9
    assert WalkState.STOPPING in _states(run)


def test_a_zero_command_stops_and_a_new_command_walks_again_from_there(prepared):
    walker = Walker(prepared)
    run = drive(walker, ((0.0, VelocityCommand(0.3, 0.0, 0.3)),
                         (3.0, VelocityCommand(0.0, 0.0, 0.0))), 10.0)
    assert run.ticks[-1][2].state == WalkState.STANDING
    first_end = walker.phases[-1].end
    pose = walker.odometry(first_end + 0.5).pose
    again = drive(walker, ((0.0, VelocityCommand(0.3, 0.0, 0.0)), (2.0, None)), 22.0,
                  start=10.0)
    assert _states(again) == [WalkState.STARTING, WalkState.WALKING, WalkState.STOPPING,
                              WalkState.STANDING]
    second = [p for p in walker.phases if p.walk == 1]
    assert second[0].start >= 10.0 - 1e-9 and second[0].first
    np.testing.assert_allclose(walker.odometry(second[0].start + 1e-3).pose, pose, atol=1e-9)
    table = walker.table()  # joins the two walks (a jump would raise) and the gap standing
    validate_walk_table(table)
    assert np.abs(table.dq[-1]).max() <= 1e-9


def test_a_command_outside_the_library_is_clamped_with_a_message(prepared):
    walker = Walker(prepared)
    walker.set_command(VelocityCommand(2.0, 0.0, 0.0), 0.0)
    message = walker.status(0.0).clamped
    assert 'outside' in message and 'gait_vx0.50_vy+0.00_wz+0.00' in message
    walker.set_command(VelocityCommand(0.3, 0.0, 0.0), 0.1)
    assert walker.status(0.1).clamped == ''


def test_a_bad_command_is_refused_and_the_last_valid_one_holds(prepared):
    walker = Walker(prepared)
    walker.set_command(VelocityCommand(0.3, 0.0, 0.0), 0.0)
    for bad in (VelocityCommand(float('nan'), 0.0, 0.0), VelocityCommand(0.0, 0.0, 1e9)):
        with pytest.raises(CommandError, match='keeping the last valid command'):
            walker.set_command(bad, 0.05)
    assert walker.status(0.05).command == VelocityCommand(0.3, 0.0, 0.0)


def test_a_missing_library_is_refused_naming_it(tmp_path):
    with pytest.raises((OSError, ValueError)) as error:
        Walker.from_library(tmp_path / 'nowhere')
    assert 'nowhere' in str(error.value)
