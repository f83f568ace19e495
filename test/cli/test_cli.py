"""The command-line tool writes the promised files and exits with meaningful codes."""

import csv
import json

import pytest

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_OK
from spejbl_gait_planner.robot.model import JOINT_NAMES

FAST = """grid_intervals: 16
solver:
  max_iterations: 300
"""


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    config = root / "fast.yaml"
    config.write_text(FAST)
    out = root / "plan"
    code = main(["plan", "--gait-config", str(config), "--out", str(out), "--quiet"])
    return code, out


@pytest.mark.slow
def test_plan_writes_summary_trajectory_urdf_and_figures(planned):
    code, out = planned
    assert code == EXIT_OK
    data = json.loads((out / "summary.json").read_text())
    for key in ("success", "step_duration", "step_length", "velocity", "cost",
                "mean_normal_force", "max_abs_torque", "max_abs_joint_velocity",
                "min_cop_margin", "min_friction_margin", "min_clearance", "cyclic_residual",
                "iterations", "solve_time_s"):
        assert key in data, key
    assert data["success"] is True and data["cyclic_residual"] <= 1e-8
    with open(out / "trajectory.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    assert header[:2] == ["t", f"q_{JOINT_NAMES[0]}"]
    assert header[-8:] == ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z", "cop_x", "cop_y"]
    assert len(header) == 1 + 4 * 12 + 8
    times = [float(row[0]) for row in rows[1:]]
    assert times[0] == 0.0 and times[-1] == pytest.approx(data["step_duration"])
    assert len(times) == round(data["step_duration"] * 1000) + 1  # 1 kHz
    assert (out / "robot.urdf").read_text().startswith("<?xml")
    for name in ("joint_positions", "normal_force", "cop", "torques"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000


def test_bad_config_exits_with_code_2_and_names_the_key(tmp_path, capsys):
    broken = tmp_path / "robot.yaml"
    broken.write_text("name: x\n")
    code = main(["plan", "--config", str(broken), "--out", str(tmp_path / "o")])
    assert code == EXIT_BAD_INPUT
    assert "geometry" in capsys.readouterr().err


def test_bad_argument_is_rejected_by_the_parser(tmp_path):
    with pytest.raises(SystemExit) as caught:
        main(["plan", "--step-duration", "-1", "--out", str(tmp_path)])
    assert caught.value.code == 2


def test_export_urdf(tmp_path):
    path = tmp_path / "sub" / "robot.urdf"
    assert main(["export-urdf", str(path)]) == EXIT_OK
    text = path.read_text()
    assert all(f'name="{name}"' in text for name in JOINT_NAMES)


@pytest.mark.parametrize("bounds", ["0.8,0.3", "0.3", "0.3,0.5,0.7", "a,b"])
def test_bad_step_duration_bounds_are_rejected_by_the_parser(tmp_path, bounds):
    with pytest.raises(SystemExit) as caught:
        main(["plan", "--step-duration-bounds", bounds, "--out", str(tmp_path)])
    assert caught.value.code == 2
