"""Command scripts: read, and refused with the row and the field at fault."""

import pytest

from spejbl_gait_planner.library.command_walk import active_command
from spejbl_gait_planner.library.commands import CommandFileError, read_commands

GOOD = "t_start,vx,vy,wz\n0,0.3,0,0\n3,0.3,0,0.3\n6, 0.5, 0, 0\n9,0,0,0\n"


def _file(tmp_path, text):
    path = tmp_path / "commands.csv"
    path.write_text(text)
    return path


def test_a_good_script(tmp_path):
    commands = read_commands(_file(tmp_path, GOOD))
    assert [c.key for c in commands] == [(0.3, 0, 0), (0.3, 0, 0.3), (0.5, 0, 0), (0, 0, 0)]
    assert [c.row for c in commands] == [1, 2, 3, 4] and commands[-1].is_stop
    assert active_command(commands, 2.99).row == 1 and active_command(commands, 3.0).row == 2
    assert active_command(commands, 100.0).is_stop


@pytest.mark.parametrize("text, row, field, words", [
    ("t_start,vx,wz\n0,0.3,0\n5,0,0\n", None, "vy", "missing column"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n4,0.3,0,0.2\n4,0,0,0\n", 3, "t_start", "must increase"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n2,0.3,0,0.2\n1,0,0,0\n", 3, "t_start", "must increase"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n4,0.3,0,2.5\n8,0,0,0\n", 2, "wz", "outside [-1, 1]"),
    ("t_start,vx,vy,wz\n0,-0.1,0,0\n8,0,0,0\n", 1, "vx", "outside [0, 1]"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n4,0.3,,0\n8,0,0,0\n", 2, "vy", "missing value"),
    ("t_start,vx,vy,wz\n0,fast,0,0\n8,0,0,0\n", 1, "vx", "not a number"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n4,0.3,0,nan\n8,0,0,0\n", 2, "wz", "finite"),
    ("t_start,vx,vy,wz\n1,0.3,0,0\n8,0,0,0\n", 1, "t_start", "must be 0"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n8,0.3,0,0.2\n", 2, "vx", "must be the stop"),
    ("t_start,vx,vy,wz\n0,0.3,0,0\n4,0,0,0\n8,0,0,0\n", 2, "vx", "only the last row"),
])
def test_a_bad_script_is_refused_naming_the_row_and_the_field(
        tmp_path, text, row, field, words):
    with pytest.raises(CommandFileError) as raised:
        read_commands(_file(tmp_path, text))
    error = raised.value
    assert (error.row, error.field) == (row, field)
    assert words in str(error) and f"field '{field}'" in str(error)
    if row is not None:
        assert f"row {row} " in str(error)
