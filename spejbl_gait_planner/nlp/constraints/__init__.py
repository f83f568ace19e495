"""Constraint families: the paper's (16)-(25) and the hardware profile's."""
