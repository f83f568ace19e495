"""The one table of plausible ranges and the one number validator.

Every number read from a robot file, a gait file, a study file, a planning request or a node
parameter is checked by :func:`check_number` against an entry of :data:`RANGES`, so one
quantity has one range wherever it comes from. Refusals name the key and show the value once
(the error class adds ``(got VALUE)``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import numbers
from typing import Any, Callable

from spejbl_gait_planner.errors import ConfigError


@dataclass(frozen=True)
class Range:
    """Plausible values of one quantity.

    Attributes:
        low, high: bounds in ``unit`` (``-inf`` / ``inf``: unbounded on that side).
        unit: SI unit shown in messages ('' for a pure number).
        integer: the quantity is an integer (an int, not a float holding one).
        open_low: ``low`` itself is excluded (a value must be > low).
    """

    low: float
    high: float
    unit: str = ""
    integer: bool = False
    open_low: bool = False

    def interval(self) -> str:
        """Return the accepted values, e.g. ``in (0, 1e+04] kg`` or ``>= 0``."""
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.low) and math.isinf(self.high):
            return "finite"
        if math.isinf(self.high):
            return f"{'>' if self.open_low else '>='} {self.low:g}{unit}"
        if math.isinf(self.low):
            return f"<= {self.high:g}{unit}"
        return f"in {'(' if self.open_low else '['}{self.low:g}, {self.high:g}]{unit}"

    def describe(self, zero_is_default: bool = False) -> str:
        """Return the rule as the README and the messages state it."""
        rule = self.interval()
        if self.integer and rule != "finite":
            rule = f"an integer {rule}"
        return f"0 (default) or {rule}" if zero_is_default else rule

    def contains(self, number: float) -> bool:
        """Tell whether a finite ``number`` lies in the range."""
        above = number > self.low if self.open_low else number >= self.low
        return above and number <= self.high


_INF = math.inf

#: The one table: quantity -> plausible range (SI units). The robot file's magnitudes are
#: what no robot this planner is for has beyond them (a 10 km leg, a 1e300 kg torso); a
#: request's solver budget is narrower than a file's (a client must not hold the node for a
#: day), everything else is one range for every source.
RANGES: dict[str, Range] = {
    # robot file (robot/config.py)
    "length": Range(0.0, 10.0, "m", open_low=True),           # d1, d3, d4, d7, sole size
    "offset": Range(-10.0, 10.0, "m"),                          # l1, l4, centres of mass
    "mass": Range(0.0, 1e4, "kg", open_low=True),
    "inertia": Range(-1e4, 1e4, "kg m^2"),                      # inertia matrix entries
    "armature": Range(0.0, 1e4, "kg m^2"),                      # reflected rotor inertia
    "joint_angle": Range(-2.0 * math.pi, 2.0 * math.pi, "rad"),
    "torque_limit": Range(0.0, 1e5, "N m", open_low=True),
    "velocity_limit": Range(0.0, 1e4, "rad/s", open_low=True),
    "gravity": Range(0.0, 100.0, "m/s^2", open_low=True),
    # robot file, gait file and requests
    "friction_coefficient": Range(0.01, 5.0),
    # gait file, requests, studies, node parameters
    "step_duration": Range(0.1, 3.0, "s"),                      # Ts, fixed or its bounds
    "target_velocity": Range(0.01, 3.0, "m/s"),
    "grid_intervals": Range(6, 2000, integer=True),
    "verification_rate": Range(0.0, 1e5, "Hz", open_low=True),  # 1e5: 58 000 samples/Ts
    "margin": Range(0.0, _INF),                                 # constraint margins [SI]
    "hardware_bound": Range(0.0, _INF, open_low=True),          # hardware families [SI]
    "guess_shape": Range(-_INF, _INF),                          # initial guess [m, rad]
    "max_iterations": Range(1, 100000, integer=True),
    "tolerance": Range(0.0, 1.0, open_low=True),
    "max_solve_time": Range(0.0, 86400.0, "s", open_low=True),
    "request_solve_time": Range(0.05, 3600.0, "s"),
    "half_steps": Range(1, 100, integer=True),
    # study files (studies/study.py)
    "samples": Range(1, 100000, integer=True),
    "seed": Range(0, _INF, integer=True),
    "level": Range(-_INF, _INF),                                # a varied or fixed value
    "scale": Range(0.0, _INF, open_low=True),                   # a factor of the nominal
}


def _label(quantity: str) -> str:
    return quantity.replace("_", " ")


def check_number(value: Any, key: str, quantity: str, *,
                 error: Callable[[str, Any, str], Exception] = ConfigError,
                 zero_is_default: bool = False) -> float:
    """Return ``value`` as a float (an int for integer quantities) if it is plausible.

    Args:
        value: the value as read (YAML, message field, parameter).
        key: where it was read, named in the error (``segments.foot.mass``).
        quantity: its entry of :data:`RANGES`.
        error: the error class, called as ``error(key, value, reason)`` (ConfigError for
            files, RequestError for requests).
        zero_is_default: 0 is accepted too, and means "the default" (request fields).

    Raises:
        the ``error`` class: not a number (a bool is not one), not finite, not an integer
        for an integer quantity, or out of the range.
    """
    bounds = RANGES[quantity]
    rule = bounds.describe(zero_is_default)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(key, value, "must be an integer" if bounds.integer else "must be a number")
    if bounds.integer:
        if not isinstance(value, numbers.Integral):
            raise error(key, value, f"must be {rule}")
        number: float = int(value)
    else:
        try:
            number = float(value)
        except OverflowError:  # an int beyond the float range
            raise error(key, value, f"is too large for a float; must be {rule}") from None
        if not math.isfinite(number):
            raise error(key, value, f"must be finite ({rule})")
    if zero_is_default and number == 0:
        return number
    if not bounds.contains(number):
        raise error(key, value, f"must be {rule}" + (
            "" if zero_is_default else f" (the plausible range of a {_label(quantity)})"))
    return number
