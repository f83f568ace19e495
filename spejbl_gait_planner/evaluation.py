"""One pass over a time grid: everything the cost and the constraints need for a candidate.

For a half step and a grid of times this computes the joint trajectory, the Newton-Euler
torques and stance-foot wrench (RNEA), the positions of the swing-sole corners, knees and
ankles, plus the double-support and impact quantities. Nothing is computed twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .frames import R_REP_FROM_PAPER
from .gait import HalfStep
from .model import RobotModel
from .spline import spline_basis, SplineBasis

#: Frames whose world positions are sampled along the half step.
TRACKED_POINTS: tuple[str, ...] = ("l_sole", "r_knee", "l_knee", "r_ankle", "l_ankle")


@dataclass
class GridEvaluation:
    """Samples of one half step on a time grid (right foot in stance, r_sole frame).

    Attributes:
        times: (N,) [s].
        q, dq, ddq: (N, 12) joint positions [rad], velocities [rad/s], accelerations.
        torque: (N, 12) joint torques [N m].
        wrench: (N, 6) ground force [N] and moment at the r_sole origin [N m] on the foot.
        swing_corners: (N, 4, 3) world positions of the left-sole corners [m].
        points: world positions (N, 3) of the TRACKED_POINTS frames [m], by name.
        half_step: the half step the samples belong to.
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    torque: np.ndarray
    wrench: np.ndarray
    swing_corners: np.ndarray
    points: dict[str, np.ndarray]
    half_step: HalfStep


def uniform_grid(duration: float, intervals: int, end_refinement: int = 0) -> np.ndarray:
    """Times 0, Ts/n, ..., Ts (n + 1 samples) [s], plus extra samples near both ends.

    Args:
        end_refinement: extra equally spaced samples inside the first and the last interval,
            where the swing sole is close to the ground.
    """
    times = np.linspace(0.0, duration, intervals + 1)
    if end_refinement > 0:
        inner = np.linspace(0.0, duration / intervals, end_refinement + 2)[1:-1]
        times = np.unique(np.concatenate([times, inner, duration - inner]))
    return times


def dense_grid(duration: float, rate: float) -> np.ndarray:
    """Grid with spacing <= 1 / rate [s], both ends included."""
    intervals = max(1, int(np.ceil(duration * rate - 1e-9)))
    return np.linspace(0.0, duration, intervals + 1)


class GridEvaluator:
    """Evaluates half steps on one fixed time grid (basis matrices precomputed).

    Args:
        robot: the biped.
        duration: Ts [s].
        times: grid times (N,) in [0, Ts].
    """

    def __init__(self, robot: RobotModel, duration: float, times: np.ndarray) -> None:
        self.robot = robot
        self.duration = float(duration)
        self.times = np.asarray(times, dtype=float)
        self.basis: SplineBasis = spline_basis(self.duration, self.times)
        self._data = robot.model.createData()
        count = self.times.size
        self._torque = np.empty((count, 12))
        self._wrench_local = np.empty((count, 6))
        self._frame_ids = {name: robot.frame_ids[name] for name in TRACKED_POINTS}

    def evaluate(self, half_step: HalfStep) -> GridEvaluation:
        """Sample the half step on the grid (RNEA and forward kinematics per sample)."""
        robot, model, data = self.robot, self.robot.model, self._data
        knots = half_step.knots
        q = self.basis.position @ knots
        dq = self.basis.velocity @ knots
        ddq = self.basis.acceleration @ knots
        count = self.times.size
        configuration = robot.pin_configuration(np.zeros(12))
        velocity = np.zeros(18)
        acceleration = np.zeros(18)
        points = {name: np.empty((count, 3)) for name in TRACKED_POINTS}
        sole_rotation = np.empty((count, 3, 3))
        torque = np.empty((count, 12))
        wrench_local = np.empty((count, 6))
        frame_items = list(self._frame_ids.items())
        for i in range(count):
            configuration[7:] = q[i]
            velocity[6:] = dq[i]
            acceleration[6:] = ddq[i]
            generalized = pin.rnea(model, data, configuration, velocity, acceleration)
            torque[i] = generalized[6:]
            wrench_local[i] = generalized[:6]
            pin.forwardKinematics(model, data, configuration)
            for name, frame_id in frame_items:
                placement = pin.updateFramePlacement(model, data, frame_id)
                points[name][i] = placement.translation
            sole_rotation[i] = data.oMf[self._frame_ids["l_sole"]].rotation
        wrench = np.empty_like(wrench_local)
        wrench[:, :3] = wrench_local[:, :3] @ R_REP_FROM_PAPER.T
        wrench[:, 3:] = wrench_local[:, 3:] @ R_REP_FROM_PAPER.T
        corners = points["l_sole"][:, None, :] + np.einsum(
            "nij,cj->nci", sole_rotation, robot.sole_corners)
        return GridEvaluation(times=self.times, q=q, dq=dq, ddq=ddq, torque=torque,
                              wrench=wrench, swing_corners=corners, points=points,
                              half_step=half_step)
