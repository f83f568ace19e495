"""The stance foot's contact on the grid: friction cone (21), unilateral (23), CoP (25).

Rows are forces divided by the robot's weight (friction, normal force) or CoP distances
weighted by the normal force, in weight x cm (CoP: linear in the wrench).
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.constraints.cones import cone_jacobian, tangential_norm
from spejbl_gait_planner.nlp.terms import CENTIMETRE, family_output, InequalityFamily, MarginFamily


class StanceFriction(MarginFamily):
    """(21) friction cone on the stance foot: |F_t| <= mu F_n (rows in robot weights)."""

    name, unit = "friction", "N"

    @staticmethod
    def _tangential(ev):
        force = ev.wrench[:, :3]
        return tangential_norm(force[:, 0], force[:, 1])

    def _margins(self, ev, ctx):
        return ctx.friction * ev.wrench[:, 2] - self._tangential(ev)

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, ev.times.size)
        return cone_jacobian(ev.wrench[:, :3].T, self._tangential(ev), d.wrench[:, 0],
                             d.wrench[:, 1], d.wrench[:, 2], ctx.friction, self.scale(ctx), out)

    def scale(self, ctx):
        return ctx.weight


class StanceUnilateral(MarginFamily):
    """(23) the ground only pushes: F_n >= ``min_normal_force`` (+0.2 N in the optimiser)."""

    name, unit = "normal_force", "N"
    tightenings = {"min_normal_force": (1.0, 0.2)}

    def _margins(self, ev, ctx):
        return ev.wrench[:, 2] - self.bound(ctx, "min_normal_force")

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, ev.times.size)
        np.multiply(d.wrench[:, 2], 1.0 / self.scale(ctx), out=out)
        return out

    def scale(self, ctx):
        return ctx.weight


class CenterOfPressure(InequalityFamily):
    """(25) CoP inside the stance sole, shrunk by ``cop_margin``; rows linear in the wrench.

    The margin is 1 mm wider inside the optimiser; rows are in weight x cm.
    """

    name, unit = "cop", "m"
    tightenings = {"cop_margin": (1.0, 0.001)}

    def _polygon(self, ctx):
        config, margin = ctx.robot.config, self.bound(ctx, "cop_margin")
        return (-config.foot_length + margin, -margin,
                -0.5 * config.foot_width + margin, 0.5 * config.foot_width - margin)

    def values(self, ev, ctx):
        x_min, x_max, y_min, y_max = self._polygon(ctx)
        fz, mx, my = ev.wrench[:, 2], ev.wrench[:, 3], ev.wrench[:, 4]
        rows = np.concatenate([-my - x_min * fz, x_max * fz + my, mx - y_min * fz,
                               y_max * fz - mx])
        return rows / self.scale(ctx)

    def margin(self, ev, ctx):
        """Smallest distance [m] of the CoP inside the sole edges (margin not included)."""
        config = ctx.robot.config
        fz = ev.wrench[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            cop_x, cop_y = -ev.wrench[:, 4] / fz, ev.wrench[:, 3] / fz
        distances = np.minimum.reduce([cop_x + config.foot_length, -cop_x,
                                       cop_y + 0.5 * config.foot_width,
                                       0.5 * config.foot_width - cop_y])
        distances = np.where(fz > 0, distances, -np.inf)
        return float(distances.min())

    def jacobian(self, ev, ctx, d, out=None):
        x_min, x_max, y_min, y_max = self._polygon(ctx)
        count = ev.times.size
        out = family_output(out, 4 * count)
        blocks = out.reshape(4, count, -1)
        fz, mx, my = d.wrench[:, 2], d.wrench[:, 3], d.wrench[:, 4]
        # rows: -my - x_min fz, x_max fz + my, mx - y_min fz, y_max fz - mx
        np.multiply(fz, -x_min, out=blocks[0])
        blocks[0] -= my
        np.multiply(fz, x_max, out=blocks[1])
        blocks[1] += my
        np.multiply(fz, -y_min, out=blocks[2])
        blocks[2] += mx
        np.multiply(fz, y_max, out=blocks[3])
        blocks[3] -= mx
        out *= 1.0 / self.scale(ctx)
        return out

    def jacobian_rows(self, ev, ctx, d, rows):
        x_min, x_max, y_min, y_max = self._polygon(ctx)
        rows = np.asarray(rows, dtype=int)
        block, sample = np.divmod(rows, ev.times.size)
        force = np.array([-x_min, x_max, -y_min, y_max])[block]
        moment_x = np.array([0.0, 0.0, 1.0, -1.0])[block]
        moment_y = np.array([-1.0, 1.0, 0.0, 0.0])[block]
        wrench = d.wrench[sample]
        result = force[:, None] * wrench[:, 2] + moment_x[:, None] * wrench[:, 3] \
            + moment_y[:, None] * wrench[:, 4]
        return result * (1.0 / self.scale(ctx))

    def scale(self, ctx):
        return ctx.weight * CENTIMETRE

    def physical_tolerance(self, ctx):
        """Return the accepted CoP distance outside the shrunk sole [m] at F_n = weight.

        The rows are the distance times F_n / (weight x cm), so at a normal force F_n the
        tolerance is ``tolerance`` x 1 cm x weight / F_n.
        """
        return float(self.tolerance * CENTIMETRE)
