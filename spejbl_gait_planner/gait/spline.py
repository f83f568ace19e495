"""Three-segment C2 cubic splines of the joints (paper section 4.1, eq. 26).

Each joint follows a clamped cubic spline through four knots at t = 0, T/3, 2T/3, T with
prescribed end velocities. Position, velocity and acceleration are linear in the six knot
values (q0, q1, q2, q3, v0, v3), so for a fixed time grid they are ``basis @ knots``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

SEGMENTS = 3


@dataclass(frozen=True)
class SplineBasis:
    """Linear maps from knot values to samples on a time grid.

    Attributes:
        times: sample times (N,) [s] in [0, duration].
        position, velocity, acceleration: (N, 6) matrices; row k maps the knot vector
            (q0, q1, q2, q3, v0, v3) to q(t_k) [rad], q_dot(t_k) [rad/s], q_ddot(t_k)
            [rad/s^2].
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def interior_velocities_map(duration: float) -> np.ndarray:
    """Matrix (2, 6) giving the velocities at the interior knots (C2 continuity)."""
    h = duration / SEGMENTS
    # 4 v1 + v2 = 3 (q2 - q0) / h - v0 ;  v1 + 4 v2 = 3 (q3 - q1) / h - v3
    rhs = np.array([[-3 / h, 0.0, 3 / h, 0.0, -1.0, 0.0],
                    [0.0, -3 / h, 0.0, 3 / h, 0.0, -1.0]])
    return np.linalg.solve(np.array([[4.0, 1.0], [1.0, 4.0]]), rhs)


def spline_basis(duration: float, times: np.ndarray) -> SplineBasis:
    """Basis matrices of the clamped 3-segment spline of ``duration`` [s] at ``times``."""
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"spline duration must be finite and > 0, got {duration!r}")
    times = np.asarray(times, dtype=float)
    h = duration / SEGMENTS
    interior = interior_velocities_map(duration)
    # knot positions and velocities as linear maps of the 6 knot values
    knot_q = np.eye(6)[:4]
    knot_v = np.vstack([np.eye(6)[4], interior[0], interior[1], np.eye(6)[5]])
    segment = np.minimum((times / h).astype(int), SEGMENTS - 1)
    segment = np.maximum(segment, 0)
    s = (times - segment * h) / h  # local coordinate in [0, 1]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, \
        s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, \
        3 * s**2 - 2 * s
    a00, a10, a01, a11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    q_start, q_end = knot_q[segment], knot_q[segment + 1]
    v_start, v_end = knot_v[segment], knot_v[segment + 1]
    col = (slice(None), None)
    position = h00[col] * q_start + h10[col] * h * v_start + h01[col] * q_end \
        + h11[col] * h * v_end
    velocity = (d00[col] * q_start + d01[col] * q_end) / h + d10[col] * v_start \
        + d11[col] * v_end
    acceleration = (a00[col] * q_start + a01[col] * q_end) / h**2 \
        + (a10[col] * v_start + a11[col] * v_end) / h
    return SplineBasis(times=times, position=position, velocity=velocity,
                       acceleration=acceleration)


@lru_cache(maxsize=32)
def _end_rows(duration: float) -> np.ndarray:
    rows = spline_basis(duration, np.array([0.0, duration])).acceleration
    rows.setflags(write=False)
    return rows


def end_acceleration_rows(duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows (6,) of q_ddot(0) and q_ddot(T) [rad/s^2 per knot unit] of ``spline_basis``.

    Read-only and cached per duration [s] (the transitions need them at every candidate).
    """
    rows = _end_rows(float(duration))
    return rows[0], rows[1]


def knot_matrix(q_start: np.ndarray, q_int1: np.ndarray, q_int2: np.ndarray,
                q_end: np.ndarray, dq_start: np.ndarray, dq_end: np.ndarray) -> np.ndarray:
    """Stack per-joint knot values into the (6, n_joints) matrix the basis multiplies."""
    return np.vstack([q_start, q_int1, q_int2, q_end, dq_start, dq_end])


#: Powers of the segment length h = T / 3 in each basis column at fixed normalised times
#: s = t / T: the knot positions (columns 0-3) enter q with h^0, q_dot with h^-1 and q_ddot
#: with h^-2; the end velocities (columns 4, 5) one power of h higher.
_DURATION_POWERS = {"position": np.array([0, 0, 0, 0, 1, 1]),
                    "velocity": np.array([-1, -1, -1, -1, 0, 0]),
                    "acceleration": np.array([-2, -2, -2, -2, -1, -1])}


def duration_derivative(basis: SplineBasis, duration: float) -> SplineBasis:
    """Return dB/dT of ``spline_basis(duration, times)`` with the times scaled with T.

    When the grid is t_k = s_k T for fixed s_k (as a grid built for Ts and stretched with
    it), every basis column is a power of h = T / 3 (``_DURATION_POWERS``), so
    dB/dT = B * power / T exactly. The ``times`` of the result are dt_k/dT = s_k.
    """
    return SplineBasis(
        times=basis.times / duration,
        position=basis.position * (_DURATION_POWERS["position"] / duration),
        velocity=basis.velocity * (_DURATION_POWERS["velocity"] / duration),
        acceleration=basis.acceleration * (_DURATION_POWERS["acceleration"] / duration))
