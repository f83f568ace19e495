"""Closed-chain double-support dynamics: joint torques and both feet's contact wrenches.

Model: the single-support model rooted at the right sole (free flyer at the world origin,
``r_sole`` frame, REP 103 axes, gravity -z) with the left sole fixed on the ground too. A
sample is (q, q_dot, q_ddot) of the 12 joints with both soles flat and fixed; the base (the
right foot) does not move. Newton-Euler (Pinocchio RNEA with the base at rest) gives the
generalised forces b (18,), which the two contact wrenches and the joint torques balance::

    b = J_r^T w_r + J_l^T w_l + [0_6; tau]

with J_r, J_l the LOCAL Jacobians of ``r_sole`` and ``l_sole``. A wrench w = (f, m) is the
force [N] and moment [N m] of the ground on the foot at the origin of its sole frame (toe tip,
middle of the width, on the sole plane) in the sole's axes. The first six rows give w_r from
w_l; the last twelve give tau from w_l: six unknowns are left, the load split.

Load split (the stated per-sample rule): minimise sum_i (tau_i / tau_max_i)^2 subject to each
foot's contact wrench cone, a QP in w_l (6 variables) solved by DAQP:

- the wrench is the sum of four corner forces of the sole shrunk by ``cop_margin`` on each
  side, each inside the friction pyramid |f_x|, |f_y| <= (mu / sqrt 2) f_z inscribed in the
  Coulomb cone (so every corner force obeys the exact cone); in closed form (Caron, Pham and
  Nakamura, ICRA 2015, rectangular support areas) this is 16 linear rows per foot:
  friction (4), CoP inside the shrunk sole (4) and yaw-moment friction (8);
- unilateral: f_z >= ``min_normal_force`` (0 by default, so a foot can unload to zero at
  lift-off); optionally f_z <= a per-sample limit (a ramp to 0 unloads a foot continuously);
- with ``limit_torques`` (default) |tau_i| <= tau_max_i as well.

A tiny penalty on both wrenches' squared norms (``load_split.REGULARISATION`` of the
Hessian's trace) keeps the QP strictly convex near a stretched leg without favouring either
foot. Fallback when the QP is infeasible: the split that minimises the largest scaled
violation (an elastic QP), flagged infeasible, with the tightest row and its amount in
``slack``; ``strict=True`` raises :class:`DoubleSupportError` naming the sample, its time
and the row instead. Module ``robot.load_split`` builds the N samples' QPs at once and
solves them. Every contact row is scaled so that its f_z coefficient is -1 for the wrench
reduced at the sole centre: its slack is the normal force [N] the foot could lose (at an
unchanged force and moment about the centre otherwise) before the row is violated; margins
divide it by the weight (0.1 = 10 % of the robot's weight); torque rows are divided by the
joint's limit.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.robot.kinematics import whole_body_configuration
from spejbl_gait_planner.robot.load_split import DAQP_OPTIMAL, solve_splits, split_problems
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel

#: Name of the phase in messages.
PHASE = "double support"
FEET = ("right", "left")
#: Largest accepted sole motion of a sample: velocity [m/s, rad/s] and acceleration.
CLOSURE_TOLERANCE = 1e-6
#: Largest accepted height [m] and tilt [rad] of the left sole.
FLAT_TOLERANCE = 1e-6


class DoubleSupportError(GaitPlannerError):
    """A double-support sample has no admissible load split.

    Attributes:
        sample: index of the sample; time: its time [s] (or None).
        constraint: the most violated row (e.g. ``left yaw friction``, ``r_knee torque``).
        amount: its violation, a fraction of the weight (contact rows) or of the joint's
            torque limit (torque rows).
    """

    def __init__(self, sample: int, time: float | None, constraint: str,
                 amount: float) -> None:
        self.sample, self.time, self.constraint, self.amount = sample, time, constraint, amount
        at = f" (t = {time:.6g} s)" if time is not None else ""
        unit = "of the torque limit" if constraint.endswith("torque") else "of the weight"
        super().__init__(f"{PHASE}: sample {sample}{at}: no load split satisfies the "
                         f"constraints; {constraint} violated by {amount:.3g} {unit}")


@dataclass(frozen=True)
class ContactRule:
    """Contact constraints of each foot (module docstring).

    Attributes:
        friction: Coulomb coefficient mu [1].
        cop_margin: the corner forces act on the sole shrunk by this on each side [m].
        min_normal_force: lower bound of each foot's normal force [N].
        limit_torques: the split must also keep |tau_i| <= tau_max_i (rows ``<joint>
            torque``, scaled by the limit).
    """

    friction: float
    cop_margin: float = 0.0
    min_normal_force: float = 0.0
    limit_torques: bool = True

    def __post_init__(self) -> None:
        """Check the numbers (ValueError naming the field)."""
        for name in ("friction", "cop_margin", "min_normal_force"):
            value = getattr(self, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            positive = name != "friction" or (number and value > 0.0)
            if not (number and math.isfinite(value) and value >= 0.0 and positive):
                raise ValueError(f"contact rule {name} must be a finite number "
                                 f"{'> 0' if name == 'friction' else '>= 0'}, got {value!r}")


def contact_rule(robot: RobotModel, constraints: ConstraintOptions,
                 friction: float | None = None) -> ContactRule:
    """Build the rule of a gait file: its CoP margin, the robot's mu (or ``friction``).

    The normal force may go to 0 (a foot unloads before lift-off), unlike the stance foot's
    ``min_normal_force`` in single support.
    """
    mu = robot.config.friction_coefficient if friction is None else friction
    return ContactRule(friction=float(mu), cop_margin=constraints.cop_margin)


def wrench_cone_rows(length: float, width: float, rule: ContactRule
                     ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Linear rows G w <= h of one foot's contact wrench cone, w at the sole-frame origin.

    Args:
        length, width: sole size [m] (the sole spans x in [-length, 0], |y| <= width / 2).
        rule: friction and margins.

    Returns:
        G (17, 6), h (17,) [N] and the row names; each row is scaled so that its f_z
        coefficient is -1 for the wrench reduced at the sole centre (the slack h - G w is a
        force).
    """
    half_x, half_y = 0.5 * length - rule.cop_margin, 0.5 * width - rule.cop_margin
    if half_x <= 0.0 or half_y <= 0.0:
        raise ValueError(f"cop_margin {rule.cop_margin!r} m leaves no sole of {length=}, "
                         f"{width=}")
    mu = rule.friction / math.sqrt(2.0)
    rows, names = [], []

    def add(name: str, fx: float, fy: float, fz: float, tx: float, ty: float,
            tz: float) -> None:
        rows.append(np.array([fx, fy, fz, tx, ty, tz]) / -fz)
        names.append(name)

    for sign in (1.0, -1.0):
        add("friction", sign, 0.0, -mu, 0.0, 0.0, 0.0)
        add("friction", 0.0, sign, -mu, 0.0, 0.0, 0.0)
        add("CoP", 0.0, 0.0, -half_y, sign, 0.0, 0.0)
        add("CoP", 0.0, 0.0, -half_x, 0.0, sign, 0.0)
    for s1 in (1.0, -1.0):
        for s2 in (1.0, -1.0):
            spin = -mu * (half_x + half_y)
            add("yaw friction", s1 * half_y, s2 * half_x, spin, -s1 * mu, -s2 * mu, -1.0)
            add("yaw friction", s1 * half_y, s2 * half_x, spin, s1 * mu, s2 * mu, 1.0)
    add("unilateral", 0.0, 0.0, -1.0, 0.0, 0.0, 0.0)
    centre_rows = np.array(rows)
    # wrench at the sole centre (-length / 2, 0, 0) from the one at the origin
    to_centre = np.eye(6)
    to_centre[4, 2] = -0.5 * length  # m_y - (length / 2) f_z
    to_centre[5, 1] = 0.5 * length   # m_z + (length / 2) f_y
    bounds = np.zeros(len(rows))
    bounds[-1] = -rule.min_normal_force
    return centre_rows @ to_centre, bounds, names


@dataclass(frozen=True)
class DoubleSupportDynamics:
    """Torques and contact wrenches of double-support samples.

    Attributes:
        torque: (N, 12) joint torques [N m].
        right_wrench, left_wrench: (N, 6) ground on each foot at its sole origin, in its sole
            axes: force [N] then moment [N m].
        feasible: (N,) the split satisfies every row.
        slack: (N, R) scaled slack of every row (fraction of the weight for contact rows,
            of the joint's torque limit for torque rows; inf for an absent bound; < 0:
            violated).
        row_names: (R,) ``<foot> <constraint>`` or ``<joint> torque``.
    """

    torque: np.ndarray
    right_wrench: np.ndarray
    left_wrench: np.ndarray
    feasible: np.ndarray
    slack: np.ndarray
    row_names: tuple[str, ...]

    @property
    def margin(self) -> np.ndarray:
        """Return the (N,) smallest slack of each sample."""
        return self.slack.min(axis=1)

    @property
    def limiting(self) -> tuple[str, ...]:
        """Return the (N,) name of the row with the smallest slack of each sample."""
        return tuple(self.row_names[i] for i in np.argmin(self.slack, axis=1))

    def margins(self) -> dict[str, float]:
        """Return the smallest slack over the samples per family (``right CoP``, ``torque``)."""
        families: dict[str, float] = {}
        for name, column in zip(self.row_names, self.slack.T):
            family = "torque" if name.endswith(" torque") else name
            families[family] = min(families.get(family, math.inf), float(column.min()))
        return families

    @property
    def normal_forces(self) -> np.ndarray:
        """Return the (N, 2) normal forces [N] of the right and the left foot."""
        return np.column_stack([self.right_wrench[:, 2], self.left_wrench[:, 2]])

    def center_of_pressure(self, foot: str) -> np.ndarray:
        """Return the (N, 2) CoP [m] of ``foot`` ('right' or 'left') in its sole frame."""
        wrench = {"right": self.right_wrench, "left": self.left_wrench}[foot]
        with np.errstate(divide="ignore", invalid="ignore"):
            return center_of_pressure(wrench[:, :3], wrench[:, 3:])


def _as_samples(name: str, values: Any) -> np.ndarray:
    array = np.array(values, dtype=float)
    array = array[None] if array.ndim == 1 else array
    if array.ndim != 2 or array.shape[1] != 12 or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (N, 12) joint values, got {array.shape=}")
    return array


def row_names(rule: ContactRule) -> tuple[str, ...]:
    """Names of the rows of :attr:`DoubleSupportDynamics.slack` for ``rule``."""
    _, _, names = wrench_cone_rows(1.0, 1.0, ContactRule(friction=1.0))
    torques = [f"{joint} torque" for joint in JOINT_NAMES for _ in (1, -1)]
    return tuple([f"{foot} {name}" for foot in FEET for name in names]
                 + [f"{foot} normal force limit" for foot in FEET]
                 + (torques if rule.limit_torques else []))


def double_support_dynamics(robot: RobotModel, q: np.ndarray, dq: np.ndarray,
                            ddq: np.ndarray, rule: ContactRule,
                            times: np.ndarray | None = None,
                            normal_force_limits: np.ndarray | None = None,
                            strict: bool = False,
                            data: pin.Data | None = None) -> DoubleSupportDynamics:
    """Newton-Euler torques and the minimum-torque load split of each sample.

    Args:
        robot: the biped.
        q, dq, ddq: (N, 12) (or (12,)) joint positions [rad], velocities [rad/s] and
            accelerations [rad/s^2] with both soles flat and fixed.
        rule: the contact constraints.
        times: (N,) sample times [s], for messages only.
        normal_force_limits: (N, 2) upper bounds [N] of the right and left normal force
            (inf: none), e.g. a ramp to 0 at a foot's lift-off.
        strict: raise on the first infeasible sample instead of using the fallback.
        data: Pinocchio scratch data owned by the caller.

    Raises:
        ValueError: bad shapes, or a sample whose left sole is not flat on the ground or
            moves (names the sample and the residual).
        DoubleSupportError: with ``strict``, a sample without an admissible split.
    """
    q, dq, ddq = (_as_samples(n, v) for n, v in (("q", q), ("dq", dq), ("ddq", ddq)))
    count = q.shape[0]
    if dq.shape[0] != count or ddq.shape[0] != count:
        raise ValueError(f"q, dq, ddq must have as many samples: {q.shape=}, {dq.shape=}, "
                         f"{ddq.shape=}")
    limits = np.full((count, 2), np.inf) if normal_force_limits is None else np.array(
        normal_force_limits, dtype=float)
    if limits.shape != (count, 2) or np.isnan(limits).any():
        raise ValueError(f"normal_force_limits must be ({count}, 2) numbers [N], got "
                         f"{limits.shape=}")
    if times is not None and np.shape(times) != (count,):
        raise ValueError(f"times must be ({count},) [s], got {np.shape(times)}")
    c, d, a, b_j = _newton_euler_blocks(robot, q, dq, ddq,
                                        data if data is not None else robot.new_data())
    rows, bounds, _ = wrench_cone_rows(robot.config.foot_length, robot.config.foot_width,
                                       rule)
    names = row_names(rule)
    problems = split_problems(c, d, a, b_j, (rows, bounds), limits, robot.limits.torque,
                              robot.weight, rule.limit_torques)
    left, flags = solve_splits(problems)
    slack = problems.upper - np.einsum("nrj,nj->nr", problems.matrix, left)  # inf: no bound
    worst = np.argmin(slack, axis=1)
    feasible = np.isin(flags, DAQP_OPTIMAL) & (slack[np.arange(count), worst] >= -1e-9)
    if strict and not feasible.all():
        i = int(np.argmin(feasible))
        raise DoubleSupportError(i, None if times is None else float(times[i]),
                                 names[worst[i]], -float(slack[i, worst[i]]))
    return DoubleSupportDynamics(torque=b_j - np.einsum("nij,nj->ni", a, left),
                                 right_wrench=c + np.einsum("nij,nj->ni", d, left),
                                 left_wrench=left, feasible=feasible, slack=slack,
                                 row_names=names)


def _newton_euler_blocks(robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                         data: pin.Data) -> tuple[np.ndarray, ...]:
    """Return c (N, 6), D (N, 6, 6), A (N, 12, 6), b_j (N, 12) of the samples' balance.

    w_r = c + D w_l from the base rows and tau = b_j - A w_l from the joint rows of
    b = J_r^T w_r + J_l^T w_l + [0_6; tau] (module docstring); each sample's closure is
    checked first (ValueError naming the sample).
    """
    model, count = robot.model, q.shape[0]
    frames = robot.frame_ids["r_sole"], robot.frame_ids["l_sole"]
    right_j, left_j = np.empty((count, 6, 18)), np.empty((count, 6, 18))
    generalized, closure = np.empty((count, 18)), np.empty((count, 14))
    configuration = robot.pin_configuration(np.zeros(12))
    velocity, acceleration = np.zeros(18), np.zeros(18)
    for i in range(count):
        configuration[7:], velocity[6:], acceleration[6:] = q[i], dq[i], ddq[i]
        pin.forwardKinematics(model, data, configuration, velocity, acceleration)
        placement = pin.updateFramePlacement(model, data, frames[1])
        closure[i, 0], closure[i, 1] = placement.translation[2], placement.rotation[2, 2]
        closure[i, 2:8] = pin.getFrameVelocity(model, data, frames[1], pin.LOCAL).vector
        closure[i, 8:] = pin.getFrameAcceleration(model, data, frames[1], pin.LOCAL).vector
        pin.computeJointJacobians(model, data, configuration)
        right_j[i] = pin.getFrameJacobian(model, data, frames[0], pin.LOCAL)
        left_j[i] = pin.getFrameJacobian(model, data, frames[1], pin.LOCAL)
        generalized[i] = pin.rnea(model, data, configuration, velocity, acceleration)
    _check_closure(closure)
    base_inverse_t = np.linalg.inv(np.swapaxes(right_j[:, :, :6], 1, 2))
    c = np.einsum("nij,nj->ni", base_inverse_t, generalized[:, :6])
    d = -base_inverse_t @ np.swapaxes(left_j[:, :, :6], 1, 2)
    return c, d, np.swapaxes(left_j[:, :, 6:], 1, 2), generalized[:, 6:]


def _check_closure(closure: np.ndarray) -> None:
    """Raise ValueError unless every left sole lies flat on z = 0 and does not move.

    ``closure`` (N, 14): per sample the left sole's height [m], its z axis' vertical
    component, LOCAL velocity (6,) and acceleration (6,); the first bad sample is named.
    """
    height = np.abs(closure[:, 0])
    tilt = np.arccos(np.minimum(1.0, closure[:, 1]))
    residuals = (np.abs(closure[:, 2:8]).max(axis=1), np.abs(closure[:, 8:]).max(axis=1))
    flat = (height <= FLAT_TOLERANCE) & (tilt <= FLAT_TOLERANCE)
    still = (residuals[0] <= CLOSURE_TOLERANCE) & (residuals[1] <= CLOSURE_TOLERANCE)
    if (flat & still).all():
        return
    sample = int(np.argmin(flat & still))
    if not flat[sample]:
        raise ValueError(f"{PHASE}: sample {sample}: the left sole is not flat on the ground "
                         f"(height {height[sample]:.3e} m, tilt {tilt[sample]:.3e} rad)")
    for name, residual in zip(("velocity", "acceleration"), residuals):
        if not residual[sample] <= CLOSURE_TOLERANCE:
            raise ValueError(f"{PHASE}: sample {sample}: the left sole {name} is "
                             f"{residual[sample]:.3e} (SI), not 0: the chain is not closed")


def closure_jacobian(robot: RobotModel, q: np.ndarray, data: pin.Data | None = None
                     ) -> np.ndarray:
    """LOCAL Jacobian (12, 12) of the pelvis (rows 0-5) and left-sole (rows 6-11) twists.

    Rows: linear [m/s] then angular [rad/s] velocity of each frame in its own axes, per
    unit joint velocity, with the right sole fixed.
    """
    data = data if data is not None else robot.new_data()
    model = robot.model
    pin.computeJointJacobians(model, data, robot.pin_configuration(q))
    pin.updateFramePlacements(model, data)
    return np.vstack([pin.getFrameJacobian(model, data, robot.frame_ids[name], pin.LOCAL)[:, 6:]
                      for name in ("pelvis", "l_sole")])


def closed_chain_state(robot: RobotModel, pelvis: np.ndarray, left_sole: np.ndarray,
                       pelvis_twist: np.ndarray, pelvis_acceleration: np.ndarray,
                       data: pin.Data | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint state (q, q_dot, q_ddot) (12,) each of a pelvis motion with both soles fixed.

    Args:
        robot: the biped.
        pelvis: 4x4 pose of the pelvis frame in r_sole.
        left_sole: 4x4 pose of the (fixed) left sole in r_sole.
        pelvis_twist: (6,) LOCAL twist of the pelvis: R^T p_dot [m/s] then the angular
            velocity in pelvis axes [rad/s].
        pelvis_acceleration: (6,) time derivative of ``pelvis_twist`` (Pinocchio's LOCAL
            spatial acceleration).

    Raises:
        InverseKinematicsError: when a leg cannot reach.
    """
    data = data if data is not None else robot.new_data()
    q = whole_body_configuration(robot, pelvis, left_sole, data=data)
    dq, ddq = closed_chain_rates(robot, q[None], np.asarray(pelvis_twist, dtype=float)[None],
                                 np.asarray(pelvis_acceleration, dtype=float)[None], data)
    return q, dq[0], ddq[0]


def closed_chain_rates(robot: RobotModel, q: np.ndarray, pelvis_twists: np.ndarray,
                       pelvis_accelerations: np.ndarray, data: pin.Data | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocities and accelerations (N, 12) of N closed-chain samples.

    q_dot solves J q_dot = [twist; 0] and q_ddot solves J q_ddot = [acceleration; 0] - drift
    (J the :func:`closure_jacobian`, drift the frames' LOCAL accelerations at q_ddot = 0).

    Args:
        robot: the biped.
        q: (N, 12) joint positions [rad] with both soles on the ground.
        pelvis_twists: (N, 6) LOCAL pelvis twists (as in :func:`closed_chain_state`).
        pelvis_accelerations: (N, 6) their time derivatives.
        data: Pinocchio scratch data owned by the caller.
    """
    data = data if data is not None else robot.new_data()
    model, count = robot.model, q.shape[0]
    frames = robot.frame_ids["pelvis"], robot.frame_ids["l_sole"]
    configuration, velocity = robot.pin_configuration(np.zeros(12)), np.zeros(18)
    jacobians = np.empty((count, 12, 12))
    for i in range(count):  # closure_jacobian of every sample
        configuration[7:] = q[i]
        pin.computeJointJacobians(model, data, configuration)
        pin.updateFramePlacements(model, data)
        for row, frame in zip((0, 6), frames):
            jacobians[i, row:row + 6] = pin.getFrameJacobian(model, data, frame,
                                                             pin.LOCAL)[:, 6:]
    target = np.zeros((count, 12, 1))
    target[:, :6, 0] = pelvis_twists
    dq = np.linalg.solve(jacobians, target)[..., 0]
    zero = np.zeros(18)
    target = np.zeros((count, 12, 1))
    target[:, :6, 0] = pelvis_accelerations
    for i in range(count):
        configuration[7:], velocity[6:] = q[i], dq[i]
        pin.forwardKinematics(model, data, configuration, velocity, zero)
        for row, frame in zip((0, 6), frames):
            drift = pin.getFrameAcceleration(model, data, frame, pin.LOCAL).vector
            target[i, row:row + 6, 0] -= drift
    return dq, np.linalg.solve(jacobians, target)[..., 0]


__all__ = ["CLOSURE_TOLERANCE", "ContactRule", "DoubleSupportDynamics", "DoubleSupportError",
           "FEET", "PHASE", "closed_chain_rates", "closed_chain_state", "closure_jacobian",
           "contact_rule", "double_support_dynamics", "row_names", "wrench_cone_rows"]
