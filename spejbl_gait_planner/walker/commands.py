"""Velocity commands of the walker (robot frame, REP 103) and their checks.

Contract stub of the walker interface (replaced by the walker branch's module on merge).
"""

from __future__ import annotations

from dataclasses import dataclass
import math


class CommandError(ValueError):
    """A command the walker refuses; the message names the offending field and value."""


@dataclass(frozen=True)
class VelocityCommand:
    """A velocity command in the robot frame: vx, vy [m/s] and wz [rad/s] (REP 103)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def is_zero(self, tol: float = 1e-3) -> bool:
        """Return whether every component is within ``tol`` of zero."""
        return max(abs(self.vx), abs(self.vy), abs(self.wz)) <= tol


def check_command(vx: float, vy: float, wz: float, limit: float = 10.0) -> VelocityCommand:
    """Return the command, or raise CommandError for a NaN/inf or a |value| > ``limit``."""
    for name, value in (('vx', vx), ('vy', vy), ('wz', wz)):
        if not math.isfinite(value):
            raise CommandError(f'{name} must be finite, got {value!r}')
        if abs(value) > limit:
            raise CommandError(f'|{name}| must be <= {limit:g}, got {value!r}')
    return VelocityCommand(float(vx), float(vy), float(wz))
