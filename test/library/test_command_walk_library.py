"""A command walk through a tiny planned library (2 gaits, their 2 transitions)."""

import numpy as np

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.library.command_walk import plan_command_walk
from spejbl_gait_planner.library.commands import check_commands, Command
from spejbl_gait_planner.library.entries import plan_gait, plan_transition
from spejbl_gait_planner.library.gait_sources import LibraryGaits
from spejbl_gait_planner.library.spec import LibrarySpec
from spejbl_gait_planner.library.store import IndexWriter, write_manifest
from spejbl_gait_planner.simulation.controller import roll_pitch_yaw
from spejbl_gait_planner.walk.walk_csv import validate_walk_table

SPEC = LibrarySpec(name="tiny", axes=((0.3,), (0.0,), (0.0, 0.2)), step_duration=0.58,
                   step_duration_bounds=None, gait_config=None, max_solve_time=60.0)


def _tiny_library(directory):
    straight = plan_gait(SPEC, TurningCommand(0.3, 0.0, 0.0))
    turn = plan_gait(SPEC, TurningCommand(0.3, 0.0, 0.2), parent=straight)
    writer = IndexWriter(directory, [])
    for entry in (straight, turn, plan_transition(SPEC, straight, turn),
                  plan_transition(SPEC, turn, straight)):
        assert entry.feasible, entry.row["reason"]
        writer.write(entry)
    writer.close()
    write_manifest(directory, SPEC, {"gait_feasible": 2, "transition_feasible": 2})


def test_a_script_snaps_to_the_library_and_walks_its_transitions_from_rest_to_rest(tmp_path):
    _tiny_library(tmp_path)
    gaits = LibraryGaits(tmp_path)
    script = check_commands([Command(0.0, 0.3, 0.0, 0.0, 1), Command(2.0, 0.3, 0.0, 0.25, 2),
                             Command(3.5, 0.3, 0.0, 0.0, 3), Command(5.0, 0.0, 0.0, 0.0, 4)])
    walk = plan_command_walk(gaits.robot, gaits.options, script, gaits)
    validate_walk_table(walk.table)
    assert np.abs(walk.table.dq[0]).max() <= 1e-9 and np.abs(walk.table.dq[-1]).max() <= 1e-9
    assert walk.join_error <= 1e-6
    names = [phase.name for phase in walk.phases]
    assert names.count("gait_transition") == 2  # there and back
    assert "gait_vx0.30_vy+0.00_wz+0.20" in walk.gaits  # wz 0.25 snapped to the grid
    yaw = np.unwrap(roll_pitch_yaw(walk.table.pelvis_poses()[:, :3, :3])[:, 2])
    assert walk.heading_change > 0.0 and abs(walk.heading_change - (yaw[-1] - yaw[0])) <= 1e-9
