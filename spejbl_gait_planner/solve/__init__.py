"""Solving: the SQP, the solver front end, dense re-verification."""
