"""The minimum-torque load split of N double-support samples: N small QPs, built at once.

The rule (cost, rows, scaling, regularisation, elastic fallback) is stated in module
``robot.double_support``; this module assembles the N samples' QPs with numpy over the
sample axis and solves each with DAQP. The variable of a QP is the left foot's wrench
w_l (6,) [N, N m] at the left sole origin in its axes; per sample the two Newton-Euler
blocks are w_r = c + D w_l (the base rows) and tau = b_j - A w_l (the joint rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

#: Identity added to the QP's Hessian, relative to its trace.
REGULARISATION = 1e-10
#: Weight of the elastic variable (largest scaled violation) against the torque cost.
ELASTIC_WEIGHT = 1e6
#: DAQP's exit flags of an optimal solution.
DAQP_OPTIMAL = (1, 2)
_INFINITY = 1e30


@dataclass(frozen=True)
class SplitProblems:
    """N QPs: minimise 1/2 x^T H x + g^T x subject to M x <= u (rows with u = inf absent).

    Attributes:
        hessian: (N, 6, 6); gradient: (N, 6); matrix: (N, R, 6); upper: (N, R) (inf: no
            bound). Rows are scaled (``robot.double_support`` module docstring), so the
            slack u - M x is a fraction of the weight (contact rows) or of the torque limit.
    """

    hessian: np.ndarray
    gradient: np.ndarray
    matrix: np.ndarray
    upper: np.ndarray


def split_problems(c: np.ndarray, d: np.ndarray, a: np.ndarray, b_j: np.ndarray,
                   cone: tuple[np.ndarray, np.ndarray], normal_force_limits: np.ndarray,
                   torque_limit: np.ndarray, weight: float,
                   limit_torques: bool) -> SplitProblems:
    """Assemble the N load-split QPs (module docstring).

    Args:
        c: (N, 6) [N, N m], the right wrench at w_l = 0.
        d: (N, 6, 6), its change per w_l (w_r = c + d w_l).
        a: (N, 12, 6), the joint torques' change per w_l (tau = b_j - a w_l).
        b_j: (N, 12) [N m], the joint torques at w_l = 0.
        cone: one foot's contact rows G (17, 6) and bounds h (17,) [N], G w <= h.
        normal_force_limits: (N, 2) caps [N] of the right and left normal force (inf: none).
        torque_limit: (12,) [N m].
        weight: the robot's weight [N] (contact rows are divided by it).
        limit_torques: add the rows |tau_i| <= tau_max_i.
    """
    rows, bounds = cone
    count = c.shape[0]
    weights = 1.0 / torque_limit ** 2
    a_t = np.swapaxes(a, 1, 2)
    hessian = a_t @ (weights[:, None] * a)
    gradient = -np.einsum("nij,nj->ni", a_t, weights * b_j)
    # + eps (|w_l|^2 + |w_r|^2): strictly convex, and symmetric in the two feet
    epsilon = REGULARISATION * np.trace(hessian, axis1=1, axis2=2)
    d_t = np.swapaxes(d, 1, 2)
    hessian = hessian + epsilon[:, None, None] * (np.eye(6) + d_t @ d)
    gradient = gradient + epsilon[:, None] * np.einsum("nij,nj->ni", d_t, c)
    limit_row = np.zeros((count, 1, 6))
    limit_row[:, 0, 2] = 1.0
    blocks = [rows @ d / weight, np.broadcast_to(rows / weight, (count, *rows.shape)),
              d[:, 2:3, :] / weight, limit_row / weight]
    upper = [(bounds - c @ rows.T) / weight,
             np.broadcast_to(bounds / weight, (count, bounds.size)),
             (normal_force_limits[:, :1] - c[:, 2:3]) / weight,
             normal_force_limits[:, 1:] / weight]
    if limit_torques:  # -tau_max <= b_j - a x <= tau_max, per unit of the limit
        signs = np.tile([1.0, -1.0], 12)
        joint_rows = np.repeat(a / torque_limit[:, None], 2, axis=1)
        blocks.append(-signs[:, None] * joint_rows)
        upper.append(1.0 - signs * np.repeat(b_j / torque_limit, 2, axis=1))
    return SplitProblems(hessian=hessian, gradient=gradient,
                         matrix=np.concatenate(blocks, axis=1),
                         upper=np.concatenate(upper, axis=1))


def solve_split(hessian: np.ndarray, gradient: np.ndarray, matrix: np.ndarray,
                upper: np.ndarray) -> tuple[np.ndarray, int]:
    """Solve one split QP, its rows' bounds all finite; when infeasible, the elastic QP.

    Returns:
        w_l (6,) and DAQP's exit flag (``DAQP_OPTIMAL``), or -1 for the elastic fallback
        (the split that minimises the largest scaled violation).
    """
    lower = np.full(upper.size, -_INFINITY)
    sense = np.zeros(upper.size, dtype=np.int32)
    x, _, flag, _ = daqp.solve(hessian, gradient, matrix, upper, lower, sense,
                               primal_tol=1e-12)
    if flag in DAQP_OPTIMAL:
        return np.asarray(x), int(flag)
    scale = max(1.0, float(np.abs(np.diag(hessian)).max()))
    full = np.zeros((7, 7))
    full[:6, :6] = hessian
    full[6, 6] = 1e-9 * scale
    elastic = np.vstack([np.hstack([matrix, -np.ones((upper.size, 1))]),
                         np.eye(1, 7, 6) * -1.0])
    bounds = np.concatenate([upper, [0.0]])
    x, _, _, _ = daqp.solve(full, np.concatenate([gradient, [ELASTIC_WEIGHT * scale]]),
                            elastic, bounds, np.full(bounds.size, -_INFINITY),
                            np.zeros(bounds.size, dtype=np.int32), primal_tol=1e-12)
    return np.asarray(x)[:6], -1


def solve_splits(problems: SplitProblems) -> tuple[np.ndarray, np.ndarray]:
    """Solve every QP of ``problems``: w_l (N, 6) and the exit flags (N,) (``solve_split``).

    Rows whose bound is inf are left out; when the first sample's finite rows are every
    sample's (as usual), they are taken out of all samples at once.
    """
    count = problems.gradient.shape[0]
    left, flags = np.empty((count, 6)), np.empty(count, dtype=int)
    finite = np.isfinite(problems.upper)
    if count and (finite == finite[0]).all():  # DAQP reads C-contiguous rows
        matrix = np.ascontiguousarray(problems.matrix[:, finite[0]])
        upper = np.ascontiguousarray(problems.upper[:, finite[0]])
    else:
        matrix = [np.ascontiguousarray(m[f]) for m, f in zip(problems.matrix, finite)]
        upper = [u[f] for u, f in zip(problems.upper, finite)]
    for i in range(count):
        left[i], flags[i] = solve_split(problems.hessian[i], problems.gradient[i], matrix[i],
                                        upper[i])
    return left, flags


__all__ = ["DAQP_OPTIMAL", "ELASTIC_WEIGHT", "REGULARISATION", "SplitProblems",
           "solve_split", "solve_splits", "split_problems"]
