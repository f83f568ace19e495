"""MuJoCo simulation of planned walks."""
