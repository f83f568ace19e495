"""The double-support phases of a walk from and to standing: weight shift, return, settle.

Frames: the right sole frame ``r_sole`` (REP 103, ground z = 0); SI units.

- **Weight shift** (initiation, :func:`weight_shift_phase`): from the standing pose at rest
  to the *shifted pose* at rest, where the centre of mass projects onto a target point of
  the right (stance) sole: by default half-way along it (``x = -foot_length / 2``) and
  :data:`COM_MARGIN` inside its inner (left) edge (``y = foot_width / 2 - COM_MARGIN``),
  so the stated CoM margin (its distance to the sole's edges) is 0.025 m. (The sole's
  centre line would need a roll of the stance ankle beyond SPEJBL's 0.5 rad: the feet are
  heavy, so the pelvis must move about twice as far as the CoM.) The shifted pose keeps
  the standing pelvis height, orientation and
  both soles; only the pelvis x, y move, found by Newton's method on the CoM with its exact
  closed-chain Jacobian (no joint angle is typed). The left foot is unloaded by a ramp
  (``NormalForceRamp('left', 'unload')``) and carries exactly 0 N at the end, so a
  single-support half step can start there from rest. Default duration
  :data:`WEIGHT_SHIFT_DURATION`.
- **Weight return** (:func:`weight_return_phase`): the reverse, loading the left foot from
  0 N; a walk that aborts its start (or a test) ends standing on both feet with it.
- **Settle** (termination, :func:`settle_phase`): from a post-impact state with both soles
  on the ground (pelvis moving) to the standing pose at rest; no cap.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import InverseKinematicsError
from spejbl_gait_planner.gait.double_support_phase import (DoubleSupportPhase, NormalForceRamp,
                                                           PhaseError)
from spejbl_gait_planner.gait.pose_spline import PelvisState
from spejbl_gait_planner.robot.double_support import closure_jacobian
from spejbl_gait_planner.robot.kinematics import frame_placements, whole_body_configuration
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel
from spejbl_gait_planner.robot.standing import center_of_mass, StandingPose

#: Phase names in walk files.
WEIGHT_SHIFT, WEIGHT_RETURN, SETTLE = "weight_shift", "weight_return", "settle"
#: Default durations [s] of the weight shift (and its return) and of the settle phase.
WEIGHT_SHIFT_DURATION, SETTLE_DURATION = 1.0, 0.8
#: Default distance [m] of the shifted CoM projection inside the right sole's inner edge.
COM_MARGIN = 0.025
#: Convergence of the CoM placement [m] and the Newton budget.
COM_TOLERANCE, COM_ITERATIONS = 1e-12, 30
#: Largest accepted mismatch [m, rad] between the landed left sole and the standing one.
PLACEMENT_TOLERANCE = 1e-9


def right_sole_margin(robot: RobotModel, point: np.ndarray) -> float:
    """Signed distance [m] of ``point`` (x, y) to the right sole's edges (> 0 inside)."""
    length, width = robot.config.foot_length, robot.config.foot_width
    x, y = float(point[0]), float(point[1])
    return min(x + length, -x, 0.5 * width - abs(y))


def _configuration(robot: RobotModel, phase: str, pelvis: np.ndarray,
                   left_sole: np.ndarray) -> np.ndarray:
    try:
        return whole_body_configuration(robot, pelvis, left_sole)
    except InverseKinematicsError as error:
        raise PhaseError(phase, "leg reach", str(error)) from None


def _check_range(robot: RobotModel, phase: str, q: np.ndarray) -> None:
    lower, upper = robot.limits.lower, robot.limits.upper
    for k in np.flatnonzero((q < lower) | (q > upper)):
        raise PhaseError(phase, f"joint range of {JOINT_NAMES[k]}",
                         f"{q[k]:.4f} rad outside [{lower[k]:g}, {upper[k]:g}] rad")


def default_com_target(robot: RobotModel) -> np.ndarray:
    """Return the default CoM target (x, y) [m] in r_sole (module docstring)."""
    config = robot.config
    return np.array([-0.5 * config.foot_length, 0.5 * config.foot_width - COM_MARGIN])


def com_pelvis_jacobian(robot: RobotModel, q: np.ndarray, rotation: np.ndarray,
                        data: pin.Data | None = None) -> np.ndarray:
    """Return d com / d p (3, 3): the CoM's motion per pelvis translation, both soles fixed.

    The joints move by J^-1 [R^T dp; 0] (:func:`closure_jacobian`), the CoM by the CoM
    Jacobian of the joints times that; both in r_sole axes [m / m].

    Args:
        robot: the biped.
        q: (12,) joint positions [rad] with both soles on the ground.
        rotation: (3, 3) the pelvis orientation in r_sole (kept fixed).
        data: Pinocchio scratch data owned by the caller.
    """
    data = data if data is not None else robot.new_data()
    com_jacobian = pin.jacobianCenterOfMass(robot.model, data, robot.pin_configuration(q))
    motion = np.linalg.solve(closure_jacobian(robot, q, data),
                             np.vstack([np.asarray(rotation).T, np.zeros((9, 3))]))
    return com_jacobian[:, 6:] @ motion


def shifted_pose(robot: RobotModel, standing: StandingPose,
                 com_target: tuple[float, float] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis pose (4, 4) and joints (12,) putting the CoM over the right sole (docstring).

    Args:
        robot: the biped.
        standing: the standing pose (soles, pelvis height and orientation kept).
        com_target: the CoM ground projection (x, y) [m] in r_sole; None:
            :func:`default_com_target`.

    Raises:
        PhaseError (phase ``weight_shift``): ``leg reach``, ``joint range of <joint>``,
            ``CoM margin`` (target outside the right sole), ``CoM placement`` (no
            convergence).
    """
    target = default_com_target(robot) if com_target is None else np.asarray(com_target,
                                                                             dtype=float)
    if target.shape != (2,) or not np.all(np.isfinite(target)):
        raise PhaseError(WEIGHT_SHIFT, "CoM target", f"must be two finite numbers [m], got "
                         f"{com_target!r}")
    margin = right_sole_margin(robot, target)
    if margin <= 0.0:
        raise PhaseError(WEIGHT_SHIFT, "CoM margin", f"the target {target.tolist()} m lies "
                         f"{-margin:.4f} m outside the right sole", amount=-margin)
    data = robot.new_data()
    pelvis = standing.pose.pelvis_pose()
    left_sole = standing.left_sole
    error = np.full(2, np.inf)
    for _ in range(COM_ITERATIONS):
        q = _configuration(robot, WEIGHT_SHIFT, pelvis, left_sole)
        error = center_of_mass(robot, q, data)[:2] - target
        if np.abs(error).max() <= COM_TOLERANCE:
            break
        slope = com_pelvis_jacobian(robot, q, pelvis[:3, :3], data)[:2, :2]
        pelvis = pelvis.copy()
        pelvis[:2, 3] -= np.linalg.solve(slope, error)
    else:
        raise PhaseError(WEIGHT_SHIFT, "CoM placement", f"the CoM misses its target by "
                         f"{np.abs(error).max():.3e} m after {COM_ITERATIONS} iterations")
    _check_range(robot, WEIGHT_SHIFT, q)
    return pelvis, q


def weight_shift_phase(robot: RobotModel, standing: StandingPose,
                       duration: float = WEIGHT_SHIFT_DURATION,
                       com_target: tuple[float, float] | None = None) -> DoubleSupportPhase:
    """Return the weight shift from standing at rest (module docstring)."""
    target, _ = shifted_pose(robot, standing, com_target)
    return DoubleSupportPhase(
        name=WEIGHT_SHIFT, duration=duration,
        start=PelvisState.at_rest(standing.pose.pelvis_pose()), end=PelvisState.at_rest(target),
        left_sole=standing.left_sole, ramp=NormalForceRamp("left", "unload"))


def weight_return_phase(robot: RobotModel, standing: StandingPose,
                        duration: float = WEIGHT_SHIFT_DURATION,
                        com_target: tuple[float, float] | None = None) -> DoubleSupportPhase:
    """Return the reverse of :func:`weight_shift_phase`: the left foot loaded from 0 N."""
    start, _ = shifted_pose(robot, standing, com_target)
    return DoubleSupportPhase(
        name=WEIGHT_RETURN, duration=duration, start=PelvisState.at_rest(start),
        end=PelvisState.at_rest(standing.pose.pelvis_pose()), left_sole=standing.left_sole,
        ramp=NormalForceRamp("left", "load"))


def pelvis_state(robot: RobotModel, q: np.ndarray, dq: np.ndarray,
                 acceleration: np.ndarray | None = None) -> PelvisState:
    """Pelvis pose and LOCAL twist of joint state (q, dq) with the right sole fixed.

    Args:
        robot: the biped.
        q: (12,) joint positions [rad], both soles on the ground.
        dq: (12,) joint velocities [rad/s] with both soles still.
        acceleration: the pelvis acceleration to start from (6,), default zero.
    """
    data = robot.new_data()
    pose = frame_placements(robot, q, ["pelvis"], data)["pelvis"]
    twist = closure_jacobian(robot, q, data)[:6] @ np.asarray(dq, dtype=float)
    return PelvisState(pose=pose, twist=twist,
                       acceleration=np.zeros(6) if acceleration is None else acceleration)


def settle_phase(robot: RobotModel, q: np.ndarray, dq: np.ndarray, standing: StandingPose,
                 duration: float = SETTLE_DURATION,
                 acceleration: np.ndarray | None = None) -> DoubleSupportPhase:
    """Return the settle from a post-impact state (q, dq) to the standing pose at rest.

    Args:
        q, dq: (12,) the state right after the impact, both soles on the ground and still.
        standing: the pose to settle in; its left sole must be where the left sole landed.
        duration: T [s].
        acceleration: the pelvis acceleration at the start (6,) [LOCAL], default zero (the
            torques may jump at an impact; the velocities do not).

    Raises:
        PhaseError (phase ``settle``): ``left sole placement`` when the landed sole is not
            the standing one; ``duration``.
    """
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    landed = frame_placements(robot, q, ["l_sole"])["l_sole"]
    mismatch = float(np.abs(landed - standing.left_sole).max())
    if not math.isfinite(mismatch) or mismatch > PLACEMENT_TOLERANCE:
        raise PhaseError(SETTLE, "left sole placement", f"the landed left sole differs from "
                         f"the standing one by {mismatch:.3e} (m, rad)", amount=mismatch)
    return DoubleSupportPhase(
        name=SETTLE, duration=duration, start=pelvis_state(robot, q, dq, acceleration),
        end=PelvisState.at_rest(standing.pose.pelvis_pose()), left_sole=standing.left_sole)


__all__ = ["COM_MARGIN", "COM_TOLERANCE", "SETTLE", "SETTLE_DURATION", "WEIGHT_RETURN",
           "WEIGHT_SHIFT", "WEIGHT_SHIFT_DURATION", "com_pelvis_jacobian", "default_com_target",
           "pelvis_state", "right_sole_margin", "settle_phase", "shifted_pose",
           "weight_return_phase", "weight_shift_phase"]
