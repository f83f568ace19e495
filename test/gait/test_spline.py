"""Tests of the 3-segment clamped cubic spline against scipy and for C2 continuity."""

import numpy as np
from scipy.interpolate import CubicSpline

from spejbl_gait_planner.gait.spline import knot_matrix, spline_basis


def test_matches_scipy_clamped_cubic_spline():
    rng = np.random.default_rng(30)
    duration = 0.58
    knots_t = np.linspace(0.0, duration, 4)
    times = np.linspace(0.0, duration, 257)
    basis = spline_basis(duration, times)
    for _ in range(20):
        values = rng.normal(size=4)
        v0, v3 = rng.normal(size=2)
        reference = CubicSpline(knots_t, values, bc_type=((1, v0), (1, v3)))
        knots = np.concatenate([values, [v0, v3]])
        assert np.allclose(basis.position @ knots, reference(times), atol=1e-12)
        assert np.allclose(basis.velocity @ knots, reference(times, 1), atol=1e-10)
        assert np.allclose(basis.acceleration @ knots, reference(times, 2), atol=1e-8)


def test_c2_continuity_at_interior_knots():
    rng = np.random.default_rng(31)
    duration = 0.9
    eps = 1e-9
    for knot in (duration / 3, 2 * duration / 3):
        basis = spline_basis(duration, np.array([knot - eps, knot + eps]))
        knots = rng.normal(size=6)
        for matrix, tolerance in ((basis.position, 1e-8), (basis.velocity, 1e-6),
                                  (basis.acceleration, 1e-6)):
            left, right = matrix @ knots
            assert abs(left - right) < tolerance


def test_interpolates_knots_and_end_velocities():
    duration = 1.2
    basis = spline_basis(duration, np.linspace(0.0, duration, 4))
    knots = knot_matrix(*(np.full(2, v) for v in (1.0, 2.0, -1.0, 0.5, 3.0, -2.0)))
    assert np.allclose(basis.position @ knots, [[1, 1], [2, 2], [-1, -1], [0.5, 0.5]])
    assert np.allclose((basis.velocity @ knots)[[0, 3]], [[3, 3], [-2, -2]])


def test_rejects_bad_duration():
    import pytest
    with pytest.raises(ValueError, match="duration"):
        spline_basis(float("nan"), np.zeros(1))
    with pytest.raises(ValueError, match="duration"):
        spline_basis(-1.0, np.zeros(1))


def test_duration_derivative_matches_central_differences_on_a_stretched_grid():
    from spejbl_gait_planner.gait.spline import duration_derivative

    normalised = np.concatenate([np.linspace(0.0, 1.0, 31), [0.01, 0.99, 1 / 3, 2 / 3]])
    duration, step = 0.58, 1e-6
    exact = duration_derivative(spline_basis(duration, normalised * duration), duration)
    plus = spline_basis(duration + step, normalised * (duration + step))
    minus = spline_basis(duration - step, normalised * (duration - step))
    for name in ("position", "velocity", "acceleration"):
        reference = (getattr(plus, name) - getattr(minus, name)) / (2 * step)
        scale = np.abs(reference).max()
        assert np.allclose(getattr(exact, name), reference, rtol=0, atol=1e-7 * scale), name
