"""Inequality families that make a plan fit for hardware (beyond the paper's problem).

The paper's impact model assumes that the whole swing sole touches down at once, and its
problem does not bound the torso's attitude or the joint speeds right after the impact.
These families add what a physical robot (or MuJoCo, :mod:`~spejbl_gait_planner.simulation.run`)
needs, each enabled by its option in ``constraints`` of the gait file (None = off):

* :class:`LandingAngularVelocity` (``max_landing_angular_velocity`` [rad/s]): each
  component of the swing sole's angular velocity just before impact (at q_f, q_dot^-,
  world axes) is bounded, so the sole lands flat instead of on an edge;
* :class:`LandingVerticalSpeed` (``max_landing_speed`` [m/s]): each sole corner descends at
  most this fast just before impact;
* :class:`TorsoAttitude` (``max_torso_roll``, ``max_torso_pitch`` [rad]): the pelvis roll
  and pitch (Z-Y-X angles of the pelvis frame in r_sole, whose z is vertical) on the grid;
* :class:`PostImpactJointSpeed` (``max_post_impact_joint_speed`` [rad/s]): |q_dot^+| of every
  joint (the joint-speed limit of the paper already applies to q_dot^+; this bounds it
  separately, typically lower, because the impact reverses joints abruptly).

Each family follows the term contract (:mod:`~spejbl_gait_planner.nlp.terms`): scaled rows
>= 0 when satisfied, a margin in physical units, and the exact Jacobian (rows, n) from the
derivatives it asks the candidate's
:class:`~spejbl_gait_planner.nlp.derivatives.CandidateDerivatives` for (the knots). Like the
paper's torque and speed limits, every bound is multiplied by ``ctx.limit_scale`` (< 1 inside
the optimiser, so that the dense verification with the configured bounds holds between the
optimiser's samples). Each family names the options that switch it on (``enabled_by``).
Families that need Pinocchio own their ``pin.Data``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.nlp.evaluation import GridEvaluation
from spejbl_gait_planner.robot.model import CORNER_NAMES, RobotModel
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.nlp.terms import InequalityFamily, MarginFamily, output_array

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Axes of an angular velocity for ``pin.rpy.computeRpyJacobianInverse``: the world's.
_WORLD_AXES = pin.ReferenceFrame.WORLD
#: Row scale of the attitude rows [rad] (0.1 rad ~ 6 degrees per unit).
ATTITUDE_SCALE = 0.1


class _LandingFamily(MarginFamily):
    """Shared state of the landing families: velocities of the swing sole at (q_f, dq^-)."""

    def __init__(self) -> None:
        self._data: pin.Data | None = None
        self._model: pin.Model | None = None

    def _data_for(self, robot: RobotModel) -> pin.Data:
        if self._model is not robot.model:
            self._model, self._data = robot.model, robot.new_data()
        return self._data

    def _frames(self, robot: RobotModel) -> list[int]:
        raise NotImplementedError

    def _state(self, ev: GridEvaluation, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        step = ev.half_step
        return (robot.pin_configuration(step.q_final),
                np.concatenate([np.zeros(6), step.dq_before_impact]))

    def _velocities(self, ev: GridEvaluation, robot: RobotModel) -> np.ndarray:
        """Return the spatial velocities (F, 6) of the frames, linear then angular."""
        model, data = robot.model, self._data_for(robot)
        pin.forwardKinematics(model, data, *self._state(ev, robot))
        pin.updateFramePlacements(model, data)
        return np.array([pin.getFrameVelocity(model, data, frame, _WORLD).vector
                         for frame in self._frames(robot)])

    def _velocity_jacobians(self, ev: GridEvaluation, robot: RobotModel,
                            d: CandidateDerivatives) -> np.ndarray:
        """Return d(velocity)/dx (F, 6, variables) of the frames' spatial velocities (world axes).

        From the LOCAL derivatives: v_world = R v_local, so d v_world / dq_k =
        R d v_local / dq_k + w_k x v_world with w_k the angular Jacobian column (world axes).
        (Pinocchio 4.1's LOCAL_WORLD_ALIGNED velocity derivatives leave that last term out of
        the linear part; test_local_world_aligned_velocity_derivatives_of_pinocchio shows it.)
        """
        model, data = robot.model, self._data_for(robot)
        configuration, velocity = self._state(ev, robot)
        pin.computeForwardKinematicsDerivatives(model, data, configuration, velocity,
                                                np.zeros(model.nv))
        pin.computeJointJacobians(model, data, configuration)
        pin.updateFramePlacements(model, data)
        result = np.empty((len(self._frames(robot)), 6, d.variables))
        for row, frame in enumerate(self._frames(robot)):
            d_q, d_v = pin.getFrameVelocityDerivatives(model, data, frame, pin.LOCAL)
            rotation = data.oMf[frame].rotation
            local = pin.getFrameVelocity(model, data, frame, pin.LOCAL)
            angular_jacobian = pin.getFrameJacobian(model, data, frame, _WORLD)[3:, 6:]
            d_world_q = np.empty((6, 12))
            for part, vector in ((slice(0, 3), local.linear), (slice(3, 6), local.angular)):
                world = rotation @ vector
                d_world_q[part] = (rotation @ d_q[part, 6:]
                                   + np.cross(angular_jacobian.T, world).T)
            d_world_v = np.vstack([rotation @ d_v[:3, 6:], rotation @ d_v[3:, 6:]])
            # joint columns only: the stance foot stays fixed; q_f = K[3], dq^- = K[5]
            result[row] = d_world_q @ d.knots[3] + d_world_v @ d.knots[5]
        return result


class LandingAngularVelocity(_LandingFamily):
    """|omega_i| <= max_landing_angular_velocity for the swing sole just before impact."""

    name, unit = "landing_angular_velocity", "rad/s"
    enabled_by = ("max_landing_angular_velocity",)

    def _frames(self, robot):
        return [robot.frame_ids["l_sole"]]

    def _margins(self, ev, ctx):
        limit = self.scale(ctx)
        omega = self._velocities(ev, ctx.robot)[0, 3:]
        return np.concatenate([limit - omega, limit + omega])

    def scale(self, ctx):
        return ctx.options.max_landing_angular_velocity * ctx.limit_scale

    def jacobian(self, ev, ctx, d, out=None):
        out = output_array(out, 6, d.variables)
        d_omega = self._velocity_jacobians(ev, ctx.robot, d)[0, 3:]
        np.multiply(d_omega, -1.0 / self.scale(ctx), out=out[:3])
        np.negative(out[:3], out=out[3:])
        return out


class LandingVerticalSpeed(_LandingFamily):
    """Each swing-sole corner descends at most max_landing_speed just before impact."""

    name, unit = "landing_vertical_speed", "m/s"
    enabled_by = ("max_landing_speed",)

    def _frames(self, robot):
        return [robot.frame_ids[f"l_sole_{corner}"] for corner in CORNER_NAMES]

    def _margins(self, ev, ctx):
        vertical = self._velocities(ev, ctx.robot)[:, 2]
        return self.scale(ctx) + vertical

    def scale(self, ctx):
        return ctx.options.max_landing_speed * ctx.limit_scale

    def jacobian(self, ev, ctx, d, out=None):
        out = output_array(out, len(CORNER_NAMES), d.variables)
        np.multiply(self._velocity_jacobians(ev, ctx.robot, d)[:, 2], 1.0 / self.scale(ctx),
                    out=out)
        return out


def _pelvis_frame(robot: RobotModel) -> tuple[int, np.ndarray]:
    """Index k (0..11) of the joint frame carrying the pelvis and the pelvis rotation in it."""
    model = robot.model
    frame = model.frames[robot.frame_ids["pelvis"]]
    return model.joints[frame.parentJoint].idx_v - 6, frame.placement.rotation.copy()


class TorsoAttitude(MarginFamily):
    """|roll| <= max_torso_roll and |pitch| <= max_torso_pitch of the pelvis on the grid.

    Angles: ``pin.rpy.matrixToRpy`` of the pelvis rotation R = Rz(yaw) Ry(pitch) Rx(roll)
    in r_sole (z vertical, the stance sole is flat). Their derivatives: d rpy =
    ``pin.rpy.computeRpyJacobianInverse(rpy, WORLD)`` omega, with the pelvis' angular
    velocity omega = sum_k z_k dq_k over the joints below it (world axes z_k).
    Rows: (limit - angle) and (limit + angle) per sample, roll then pitch, / ATTITUDE_SCALE.
    """

    name, unit = "torso_attitude", "rad"
    enabled_by = ("max_torso_roll", "max_torso_pitch")

    @staticmethod
    def _angles(ev: GridEvaluation, robot: RobotModel) -> np.ndarray:
        """Return roll, pitch, yaw (N, 3) [rad] of the pelvis on the grid."""
        joint, local = _pelvis_frame(robot)
        rotations = ev.joint_placements[:, joint, :, :3] @ local
        return np.array([pin.rpy.matrixToRpy(rotation) for rotation in rotations])

    def _margins(self, ev, ctx):
        angles = self._angles(ev, ctx.robot)
        roll, pitch = angles[:, 0], angles[:, 1]
        roll_limit = ctx.options.max_torso_roll * ctx.limit_scale
        pitch_limit = ctx.options.max_torso_pitch * ctx.limit_scale
        return np.concatenate([roll_limit - roll, roll_limit + roll,
                               pitch_limit - pitch, pitch_limit + pitch])

    def scale(self, ctx):
        return ATTITUDE_SCALE

    def jacobian(self, ev, ctx, d, out=None):
        count = ev.times.size
        out = output_array(out, 4 * count, d.variables)
        joint, _ = _pelvis_frame(ctx.robot)
        inverse = np.array([pin.rpy.computeRpyJacobianInverse(angles, _WORLD_AXES)[:2]
                            for angles in self._angles(ev, ctx.robot)])   # (N, 2, 3)
        axes = ev.joint_placements[:, :joint + 1, :, 2]                # (N, K, 3) world z_k
        omega = np.einsum("nkc,nkx->ncx", axes, d.q[:, :joint + 1])    # (N, 3, n)
        d_angles = np.einsum("nac,ncx->anx", inverse, omega)           # (2, N, n)
        blocks = out.reshape(4, count, out.shape[1])
        np.multiply(d_angles[0], -1.0 / self.scale(ctx), out=blocks[0])
        np.negative(blocks[0], out=blocks[1])
        np.multiply(d_angles[1], -1.0 / self.scale(ctx), out=blocks[2])
        np.negative(blocks[2], out=blocks[3])
        return out


class PostImpactJointSpeed(MarginFamily):
    """|q_dot^+_i| <= max_post_impact_joint_speed right after the impact."""

    name, unit = "post_impact_joint_speed", "rad/s"
    enabled_by = ("max_post_impact_joint_speed",)

    def _margins(self, ev, ctx):
        limit = self.scale(ctx)
        after = ev.half_step.impact.dq_after
        return np.concatenate([limit - after, limit + after])

    def scale(self, ctx):
        return ctx.options.max_post_impact_joint_speed * ctx.limit_scale

    def jacobian(self, ev, ctx, d, out=None):
        out = output_array(out, 24, d.variables)
        np.multiply(d.dq_after, -1.0 / self.scale(ctx), out=out[:12])
        np.negative(out[:12], out=out[12:])
        return out


#: The hardware families in reporting order; each is on when its ``enabled_by`` options are set.
HARDWARE_FAMILIES: tuple[type[InequalityFamily], ...] = (
    LandingAngularVelocity, LandingVerticalSpeed, TorsoAttitude, PostImpactJointSpeed)


def hardware_families(options: ConstraintOptions) -> list[InequalityFamily]:
    """Return new instances of the hardware families enabled in ``options``, in order."""
    return [family() for family in HARDWARE_FAMILIES
            if all(getattr(options, name) is not None for name in family.enabled_by)]


__all__ = ["HARDWARE_FAMILIES", "LandingAngularVelocity", "LandingVerticalSpeed",
           "PostImpactJointSpeed", "TorsoAttitude", "hardware_families"]
