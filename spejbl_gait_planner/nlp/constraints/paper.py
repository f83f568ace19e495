"""The hard constraints (16)-(25) of the paper plus impact validity, one class per family.

The families are the problem's :class:`~spejbl_gait_planner.nlp.terms.InequalityFamily` terms
(``ConstraintFamily`` is the same class under its former name); the prescribed velocity is
an :class:`~spejbl_gait_planner.nlp.terms.EqualityFamily` (:class:`TargetVelocity`).

Every family maps a :class:`~spejbl_gait_planner.nlp.evaluation.GridEvaluation` to a vector of
scaled values that are >= 0 when the constraint holds (scipy's inequality convention); the
scale makes each row O(1) (torques / limit, distances in cm, forces / weight, ...). Each also
reports its smallest margin in physical units for the summary, and gives the exact Jacobian
(rows, 43) of its values, in the same row order, from the derivatives of the candidate's
samples (:class:`~spejbl_gait_planner.nlp.derivatives.CandidateDerivatives`, whose last axis is
the 43 parameters).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from spejbl_gait_planner.nlp.constraints.hardware import hardware_families
from spejbl_gait_planner.robot.kinematics import hip_ankle_distances
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.nlp.terms import (CENTIMETRE, ConstraintContext, EqualityFamily,  # noqa: F401 - re-exported
                    family_output as _output, InequalityFamily, MarginFamily)

#: Smoothing of the tangential-force norm in the friction cones [N^2] / [N^2 s^2].
_NORM_SMOOTHING = 1e-12

#: Row scale of the lift-off rows [m/s].
LIFT_OFF_SCALE = 0.1

#: Today's names of the inequality base class (families written against them plug in).
ConstraintFamily = InequalityFamily


def _symmetric_limit_rows(value: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Rows (limit - value) / limit, then (limit + value) / limit, of value (R, 12)."""
    rows = np.empty((2,) + value.shape)
    np.subtract(limit, value, out=rows[0])
    np.add(limit, value, out=rows[1])
    rows /= limit
    return rows.reshape(-1)


def _symmetric_limit_jacobian(blocks: list[np.ndarray], limit: np.ndarray,
                              out: np.ndarray | None) -> np.ndarray:
    """Jacobian of ``_symmetric_limit_rows`` of the stacked blocks (R_b, 12, 43)."""
    rows = sum(block.shape[0] for block in blocks) * 12
    out = _output(out, 2 * rows)
    scale = (-1.0 / limit)[:, None]
    start = 0
    for block in blocks:
        stop = start + block.shape[0] * 12
        np.multiply(block, scale, out=out[start:stop].reshape(block.shape))
        start = stop
    np.negative(out[:rows], out=out[rows:])
    return out


def _symmetric_limit_jacobian_rows(blocks: list[np.ndarray], limit: np.ndarray,
                                   rows: np.ndarray) -> np.ndarray:
    """Compute selected rows of ``_symmetric_limit_jacobian`` (only those rows are computed)."""
    flat = [block.reshape(-1, block.shape[-1]) for block in blocks]
    stacked = flat[0] if len(flat) == 1 else np.concatenate(flat)
    count = stacked.shape[0]
    rows = np.asarray(rows, dtype=int)
    index = rows % count
    sign = np.where(rows < count, -1.0, 1.0) / limit[index % limit.size]
    return stacked[index] * sign[:, None]


def _cone_jacobian(force: np.ndarray, tangential: np.ndarray, d_x: np.ndarray,
                   d_y: np.ndarray, d_z: np.ndarray, friction: float, scale: float,
                   out: np.ndarray) -> np.ndarray:
    """Jacobian of the cone rows (mu f_z - sqrt(f_x^2 + f_y^2 + eps)) / scale.

    Args:
        force: (3, R) force (or impulse) components of each row [N] or [N s].
        tangential: (R,) smoothed tangential norms.
        d_x: (R, 43) derivatives of the x components.
        d_y: (R, 43) derivatives of the y components.
        d_z: (R, 43) derivatives of the z (normal) components.
        friction: mu [1].
        scale: row scale [N] or [N s].
        out: (R, 43) output.
    """
    np.multiply(d_z, friction, out=out)
    out -= (force[0] / tangential)[:, None] * d_x
    out -= (force[1] / tangential)[:, None] * d_y
    out *= 1.0 / scale
    return out


class TorqueLimits(InequalityFamily):
    """(16) |Gamma_i| <= Gamma_i,max on the grid."""

    name, unit = "torque", "N m"

    def values(self, ev, ctx):
        return _symmetric_limit_rows(ev.torque, ctx.torque_limit)

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.torque - np.abs(ev.torque)).min())

    def jacobian(self, ev, ctx, d, out=None):
        return _symmetric_limit_jacobian([d.torque], ctx.torque_limit, out)

    def jacobian_rows(self, ev, ctx, d, rows):
        return _symmetric_limit_jacobian_rows([d.torque], ctx.torque_limit, rows)

    def scale(self, ctx):
        """Per joint (repeated over samples and both sides): the tightened limit [N m]."""
        return ctx.torque_limit


class VelocityLimits(InequalityFamily):
    """(17) |q_dot_i| <= q_dot_i,max on the grid (including q_dot^+ and q_dot^-)."""

    name, unit = "joint_velocity", "rad/s"

    def _velocities(self, ev):
        return np.concatenate((ev.dq, ev.half_step.impact.dq_after[None, :]))

    def values(self, ev, ctx):
        return _symmetric_limit_rows(self._velocities(ev), ctx.velocity_limit)

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.velocity - np.abs(self._velocities(ev))).min())

    def jacobian(self, ev, ctx, d, out=None):
        return _symmetric_limit_jacobian([d.dq, d.dq_after[None]], ctx.velocity_limit, out)

    def jacobian_rows(self, ev, ctx, d, rows):
        return _symmetric_limit_jacobian_rows([d.dq, d.dq_after[None]], ctx.velocity_limit,
                                              rows)

    def scale(self, ctx):
        """Per joint: the tightened limit [rad/s]."""
        return ctx.velocity_limit


class JointPositionLimits(InequalityFamily):
    """(18) q_i,min <= q_i <= q_i,max on the grid."""

    name, unit = "joint_limits", "rad"

    def values(self, ev, ctx):
        lower, upper = ctx.position_bounds
        return np.concatenate([(ev.q - lower).ravel(), (upper - ev.q).ravel()])

    def margin(self, ev, ctx):
        limits = ctx.robot.limits
        return float(np.minimum(ev.q - limits.lower, limits.upper - ev.q).min())

    def jacobian(self, ev, ctx, d, out=None):
        rows = d.q.shape[0] * 12
        out = _output(out, 2 * rows)
        out[:rows] = d.q.reshape(rows, -1)
        np.negative(out[:rows], out=out[rows:])
        return out

    def jacobian_rows(self, ev, ctx, d, rows):
        flat = d.q.reshape(-1, d.q.shape[-1])
        rows = np.asarray(rows, dtype=int)
        sign = np.where(rows < flat.shape[0], 1.0, -1.0)
        return flat[rows % flat.shape[0]] * sign[:, None]


class HipAnkleDistance(MarginFamily):
    """(19) d(hip, ankle) <= l_hip for both legs in double support (initial = final)."""

    name, unit = "hip_ankle_distance", "m"

    def _margins(self, ev, ctx):
        distances = hip_ankle_distances(ctx.robot, ev.half_step.parameters.pose)
        return ctx.options.max_hip_ankle_distance - distances

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, 2)
        np.multiply(d.hip_ankle_distances, -1.0 / CENTIMETRE, out=out)
        return out


class DoubleSupportFootGap(MarginFamily):
    """(20) the inner heel and toe of the left sole stay at y >= a in double support."""

    name, unit = "double_support_foot_gap", "m"

    def _margins(self, ev, ctx):
        inner = ev.swing_corners[0, [1, 2], 1]  # toe_right and heel_right at t = 0
        return inner - ctx.options.double_support_foot_gap

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, 2)
        np.multiply(d.swing_corners[0, [1, 2], 1], 1.0 / CENTIMETRE, out=out)
        return out


class LegCollision(MarginFamily):
    """Single support: swing sole, knees and ankles keep lateral gaps to the stance leg."""

    name, unit = "leg_collision", "m"

    def _margins(self, ev, ctx):
        opts = ctx.options
        sole = ev.swing_corners[:, [1, 2], 1].ravel() - opts.swing_foot_gap
        knee = ev.points["l_knee"][:, 1] - ev.points["r_knee"][:, 1] - opts.leg_gap
        ankle = ev.points["l_ankle"][:, 1] - ev.points["r_ankle"][:, 1] - opts.leg_gap
        return np.concatenate([sole, knee, ankle])

    def jacobian(self, ev, ctx, d, out=None):
        count = ev.times.size
        out = _output(out, 4 * count)
        scale = 1.0 / CENTIMETRE
        np.multiply(d.swing_corners[:, [1, 2], 1], scale,
                    out=out[:2 * count].reshape(count, 2, -1))
        for block, (left, right) in enumerate((("l_knee", "r_knee"), ("l_ankle", "r_ankle"))):
            rows = out[(2 + block) * count:(3 + block) * count]
            np.subtract(d.points[left][:, 1], d.points[right][:, 1], out=rows)
            rows *= scale
        return out


class SwingClearance(MarginFamily):
    """Single support: the four swing-sole corners stay above h sin^3(pi t / Ts).

    The cubic start and end let a sole that lifts off (or lands) with zero normal velocity
    satisfy the profile for any positive normal acceleration.
    """

    name, unit = "clearance", "m"

    def __init__(self) -> None:
        self._grid: tuple | None = None  # (times, duration, height, inside, profile)

    def _profile(self, ev, ctx) -> tuple[np.ndarray, np.ndarray]:
        """Return the inner samples (mask) and the profile there [m] (kept per grid)."""
        duration, height = ev.half_step.duration, ctx.options.clearance_height
        grid = self._grid
        if grid is None or grid[0] is not ev.times or grid[1:3] != (duration, height):
            times = ev.times
            inside = (times > 1e-12) & (times < duration - 1e-12)
            profile = height * np.sin(np.pi * times[inside] / duration)**3
            grid = self._grid = (times, duration, height, inside, profile[:, None])
        return grid[3], grid[4]

    def _margins(self, ev, ctx):
        inside, profile = self._profile(ev, ctx)
        return (ev.swing_corners[inside, :, 2] - profile).ravel()

    def jacobian(self, ev, ctx, d, out=None):
        corners = d.swing_corners[self._profile(ev, ctx)[0], :, 2]
        out = _output(out, corners.shape[0] * corners.shape[1])
        np.multiply(corners, 1.0 / CENTIMETRE, out=out.reshape(corners.shape))
        return out


class StanceFriction(MarginFamily):
    """(21) friction cone on the stance foot: |F_t| <= mu F_n."""

    name, unit = "friction", "N"

    @staticmethod
    def _tangential(ev):
        force = ev.wrench[:, :3]
        return np.sqrt(force[:, 0]**2 + force[:, 1]**2 + _NORM_SMOOTHING)

    def _margins(self, ev, ctx):
        return ctx.friction * ev.wrench[:, 2] - self._tangential(ev)

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, ev.times.size)
        return _cone_jacobian(ev.wrench[:, :3].T, self._tangential(ev), d.wrench[:, 0],
                              d.wrench[:, 1], d.wrench[:, 2], ctx.friction, ctx.weight, out)

    def scale(self, ctx):
        return ctx.weight


class StanceUnilateral(MarginFamily):
    """(23) the ground only pushes: F_n >= min_normal_force."""

    name, unit = "normal_force", "N"

    def _margins(self, ev, ctx):
        return ev.wrench[:, 2] - ctx.options.min_normal_force

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, ev.times.size)
        np.multiply(d.wrench[:, 2], 1.0 / ctx.weight, out=out)
        return out

    def scale(self, ctx):
        return ctx.weight


class CenterOfPressure(InequalityFamily):
    """(25) CoP inside the stance sole, shrunk by cop_margin; rows linear in the wrench."""

    name, unit = "cop", "m"

    def _polygon(self, ctx):
        config, margin = ctx.robot.config, ctx.options.cop_margin
        return (-config.foot_length + margin, -margin,
                -0.5 * config.foot_width + margin, 0.5 * config.foot_width - margin)

    def values(self, ev, ctx):
        x_min, x_max, y_min, y_max = self._polygon(ctx)
        fz, mx, my = ev.wrench[:, 2], ev.wrench[:, 3], ev.wrench[:, 4]
        rows = np.concatenate([-my - x_min * fz, x_max * fz + my, mx - y_min * fz,
                               y_max * fz - mx])
        return rows / (ctx.weight * CENTIMETRE)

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
        out = _output(out, 4 * count)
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
        out *= 1.0 / (ctx.weight * CENTIMETRE)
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
        return result * (1.0 / (ctx.weight * CENTIMETRE))

    def scale(self, ctx):
        return ctx.weight * CENTIMETRE


class ImpactFriction(MarginFamily):
    """(22) the impact impulse on the left sole lies in the friction cone."""

    name, unit = "impact_friction", "N s"

    @staticmethod
    def _tangential(ev):
        impulse = ev.half_step.impact.impulse
        return np.sqrt(impulse[0]**2 + impulse[1]**2 + _NORM_SMOOTHING)

    def _margins(self, ev, ctx):
        impulse = ev.half_step.impact.impulse
        return np.array([ctx.friction * impulse[2] - self._tangential(ev)])

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, 1)
        impulse = ev.half_step.impact.impulse
        return _cone_jacobian(impulse[:3, None], np.array([self._tangential(ev)]),
                              d.impulse[None, 0], d.impulse[None, 1], d.impulse[None, 2],
                              ctx.friction, ctx.impulse_scale, out)

    def scale(self, ctx):
        return ctx.impulse_scale


class ImpactUnilateral(MarginFamily):
    """(24) the impact impulse pushes: I_n >= min_normal_impulse."""

    name, unit = "impact_normal_impulse", "N s"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.impact.impulse[2] - ctx.options.min_normal_impulse])

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, 1)
        np.multiply(d.impulse[2], 1.0 / ctx.impulse_scale, out=out[0])
        return out

    def scale(self, ctx):
        return ctx.impulse_scale


class LiftOff(MarginFamily):
    """Impact validity: after impact the old stance sole leaves the ground (corners rise)."""

    name, unit = "lift_off", "m/s"

    def _margins(self, ev, ctx):
        velocity = ev.half_step.impact.stance_foot_velocity_after
        corners = ctx.robot.sole_corners
        # vertical velocity of each corner: v_z + (w x c)_z
        vertical = velocity[2] + velocity[3] * corners[:, 1] - velocity[4] * corners[:, 0]
        return vertical - ctx.options.lift_off_velocity

    def jacobian(self, ev, ctx, d, out=None):
        corners = ctx.robot.sole_corners
        out = _output(out, corners.shape[0])
        velocity = d.stance_foot_velocity_after
        np.multiply(corners[:, 1, None], velocity[3], out=out)
        out -= corners[:, 0, None] * velocity[4]
        out += velocity[2]
        out *= 1.0 / self.scale(ctx)
        return out

    def scale(self, ctx):
        return LIFT_OFF_SCALE


class ForwardProgress(MarginFamily):
    """The new stance sole lands ahead: its x in r_sole >= min_forward_step."""

    name, unit = "forward_progress", "m"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.step[0, 3] - ctx.options.min_forward_step])

    def jacobian(self, ev, ctx, d, out=None):
        out = _output(out, 1)
        np.multiply(d.step[0], 1.0 / CENTIMETRE, out=out[0])
        return out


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
        out = _output(out, 1)
        duration = ev.half_step.duration
        # v = d / Ts: dv = dd / Ts - d dTs / Ts^2 (dTs is zero unless Ts is a variable)
        np.multiply(d.step_length, 1.0 / (duration * self.target), out=out[0])
        if d.duration is not None:
            out[0] -= d.duration * (ev.half_step.step_length / (duration**2 * self.target))
        return out

    def scale(self, ctx):
        return self.target


def default_families() -> list[InequalityFamily]:
    """Return all inequality families, in reporting order."""
    return [TorqueLimits(), VelocityLimits(), JointPositionLimits(), HipAnkleDistance(),
            DoubleSupportFootGap(), LegCollision(), SwingClearance(), StanceFriction(),
            StanceUnilateral(), CenterOfPressure(), ImpactFriction(), ImpactUnilateral(),
            LiftOff(), ForwardProgress()]


def constraint_terms(options: GaitOptions,
                     extra_families: Iterable[InequalityFamily] = ()
                     ) -> list[InequalityFamily | EqualityFamily]:
    """Return the constraint terms of a request: the inequality families, then equalities.

    Families that the options switch on (e.g. hardware limits configured in
    ``options.constraints``) belong here, after the defaults, so that the optimiser and the
    dense verification both see them; callers can also pass their own (``build_problem``,
    ``solver.solve``).

    Args:
        options: the gait options (a target velocity adds the equality term).
        extra_families: more inequality families (e.g. hardware limits), appended after
            ``constraints.default_families`` in the given order.
    """
    terms: list[InequalityFamily | EqualityFamily] = list(default_families())
    terms += hardware_families(options.constraints)
    for family in extra_families:
        if not isinstance(family, InequalityFamily):
            raise TypeError(f"extra families must be InequalityFamily terms, got {family!r}")
        terms.append(family)
    if options.target_velocity is not None:
        terms.append(TargetVelocity(options.target_velocity))
    return terms
