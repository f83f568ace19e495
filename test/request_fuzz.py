"""Seeded generator of PlanGait requests for the hardening tests, with its own oracle.

Each field is left at 0 (the default) or drawn from a pool of NaN, +-inf, negative, zero,
tiny, huge, boundary and in-range values; the flags are random. :func:`invalid_fields`
applies the documented ranges (README: "0 (default) or in [low, high]") independently of
the planner's code. Requests that pass get tiny solver limits (1-3 iterations or 0.05-0.2 s),
so that a valid one costs a fraction of a second on the fast gait config; their number is
capped. Not collected by pytest (no ``test_`` prefix).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import random
from typing import Any

from spejbl_gait_msgs.msg import GaitRequest
from spejbl_gait_msgs.srv import PlanGait

#: Documented ranges of the request fields (0 = default).
RANGES = {
    'step_duration': (0.1, 3.0),
    'friction_coefficient': (0.01, 5.0),
    'target_velocity': (0.01, 3.0),
    'max_iterations': (1, 100000),
    'max_solve_time': (0.05, 3600.0),
}
FLOAT_FIELDS = ('step_duration', 'target_velocity', 'friction_coefficient', 'max_solve_time')
INT32 = (-2 ** 31, 2 ** 31 - 1)


def _float_pool(low: float, high: float) -> list[Any]:
    """Values for a float field of range [low, high]: hostile, boundary and ordinary."""
    return [math.nan, -math.nan, math.inf, -math.inf, -0.0, -low, -1.0, -1e300, 1e300,
            5e-324, 1e-300, 1e-9, low * 0.999, low, high, high * 1.0001, 1e9, 2 ** 53,
            'out'] + ['in'] * 8


_POOLS = {name: _float_pool(*RANGES[name]) for name in FLOAT_FIELDS}
_POOLS['max_iterations'] = [INT32[0], INT32[1], -1, -100000, 100001, 10 ** 9, 1, 2, 3,
                            100000, 'out'] + ['in'] * 4


def _draw(rng: random.Random, name: str) -> Any:
    low, high = RANGES[name]
    value = rng.choice(_POOLS[name])
    if value == 'in':
        value = rng.randint(low, 50) if name == 'max_iterations' else rng.uniform(low, high)
    elif value == 'out':
        if name == 'max_iterations':
            value = rng.choice([rng.randint(INT32[0], -1), rng.randint(high + 1, INT32[1])])
        else:
            value = rng.choice([rng.uniform(-high, 0.0), rng.uniform(high * 1.001, high * 1e6),
                                rng.uniform(0.0, low * 0.999) or 1e-12])
    return value


def invalid_fields(fields: dict[str, Any]) -> list[str]:
    """Fields of a request that violate the documented ranges (in declaration order)."""
    bad = []
    for name in RANGES:
        value = fields[name]
        low, high = RANGES[name]
        if name == 'target_velocity' and fields['constrain_velocity'] and value == 0:
            bad.append(name)  # a constrained velocity needs a target
        elif name == 'target_velocity' and not fields['constrain_velocity'] and value != 0:
            bad.append(name)  # a free velocity takes no target (NaN != 0 too)
        elif not (value == 0 or low <= value <= high):  # NaN fails both comparisons
            bad.append(name)
    return bad


@dataclass
class GeneratedRequest:
    """One generated request and what the oracle expects of it."""

    index: int
    fields: dict[str, Any]
    invalid: list[str]

    def message(self) -> PlanGait.Request:
        """Return the PlanGait request message."""
        return PlanGait.Request(request=GaitRequest(**self.fields))


def generate(count: int, seed: int, max_valid: int) -> list[GeneratedRequest]:
    """Generate ``count`` requests, at most ``max_valid`` of them valid (deterministic)."""
    rng = random.Random(seed)
    requests: list[GeneratedRequest] = []
    valid = 0
    while len(requests) < count:
        fields: dict[str, Any] = {
            'constrain_velocity': rng.random() < 0.5,
            'publish': rng.random() < 0.5,
            'record': rng.random() < 0.5,
        }
        for name in RANGES:
            fields[name] = 0 if rng.random() < 0.35 else _draw(rng, name)
            if name != 'max_iterations':
                fields[name] = float(fields[name])
        invalid = invalid_fields(fields)
        if not invalid:
            if valid >= max_valid:
                continue
            if rng.random() < 0.5:  # tiny limits: a fraction of a second per solve
                fields['max_iterations'] = rng.randint(1, 3)
                if not 0 < fields['max_solve_time'] <= 0.2:
                    fields['max_solve_time'] = 0.0
            else:
                fields['max_solve_time'] = rng.uniform(0.05, 0.2)
                if not 1 <= fields['max_iterations'] <= 3:
                    fields['max_iterations'] = 0
            valid += 1
        requests.append(GeneratedRequest(len(requests), fields, invalid))
    return requests
