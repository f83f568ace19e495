"""Our own SQP for the gait problem, with DAQP solving the quadratic subproblems.

Each iteration linearises the problem at the iterate and lets DAQP (a dual active-set solver
for small dense QPs) find the step p of

    min  1/2 p^T H p + g^T p   s.t.  c_S + J_S p >= 0,  h + J_h p = 0,  lower <= z + p <= upper

on the variables z = x / s, s the half width of each bound (as SLSQP sees them).

* **Row screening.** The QP gets only the inequality rows whose scaled value is below
  ``SCREENING_MARGIN`` (0.3 of a row unit: 30 % of a torque or speed limit, 3 mm, ...) plus
  the rows active in the previous QP; their Jacobian rows alone are computed. Every row is
  still evaluated at every iterate, for the merit function and for the convergence test, so
  a row that the screening left out and a step violates enters the next QP.
* **Hessian.** H is a damped (Powell) BFGS estimate of the Lagrangian's Hessian, updated
  with the difference of the Lagrangian gradients at the current multipliers. It lives on
  the variables, not on rows, so it survives changes of the screened row set. It starts
  (and restarts) from G + GAUSS_NEWTON_REGULARISATION I, G the Gauss-Newton Hessian of J
  (2/d sum w dGamma^T dGamma, from the torque derivatives the gradient needs anyway), which
  halves the iterations of an identity start; without exact derivatives, from I. (Keeping G
  as a fixed part of H and updating only the rest, H = G + B with the secant y - G s, took
  more iterations on the nominal plan and was dropped.)
* **Merit function and line search.** phi = f + sum_i rho_i max(0, -c_i) + sum_j rho_j |h_j|
  over all rows, one penalty per row updated from the QP multipliers as in SLSQP
  (rho_i = max(|lambda_i|, (rho_i + |lambda_i|) / 2)); Armijo backtracking on phi.
* **Elastic mode.** When a linearisation has no feasible QP, one slack xi >= 0 relaxes every
  row (c + J p + xi >= 0, |h + J p| <= xi) at the price ELASTIC_WEIGHT xi in the objective.
* **Resets.** When the line search fails (or DAQP fails), H is reset to its start value at
  the current iterate and the iteration is repeated; a second failure in a row ends the
  solve.
* **No convergence test** (``tolerance`` 0): nothing but ``max_iterations`` accepted steps
  or the time limit ends the solve; a vanished step is taken (it moves nothing) and a
  second failure in a row resets H again instead of ending the solve.

Nothing here declares a gait feasible: the caller verifies the result on the dense grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import daqp
import numpy as np

from spejbl_gait_planner.nlp.problem import GaitProblem
from spejbl_gait_planner.solve.status import SolveStatus, TIME_LIMIT_MESSAGE

#: Inequality rows with a scaled value below this enter the QP (plus the previous active
#: set); rows are O(1) by construction, so 0.3 is 30 % of a limit or 3 mm of a distance.
SCREENING_MARGIN = 0.3
#: Cost of the elastic slack per unit of scaled violation.
ELASTIC_WEIGHT = 1e3
#: Armijo fraction of the merit's predicted decrease.
ARMIJO = 0.1
#: Backtracking steps of the line search before it counts as failed.
LINE_SEARCH_STEPS = 10
#: Identity added to the Gauss-Newton Hessian when it starts or resets the BFGS estimate
#: (on the bound-scaled variables; G's eigenvalues span about 3e-5 .. 30 at the guess). Smaller
#: values take fewer iterations (0.1: about 45 on the nominal plan, 0.3: 62, 1: 117) but
#: wander more often to another local optimum than SLSQP's or fail; 0.3 matched SLSQP's J
#: on every seeded request of test_sqp_robustness.
GAUSS_NEWTON_REGULARISATION = 0.3
#: Smallest ratio of the BFGS estimate's extreme eigenvalues accepted after an update.
CONDITION_LIMIT = 1e-10
#: Infinite bound as DAQP understands it.
_INFINITY = 1e30
_DAQP_OPTIMAL = (1, 2)
_DAQP_INFEASIBLE = -1


@dataclass(frozen=True)
class SqpIteration:
    """One accepted SQP step.

    Attributes:
        iteration: 1-based iteration number.
        x: the new iterate (physical variables).
        cost: scaled cost at x.
        max_violation: largest scaled violation over all rows at x.
        qp_rows: inequality rows the QP was given.
        step: the line-search step length alpha.
    """

    iteration: int
    x: np.ndarray
    cost: float
    max_violation: float
    qp_rows: int
    step: float


@dataclass
class SqpResult:
    """Outcome of :func:`run_sqp`.

    Attributes:
        x: the last iterate (physical variables, inside the bounds).
        iterations: accepted steps.
        converged: the convergence test passed at x (small change and feasible rows).
        message: why the solve ended, in words.
        qp_rows: inequality rows given to each QP.
        hessian_resets: how often B was reset.
        elastic_steps: QPs solved in elastic mode.
        status: why the solve ended (:class:`~spejbl_gait_planner.solve.status.SolveStatus`).
        hessian: the last BFGS estimate B (n, n) on the bound-scaled variables (a start for
            a solve of the same problem refined, ``run_sqp(initial_hessian=...)``).
    """

    x: np.ndarray
    iterations: int
    converged: bool
    message: str
    qp_rows: list[int]
    hessian_resets: int
    elastic_steps: int
    status: SolveStatus = SolveStatus.FAILED
    hessian: np.ndarray | None = None


class SqpTimeout(Exception):
    """Raised by the ``check_time`` callback to stop the solve at the time limit."""


class _Point:
    """Values and derivatives of the problem at one z (scaled variables)."""

    def __init__(self, problem: GaitProblem, scale: np.ndarray, z: np.ndarray) -> None:
        self.problem = problem
        self.scale = scale
        self.z = z
        self.x = z * scale
        self.cost = problem.cost(self.x)
        self.c = problem.inequalities(self.x)
        self.h = problem.equalities(self.x)
        self.violation = problem.max_violation(self.x)
        self.rows: np.ndarray | None = None
        self.g = self.jc = self.jh = None

    def differentiate(self, rows: np.ndarray) -> None:
        """Compute the gradient, the Jacobian rows ``rows`` and the equality Jacobian."""
        problem, scale = self.problem, self.scale
        self.rows = rows
        self.g = problem.gradient(self.x) * scale
        self.jc = problem.inequality_jacobian(self.x, rows) * scale
        self.jh = problem.equality_jacobian(self.x) * scale

    def gauss_newton(self) -> np.ndarray | None:
        """Return the Gauss-Newton Hessian of the scaled cost in z, or None."""
        hessian = self.problem.gauss_newton(self.x)
        if hessian is None:
            return None
        return hessian * self.scale[:, None] * self.scale[None, :]

    def lagrangian_gradient(self, multipliers: np.ndarray, rows: np.ndarray,
                            equality_multipliers: np.ndarray) -> np.ndarray:
        """Return g - J_c^T mu - J_h^T nu for the multipliers of ``rows`` (a subset)."""
        local = np.searchsorted(self.rows, rows)
        result = self.g - self.jc[local].T @ multipliers
        if self.jh.size:
            result -= self.jh.T @ equality_multipliers
        return result


def _merit(point: _Point, rho_c: np.ndarray, rho_h: np.ndarray) -> float:
    return point.cost + float(rho_c @ np.maximum(0.0, -point.c)) \
        + float(rho_h @ np.abs(point.h))


def _screen(c: np.ndarray, active: np.ndarray) -> np.ndarray:
    return np.union1d(np.flatnonzero(c < SCREENING_MARGIN), active).astype(int)


def _solve_qp(hessian: np.ndarray, point: _Point, lower: np.ndarray, upper: np.ndarray,
              active_rows: np.ndarray, elastic: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Solve the (optionally elastic) QP; returns (p, mu, nu, DAQP exit flag)."""
    n = point.z.size
    jc, jh = point.jc, point.jh
    c_s = point.c[point.rows]
    m, me = jc.shape[0], jh.shape[0]
    if not elastic:
        matrix = np.vstack([jc, jh]) if me else jc
        upper_bounds = np.concatenate([upper - point.z, np.full(m, _INFINITY), -point.h])
        lower_bounds = np.concatenate([lower - point.z, -c_s, -point.h])
        sense = np.zeros(n + m + me, dtype=np.int32)
        sense[n + m:] = 5
        warm = np.zeros(point.c.size, dtype=bool)
        warm[active_rows] = True
        sense[n + np.flatnonzero(warm[point.rows])] = 1  # warm start: the last active set
        p, _, flag, info = daqp.solve(hessian, point.g, matrix, upper_bounds, lower_bounds,
                                      sense, primal_tol=1e-9)
        lam = np.asarray(info["lam"])
        return np.asarray(p), -lam[n:n + m], -lam[n + m:], int(flag)
    # elastic: variables (p, xi); rows c + J p + xi >= 0, -xi <= h + J p <= xi
    full = np.zeros((n + 1, n + 1))
    full[:n, :n] = hessian
    full[n, n] = 1e-6 * max(1.0, float(np.abs(np.diag(hessian)).max()))
    gradient = np.concatenate([point.g, [ELASTIC_WEIGHT]])
    blocks = [np.hstack([jc, np.ones((m, 1))])]
    if me:
        blocks += [np.hstack([jh, np.ones((me, 1))]), np.hstack([jh, -np.ones((me, 1))])]
    matrix = np.vstack(blocks)
    upper_bounds = np.concatenate([upper - point.z, [_INFINITY], np.full(m, _INFINITY),
                                   np.full(me, _INFINITY), -point.h])
    lower_bounds = np.concatenate([lower - point.z, [0.0], -c_s, -point.h,
                                   np.full(me, -_INFINITY)])
    sense = np.zeros(upper_bounds.size, dtype=np.int32)
    solution, _, flag, info = daqp.solve(full, gradient, matrix, upper_bounds, lower_bounds,
                                         sense, primal_tol=1e-9)
    lam = -np.asarray(info["lam"])
    nu = lam[n + 1 + m:n + 1 + m + me] + lam[n + 1 + m + me:] if me else np.zeros(0)
    return np.asarray(solution)[:n], lam[n + 1:n + 1 + m], nu, int(flag)


def _linear_violation_change(point: _Point, p: np.ndarray, rho_c: np.ndarray,
                             rho_h: np.ndarray) -> float:
    """Change of the penalty terms predicted by the linearisation (screened rows)."""
    rows = point.rows
    now = np.maximum(0.0, -point.c[rows])
    after = np.maximum(0.0, -(point.c[rows] + point.jc @ p))
    change = float(rho_c[rows] @ (after - now))
    if point.h.size:
        change += float(rho_h @ (np.abs(point.h + point.jh @ p) - np.abs(point.h)))
    return change


def _bfgs_update(b: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Damped (Powell) BFGS update of b with step s and secant y (keeps b positive).

    An update that would leave b numerically singular (eigenvalue ratio below
    CONDITION_LIMIT) is skipped.
    """
    bs = b @ s
    sbs = float(s @ bs)
    if sbs <= 1e-16:
        return b
    sy = float(s @ y)
    if sy < 0.2 * sbs:
        theta = 0.8 * sbs / (sbs - sy)
        y = theta * y + (1.0 - theta) * bs
        sy = float(s @ y)
    updated = b - np.outer(bs, bs) / sbs + np.outer(y, y) / sy
    eigenvalues = np.linalg.eigvalsh(updated)
    if eigenvalues[0] <= CONDITION_LIMIT * eigenvalues[-1]:
        return b  # numerically singular: keep the previous estimate
    return updated


def _initial_hessian(point: _Point, n: int, gauss_newton: bool) -> np.ndarray:
    """Return the start (and reset) value of the BFGS estimate at ``point``.

    With ``gauss_newton`` and exact derivatives: G + GAUSS_NEWTON_REGULARISATION I, G the
    Gauss-Newton Hessian of the scaled cost at the point; otherwise the identity (as SLSQP).
    """
    hessian = point.gauss_newton() if gauss_newton else None
    if hessian is None:
        return np.eye(n)
    return hessian + GAUSS_NEWTON_REGULARISATION * np.eye(n)


def run_sqp(problem: GaitProblem, x0: np.ndarray, max_iterations: int, tolerance: float,
            feasibility_tolerance: float, check_time: Callable[[], None] | None = None,
            on_iteration: Callable[[SqpIteration], None] | None = None,
            gauss_newton: bool = True,
            initial_hessian: np.ndarray | None = None) -> SqpResult:
    """Minimise the problem's scaled cost from x0 (see the module docstring).

    Args:
        problem: the gait problem (its cost is O(1) at x0).
        x0: initial parameters (physical; clipped to the bounds).
        max_iterations: accepted steps at most.
        tolerance: convergence on the change of the scaled cost (or of z); 0: no
            convergence test, the solve ends on ``max_iterations`` or ``check_time`` alone.
        feasibility_tolerance: largest scaled violation of any row at convergence.
        check_time: called before every evaluation; raises :class:`SqpTimeout` to stop
            (required with ``tolerance`` 0).
        on_iteration: called after every accepted step.
        gauss_newton: start and reset the BFGS estimate from the Gauss-Newton Hessian of
            the cost (else from the identity, as SLSQP does).
        initial_hessian: (n, n) start of the BFGS estimate instead (e.g. a previous solve's
            ``SqpResult.hessian``); resets still use the start above.
    """
    if tolerance <= 0 and check_time is None:
        raise ValueError(f"{tolerance=} (no convergence test) needs a check_time limit: a "
                         "stalled solve would never end")
    check = check_time or (lambda: None)
    scale = np.maximum(0.5 * (problem.upper - problem.lower), 1e-6)
    lower, upper = problem.lower / scale, problem.upper / scale
    n = scale.size
    point = _Point(problem, scale, np.clip(np.asarray(x0, dtype=float) / scale, lower, upper))
    point.differentiate(_screen(point.c, np.zeros(0, dtype=int)))
    if initial_hessian is None:
        b = _initial_hessian(point, n, gauss_newton)
    elif np.shape(initial_hessian) == (n, n) and np.all(np.isfinite(initial_hessian)):
        b = np.array(initial_hessian, dtype=float)
    else:
        raise ValueError(f"initial_hessian must be a finite ({n}, {n}) matrix, got "
                         f"{np.shape(initial_hessian)}")
    rho_c = np.zeros(point.c.size)
    rho_h = np.zeros(point.h.size)
    active = np.zeros(0, dtype=int)
    result = SqpResult(x=point.x, iterations=0, converged=False, message="", qp_rows=[],
                       hessian_resets=0, elastic_steps=0)
    just_reset = False
    may_stop = tolerance > 0  # tolerance 0: only the limits end the solve
    try:
        while result.iterations < max_iterations:
            check()
            p, mu, nu, flag = _solve_qp(b, point, lower, upper, active, elastic=False)
            if flag == _DAQP_INFEASIBLE:
                result.elastic_steps += 1
                p, mu, nu, flag = _solve_qp(b, point, lower, upper, active, elastic=True)
            if flag not in _DAQP_OPTIMAL or not np.all(np.isfinite(p)):
                if just_reset and may_stop:
                    result.message = f"the QP subproblem failed (DAQP exit flag {flag})"
                    break
                b, just_reset = _initial_hessian(point, n, gauss_newton), True
                result.hessian_resets += 1
                continue
            result.qp_rows.append(int(point.rows.size))
            mu = np.maximum(mu, 0.0)
            lam_c = np.zeros(point.c.size)
            lam_c[point.rows] = mu
            rho_c = np.maximum(lam_c, 0.5 * (rho_c + lam_c))
            rho_h = np.maximum(np.abs(nu), 0.5 * (rho_h + np.abs(nu)))
            merit = _merit(point, rho_c, rho_h)
            slope = float(point.g @ p) + _linear_violation_change(point, p, rho_c, rho_h)
            step_norm = float(np.abs(p).max())
            if may_stop and step_norm <= 1e-12 and point.violation <= feasibility_tolerance:
                result.converged, result.message = True, "the QP step vanished at a feasible point"
                result.status = SolveStatus.CONVERGED
                break
            alpha, accepted = 1.0, None
            for _ in range(LINE_SEARCH_STEPS):
                check()
                trial = _Point(problem, scale, np.clip(point.z + alpha * p, lower, upper))
                trial_merit = _merit(trial, rho_c, rho_h)
                if np.isfinite(trial_merit) and trial_merit <= merit + ARMIJO * alpha * min(
                        slope, 0.0):
                    accepted = trial
                    break
                # minimiser of the quadratic through merit, slope and trial_merit, kept >= 0.1
                denominator = 2.0 * (trial_merit - merit - alpha * slope)
                shrink = (-slope * alpha / denominator
                          if np.isfinite(trial_merit) and denominator > 0 else 0.1)
                alpha *= min(max(shrink, 0.1), 0.5)
            if accepted is None:
                if just_reset and may_stop:
                    result.message = "the line search failed twice, after a Hessian reset"
                    break
                b, just_reset = _initial_hessian(point, n, gauss_newton), True
                result.hessian_resets += 1
                continue
            just_reset = False
            active = point.rows[mu > 0.0]
            rows_next = _screen(accepted.c, active)
            accepted.differentiate(rows_next)
            s = accepted.z - point.z
            y = (accepted.lagrangian_gradient(mu[mu > 0.0], active, nu)
                 - point.lagrangian_gradient(mu[mu > 0.0], active, nu))
            b = _bfgs_update(b, s, y)
            change = abs(accepted.cost - point.cost)
            point = accepted
            result.iterations += 1
            result.x = point.x
            if on_iteration is not None:
                on_iteration(SqpIteration(result.iterations, point.x, point.cost,
                                          point.violation, int(result.qp_rows[-1]), alpha))
            if point.violation <= feasibility_tolerance and (
                    change < tolerance or float(np.abs(s).max()) < tolerance):
                result.converged, result.status = True, SolveStatus.CONVERGED
                result.message = "converged: feasible, and the cost changed by less than " \
                    f"{tolerance:g}"
                break
        else:
            result.message = f"Iteration limit reached ({max_iterations} iterations)"
            result.status = SolveStatus.ITERATION_LIMIT
    except SqpTimeout:
        result.message, result.status = TIME_LIMIT_MESSAGE, SolveStatus.TIME_LIMIT
    result.x, result.hessian = point.x, b
    return result
