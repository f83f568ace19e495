"""The joint-level controller of the MuJoCo walks and the torso attitude they report.

The law of :mod:`~spejbl_gait_planner.simulation.run`: the planned torque plus a PD on the
planned joint positions and velocities, clipped at the torque limits::

    tau = clip(tau_ref + Kp (q_ref - q) + Kd (dq_ref - dq), -tau_max, tau_max)

Units: rad, rad/s, N m; gains in N m/rad and N m s/rad.
"""

from __future__ import annotations

import mujoco
import numpy as np


def joint_command(tau_ref: np.ndarray, q_ref: np.ndarray, dq_ref: np.ndarray, q: np.ndarray,
                  dq: np.ndarray, kp: float, kd: float, limit: np.ndarray
                  ) -> tuple[np.ndarray, bool]:
    """Return the clipped joint torques (12,) [N m] and whether any joint saturated.

    Args:
        tau_ref: feed-forward torques (12,) [N m].
        q_ref: reference joint positions (12,) [rad].
        dq_ref: reference joint velocities (12,) [rad/s].
        q: measured joint positions (12,) [rad].
        dq: measured joint velocities (12,) [rad/s].
        kp: position gain [N m/rad].
        kd: velocity gain [N m s/rad].
        limit: |torque| limits (12,) [N m].
    """
    command = tau_ref + kp * (q_ref - q) + kd * (dq_ref - dq)
    clipped = np.clip(command, -limit, limit)
    return clipped, bool(np.any(clipped != command))


def control_step(model: mujoco.MjModel, data: mujoco.MjData, qpos_index: np.ndarray,
                 dof_index: np.ndarray, tau_ref: np.ndarray, q_ref: np.ndarray,
                 dq_ref: np.ndarray, kp: float, kd: float, limit: np.ndarray
                 ) -> tuple[np.ndarray, bool]:
    """Apply :func:`joint_command` to the joints and advance MuJoCo one time step.

    Returns the applied torques (12,) [N m] and whether any joint saturated.
    """
    torque, saturated = joint_command(tau_ref, q_ref, dq_ref, data.qpos[qpos_index],
                                      data.qvel[dof_index], kp, kd, limit)
    data.qfrc_applied[dof_index] = torque
    mujoco.mj_step(model, data)
    return torque, saturated


def roll_pitch_yaw(rotations: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (..., 3) [rad] of rotations (..., 3, 3): R = Rz Ry Rx."""
    roll = np.arctan2(rotations[..., 2, 1], rotations[..., 2, 2])
    pitch = np.arctan2(-rotations[..., 2, 0], np.hypot(rotations[..., 2, 1],
                                                       rotations[..., 2, 2]))
    yaw = np.arctan2(rotations[..., 1, 0], rotations[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


__all__ = ["control_step", "joint_command", "roll_pitch_yaw"]
