"""``spejbl-gait walk --commands``: bad scripts and option mixes are refused before planning."""

import pytest

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import EXIT_BAD_INPUT


def test_a_bad_command_file_exits_2_naming_the_row_and_the_field(tmp_path, capsys):
    script = tmp_path / "commands.csv"
    script.write_text("t_start,vx,vy,wz\n0,0.3,0,0\n3,0.3,0,0.3\n2,0,0,0\n")
    code = main(["walk", "--commands", str(script), "--out", str(tmp_path / "w")])
    error = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert "row 3 field 't_start'" in error and "must increase" in error
    assert not (tmp_path / "w").exists()


def test_half_steps_and_commands_exclude_each_other(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["walk", "--half-steps", "4", "--commands", "x.csv", "--out", str(tmp_path)])
    assert "not allowed with" in capsys.readouterr().err


def test_library_applies_to_a_command_walk_only(tmp_path, capsys):
    code = main(["walk", "--half-steps", "4", "--library", str(tmp_path), "--out",
                 str(tmp_path / "w")])
    assert code == EXIT_BAD_INPUT
    assert "--library" in capsys.readouterr().err
