"""``spejbl-gait walk``: one walk, one directory; bad input exits 2, a failure writes nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest
from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_OK
from spejbl_gait_planner.gait.double_support_phase import PhaseError
import spejbl_gait_planner.walk.plan_walk as plan_walk_module
from spejbl_gait_planner.walk.walk_csv import read_walk_csv
from walk_helpers import synthetic_walk


@pytest.mark.parametrize("value", ["1", "0", "-2"])
def test_fewer_than_two_half_steps_exit_2_naming_the_option(value, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["walk", "--half-steps", value, "--out", str(tmp_path / "w")])
    assert caught.value.code == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "--half-steps" in error and ">= 2" in error and repr(value) in error
    assert not (tmp_path / "w").exists()


def test_a_half_step_count_that_is_no_integer_exits_2(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["walk", "--half-steps", "four", "--out", str(tmp_path / "w")])
    assert caught.value.code == EXIT_BAD_INPUT
    assert "not an integer: 'four'" in capsys.readouterr().err


@pytest.mark.parametrize("option", ["--robot", "--gait"])
def test_a_missing_file_exits_2_naming_option_and_path(option, tmp_path, capsys) -> None:
    missing = tmp_path / "nowhere.yaml"
    code = main(["walk", "--half-steps", "4", option, str(missing), "--out",
                 str(tmp_path / "w")])
    assert code == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert option in error and str(missing) in error and "no such file" in error
    assert not (tmp_path / "w").exists()


def test_a_directory_as_gait_file_exits_2(tmp_path, capsys) -> None:
    code = main(["walk", "--half-steps", "4", "--gait", str(tmp_path), "--out",
                 str(tmp_path / "w")])
    assert code == EXIT_BAD_INPUT
    assert "is a directory" in capsys.readouterr().err


def test_a_malformed_robot_file_exits_2_naming_the_key(tmp_path, capsys) -> None:
    broken = tmp_path / "robot.yaml"
    broken.write_text("name: x\n")
    code = main(["walk", "--half-steps", "4", "--robot", str(broken), "--out",
                 str(tmp_path / "w")])
    assert code == EXIT_BAD_INPUT
    assert "geometry" in capsys.readouterr().err


def test_a_bad_velocity_exits_2(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["walk", "--half-steps", "4", "--velocity", "-0.3", "--out", str(tmp_path)])
    assert caught.value.code == EXIT_BAD_INPUT
    assert "--velocity" in capsys.readouterr().err


def test_a_velocity_out_of_range_exits_2_naming_the_field(tmp_path, capsys) -> None:
    code = main(["walk", "--half-steps", "4", "--velocity", "7", "--out", str(tmp_path / "w")])
    assert code == EXIT_BAD_INPUT
    assert "target_velocity" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()


@pytest.fixture
def synthetic(monkeypatch):
    """Let the CLI plan the synthetic walk (the transition planner stands in for)."""
    calls = []

    def fake(robot, options, half_steps, cyclic=None):
        calls.append(half_steps)
        return synthetic_walk(half_steps)
    monkeypatch.setattr(plan_walk_module, "plan_walk", fake)
    return calls


def test_walk_writes_the_walk_file_urdf_summary_figures_and_bag(synthetic, tmp_path) -> None:
    out = tmp_path / "walk"
    assert main(["walk", "--half-steps", "4", "--out", str(out)]) == EXIT_OK
    assert synthetic == [4]
    table = read_walk_csv(out / "walk.csv")
    assert np.abs(table.dq[0]).max() <= 1e-9 and np.abs(table.dq[-1]).max() <= 1e-9
    assert 'name="r_ankle_roll"' in (out / "robot.urdf").read_text()
    summary = json.loads((out / "summary.json").read_text())
    walk = synthetic_walk(4)
    assert summary["success"] is True and summary["half_steps"] == 4
    assert summary["distance_m"] == pytest.approx(walk.distance)
    assert summary["duration_s"] == pytest.approx(table.t[-1] - table.t[0])
    phases = summary["phases"]
    assert [p["name"] for p in phases] == [p.name for p in walk.phases]
    assert all({"duration", "margins", "cost"} <= set(p) for p in phases)
    for name in ("joint_speeds", "normal_forces", "cop"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    from ros_helpers import read_bag

    messages = read_bag(out / "bag")
    (stamp, trajectory), = messages["/gait_planner/joint_trajectory"]
    times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
             for p in trajectory.points]
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(walk.duration)
    assert np.abs(trajectory.points[0].velocities).max() <= 1e-9
    assert np.abs(trajectory.points[-1].velocities).max() <= 1e-9
    assert len(messages["/joint_states"]) == len(trajectory.points) == len(messages["/tf"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_failed_walk_leaves_an_existing_directory_intact(monkeypatch, tmp_path, capsys):
    out = tmp_path / "walk"
    out.mkdir()
    (out / "walk.csv").write_text("an older walk\n")

    def infeasible(robot, options, half_steps, cyclic=None):
        raise PhaseError("settle", "right CoP", "violated by 0.01 m", time=0.3)
    monkeypatch.setattr(plan_walk_module, "plan_walk", infeasible)
    assert main(["walk", "--half-steps", "4", "--out", str(out)]) == EXIT_INFEASIBLE
    error = capsys.readouterr().err
    assert "phase 'settle': right CoP" in error
    assert [p.name for p in out.iterdir()] == ["walk.csv"]
    assert (out / "walk.csv").read_text() == "an older walk\n"
    assert [p.name for p in tmp_path.iterdir()] == ["walk"]


def test_a_new_walk_replaces_the_old_outputs(synthetic, tmp_path) -> None:
    out = tmp_path / "walk"
    assert main(["walk", "--half-steps", "3", "--out", str(out), "--no-figures",
                 "--no-bag"]) == EXIT_OK
    (out / "simulation").mkdir()
    (out / "simulation" / "summary.json").write_text("{}")
    (out / "notes.txt").write_text("mine")
    assert main(["walk", "--half-steps", "4", "--out", str(out), "--no-bag"]) == EXIT_OK
    assert json.loads((out / "summary.json").read_text())["half_steps"] == 4
    assert len(read_walk_csv(out / "walk.csv")) == len(synthetic_walk(4).table)
    assert not (out / "simulation").exists()  # it simulated the older walk
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["figures", "notes.txt", "robot.urdf",
                                                     "summary.json", "walk.csv"]


def test_an_output_path_that_is_a_file_exits_2_and_keeps_it(synthetic, tmp_path, capsys):
    out = tmp_path / "walk"
    out.write_text("not a directory")
    assert main(["walk", "--half-steps", "3", "--out", str(out), "--no-figures",
                 "--no-bag"]) == EXIT_BAD_INPUT
    assert "cannot write output" in capsys.readouterr().err
    assert out.read_text() == "not a directory"
    assert [p.name for p in tmp_path.iterdir()] == ["walk"]


def test_the_plan_options_name_the_same_files(synthetic, tmp_path) -> None:
    gait = tmp_path / "gait.yaml"
    gait.write_text("step_duration: 0.58\n")
    out = tmp_path / "walk"
    assert main(["walk", "--half-steps", "3", "--gait-config", str(gait), "--out", str(out),
                 "--no-figures", "--no-bag"]) == EXIT_OK
    assert (out / "walk.csv").is_file()
