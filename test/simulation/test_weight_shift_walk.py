"""MuJoCo: standing -> weight shift -> hold -> return, from rest, ends standing in place."""

from __future__ import annotations

import json

from double_support_helpers import rule, standing
from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.robot.urdf_export import write_urdf
from spejbl_gait_planner.walk.standing_walks import weight_shift_walk
from spejbl_gait_planner.walk.walk_csv import write_walk_csv


@pytest.mark.slow
def test_the_weight_shift_walk_simulates_and_ends_standing(tmp_path, capsys) -> None:
    robot = spejbl()
    table, _ = weight_shift_walk(robot, standing(), rule())
    write_walk_csv(table, tmp_path / "walk.csv")
    write_urdf(robot, tmp_path / "robot.urdf")
    assert main(["simulate", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "simulation" / "summary.json").read_text())
    assert summary["ended_standing"] is True and not summary["fell"]
    assert summary["max_stance_slip_mm"] < 2.0
    assert abs(summary["heading_drift_deg"]) < 0.5
    assert abs(summary["lateral_drift_m"]) < 2e-3 and summary["distance_m"] < 2e-3
    assert summary["max_tracking_error_rad"] < 0.01
    assert summary["torque_saturation_fraction"] == 0.0
    assert "ended standing" in capsys.readouterr().out


@pytest.mark.slow
def test_in_the_hold_the_simulated_left_foot_carries_no_weight() -> None:
    """The planned unloading happens in MuJoCo: after the shift the right foot carries it all."""
    from spejbl_gait_planner.robot.urdf_export import robot_to_urdf
    from spejbl_gait_planner.simulation.walk_file import simulate_walk_table

    robot = spejbl()
    table, _ = weight_shift_walk(robot, standing(), rule(), return_s=None)
    result = simulate_walk_table(robot, table, robot_to_urdf(robot), hold_s=0.5)
    trace = result.trace
    assert not result.report.fell
    hold = trace.times > 1.3  # the planned hold and the simulator's hold after it
    forces = trace.normal_force[hold] / robot.weight
    assert np.all(forces[:, 1] < 0.02) and forces[:, 0].mean() > 0.97
    assert result.report.final_max_pelvis_speed_m_s < 0.01
    assert result.report.max_stance_slip_mm < 2.0
