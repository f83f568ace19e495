"""Costs of the gait problem (the paper's criterion, eq. 27)."""
