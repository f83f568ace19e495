"""``spejbl-gait plan --turn-rate WZ``: a verified stride, its summary and its trajectory."""

import argparse
import csv
import json

import numpy as np
import pytest

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.cli.stride import wants_stride
from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_OK
from spejbl_gait_planner.resources import config_file
from spejbl_gait_planner.robot.model import JOINT_NAMES

TURN_RATE = 0.3


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """Plan the hardware profile's stride at wz = 0.3 rad/s (the default's: test_stride_solver)."""
    out = tmp_path_factory.mktemp("stride") / "turn"
    code = main(["plan", "--turn-rate", str(TURN_RATE), "--gait-config",
                 str(config_file("gait_robot.yaml")), "--out", str(out), "--quiet"])
    return code, out


def test_plan_with_a_turn_rate_writes_a_verified_stride(planned, capsys):
    code, out = planned
    assert code == EXIT_OK
    data = json.loads((out / "summary.json").read_text())
    assert data["success"] is True
    assert abs(data["heading_change_per_stride"] - 2 * TURN_RATE * data["step_duration"]) <= 1e-9
    assert data["velocity"]["turn_rate"] == pytest.approx(TURN_RATE, abs=1e-12)
    assert data["periodic_residual"] <= 1e-9
    assert data["cost_unit"] == "N^2 m s" and data["cost"] > 0
    for stance in ("right", "left"):
        half_step = data["half_steps"][stance]
        assert half_step["feasible"] is True
        assert {"torso_attitude", "landing_vertical_speed", "leg_collision"} <= set(
            half_step["margins"])
    assert (out / "robot.urdf").read_text().startswith("<?xml")


def test_the_stride_trajectory_is_continuous_and_periodic(planned):
    """At the impact the joints do not jump; after the stride they are where they began."""
    _, out = planned
    with open(out / "stride.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    assert rows[0][:3] == ["t", "stance", f"q_{JOINT_NAMES[0]}"]
    stances = [row[1] for row in rows[1:]]
    q = np.array([[float(value) for value in row[2:14]] for row in rows[1:]])
    switch = stances.index("l")
    assert set(stances[:switch]) == {"r"} and set(stances[switch:]) == {"l"}
    assert rows[switch][0] == rows[switch + 1][0]  # the impact instant, twice
    assert np.abs(q[switch - 1] - q[switch]).max() < 1e-12
    assert np.abs(q[0] - q[-1]).max() < 1e-12


def test_a_turn_rate_out_of_range_is_bad_input(tmp_path, capsys):
    code = main(["plan", "--turn-rate", "2.0", "--out", str(tmp_path), "--quiet"])
    assert code == EXIT_BAD_INPUT
    assert "turn_rate" in capsys.readouterr().err


@pytest.mark.parametrize("arguments", [["--turn-rate", "nan"], ["--lateral-velocity", "x"],
                                       ["--velocity", "-0.1"]])
def test_bad_stride_arguments_are_rejected_by_the_parser(tmp_path, arguments):
    with pytest.raises(SystemExit) as caught:
        main(["plan", *arguments, "--out", str(tmp_path)])
    assert caught.value.code == 2


@pytest.mark.parametrize("turn_rate, lateral, velocity, stride", [
    (None, None, None, False), (None, None, 0.3, False), (0.3, None, None, True),
    (None, -0.05, 0.2, True), (None, None, 0.0, True), (0.0, 0.0, 0.3, False)])
def test_plan_plans_a_stride_for_a_turn_a_side_step_or_stepping_in_place(
        turn_rate, lateral, velocity, stride):
    arguments = argparse.Namespace(turn_rate=turn_rate, lateral_velocity=lateral,
                                   velocity=velocity)
    assert wants_stride(arguments) is stride
