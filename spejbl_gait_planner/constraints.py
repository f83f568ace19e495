"""The hard constraints (16)-(25) of the paper plus impact validity, one class per family.

Every family maps a :class:`~spejbl_gait_planner.evaluation.GridEvaluation` to a vector of
scaled values that are >= 0 when the constraint holds (scipy's inequality convention); the
scale makes each row O(1) (torques / limit, distances in cm, forces / weight, ...). Each also
reports its smallest margin in physical units for the summary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .evaluation import GridEvaluation
from .kinematics import hip_ankle_distances
from .model import RobotModel
from .options import ConstraintOptions

CENTIMETRE = 0.01
#: Smoothing of the tangential-force norm in the friction cones [N^2] / [N^2 s^2].
_NORM_SMOOTHING = 1e-12


@dataclass(frozen=True)
class ConstraintContext:
    """What the families need besides the samples.

    Attributes:
        robot: the biped.
        options: margins and bounds.
        friction: Coulomb coefficient mu [1].
        limit_scale: factor (<= 1) applied to torque, velocity and joint limits (the
            optimiser uses slightly tightened limits so that the dense verification holds
            between its samples).
    """

    robot: RobotModel
    options: ConstraintOptions
    friction: float
    limit_scale: float = 1.0


class ConstraintFamily:
    """Base class: a named group of inequality rows g(x) >= 0."""

    name: str = "constraint"
    unit: str = ""

    def values(self, ev: GridEvaluation, ctx: ConstraintContext) -> np.ndarray:
        """Scaled values (>= 0 when satisfied), flattened."""
        raise NotImplementedError

    def margin(self, ev: GridEvaluation, ctx: ConstraintContext) -> float:
        """Smallest margin in physical units (``unit``); negative when violated."""
        raise NotImplementedError


def _symmetric_limit_rows(value: np.ndarray, limit: np.ndarray) -> np.ndarray:
    return np.concatenate([((limit - value) / limit).ravel(), ((limit + value) / limit).ravel()])


class TorqueLimits(ConstraintFamily):
    """(16) |Gamma_i| <= Gamma_i,max on the grid."""

    name, unit = "torque", "N m"

    def values(self, ev, ctx):
        return _symmetric_limit_rows(ev.torque, ctx.robot.limits.torque * ctx.limit_scale)

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.torque - np.abs(ev.torque)).min())


class VelocityLimits(ConstraintFamily):
    """(17) |q_dot_i| <= q_dot_i,max on the grid (including q_dot^+ and q_dot^-)."""

    name, unit = "joint_velocity", "rad/s"

    def _velocities(self, ev):
        step = ev.half_step
        return np.vstack([ev.dq, step.impact.dq_after[None, :]])

    def values(self, ev, ctx):
        return _symmetric_limit_rows(self._velocities(ev),
                                     ctx.robot.limits.velocity * ctx.limit_scale)

    def margin(self, ev, ctx):
        return float((ctx.robot.limits.velocity - np.abs(self._velocities(ev))).min())


class JointPositionLimits(ConstraintFamily):
    """(18) q_i,min <= q_i <= q_i,max on the grid."""

    name, unit = "joint_limits", "rad"

    def _bounds(self, ctx):
        limits = ctx.robot.limits
        centre = 0.5 * (limits.lower + limits.upper)
        half = 0.5 * (limits.upper - limits.lower) * ctx.limit_scale
        return centre - half, centre + half

    def values(self, ev, ctx):
        lower, upper = self._bounds(ctx)
        return np.concatenate([(ev.q - lower).ravel(), (upper - ev.q).ravel()])

    def margin(self, ev, ctx):
        limits = ctx.robot.limits
        return float(np.minimum(ev.q - limits.lower, limits.upper - ev.q).min())


class HipAnkleDistance(ConstraintFamily):
    """(19) d(hip, ankle) <= l_hip for both legs in double support (initial = final)."""

    name, unit = "hip_ankle_distance", "m"

    def _margins(self, ev, ctx):
        distances = hip_ankle_distances(ctx.robot, ev.half_step.parameters.pose)
        return ctx.options.max_hip_ankle_distance - distances

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / CENTIMETRE

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class DoubleSupportFootGap(ConstraintFamily):
    """(20) the inner heel and toe of the left sole stay at y >= a in double support."""

    name, unit = "double_support_foot_gap", "m"

    def _margins(self, ev, ctx):
        inner = ev.swing_corners[0, [1, 2], 1]  # toe_right and heel_right at t = 0
        return inner - ctx.options.double_support_foot_gap

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / CENTIMETRE

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class LegCollision(ConstraintFamily):
    """Single support: swing sole, knees and ankles keep lateral gaps to the stance leg."""

    name, unit = "leg_collision", "m"

    def _margins(self, ev, ctx):
        opts = ctx.options
        sole = ev.swing_corners[:, [1, 2], 1].ravel() - opts.swing_foot_gap
        knee = ev.points["l_knee"][:, 1] - ev.points["r_knee"][:, 1] - opts.leg_gap
        ankle = ev.points["l_ankle"][:, 1] - ev.points["r_ankle"][:, 1] - opts.leg_gap
        return np.concatenate([sole, knee, ankle])

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / CENTIMETRE

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class SwingClearance(ConstraintFamily):
    """Single support: the four swing-sole corners stay above h sin^2(pi t / Ts)."""

    name, unit = "clearance", "m"

    def _margins(self, ev, ctx):
        duration = ev.half_step.duration
        inside = (ev.times > 1e-12) & (ev.times < duration - 1e-12)
        profile = ctx.options.clearance_height * np.sin(np.pi * ev.times[inside] / duration)**2
        return (ev.swing_corners[inside, :, 2] - profile[:, None]).ravel()

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / CENTIMETRE

    def margin(self, ev, ctx):
        margins = self._margins(ev, ctx)
        return float(margins.min()) if margins.size else 0.0


class StanceFriction(ConstraintFamily):
    """(21) friction cone on the stance foot: |F_t| <= mu F_n."""

    name, unit = "friction", "N"

    def _margins(self, ev, ctx):
        force = ev.wrench[:, :3]
        tangential = np.sqrt(force[:, 0]**2 + force[:, 1]**2 + _NORM_SMOOTHING)
        return ctx.friction * force[:, 2] - tangential

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / ctx.robot.weight

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class StanceUnilateral(ConstraintFamily):
    """(23) the ground only pushes: F_n >= min_normal_force."""

    name, unit = "normal_force", "N"

    def _margins(self, ev, ctx):
        return ev.wrench[:, 2] - ctx.options.min_normal_force

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / ctx.robot.weight

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class CenterOfPressure(ConstraintFamily):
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
        return rows / (ctx.robot.weight * CENTIMETRE)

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


class ImpactFriction(ConstraintFamily):
    """(22) the impact impulse on the left sole lies in the friction cone."""

    name, unit = "impact_friction", "N s"

    def _margins(self, ev, ctx):
        impulse = ev.half_step.impact.impulse
        tangential = np.sqrt(impulse[0]**2 + impulse[1]**2 + _NORM_SMOOTHING)
        return np.array([ctx.friction * impulse[2] - tangential])

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / (ctx.robot.total_mass * 0.1)

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class ImpactUnilateral(ConstraintFamily):
    """(24) the impact impulse pushes: I_n >= min_normal_impulse."""

    name, unit = "impact_normal_impulse", "N s"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.impact.impulse[2] - ctx.options.min_normal_impulse])

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / (ctx.robot.total_mass * 0.1)

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class LiftOff(ConstraintFamily):
    """Impact validity: after impact the old stance sole leaves the ground (corners rise)."""

    name, unit = "lift_off", "m/s"

    def _margins(self, ev, ctx):
        velocity = ev.half_step.impact.stance_foot_velocity_after
        corners = ctx.robot.sole_corners
        vertical = velocity[2] + np.cross(velocity[3:], corners)[:, 2]
        return vertical - ctx.options.lift_off_velocity

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / 0.1

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


class ForwardProgress(ConstraintFamily):
    """The new stance sole lands ahead: its x in r_sole >= min_forward_step."""

    name, unit = "forward_progress", "m"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.step[0, 3] - ctx.options.min_forward_step])

    def values(self, ev, ctx):
        return self._margins(ev, ctx) / CENTIMETRE

    def margin(self, ev, ctx):
        return float(self._margins(ev, ctx).min())


def default_families() -> list[ConstraintFamily]:
    """All inequality families, in reporting order."""
    return [TorqueLimits(), VelocityLimits(), JointPositionLimits(), HipAnkleDistance(),
            DoubleSupportFootGap(), LegCollision(), SwingClearance(), StanceFriction(),
            StanceUnilateral(), CenterOfPressure(), ImpactFriction(), ImpactUnilateral(),
            LiftOff(), ForwardProgress()]
