"""Friction-cone rows shared by the stance-foot and the impact families (eqs. 21, 22)."""

from __future__ import annotations

import numpy as np

#: Smoothing of the tangential-force norm in the friction cones [N^2] / [N^2 s^2].
NORM_SMOOTHING = 1e-12


def tangential_norm(x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | float:
    """Return the smoothed tangential norm sqrt(x^2 + y^2 + NORM_SMOOTHING)."""
    return np.sqrt(x**2 + y**2 + NORM_SMOOTHING)


def cone_jacobian(force: np.ndarray, tangential: np.ndarray, d_x: np.ndarray,
                  d_y: np.ndarray, d_z: np.ndarray, friction: float, scale: float,
                  out: np.ndarray) -> np.ndarray:
    """Jacobian of the cone rows (mu f_z - sqrt(f_x^2 + f_y^2 + eps)) / scale.

    Args:
        force: (3, R) force (or impulse) components of each row [N] or [N s].
        tangential: (R,) smoothed tangential norms.
        d_x: (R, n) derivatives of the x components.
        d_y: (R, n) derivatives of the y components.
        d_z: (R, n) derivatives of the z (normal) components.
        friction: mu [1].
        scale: row scale [N] or [N s].
        out: (R, n) output.
    """
    np.multiply(d_z, friction, out=out)
    out -= (force[0] / tangential)[:, None] * d_x
    out -= (force[1] / tangential)[:, None] * d_y
    out *= 1.0 / scale
    return out
