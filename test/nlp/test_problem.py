"""The problem as a composition of terms: terms, extra families, fixed cost scale, imports."""

import subprocess
import sys

import numpy as np
import pytest

from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.nlp.costs.criterion import criterion, TorqueCriterion
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.nlp.problem import build_problem, GaitProblem
from spejbl_gait_planner.nlp.terms import EqualityFamily, MarginFamily
from spejbl_gait_planner.solve.verification import verify

from helpers import spejbl


class _KneeAbove(MarginFamily):
    """A test family in today's contract: the l_knee stays above ``height`` [m]."""

    name, unit = "knee_height", "m"

    def __init__(self, height):
        self.height = height

    def _margins(self, ev, ctx):
        return ev.points["l_knee"][:, 2] - self.height

    def jacobian(self, ev, ctx, d, out=None):
        result = d.points["l_knee"][:, 2] / self.scale(ctx)
        if out is None:
            return result
        out[:] = result
        return out


def test_terms_never_import_the_problem():
    code = ("import sys; import spejbl_gait_planner.nlp.constraints.paper,"
            " spejbl_gait_planner.nlp.costs.criterion,"
            " spejbl_gait_planner.nlp.derivatives, spejbl_gait_planner.nlp.terms;"
            " print('spejbl_gait_planner.nlp.problem' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "False"


def test_problem_is_built_from_its_terms():
    options = GaitOptions(target_velocity=0.3)
    problem = build_problem(spejbl(), options)
    assert isinstance(problem.cost_term, TorqueCriterion)
    assert [f.name for f in problem.families] == [f.name for f in default_families()]
    assert [f.name for f in problem.equality_families] == ["target_velocity"]
    assert all(isinstance(f, EqualityFamily) for f in problem.equality_families)
    with pytest.raises(ValueError, match="exactly one Cost"):
        GaitProblem(spejbl(), options, default_families())


def test_cost_scale_is_fixed_at_the_initial_guess():
    robot = spejbl()
    options = GaitOptions()
    x0 = initial_parameters(robot, options).to_vector()
    problem = build_problem(robot, options, x0)
    x0 = np.clip(x0, problem.lower, problem.upper)  # the scale is taken inside the bounds
    assert problem.cost(x0) == pytest.approx(1.0, rel=1e-12)
    x1 = x0 + 0.01
    first = problem.cost(x1)
    problem.cost(x0)
    assert problem.cost(x1) == first  # the same scale whatever was evaluated in between
    assert first * problem.cost_scale == pytest.approx(criterion(problem.evaluate(x1)))


def test_extra_families_are_optimised_and_verified():
    """An extra family plugs in with today's contract; its Jacobian rows are exact."""
    robot = spejbl()
    options = GaitOptions()
    family = _KneeAbove(10.0)  # violated everywhere: the knee is never 10 m high
    problem = build_problem(robot, options, extra_families=[family])
    x = np.clip(initial_parameters(robot, options).to_vector(), problem.lower, problem.upper)
    part = problem.family_slices()["knee_height"]
    assert part.stop == problem.inequalities(x).size
    full = problem.jacobians(x)[1][part]
    rows = np.arange(part.start, part.stop, 3)
    assert np.allclose(problem.inequality_jacobian(x, rows), problem.jacobians(x)[1][rows])
    assert np.allclose(full, family.jacobian(problem.evaluate(x), problem.context,
                                             problem.derivatives(x)))
    assert problem.violations(x)[0][0] == "knee_height"
    step = build_half_step(robot, GaitParameters.from_vector(x), options.step_duration)
    report = verify(robot, step, options, problem.friction,
                    problem.families + problem.equality_families)
    assert "knee_height" in dict(report.violations) and not report.feasible
    with pytest.raises(TypeError):
        build_problem(robot, options, extra_families=[object()])


def test_solve_optimises_and_verifies_extra_families():
    """A reachable extra bound is met by the solution and checked by the verification."""
    from spejbl_gait_planner.solve.solver import solve

    options = GaitOptions(grid_intervals=12)
    plain = solve(spejbl(), options, raise_on_failure=False)
    height = float(plain.report.evaluation.points["l_knee"][:, 2].min()) + 0.005
    solution = solve(spejbl(), options, raise_on_failure=False,
                     extra_families=[_KneeAbove(height)])
    assert solution.success, solution.solver_message
    assert solution.report.margins["knee_height"] >= 0.0
    assert solution.report.evaluation.points["l_knee"][:, 2].min() >= height - 1e-9


def test_each_family_tightens_its_own_bounds_inside_the_optimiser_only():
    """The optimiser's context applies each family's declared tightening; verification not."""
    from dataclasses import fields

    from spejbl_gait_planner.nlp.constraints.hardware import HARDWARE_FAMILIES
    from spejbl_gait_planner.nlp.problem import optimiser_context
    from spejbl_gait_planner.nlp.terms import ConstraintContext
    from spejbl_gait_planner.options import ConstraintOptions

    robot, options = spejbl(), GaitOptions()
    inside = optimiser_context(robot, options)
    outside = ConstraintContext(robot, options.constraints, inside.friction)
    known = {field.name for field in fields(ConstraintOptions)}
    families = default_families() + [family() for family in HARDWARE_FAMILIES]
    tightened = {}
    for family in families:
        assert set(family.tightenings) <= known, family.name
        assert set(family.enabled_by) <= known, family.name
        for option, (factor, offset) in family.tightenings.items():
            configured = getattr(options.constraints, option)
            assert family.bound(outside, option) == configured
            assert family.bound(inside, option) == configured * factor + offset
            tightened[option] = family.bound(inside, option)
    c = options.constraints
    assert tightened["max_hip_ankle_distance"] < c.max_hip_ankle_distance   # shorter legs
    assert tightened["cop_margin"] > c.cop_margin                           # smaller sole
    assert tightened["clearance_height"] > c.clearance_height
    assert tightened["min_normal_force"] > c.min_normal_force
