"""A double-support phase: both soles flat and fixed, the pelvis on a C2 pose spline.

Frames: the right sole frame ``r_sole`` is the world (REP 103 axes, ground z = 0); the left
sole is fixed at ``left_sole`` (4x4, flat on the ground). The pelvis follows
:class:`~spejbl_gait_planner.gait.pose_spline.PelvisSpline` between two boundary states; at
every sample both legs come from the IK (``robot.batch_kinematics``, all samples at once;
both soles sit exactly where they are fixed), (q_dot, q_ddot) from
:func:`~spejbl_gait_planner.robot.double_support.closed_chain_rates`; torques and both feet's
wrenches from the minimum-torque load split of
:func:`~spejbl_gait_planner.robot.double_support.double_support_dynamics`.

Load transfer: a phase may cap one foot's normal force by a ramp (:class:`NormalForceRamp`).
``unload`` caps it by ``peak (1 - sigma(s))`` and ``load`` by ``peak sigma(s)``, with s = t / T
and sigma(s) = 10 s^3 - 15 s^4 + 6 s^5 the C2 smooth step, so an unloading foot carries exactly
0 at the phase end (lift-off) and a loading foot exactly 0 at its start; the cap is a
continuous function of time, and the split (a strictly convex QP) depends continuously on it,
so the normal force has no jump. ``peak`` defaults to the robot's weight (about twice what a
foot carries standing). Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import GaitPlannerError, InverseKinematicsError
from spejbl_gait_planner.gait.pose_spline import PelvisSpline, PelvisState
from spejbl_gait_planner.robot.double_support import (closed_chain_rates, ContactRule,
                                                      double_support_dynamics,
                                                      DoubleSupportDynamics, FEET)
from spejbl_gait_planner.robot.batch_kinematics import whole_body_configurations
from spejbl_gait_planner.robot.kinematics import whole_body_configuration
from spejbl_gait_planner.robot.model import RobotModel

#: Rate of the dense verification grid [Hz] (the judge of every plan: >= 1 kHz).
VERIFICATION_RATE = 1000.0
#: Largest accepted height [m] and tilt [rad] of the fixed left sole.
FLAT_TOLERANCE = 1e-9
RAMP_KINDS = ("unload", "load")


class PhaseError(GaitPlannerError, ValueError):
    """A phase cannot be built or violates a constraint; names the phase, constraint, time.

    Attributes:
        phase: the phase name; constraint: what fails; time: when [s] (or None);
        amount: by how much (units in the message), or None.
    """

    def __init__(self, phase: str, constraint: str, reason: str, time: float | None = None,
                 amount: float | None = None) -> None:
        self.phase, self.constraint, self.time, self.amount = phase, constraint, time, amount
        at = f" at t = {time:.4f} s" if time is not None else ""
        super().__init__(f"phase {phase!r}: {constraint}{at}: {reason}")


def smooth_step(s: np.ndarray) -> np.ndarray:
    """Return the C2 smooth step 10 s^3 - 15 s^4 + 6 s^5 of s clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class NormalForceRamp:
    """A cap on one foot's normal force over the phase (module docstring).

    Attributes:
        foot: ``right`` or ``left``.
        kind: ``unload`` (the cap reaches 0 at the end) or ``load`` (it starts at 0).
        peak: the cap at the other end [N]; None: the robot's weight.
    """

    foot: str
    kind: str = "unload"
    peak: float | None = None

    def __post_init__(self) -> None:
        """Check the fields (ValueError naming the field and value)."""
        if self.foot not in FEET:
            raise ValueError(f"ramp foot must be one of {FEET}, got {self.foot!r}")
        if self.kind not in RAMP_KINDS:
            raise ValueError(f"ramp kind must be one of {RAMP_KINDS}, got {self.kind!r}")
        if self.peak is not None and not (isinstance(self.peak, (int, float))
                                          and math.isfinite(self.peak) and self.peak > 0.0):
            raise ValueError(f"ramp peak must be a finite number > 0 [N], got {self.peak!r}")

    def limits(self, robot: RobotModel, times: np.ndarray, duration: float) -> np.ndarray:
        """Return the (N, 2) normal-force caps [N] (right, left) at ``times`` [s]."""
        peak = robot.weight if self.peak is None else float(self.peak)
        sigma = smooth_step(np.asarray(times, dtype=float) / duration)
        cap = peak * (1.0 - sigma if self.kind == "unload" else sigma)
        limits = np.full((cap.size, 2), np.inf)
        limits[:, FEET.index(self.foot)] = cap
        return limits


@dataclass(frozen=True)
class DoubleSupportPhase:
    """What defines a double-support phase (module docstring).

    Attributes:
        name: the phase name (walk files, messages), e.g. ``weight_shift``.
        duration: T [s].
        start, end: the pelvis boundary states.
        left_sole: (4, 4) pose of the fixed left sole in r_sole.
        ramp: optional normal-force cap of one foot.
    """

    name: str
    duration: float
    start: PelvisState
    end: PelvisState
    left_sole: np.ndarray
    ramp: NormalForceRamp | None = None

    def __post_init__(self) -> None:
        """Check the duration and that the left sole lies flat on the ground (PhaseError)."""
        if isinstance(self.duration, bool) or not isinstance(self.duration, (int, float)) or \
                not (math.isfinite(self.duration) and self.duration > 0.0):
            raise PhaseError(self.name, "duration", "must be a finite number > 0 s "
                             f"(got {self.duration!r})")
        sole = np.asarray(self.left_sole, dtype=float)
        if sole.shape != (4, 4) or not np.all(np.isfinite(sole)):
            raise PhaseError(self.name, "left sole", f"must be a finite 4x4 pose, got "
                             f"{sole.shape}")
        tilt = math.acos(min(1.0, float(sole[2, 2])))
        if abs(sole[2, 3]) > FLAT_TOLERANCE or tilt > FLAT_TOLERANCE:
            raise PhaseError(self.name, "left sole", f"must lie flat on the ground (height "
                             f"{sole[2, 3]:.3e} m, tilt {tilt:.3e} rad)")
        object.__setattr__(self, "left_sole", sole.copy())

    def spline(self) -> PelvisSpline:
        """Return the pelvis spline of the phase."""
        return PelvisSpline(self.duration, self.start, self.end)


@dataclass(frozen=True)
class DoubleSupportSamples:
    """A phase sampled at N times.

    Attributes:
        phase: the phase sampled.
        times: (N,) [s] from the phase start.
        pelvis: (N, 4, 4) pelvis poses in r_sole (the spline's).
        q, dq, ddq: (N, 12) joint positions [rad], velocities [rad/s], accelerations.
        dynamics: torques and both wrenches (with the row slacks).
        normal_force_limits: (N, 2) caps [N] (inf: none) of the right and left foot.
        rule: the contact rule the split obeyed.
    """

    phase: DoubleSupportPhase
    times: np.ndarray
    pelvis: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    dynamics: DoubleSupportDynamics
    normal_force_limits: np.ndarray
    rule: ContactRule

    @property
    def torque(self) -> np.ndarray:
        """Return the (N, 12) joint torques [N m]."""
        return self.dynamics.torque


def phase_times(duration: float, rate: float = VERIFICATION_RATE) -> np.ndarray:
    """Return 0, 1/rate, ... and the end ``duration`` [s] (the end once)."""
    count = int(math.floor(duration * rate + 1e-9))
    times = np.arange(count + 1) / rate
    if duration - times[-1] < 1e-9:
        times[-1] = duration
    else:
        times = np.append(times, duration)
    return times


def sample_double_support(robot: RobotModel, phase: DoubleSupportPhase, rule: ContactRule,
                          times: np.ndarray | None = None,
                          data: pin.Data | None = None) -> DoubleSupportSamples:
    """Sample ``phase`` (default: the 1 kHz grid with both ends): IK, joint states, dynamics.

    Raises:
        PhaseError: a leg cannot reach the pelvis pose of a sample (constraint ``leg reach``,
            with the time).
    """
    times = phase_times(phase.duration) if times is None else np.asarray(times, dtype=float)
    data = data if data is not None else robot.new_data()
    pelvis = phase.spline().evaluate(times)
    count = times.size
    q, solved = whole_body_configurations(robot, pelvis.poses, phase.left_sole, data)
    for i in np.flatnonzero(~solved):  # the scalar IK solves them or names the failure
        try:
            q[i] = whole_body_configuration(robot, pelvis.poses[i], phase.left_sole, data=data)
        except InverseKinematicsError as error:
            raise PhaseError(phase.name, "leg reach", str(error), float(times[i])) from None
    dq, ddq = closed_chain_rates(robot, q, pelvis.twists, pelvis.accelerations, data)
    limits = (np.full((count, 2), np.inf) if phase.ramp is None
              else phase.ramp.limits(robot, times, phase.duration))
    dynamics = double_support_dynamics(robot, q, dq, ddq, rule, times=times,
                                       normal_force_limits=limits, data=data)
    return DoubleSupportSamples(phase=phase, times=times, pelvis=pelvis.poses, q=q, dq=dq,
                                ddq=ddq, dynamics=dynamics, normal_force_limits=limits,
                                rule=rule)


__all__ = ["DoubleSupportPhase", "DoubleSupportSamples", "NormalForceRamp", "PhaseError",
           "RAMP_KINDS", "VERIFICATION_RATE", "phase_times", "sample_double_support",
           "smooth_step"]
