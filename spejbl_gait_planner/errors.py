"""Domain errors of the gait planner; every public failure is one of these."""

from __future__ import annotations

from typing import Any


class GaitPlannerError(Exception):
    """Base class of every error the planner raises on purpose."""


class ConfigError(GaitPlannerError, ValueError):
    """A configuration file or mapping is malformed; names the offending key and value."""

    def __init__(self, key: str, value: Any, reason: str) -> None:
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"config key '{key}': {reason} (got {value!r})")


class InverseKinematicsError(GaitPlannerError, ValueError):
    """A requested pose cannot be reached by a leg."""


class RequestError(GaitPlannerError, ValueError):
    """A planning request has an invalid field; names the field and its value."""

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"request field '{field}': {reason} (got {value!r})")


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
