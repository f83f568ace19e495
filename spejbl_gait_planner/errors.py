"""Domain errors of the gait planner; every public failure is one of these."""

from __future__ import annotations

import reprlib
from typing import Any

_REPR = reprlib.Repr()
_REPR.maxstring = 120
_REPR.maxother = 120
_REPR.maxlevel = 4


def show_value(value: Any) -> str:
    """Return a short, always-printable representation of an offending value."""
    try:
        return _REPR.repr(value)
    except (ValueError, RecursionError):  # e.g. a > 4300-digit integer
        return f"<{type(value).__name__}>"


class GaitPlannerError(Exception):
    """Base class of every error the planner raises on purpose."""


class ConfigError(GaitPlannerError, ValueError):
    """A configuration file or mapping is malformed; names the offending key and value."""

    def __init__(self, key: str, value: Any, reason: str) -> None:
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"config key '{key}': {reason} (got {show_value(value)})")


class InverseKinematicsError(GaitPlannerError, ValueError):
    """A requested pose cannot be reached by a leg."""


class RequestError(GaitPlannerError, ValueError):
    """A planning request has an invalid field; names the field and its value."""

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"request field '{field}': {reason} (got {show_value(value)})")


class PlanningError(GaitPlannerError):
    """The optimiser did not reach a verified feasible gait.

    Attributes:
        result: the solver's result object (or None when the solve did not start).
        violations: list of (constraint name, amount) sorted by decreasing amount.
    """

    def __init__(self, message: str, result: Any = None,
                 violations: list[tuple[str, float]] | None = None) -> None:
        self.result = result
        self.violations = violations or []
        super().__init__(message)


class RecordingError(GaitPlannerError, OSError):
    """Writing a bag failed; bags written before are untouched."""


#: Exit codes of the command-line tools: success (a verified gait, a walk that did not fall),
#: no verified gait / the robot fell (files are still written), bad input.
EXIT_OK, EXIT_INFEASIBLE, EXIT_BAD_INPUT = 0, 1, 2


class Cancelled(Exception):
    """A solve or a simulation stopped because its cancel event was set (e.g. a shutdown).

    Deliberately not a :class:`GaitPlannerError`: no handler of planning failures swallows it.
    """
