"""Validity of the impact: impulse in the friction cone (22), pushing (24), lift-off."""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.constraints.cones import cone_jacobian, tangential_norm
from spejbl_gait_planner.nlp.terms import family_output, MarginFamily

#: Row scale of the lift-off rows [m/s].
LIFT_OFF_SCALE = 0.1


class ImpactFriction(MarginFamily):
    """(22) the impact impulse on the left sole lies in the friction cone."""

    name, unit = "impact_friction", "N s"

    @staticmethod
    def _tangential(ev):
        impulse = ev.half_step.impact.impulse
        return tangential_norm(impulse[0], impulse[1])

    def _margins(self, ev, ctx):
        impulse = ev.half_step.impact.impulse
        return np.array([ctx.friction * impulse[2] - self._tangential(ev)])

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 1)
        impulse = ev.half_step.impact.impulse
        return cone_jacobian(impulse[:3, None], np.array([self._tangential(ev)]),
                             d.impulse[None, 0], d.impulse[None, 1], d.impulse[None, 2],
                             ctx.friction, self.scale(ctx), out)

    def scale(self, ctx):
        """Impulse rows: a tenth of the robot's mass in kg [N s]."""
        return ctx.impulse_scale


class ImpactUnilateral(MarginFamily):
    """(24) the impact impulse pushes: I_n >= ``min_normal_impulse`` [N s]."""

    name, unit = "impact_normal_impulse", "N s"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.impact.impulse[2] - self.bound(ctx, "min_normal_impulse")])

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 1)
        np.multiply(d.impulse[2], 1.0 / self.scale(ctx), out=out[0])
        return out

    def scale(self, ctx):
        return ctx.impulse_scale


class LiftOff(MarginFamily):
    """After impact the old stance sole's corners rise at >= ``lift_off_velocity`` [m/s]."""

    name, unit = "lift_off", "m/s"

    def _margins(self, ev, ctx):
        velocity = ev.half_step.impact.stance_foot_velocity_after
        corners = ctx.robot.sole_corners
        # vertical velocity of each corner: v_z + (w x c)_z
        vertical = velocity[2] + velocity[3] * corners[:, 1] - velocity[4] * corners[:, 0]
        return vertical - self.bound(ctx, "lift_off_velocity")

    def jacobian(self, ev, ctx, d, out=None):
        corners = ctx.robot.sole_corners
        out = family_output(out, corners.shape[0])
        velocity = d.stance_foot_velocity_after
        np.multiply(corners[:, 1, None], velocity[3], out=out)
        out -= corners[:, 0, None] * velocity[4]
        out += velocity[2]
        out *= 1.0 / self.scale(ctx)
        return out

    def scale(self, ctx):
        return LIFT_OFF_SCALE
