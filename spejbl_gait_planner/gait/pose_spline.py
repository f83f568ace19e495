"""A C2 pose spline of the pelvis between two boundary states (double-support phases).

Frames and units: poses are 4x4 transforms of the pelvis frame in the right sole frame
``r_sole`` (REP 103 axes) [m]; a twist is Pinocchio's LOCAL twist (v, w): v = R^T p_dot
[m/s], w the angular velocity in pelvis axes [rad/s], so R_dot = R [w]x; an acceleration is
the time derivative of that twist (Pinocchio's LOCAL spatial acceleration), whose linear part
is R^T p_ddot - w x v.

Curve: the position p(t) is a quintic per coordinate, the orientation is R(t) = R0 exp(phi(t))
with phi(t) (3,) a quintic per coordinate; each quintic matches position, first and second
derivative at both ends, so the pose is C2 in time (C-infinity inside). With J_r the right
Jacobian of SO(3), w = J_r(phi) phi_dot and w_dot = J_r(phi) phi_ddot + (d/dt J_r) phi_dot; at
t = 0, phi = 0 and J_r = I, and at the end these maps are inverted exactly, so both boundary
states (pose, twist, acceleration) are met to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

#: Below this rotation angle [rad] the SO(3) coefficients use their Taylor series.
SMALL_ANGLE = 1e-2


def _skew(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _coefficients(angle: float) -> tuple[float, float, float, float]:
    """Return a, b of J_r = I - a [phi]x + b [phi]x^2 and a'(theta)/theta, b'(theta)/theta."""
    t2 = angle * angle
    if angle < SMALL_ANGLE:
        return (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
                -1.0 / 12.0 + t2 / 180.0, -1.0 / 60.0 + t2 / 1260.0)
    c, s = math.cos(angle), math.sin(angle)
    a, b = (1.0 - c) / t2, (angle - s) / (t2 * angle)
    return a, b, (angle * s - 2.0 * (1.0 - c)) / (t2 * t2), \
        ((1.0 - c) * angle - 3.0 * (angle - s)) / (t2 * t2 * angle)


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian (3, 3) of exp on SO(3): exp(phi + d) ~ exp(phi) exp(J_r(phi) d)."""
    phi = np.asarray(phi, dtype=float)
    a, b, _, _ = _coefficients(float(np.linalg.norm(phi)))
    skew = _skew(phi)
    return np.eye(3) - a * skew + b * skew @ skew


def right_jacobian_rate(phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """Time derivative (3, 3) of J_r(phi(t)) for phi_dot = d phi / dt [rad/s]."""
    phi, phi_dot = np.asarray(phi, dtype=float), np.asarray(phi_dot, dtype=float)
    a, b, da, db = _coefficients(float(np.linalg.norm(phi)))
    rate = float(phi @ phi_dot)  # theta * theta_dot
    skew, skew_dot = _skew(phi), _skew(phi_dot)
    return (-da * rate * skew - a * skew_dot + db * rate * skew @ skew
            + b * (skew_dot @ skew + skew @ skew_dot))


def _quintic(duration: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Coefficients (6, k) in s = t / T of quintics with (x, x', x'') [t-derivatives] at ends."""
    (x0, v0, a0), (x1, v1, a1) = (np.asarray(start, float), np.asarray(end, float))
    d = duration
    v0, a0, v1, a1 = v0 * d, a0 * d * d, v1 * d, a1 * d * d  # derivatives in s
    c3 = 10.0 * (x1 - x0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15.0 * (x1 - x0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1
    c5 = 6.0 * (x1 - x0) - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1
    return np.array([x0, v0, 0.5 * a0, c3, c4, c5])


def _evaluate(coefficients: np.ndarray, duration: float, times: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second t-derivative (N, k) of the quintics at ``times``."""
    s = np.asarray(times, dtype=float)[:, None] / duration
    c = coefficients
    value = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
    first = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
    second = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
    return value, first / duration, second / duration ** 2


@dataclass(frozen=True)
class PelvisState:
    """Pose (4, 4), LOCAL twist (6,) and its time derivative (6,) of the pelvis (module doc)."""

    pose: np.ndarray
    twist: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        """Check shapes and finiteness (ValueError naming the field)."""
        for name, shape in (("pose", (4, 4)), ("twist", (6,)), ("acceleration", (6,))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(f"pelvis state {name} must be finite {shape}, got "
                                 f"{value.shape=}")
            object.__setattr__(self, name, value.copy())
        rotation = self.pose[:3, :3]
        if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-9 or np.linalg.det(
                rotation) <= 0.0:
            raise ValueError("pelvis state pose must hold a rotation matrix")

    @classmethod
    def at_rest(cls, pose: np.ndarray) -> "PelvisState":
        """Return the state of a pelvis standing still at ``pose``."""
        return cls(pose=np.asarray(pose, dtype=float), twist=np.zeros(6),
                   acceleration=np.zeros(6))

    @property
    def is_at_rest(self) -> bool:
        """Return whether the twist and the acceleration are exactly zero."""
        return not (np.any(self.twist) or np.any(self.acceleration))


@dataclass(frozen=True)
class PoseSamples:
    """Pelvis samples: poses (N, 4, 4), LOCAL twists (N, 6), accelerations (N, 6)."""

    poses: np.ndarray
    twists: np.ndarray
    accelerations: np.ndarray


class PelvisSpline:
    """The C2 pelvis motion of ``duration`` [s] from ``start`` to ``end`` (module docstring)."""

    def __init__(self, duration: float, start: PelvisState, end: PelvisState) -> None:
        """Fit both quintics; raise ValueError for a bad duration or a half-turn rotation."""
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not (
                math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"spline duration must be a finite number > 0 [s], got "
                             f"{duration!r}")
        self.duration, self.start, self.end = float(duration), start, end
        r0, r1 = start.pose[:3, :3], end.pose[:3, :3]
        p_dot0 = r0 @ start.twist[:3]
        p_ddot0 = r0 @ (start.acceleration[:3] + np.cross(start.twist[3:], start.twist[:3]))
        p_dot1 = r1 @ end.twist[:3]
        p_ddot1 = r1 @ (end.acceleration[:3] + np.cross(end.twist[3:], end.twist[:3]))
        phi1 = np.array(pin.log3(r0.T @ r1))
        if np.linalg.norm(phi1) > 0.9 * math.pi:
            raise ValueError(f"the pelvis turns by {np.linalg.norm(phi1):.3f} rad, too close "
                             "to a half turn for one spline")
        inverse = np.linalg.inv(right_jacobian(phi1))
        phi_dot1 = inverse @ end.twist[3:]
        phi_ddot1 = inverse @ (end.acceleration[3:]
                               - right_jacobian_rate(phi1, phi_dot1) @ phi_dot1)
        self._position = _quintic(self.duration, (start.pose[:3, 3], p_dot0, p_ddot0),
                                  (end.pose[:3, 3], p_dot1, p_ddot1))
        self._rotation = _quintic(self.duration, (np.zeros(3), start.twist[3:],
                                                  start.acceleration[3:]),
                                  (phi1, phi_dot1, phi_ddot1))

    def evaluate(self, times: np.ndarray) -> PoseSamples:
        """Sample the pose, twist and acceleration at ``times`` (N,) in [0, duration] [s]."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if times.ndim != 1 or not np.all(np.isfinite(times)) or times.min() < -1e-12 or (
                times.max() > self.duration * (1.0 + 1e-12)):
            raise ValueError(f"times must be finite and lie in [0, {self.duration:g}] s")
        p, p_dot, p_ddot = _evaluate(self._position, self.duration, times)
        phi, phi_dot, phi_ddot = _evaluate(self._rotation, self.duration, times)
        count = times.size
        poses = np.tile(np.eye(4), (count, 1, 1))
        twists, accelerations = np.empty((count, 6)), np.empty((count, 6))
        r0 = self.start.pose[:3, :3]
        for i in range(count):
            rotation = r0 @ pin.exp3(phi[i])
            jacobian = right_jacobian(phi[i])
            omega = jacobian @ phi_dot[i]
            velocity = rotation.T @ p_dot[i]
            poses[i, :3, :3], poses[i, :3, 3] = rotation, p[i]
            twists[i] = np.concatenate([velocity, omega])
            accelerations[i, 3:] = (jacobian @ phi_ddot[i]
                                    + right_jacobian_rate(phi[i], phi_dot[i]) @ phi_dot[i])
            accelerations[i, :3] = rotation.T @ p_ddot[i] - np.cross(omega, velocity)
        return PoseSamples(poses=poses, twists=twists, accelerations=accelerations)


__all__ = ["PelvisSpline", "PelvisState", "PoseSamples", "right_jacobian",
           "right_jacobian_rate"]
