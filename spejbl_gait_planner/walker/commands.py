"""Velocity commands of the walker: (vx, vy, wz) in the robot frame (REP 103), checked.

A command is refused (:class:`CommandError`, naming the field and its value) when a value is
not a finite number or its magnitude exceeds ``limit`` (an absurd command, e.g. 1e9 m/s);
the caller then keeps the last valid command. Units: m/s, m/s, rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from spejbl_gait_planner.errors import GaitPlannerError, show_value

#: Largest accepted magnitude of each component [m/s, rad/s].
COMMAND_LIMIT = 10.0
#: Below this magnitude [m/s, rad/s] on every axis a command means stop.
ZERO_TOLERANCE = 1e-3


class CommandError(GaitPlannerError, ValueError):
    """A velocity command is refused; names the offending field and value."""


@dataclass(frozen=True)
class VelocityCommand:
    """A velocity command in the robot frame (REP 103).

    Attributes:
        vx: forward velocity [m/s]; vy: lateral velocity [m/s] (left > 0);
        wz: turn rate [rad/s] (counter-clockwise > 0).
    """

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def is_zero(self, tol: float = ZERO_TOLERANCE) -> bool:
        """Return whether every component is within ``tol`` of 0 (the command to stop)."""
        return max(abs(self.vx), abs(self.vy), abs(self.wz)) <= tol

    def as_tuple(self) -> tuple[float, float, float]:
        """Return (vx, vy, wz) [m/s, m/s, rad/s]."""
        return (self.vx, self.vy, self.wz)


def check_command(vx: Any, vy: Any, wz: Any, limit: float = COMMAND_LIMIT) -> VelocityCommand:
    """Return the command (vx, vy, wz) if every value is finite and within +-``limit``.

    Raises:
        CommandError: a value is not a real number, NaN, inf or beyond ``limit``; names it.
    """
    values = []
    for name, value in (("vx", vx), ("vy", vy), ("wz", wz)):
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise CommandError(f"command {name} = {show_value(value)} is not a number; "
                               "keeping the last valid command") from None
        if isinstance(value, bool) or not math.isfinite(number):
            raise CommandError(f"command {name} = {show_value(value)} is not a finite number; "
                               "keeping the last valid command")
        if abs(number) > limit:
            raise CommandError(f"command {name} = {number!r} exceeds the limit +-{limit:g}; "
                               "keeping the last valid command")
        values.append(number)
    return VelocityCommand(*values)


__all__ = ["COMMAND_LIMIT", "CommandError", "VelocityCommand", "ZERO_TOLERANCE",
           "check_command"]
