"""Joint limits on the grid: torques (16), velocities (17) and positions (18).

Rows are (limit -/+ value) / limit per joint and sample; the limits are the robot's,
multiplied by ``ctx.limit_scale`` (< 1 inside the optimiser).
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.terms import family_output, InequalityFamily


def symmetric_limit_rows(value: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Rows (limit - value) / limit, then (limit + value) / limit, of value (R, 12)."""
    rows = np.empty((2,) + value.shape)
    np.subtract(limit, value, out=rows[0])
    np.add(limit, value, out=rows[1])
    rows /= limit
    return rows.reshape(-1)


def symmetric_limit_jacobian(blocks: list[np.ndarray], limit: np.ndarray,
                             out: np.ndarray | None) -> np.ndarray:
    """Jacobian of ``symmetric_limit_rows`` of the stacked blocks (R_b, 12, n)."""
    rows = sum(block.shape[0] for block in blocks) * 12
    out = family_output(out, 2 * rows)
    scale = (-1.0 / limit)[:, None]
    start = 0
    for block in blocks:
        stop = start + block.shape[0] * 12
        np.multiply(block, scale, out=out[start:stop].reshape(block.shape))
        start = stop
    np.negative(out[:rows], out=out[rows:])
    return out


def symmetric_limit_jacobian_rows(blocks: list[np.ndarray], limit: np.ndarray,
                                  rows: np.ndarray) -> np.ndarray:
    """Compute selected rows of ``symmetric_limit_jacobian`` (only those rows are computed)."""
    flat = [block.reshape(-1, block.shape[-1]) for block in blocks]
    stacked = flat[0] if len(flat) == 1 else np.concatenate(flat)
    count = stacked.shape[0]
    rows = np.asarray(rows, dtype=int)
    index = rows % count
    sign = np.where(rows < count, -1.0, 1.0) / limit[index % limit.size]
    return stacked[index] * sign[:, None]


class TorqueLimits(InequalityFamily):
    """(16) |Gamma_i| <= Gamma_i,max on the grid."""

    name, unit = "torque", "N m"

    def values(self, ev, ctx):
        return symmetric_limit_rows(ev.torque, self.scale(ctx))

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.torque - np.abs(ev.torque)).min())

    def jacobian(self, ev, ctx, d, out=None):
        return symmetric_limit_jacobian([d.torque], self.scale(ctx), out)

    def jacobian_rows(self, ev, ctx, d, rows):
        return symmetric_limit_jacobian_rows([d.torque], self.scale(ctx), rows)

    def scale(self, ctx):
        """Per joint (repeated over samples and both sides): the tightened limit [N m]."""
        return ctx.torque_limit


class VelocityLimits(InequalityFamily):
    """(17) |q_dot_i| <= q_dot_i,max on the grid (including q_dot^+ and q_dot^-)."""

    name, unit = "joint_velocity", "rad/s"

    def _velocities(self, ev):
        return np.concatenate((ev.dq, ev.half_step.impact.dq_after[None, :]))

    def values(self, ev, ctx):
        return symmetric_limit_rows(self._velocities(ev), self.scale(ctx))

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.velocity - np.abs(self._velocities(ev))).min())

    def jacobian(self, ev, ctx, d, out=None):
        return symmetric_limit_jacobian([d.dq, d.dq_after[None]], self.scale(ctx), out)

    def jacobian_rows(self, ev, ctx, d, rows):
        return symmetric_limit_jacobian_rows([d.dq, d.dq_after[None]], self.scale(ctx), rows)

    def scale(self, ctx):
        """Per joint: the tightened limit [rad/s]."""
        return ctx.velocity_limit


class JointPositionLimits(InequalityFamily):
    """(18) q_i,min <= q_i <= q_i,max on the grid (rows in rad: scale 1)."""

    name, unit = "joint_limits", "rad"

    def values(self, ev, ctx):
        lower, upper = ctx.position_bounds
        return np.concatenate([(ev.q - lower).ravel(), (upper - ev.q).ravel()])

    def margin(self, ev, ctx):
        limits = ctx.robot.limits
        return float(np.minimum(ev.q - limits.lower, limits.upper - ev.q).min())

    def jacobian(self, ev, ctx, d, out=None):
        rows = d.q.shape[0] * 12
        out = family_output(out, 2 * rows)
        out[:rows] = d.q.reshape(rows, -1)
        np.negative(out[:rows], out=out[rows:])
        return out

    def jacobian_rows(self, ev, ctx, d, rows):
        flat = d.q.reshape(-1, d.q.shape[-1])
        rows = np.asarray(rows, dtype=int)
        sign = np.where(rows < flat.shape[0], 1.0, -1.0)
        return flat[rows % flat.shape[0]] * sign[:, None]
