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


def _skew(vectors: np.ndarray) -> np.ndarray:
    """Return the skew matrices (..., 3, 3) of vectors (..., 3)."""
    x, y, z = np.moveaxis(np.asarray(vectors, dtype=float), -1, 0)
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                     np.stack([-y, x, zero], -1)], -2)


def _coefficients(angles: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return a, b of J_r = I - a [phi]x + b [phi]x^2 and a'(theta)/theta, b'(theta)/theta.

    Elementwise over ``angles`` [rad] (any shape); Taylor series below SMALL_ANGLE.
    """
    angle = np.asarray(angles, dtype=float)
    small = angle < SMALL_ANGLE
    t2 = angle * angle
    series = (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
              -1.0 / 12.0 + t2 / 180.0, -1.0 / 60.0 + t2 / 1260.0)
    safe = np.where(small, 1.0, angle)
    s2 = safe * safe
    c, s = np.cos(safe), np.sin(safe)
    exact = ((1.0 - c) / s2, (safe - s) / (s2 * safe),
             (safe * s - 2.0 * (1.0 - c)) / (s2 * s2),
             ((1.0 - c) * safe - 3.0 * (safe - s)) / (s2 * s2 * safe))
    return tuple(np.where(small, near, far) for near, far in zip(series, exact))


def _right_jacobians(phi: np.ndarray) -> np.ndarray:
    """Right Jacobians (N, 3, 3) of exp on SO(3) at rotation vectors phi (N, 3)."""
    a, b, _, _ = _coefficients(np.linalg.norm(phi, axis=-1))
    skew = _skew(phi)
    return np.eye(3) - a[:, None, None] * skew + b[:, None, None] * (skew @ skew)


def _right_jacobian_rates(phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """Time derivatives (N, 3, 3) of J_r(phi(t)) for phi, phi_dot (N, 3) [rad, rad/s]."""
    a, b, da, db = (v[:, None, None] for v in _coefficients(np.linalg.norm(phi, axis=-1)))
    rate = np.einsum("ij,ij->i", phi, phi_dot)[:, None, None]  # theta * theta_dot
    skew, skew_dot = _skew(phi), _skew(phi_dot)
    return (-da * rate * skew - a * skew_dot + db * rate * (skew @ skew)
            + b * (skew_dot @ skew + skew @ skew_dot))


def _exp3(phi: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) exp([phi]x) of rotation vectors phi (N, 3) (Rodrigues).

    sin(theta) / theta = 1 - theta^2 b and (1 - cos theta) / theta^2 = a, with the a, b of
    :func:`_coefficients` (so the small-angle series are shared).
    """
    a, b, _, _ = _coefficients(np.linalg.norm(phi, axis=-1))
    skew = _skew(phi)
    sinc = 1.0 - np.einsum("ij,ij->i", phi, phi) * b
    return np.eye(3) + sinc[:, None, None] * skew + a[:, None, None] * (skew @ skew)


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian (3, 3) of exp on SO(3): exp(phi + d) ~ exp(phi) exp(J_r(phi) d)."""
    return _right_jacobians(np.asarray(phi, dtype=float)[None])[0]


def right_jacobian_rate(phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """Time derivative (3, 3) of J_r(phi(t)) for phi_dot = d phi / dt [rad/s]."""
    return _right_jacobian_rates(np.asarray(phi, dtype=float)[None],
                                 np.asarray(phi_dot, dtype=float)[None])[0]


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
        rotations = self.start.pose[:3, :3] @ _exp3(phi)
        jacobians = _right_jacobians(phi)
        omega = np.einsum("nij,nj->ni", jacobians, phi_dot)
        velocity = np.einsum("nji,nj->ni", rotations, p_dot)  # R^T p_dot
        poses = np.tile(np.eye(4), (count, 1, 1))
        poses[:, :3, :3], poses[:, :3, 3] = rotations, p
        twists, accelerations = np.empty((count, 6)), np.empty((count, 6))
        twists[:, :3], twists[:, 3:] = velocity, omega
        accelerations[:, 3:] = (np.einsum("nij,nj->ni", jacobians, phi_ddot)
                                + np.einsum("nij,nj->ni",
                                            _right_jacobian_rates(phi, phi_dot), phi_dot))
        accelerations[:, :3] = (np.einsum("nji,nj->ni", rotations, p_ddot)
                                - np.cross(omega, velocity))
        return PoseSamples(poses=poses, twists=twists, accelerations=accelerations)


__all__ = ["PelvisSpline", "PelvisState", "PoseSamples", "right_jacobian",
           "right_jacobian_rate"]
