"""Velocity commands: bad values are refused with a message naming them."""

import math

import pytest

from spejbl_gait_planner.walker.commands import check_command, CommandError, VelocityCommand


@pytest.mark.parametrize('values, field', [((math.nan, 0.0, 0.0), 'vx'),
                                           ((0.0, math.inf, 0.0), 'vy'),
                                           ((0.0, 0.0, -math.inf), 'wz'),
                                           ((1e9, 0.0, 0.0), 'vx'),
                                           ((0.0, 0.0, 'fast'), 'wz'),
                                           ((True, 0.0, 0.0), 'vx')])
def test_nan_inf_and_absurd_commands_are_refused_naming_the_field(values, field):
    with pytest.raises(CommandError, match=f'command {field} = '):
        check_command(*values)


def test_a_valid_command_is_kept_and_zero_means_stop():
    command = check_command(0.3, -0.05, 0.2)
    assert command == VelocityCommand(0.3, -0.05, 0.2)
    assert command.as_tuple() == (0.3, -0.05, 0.2) and not command.is_zero()
    assert VelocityCommand(0.0005, 0.0, -0.0005).is_zero()
    assert check_command(10.0, 0.0, 0.0).vx == 10.0  # the limit itself is accepted
