"""The landing impact of a walk's termination: both soles stay down (no lift-off).

The families read the :class:`~spejbl_gait_planner.robot.double_support_impact.DoubleSupportImpact`
that a termination half step carries as its ``impact`` (computed with the pre-impact joint
accelerations, so the stance foot is checked with its pre-load). They replace the cyclic
impact's families (``impact_friction``, ``impact_normal_impulse``, ``lift_off``): the
right foot does not lift off, and both feet's impulses must be admissible. Rows: each
foot's friction and unilateral margins in impulse units (a tenth of the robot's mass in kg
[N s], as the cyclic impact rows), and each foot's impulse CoP margin in cm. A CoP margin is
-inf when the normal impulse does not push; its row is then held at ``FLOOR`` (finite, so
the optimiser keeps going, and still violated). Their Jacobians come from the candidate's
``landing_margins`` (module ``transition_derivatives``).
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.terms import CENTIMETRE, InequalityFamily, output_array
from spejbl_gait_planner.robot.double_support_impact import FEET

#: Scaled row of an undefined (non-pushing) CoP margin.
FLOOR = -100.0
#: Inside the optimiser (``ctx.tighten``) the impulse rows are held this much (scaled) above
#: zero, so that the dense verification, which has no slack, holds them.
TIGHTENING = 1e-4


class _ImpactMargins(InequalityFamily):
    """Rows from the margins ``<foot> <kind>`` of the double-support impact."""

    kinds: tuple[str, ...] = ()

    def _physical(self, ev) -> np.ndarray:
        margins = ev.half_step.impact.margins
        return np.array([margins[f"{foot} {kind}"] for kind in self.kinds for foot in FEET])

    def values(self, ev, ctx):
        rows = np.maximum(self._physical(ev) / self.scale(ctx), FLOOR)
        return rows - TIGHTENING if ctx.tighten else rows

    def margin(self, ev, ctx):
        return float(self._physical(ev).min())

    def jacobian(self, ev, ctx, d, out=None):
        """Return d rows / dx from ``d.landing_margins`` (zero where a row is floored)."""
        slopes = d.landing_margins
        names = [f"{foot} {kind}" for kind in self.kinds for foot in FEET]
        out = output_array(out, len(names), d.variables)
        floored = self._physical(ev) / self.scale(ctx) <= FLOOR
        for row, name in enumerate(names):
            out[row] = 0.0 if floored[row] else slopes[name] / self.scale(ctx)
        return out


class LandingImpulse(_ImpactMargins):
    """Both feet's impulses in their friction cones and pushing (right then left)."""

    name, unit = "landing_impulse", "N s"
    kinds = ("impulse friction", "impulse unilateral")

    def scale(self, ctx):
        """Impulse rows: a tenth of the robot's mass in kg [N s]."""
        return ctx.impulse_scale


class LandingImpulseCoP(_ImpactMargins):
    """Both feet's impulse CoP at least ``cop_margin`` inside the sole [m]."""

    name, unit = "landing_impulse_cop", "m"
    kinds = ("impulse CoP",)

    def scale(self, ctx):
        """Rows in cm."""
        return CENTIMETRE


__all__ = ["FLOOR", "LandingImpulse", "LandingImpulseCoP", "SettleStartSpeed"]


class SettleStartSpeed(InequalityFamily):
    """|q_dot^+_i| <= ``limit`` [rad/s] right after the landing: the settle starts nearly at rest.

    The settle (``gait.standing_phases.settle_phase``) brings the pelvis from its
    post-impact twist to rest at the standing pose on a spline of fixed duration; a pelvis
    still moving at walking speed overshoots the standing pose by several centimetres (joint
    ranges and the CoP fail), so the termination half step must brake in single support.
    """

    name, unit = "settle_start_speed", "rad/s"

    def __init__(self, limit: float) -> None:
        if not (np.isfinite(limit) and limit > 0.0):
            raise ValueError(f"settle start speed limit must be finite and > 0 rad/s, "
                             f"got {limit!r}")
        self.limit = float(limit)

    def values(self, ev, ctx):
        """Return (limit -/+ q_dot^+) / limit (24 rows)."""
        after, limit = ev.half_step.impact.dq_after, self.scale(ctx)
        return np.concatenate([limit - after, limit + after]) / limit

    def scale(self, ctx):
        """Return the limit [rad/s] times ``ctx.limit_scale`` (< 1 inside the optimiser)."""
        return self.limit * ctx.limit_scale

    def margin(self, ev, ctx):
        """Return limit - max |q_dot^+| [rad/s]."""
        return float(self.limit - np.abs(ev.half_step.impact.dq_after).max())

    def jacobian(self, ev, ctx, d, out=None):
        """Return d rows / dx from d q_dot^+ / dx."""
        out = output_array(out, 24, d.variables)
        np.multiply(d.dq_after, -1.0 / self.scale(ctx), out=out[:12])
        np.negative(out[:12], out=out[12:])
        return out
