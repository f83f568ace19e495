"""A stride: a right-stance and a left-stance half step, each with its own parameters.

A turning or side-stepping gait is not the E-mirror of itself, so its period is a stride.
Each half step is built as today's (``half_step``: right foot in stance, its own r_sole
frame); the left-stance half step is the E-mirror image of the motion the robot makes, as
the odd half steps of the straight gait are. The half steps close the cycle on each other
instead of on themselves (eq. 14 and 15 across the stride):

    q_f(right) = E q_i(left),        q_f(left) = E q_i(right),
    dq_i(left) = E dq^+(right),      dq_i(right) = E dq^+(left),

with q_i of each half step the double-support IK of its own pose. So after two half steps
the robot is in the same state, seen from its (turned and displaced) right sole: the gait is
periodic in the frame that turns with the robot.

The heading change is commanded: the swing sole of the right-stance pose has the yaw
``psi - wz Ts`` (the left sole is behind, turned back by one half step's heading change) and
the mirrored pose of the left-stance half step ``psi + wz Ts``, so the stride turns by
exactly 2 wz Ts (to the left for wz > 0); psi, a toe-out the two poses share, is free, as
the straight gait's swing-foot yaw.

The speed of the stride is the constant planar velocity of the robot's frame at the
right-stance double support (``reference_frame``: at the middle of the hips, with the mean
heading of the two soles): its displacement from one right-stance double support to the
next, as the SE(2) logarithm (module ``planar``) divided by the stride's duration 2 Ts, is
``twist`` = (vx, vy, wz), vx the speed along the circular path, vy across it (left > 0);
``path_length`` = |(vx, vy)| 2 Ts. A straight gait (two mirrored half steps) travels along
the mean heading of its soles, so there vy = 0, vx = d / Ts and the path is 2 d.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import RequestError
from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.gait.spline import knot_matrix
from spejbl_gait_planner.robot.dynamics import impact
from spejbl_gait_planner.robot.kinematics import double_support_configuration
from spejbl_gait_planner.robot.model import RobotModel

#: The two half steps of a stride, in order: right foot in stance, then left foot.
STANCES: tuple[str, str] = ("right", "left")


@dataclass(frozen=True)
class TurningCommand:
    """What a stride is asked for.

    Attributes:
        forward_velocity: vx [m/s] along the turning path (>= 0), or None (free: the
            optimiser chooses it, as the straight gait's free velocity).
        lateral_velocity: vy [m/s] across the path, to the left when > 0.
        turn_rate: wz [rad/s], counter-clockwise (to the left) when > 0.
    """

    forward_velocity: float | None = None
    lateral_velocity: float = 0.0
    turn_rate: float = 0.0

    def __post_init__(self) -> None:
        """Refuse values that are not finite, and a negative forward velocity.

        Raises:
            RequestError: naming the offending field and value.
        """
        vx = self.forward_velocity
        if vx is not None and not (math.isfinite(vx) and vx >= 0.0):
            raise RequestError("forward_velocity", vx,
                               "must be finite and >= 0 m/s (or None: free)")
        for name in ("lateral_velocity", "turn_rate"):
            if not math.isfinite(getattr(self, name)):
                raise RequestError(name, getattr(self, name), "must be finite")

    @property
    def in_place(self) -> bool:
        """Tell whether the stride steps in place (vx = vy = 0; it may turn)."""
        return self.forward_velocity == 0.0 and self.lateral_velocity == 0.0

    def swing_yaws(self, duration: float) -> tuple[float, float]:
        """Return -wz Ts, +wz Ts [rad]: the swing-foot yaws of the two poses, less psi."""
        heading = self.turn_rate * duration
        return -heading, heading


@dataclass(frozen=True)
class Stride:
    """Two half steps that close the cycle on each other (module docstring).

    Attributes:
        duration: Ts of each half step [s].
        half_steps: the right-stance half step (r_sole frame), then the left-stance one (in
            its mirrored frame, as a right-stance half step of the mirror image).
    """

    duration: float
    half_steps: tuple[HalfStep, HalfStep]

    @cached_property
    def sole_displacement(self) -> np.ndarray:
        """Return (x, y, yaw) (3,) of the right sole after the stride, in the first r_sole."""
        first, second = (planar.planar_pose(step.step) for step in self.half_steps)
        return planar.compose(first, planar.mirror_pose(second))[0]

    @property
    def heading_change(self) -> float:
        """Return the yaw [rad] the robot turns by over the stride (counter-clockwise > 0)."""
        return float(self.sole_displacement[2])

    @cached_property
    def reference_frame(self) -> np.ndarray:
        """Return (x, y, heading) of the robot's frame in r_sole at the first double support.

        x, y [m]: the pelvis (middle of the hips); heading [rad]: half the left sole's yaw,
        the mean of the two soles' headings.
        """
        pose = self.half_steps[0].parameters.pose
        return np.array([pose.pelvis_x, pose.pelvis_y, 0.5 * pose.swing_foot_yaw])

    @cached_property
    def arc(self) -> np.ndarray:
        """Return (u, v, theta): the robot frame's displacement along its arc [m], its turn."""
        displacement = planar.conjugate(self.sole_displacement, self.reference_frame)[0]
        return planar.log(displacement)[0]

    @property
    def twist(self) -> np.ndarray:
        """Return (vx, vy, wz) [m/s, m/s, rad/s]: the robot frame's constant velocity."""
        return self.arc / (2.0 * self.duration)

    @property
    def path_length(self) -> float:
        """Return the robot frame's path length over a stride [m] (2 d for a straight gait)."""
        return float(math.hypot(self.arc[0], self.arc[1]))


def build_stride(robot: RobotModel, right: GaitParameters, left: GaitParameters,
                 duration: float, data: pin.Data | None = None) -> Stride:
    """Assemble the stride of two half steps' parameters (each in its own stance frame).

    Args:
        robot: the biped.
        right: the 43 parameters of the right-stance half step (its pose: the double
            support at its start, left sole behind).
        left: those of the left-stance half step, in its mirrored frame.
        duration: Ts of each half step [s].
        data: Pinocchio scratch data owned by the caller (a new one when None).

    Raises:
        InverseKinematicsError: never for an out-of-reach pose (the IK clamps, as the
            cyclic half step's does; the hip-ankle distance rows keep solutions reachable).
    """
    parameters = (right, left)
    initial = [double_support_configuration(robot, p.pose, check=False, clamp=True)
               for p in parameters]
    exchange = robot.exchange
    finals = [exchange @ initial[1], exchange @ initial[0]]
    impacts = [impact(robot, finals[k], parameters[k].dq_minus, data) for k in range(2)]
    steps = []
    for k in range(2):
        dq_initial = exchange @ impacts[1 - k].dq_after
        p = parameters[k]
        knots = knot_matrix(initial[k], p.q_int1, p.q_int2, finals[k], dq_initial, p.dq_minus)
        steps.append(HalfStep(duration=duration, parameters=p, q_initial=initial[k],
                              q_final=finals[k], dq_initial=dq_initial,
                              dq_before_impact=p.dq_minus.copy(), impact=impacts[k],
                              knots=knots, step=impacts[k].new_stance_sole))
    return Stride(duration=float(duration), half_steps=(steps[0], steps[1]))


__all__ = ["STANCES", "Stride", "TurningCommand", "build_stride"]
