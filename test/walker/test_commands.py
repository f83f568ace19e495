"""walker.commands: finite, bounded commands pass unchanged; NaN/inf and absurd ones raise."""

import math

import pytest

from spejbl_gait_planner.walker.commands import check_command, CommandError, VelocityCommand


def test_a_valid_command_passes_unchanged():
    assert check_command(0.3, -0.05, 0.3) == VelocityCommand(0.3, -0.05, 0.3)
    assert VelocityCommand(0.0, 0.0, 0.0005).is_zero()
    assert not VelocityCommand(0.3, 0.0, 0.0).is_zero()


@pytest.mark.parametrize('values, field', [((math.nan, 0, 0), 'vx'), ((0, math.inf, 0), 'vy'),
                                           ((0, 0, -1e9), 'wz')])
def test_bad_values_raise_naming_the_field(values, field):
    with pytest.raises(CommandError, match=field):
        check_command(*values)
