"""A command walk through two gaits planned on the fly: continuous from rest to rest."""

import functools
import math

import numpy as np

from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.library.command_walk import plan_command_walk
from spejbl_gait_planner.library.commands import check_commands, Command
from spejbl_gait_planner.library.gait_sources import PlannedGaits
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.simulation.controller import roll_pitch_yaw
from spejbl_gait_planner.walk.walk_csv import validate_walk_table
from spejbl_gait_planner.walk.walk_path import double_support_rows, planned_path_length

from helpers import spejbl

#: Straight at 0.3 m/s, a small left turn from t = 2.5 s, the stop from t = 4.5 s.
SCRIPT = [Command(0.0, 0.3, 0.0, 0.0, 1), Command(2.5, 0.3, 0.0, 0.2, 2),
          Command(4.5, 0.0, 0.0, 0.0, 3)]
STRAIGHT, TURN = "gait_vx0.30_vy+0.00_wz+0.00", "gait_vx0.30_vy+0.00_wz+0.20"


@functools.lru_cache(maxsize=1)
def _walk():
    gaits = PlannedGaits(spejbl(), GaitOptions())
    return plan_command_walk(spejbl(), GaitOptions(), check_commands(SCRIPT), gaits), gaits


def test_the_walk_chains_the_strides_and_the_transition_from_rest_to_rest():
    walk, _ = _walk()
    validate_walk_table(walk.table)
    names = [phase.name for phase in walk.phases]
    assert names == ["standing", "weight_shift", "initiation", STRAIGHT, STRAIGHT, STRAIGHT,
                     "gait_transition", TURN, "termination", "settle", "standing"]
    assert np.abs(walk.table.dq[0]).max() <= 1e-9 and np.abs(walk.table.dq[-1]).max() <= 1e-9
    assert walk.join_error <= 1e-6
    assert [entry["walked"] for entry in walk.schedule] == [
        STRAIGHT, f"{STRAIGHT} -> {TURN}", "termination"]


def test_the_planned_heading_is_the_sum_of_the_strides_and_the_transition():
    walk, gaits = _walk()
    straight = gaits.gait(SCRIPT[0].turning())
    turn = gaits.gait(SCRIPT[1].turning())
    (hop,) = gaits.route(straight, turn)
    transition_yaw = planar.planar_pose(hop.half_step.step)[2]
    turn_left_yaw = -planar.planar_pose(turn.stride.half_steps[1].step)[2]
    expected = 2 * straight.stride.heading_change + transition_yaw + turn_left_yaw
    yaw = np.unwrap(roll_pitch_yaw(walk.table.pelvis_poses()[:, :3, :3])[:, 2])
    assert abs(walk.heading_change - expected) <= 1e-9
    assert abs((yaw[-1] - yaw[0]) - expected) <= 1e-9
    assert expected > 0.5 * 0.2 * turn.stride.duration  # it turns left


def test_the_path_runs_through_the_sole_midpoints_at_each_impact():
    walk, _ = _walk()
    rows = double_support_rows(walk.table)
    assert rows.size == walk.half_steps + 2  # start, every landing, end
    length = planned_path_length(spejbl(), walk.table)
    assert walk.path_length == length and walk.distance <= length <= 1.05 * walk.distance
    assert math.isclose(walk.duration, walk.table.t[-1])
