"""Eq. (19): the hip-ankle distance of both legs in double support, end to end.

The distances come from the double-support pose itself (``kinematics.hip_ankle_vectors``,
not from the IK), so they are defined and smooth where the pose is out of reach; their
derivative w.r.t. the 7 pose parameters is analytic (:func:`hip_ankle_jacobian`). The
initial and the final double support are the same pose (mirrored), so two rows suffice.
"""

from __future__ import annotations

import math

import numpy as np

from spejbl_gait_planner.nlp.terms import family_output, MarginFamily
from spejbl_gait_planner.robot.kinematics import (DoubleSupportPose, hip_ankle_vectors,
                                                  leg_constants)
from spejbl_gait_planner.robot.model import RobotModel


def hip_ankle_distances(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    """Return the distances [m] hip centre to ankle centre of the right and left leg.

    The lengths of :func:`~spejbl_gait_planner.robot.kinematics.hip_ankle_vectors`.
    """
    return np.array([math.hypot(*vector) for vector in hip_ankle_vectors(robot, pose)])


def hip_ankle_jacobian(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    """Return d(hip-ankle distances)/d pose (2, 7) of :func:`hip_ankle_distances`.

    Each distance is |v| with v = hip - ankle, so its derivative is u . dv (u = v / |v|):
    the pelvis position moves the hips one to one, the pitch turns them about y, and the
    swing-foot position and yaw move the left ankle.
    """
    (right_hip, left_hip), (_, left_ankle) = leg_constants(robot).leg_points
    c, s = math.cos(pose.pelvis_pitch), math.sin(pose.pelvis_pitch)
    cz, sz = math.cos(pose.swing_foot_yaw), math.sin(pose.swing_foot_yaw)
    rows = [[0.0] * 7 for _ in range(2)]
    for row, (hip, vector) in enumerate(zip((right_hip, left_hip),
                                            hip_ankle_vectors(robot, pose))):
        length = math.sqrt(vector[0] ** 2 + vector[1] ** 2 + vector[2] ** 2)
        ux, uy, uz = vector[0] / length, vector[1] / length, vector[2] / length
        values = rows[row]
        values[3:6] = ux, uy, uz                                       # pelvis x, y, z
        # d hip / d pitch = (-s h0 + c h2, 0, -c h0 - s h2)
        values[6] = ux * (-s * hip[0] + c * hip[2]) + uz * (-c * hip[0] - s * hip[2])
        if row == 1:
            values[0:2] = -ux, -uy                                     # swing foot x, y
            # d ankle / d yaw = (-sz a0 - cz a1, cz a0 - sz a1, 0)
            values[2] = -(ux * (-sz * left_ankle[0] - cz * left_ankle[1])
                          + uy * (cz * left_ankle[0] - sz * left_ankle[1]))  # foot yaw
    return np.array(rows)


class HipAnkleDistance(MarginFamily):
    """(19) d(hip, ankle) <= l_hip for both legs in double support (initial = final).

    Bound ``max_hip_ankle_distance`` [m], 0.5 mm shorter inside the optimiser; rows in cm.
    """

    name, unit = "hip_ankle_distance", "m"
    tightenings = {"max_hip_ankle_distance": (1.0, -0.0005)}

    def _margins(self, ev, ctx):
        distances = hip_ankle_distances(ctx.robot, ev.half_step.parameters.pose)
        return self.bound(ctx, "max_hip_ankle_distance") - distances

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 2)
        distances = d.pose_columns(hip_ankle_jacobian(ctx.robot, ev.half_step.parameters.pose))
        np.multiply(distances, -1.0 / self.scale(ctx), out=out)
        return out
