"""One pass over a time grid: everything the cost and the constraints need for a candidate.

For a half step and a grid of times this computes the joint trajectory, the Newton-Euler
torques and stance-foot wrench (RNEA), the positions of the swing-sole corners, knees and
ankles, plus the double-support and impact quantities. Nothing is computed twice: the three
spline samples come from one matrix product, the RNEA of every sample is one batched call
(``pin.rneaInParallel`` on one thread), and
the joint placements, tracked points and sole corners are computed for the whole grid at
once (:class:`ChainKinematics`); the derivative pass reuses those placements and points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.gait.spline import spline_basis, SplineBasis

#: Column order and signs that turn the free-flyer force and moment (paper R0 axes) into the
#: wrench in r_sole axes: x = z0, y = -y0, z = x0 (R_REP_FROM_PAPER, a signed permutation).
_WRENCH_FROM_PAPER = np.array([2, 1, 0, 5, 4, 3])
_WRENCH_SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0])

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
        joint_placements: (N, 12, 3, 4) world placements [R | t] of the joint frames 1..12
            (used by the derivatives), or None.
        all_points: (N, P, 3) the TRACKED_POINTS then the four swing-sole corners [m] (the
            arrays in ``points`` and ``swing_corners`` are views of it), or None.
        weights: (N,) trapezoid weights of ``times`` [s] (``trapezoid_weights``), or None.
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
    joint_placements: np.ndarray | None = None
    all_points: np.ndarray | None = None
    weights: np.ndarray | None = None


def uniform_grid(duration: float, intervals: int, end_refinement: int = 0) -> np.ndarray:
    """Return the times 0, Ts/n, ..., Ts (n + 1 samples) [s], plus samples near both ends.

    Args:
        duration: Ts [s].
        intervals: number n of equal intervals.
        end_refinement: extra equally spaced samples inside the first and the last interval,
            where the swing sole is close to the ground.
    """
    times = np.linspace(0.0, duration, intervals + 1)
    if end_refinement > 0:
        inner = np.linspace(0.0, duration / intervals, end_refinement + 2)[1:-1]
        times = np.unique(np.concatenate([times, inner, duration - inner]))
    return times


def dense_grid(duration: float, rate: float) -> np.ndarray:
    """Return a grid with spacing <= 1 / rate [s], both ends included."""
    intervals = max(1, int(np.ceil(duration * rate - 1e-9)))
    return np.linspace(0.0, duration, intervals + 1)


def trapezoid_weights(times: np.ndarray) -> np.ndarray:
    """Weights w (N,) [s] with sum(w * y) the trapezoidal integral of samples y over times."""
    times = np.asarray(times, dtype=float)
    weights = np.zeros(times.size)
    if times.size > 1:
        steps = np.diff(times)
        weights[:-1] += 0.5 * steps
        weights[1:] += 0.5 * steps
    return weights


@dataclass(frozen=True)
class PointSet:
    """Points attached to joints, placed on the whole grid from the joint placements.

    Attributes:
        names: one name per point (the TRACKED_POINTS, then ``corner_0`` .. ``corner_3`` of
            the left sole in CORNER_NAMES order).
        joints: (P,) index k (0..11, joint q_{k+1}) of the joint frame carrying each point.
        local: (P, 4) homogeneous coordinates of each point in its joint frame [m].
        ancestors: (P, 12) 1 where joint k (q_{k+1}) moves the point, else 0.
    """

    names: tuple[str, ...]
    joints: np.ndarray
    local: np.ndarray
    ancestors: np.ndarray


def point_set(robot: RobotModel) -> PointSet:
    """Build the tracked points and left-sole corners of ``robot`` as a :class:`PointSet`."""
    model = robot.model
    frames = [model.frames[robot.frame_ids[name]] for name in TRACKED_POINTS]
    sole = model.frames[robot.frame_ids["l_sole"]]
    names = list(TRACKED_POINTS) + [f"corner_{k}" for k in range(len(robot.sole_corners))]
    parents = [frame.parentJoint for frame in frames] + [sole.parentJoint] * len(
        robot.sole_corners)
    local = [frame.placement.translation for frame in frames]
    local += [sole.placement.rotation @ corner + sole.placement.translation
              for corner in robot.sole_corners]
    ancestors = np.zeros((len(names), 12))
    for row, joint_id in enumerate(parents):
        for support in model.supports[joint_id]:
            index = model.joints[support].idx_v - 6
            if 0 <= index < 12:
                ancestors[row, index] = 1.0
    return PointSet(names=tuple(names),
                    joints=np.array([model.joints[j].idx_v - 6 for j in parents]),
                    local=np.column_stack([np.array(local), np.ones(len(local))]),
                    ancestors=ancestors)


class ChainKinematics:
    """Forward kinematics of the 12 joint frames for a whole grid at once.

    The model is a serial chain: the free-flyer stance foot (held at the identity) followed
    by 12 revolute joints about their local z axes, so the world placement of joint k is
    T_k = T_(k-1) P_k Rz(q_k) with P_k the constant joint placement. One batched product per
    joint replaces per-sample ``pin.forwardKinematics`` calls and placement reads (which
    cost several times the product in Python); the result equals Pinocchio's to round-off.

    Args:
        robot: the biped (the chain structure is checked).
        count: number of samples N.

    Raises:
        ValueError: when the model is not a free-flyer followed by a serial RZ chain.
    """

    def __init__(self, robot: RobotModel, count: int) -> None:
        model = robot.model
        kinds = [model.joints[j].shortname() for j in range(model.njoints)]
        if kinds[1:] != ["JointModelFreeFlyer"] + ["JointModelRZ"] * 12 or any(
                model.parents[j] != j - 1 for j in range(2, model.njoints)):
            raise ValueError(f"expected a free flyer and 12 serial RZ joints, got {kinds=}")
        self._base = model.jointPlacements[1].homogeneous[:3].copy()
        self._placements = np.array([model.jointPlacements[j].homogeneous
                                     for j in range(2, 14)])
        self._rotations = np.zeros((count, 12, 4, 4))
        self._rotations[:, :, 2, 2] = 1.0
        self._rotations[:, :, 3, 3] = 1.0
        self._steps = np.empty((count, 12, 4, 4))

    def placements(self, q: np.ndarray) -> np.ndarray:
        """Return [R | t] (N, 12, 3, 4) of the joint frames 1..12 in the world frame.

        The chain runs over joints, each step one batched product over the samples, in a
        joint-major buffer (12, N, 3, 4); the result is its (N, 12, 3, 4) view.

        Args:
            q: joint positions (N, 12) [rad].
        """
        rotations = self._rotations
        if q.shape != rotations.shape[:2]:
            raise ValueError(f"{q.shape=} but the kinematics is for {rotations.shape[:2]}")
        cosine, sine = np.cos(q), np.sin(q)
        rotations[:, :, 0, 0] = cosine
        rotations[:, :, 1, 1] = cosine
        rotations[:, :, 1, 0] = sine
        np.negative(sine, out=rotations[:, :, 0, 1])
        np.matmul(self._placements, rotations, out=self._steps)
        steps = self._steps.transpose(1, 0, 2, 3)
        chain = np.empty((12, q.shape[0], 3, 4))
        np.matmul(self._base, steps[0], out=chain[0])
        for k in range(1, 12):
            np.matmul(chain[k - 1], steps[k], out=chain[k])
        return chain.transpose(1, 0, 2, 3)


class GridEvaluator:
    """Evaluates half steps on one time grid (basis matrices precomputed).

    The returned :class:`GridEvaluation` owns its arrays (a later call never overwrites
    them); the per-sample Pinocchio inputs are preallocated scratch buffers. A half step of
    another duration (Ts as an optimisation variable) stretches the grid with it: the
    normalised times t / Ts stay fixed and the basis is rebuilt for the new Ts.

    Args:
        robot: the biped.
        duration: Ts [s].
        times: grid times (N,) in [0, Ts].
    """

    def __init__(self, robot: RobotModel, duration: float, times: np.ndarray) -> None:
        self.robot = robot
        times = np.asarray(times, dtype=float)
        self.normalised_times = times / float(duration)
        self._set_duration(float(duration), times)
        self.points = point_set(robot)
        count = self.times.size
        self.kinematics = ChainKinematics(robot, count)
        # one-thread pool: the batched RNEA (one C++ call for the grid, no per-sample binding)
        self._pool = pin.ModelPool(robot.model, 1)
        self._configuration = np.tile(robot.pin_configuration(np.zeros(12)), (count, 1))
        self._velocity = np.zeros((count, 18))
        self._acceleration = np.zeros((count, 18))

    def _set_duration(self, duration: float, times: np.ndarray | None = None) -> None:
        """Stretch the grid to ``duration`` [s] (new arrays: earlier evaluations keep theirs)."""
        self.duration = duration
        self.times = self.normalised_times * duration if times is None else times
        self.basis: SplineBasis = spline_basis(duration, self.times)
        self.weights = trapezoid_weights(self.times)
        self.stacked_basis = np.vstack([self.basis.position, self.basis.velocity,
                                        self.basis.acceleration])

    def evaluate(self, half_step: HalfStep) -> GridEvaluation:
        """Sample the half step on the grid (batched RNEA, batched kinematics)."""
        if half_step.duration != self.duration:
            self._set_duration(float(half_step.duration))
        count = self.times.size
        samples = self.stacked_basis @ half_step.knots
        q, dq, ddq = samples[:count], samples[count:2 * count], samples[2 * count:]
        configuration, velocity, acceleration = (self._configuration, self._velocity,
                                                 self._acceleration)
        configuration[:, 7:] = q
        velocity[:, 6:] = dq
        acceleration[:, 6:] = ddq
        generalized = np.empty((count, 18))  # transposed: the (18, N) column-major batch
        pin.rneaInParallel(1, self._pool, configuration.T, velocity.T, acceleration.T,
                           generalized.T)
        placements = self.kinematics.placements(q)
        points = np.einsum("npij,pj->npi", placements[:, self.points.joints],
                           self.points.local)
        torque = generalized[:, 6:].copy()
        # R_REP_FROM_PAPER is a signed permutation: the wrench in r_sole axes, exactly
        wrench = generalized[:, _WRENCH_FROM_PAPER]
        wrench *= _WRENCH_SIGNS
        tracked = len(TRACKED_POINTS)
        return GridEvaluation(times=self.times, q=q, dq=dq, ddq=ddq, torque=torque,
                              wrench=wrench, swing_corners=points[:, tracked:],
                              points={name: points[:, k]
                                      for k, name in enumerate(TRACKED_POINTS)},
                              half_step=half_step, joint_placements=placements,
                              all_points=points, weights=self.weights)
