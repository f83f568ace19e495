"""The prescribed average velocity as an equality family."""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.terms import EqualityFamily, family_output


class TargetVelocity(EqualityFamily):
    """The prescribed average velocity d / Ts = v*, as the row (d / Ts - v*) / v*."""

    name, unit = "target_velocity", "1"

    def __init__(self, target: float) -> None:
        if not np.isfinite(target) or target <= 0.0:
            raise ValueError(f"target velocity must be finite and > 0, got {target!r}")
        self.target = float(target)

    def values(self, ev, ctx):
        return np.array([(ev.half_step.velocity - self.target) / self.target])

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 1)
        duration = ev.half_step.duration
        # v = d / Ts: dv = dd / Ts - d dTs / Ts^2 (dTs is zero unless Ts is a variable)
        np.multiply(d.step_length, 1.0 / (duration * self.target), out=out[0])
        if d.duration is not None:
            out[0] -= d.duration * (ev.half_step.step_length / (duration**2 * self.target))
        return out

    def scale(self, ctx):
        return self.target
