"""How a solve ended: one status for both optimisers, the solver and its callers."""

from __future__ import annotations

from enum import Enum


class SolveStatus(Enum):
    """Why an optimiser (or the whole solve) stopped.

    CONVERGED: the optimiser's convergence test passed (the dense verification decides
    feasibility separately). ITERATION_LIMIT: ``max_iterations`` reached. TIME_LIMIT:
    ``max_solve_time`` stopped it (the result depends on the machine's speed and load).
    FAILED: the optimiser gave up (e.g. a failed QP or line search, or SLSQP's own exit).
    """

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration limit"
    TIME_LIMIT = "time limit"
    FAILED = "failed"


#: How the messages begin when ``max_solve_time`` stopped a solve.
TIME_LIMIT_MESSAGE = "stopped at the time limit"
