"""The 43 optimisation parameters of a cyclic half step, with a named layout.

================  =====  ==========================================================
block             size   meaning
================  =====  ==========================================================
q_int1            12     joint values at t = Ts/3 [rad]
q_int2            12     joint values at t = 2Ts/3 [rad]
dq_minus          12     joint velocities just before impact [rad/s]
pose              7      double-support pose (kinematics.DoubleSupportPose order)
================  =====  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spejbl_gait_planner.robot.kinematics import DoubleSupportPose

POSE_NAMES: tuple[str, ...] = tuple(DoubleSupportPose.__dataclass_fields__)

LAYOUT: dict[str, slice] = {
    "q_int1": slice(0, 12),
    "q_int2": slice(12, 24),
    "dq_minus": slice(24, 36),
    "pose": slice(36, 43),
}
PARAMETER_COUNT = 43
#: Index of Ts [s] in the optimisation variables when the step duration is free (the 44th).
DURATION_INDEX = 43


@dataclass(frozen=True)
class GaitParameters:
    """A parameter vector split into its named blocks (copies, never views)."""

    q_int1: np.ndarray
    q_int2: np.ndarray
    dq_minus: np.ndarray
    pose: DoubleSupportPose

    @classmethod
    def from_vector(cls, x: np.ndarray) -> "GaitParameters":
        """Split a (43,) vector."""
        x = np.asarray(x, dtype=float)
        if x.shape != (PARAMETER_COUNT,):
            raise ValueError(f"expected {PARAMETER_COUNT} parameters, got {x.shape=}")
        return cls(q_int1=x[LAYOUT["q_int1"]].copy(), q_int2=x[LAYOUT["q_int2"]].copy(),
                   dq_minus=x[LAYOUT["dq_minus"]].copy(),
                   pose=DoubleSupportPose.from_array(x[LAYOUT["pose"]]))

    def to_vector(self) -> np.ndarray:
        """Join the blocks into a (43,) vector."""
        x = np.empty(PARAMETER_COUNT)
        x[LAYOUT["q_int1"]] = self.q_int1
        x[LAYOUT["q_int2"]] = self.q_int2
        x[LAYOUT["dq_minus"]] = self.dq_minus
        x[LAYOUT["pose"]] = self.pose.as_array()
        return x
