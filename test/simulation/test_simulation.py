"""MuJoCo walks of a solved plan: the nominal gait walks, feedforward alone falls, CLI files."""

from __future__ import annotations

import json

from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import (plan, PlanRequest, VALIDATION_HALF_STEPS,
                                          validate_in_simulation)
from spejbl_gait_planner.walk.results import write_summary
from spejbl_gait_planner.simulation.figures import settings_title
from spejbl_gait_planner.simulation.run import (half_step_from_summary, simulate_half_step,
                                                SimulationSettings, SimulationTrace,
                                                touchdown_times)
from spejbl_gait_planner.solve.solver import solve
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf, write_urdf


@pytest.fixture(scope="module")
def solution():
    """Solve the nominal plan (Ts = 0.58 s, velocity free) once for the module."""
    result = solve(spejbl(), load_gait_options())
    assert result.success
    return result


@pytest.fixture(scope="module")
def plan_dir(solution, tmp_path_factory):
    """Write a plan directory as `spejbl-gait plan` does (summary.json + robot.urdf)."""
    directory = tmp_path_factory.mktemp("plan")
    write_summary(solution, directory / "summary.json")
    write_urdf(solution.robot, directory / "robot.urdf")
    return directory


@pytest.mark.slow
def test_two_half_steps_walk(solution):
    """Feedforward + PD walks two half steps close to the plan, with physical contact."""
    robot = solution.robot
    result = simulate_half_step(robot, solution.half_step, robot_to_urdf(robot), 2)
    m = result.metrics
    assert result.walked and not m["fell"] and m["half_steps_completed"] == 2
    assert abs(m["distance_error_fraction"]) < 0.03
    assert m["planned_distance_m"] == pytest.approx(
        2 * solution.half_step.step_length, rel=0.05)
    assert m["max_tracking_error_rad"] < 0.1
    assert abs(m["lateral_drift_m"]) < 0.02 and abs(m["heading_drift_deg"]) < 3.0
    assert m["max_foot_slip_m"] < 0.005
    # the impact of the left sole at Ts makes a force peak above the body weight
    assert len(m["impact_peak_body_weights"]) == 1 and m["max_impact_peak_body_weights"] > 1.0
    # in single support the stance sole alone carries the robot: mean force about the weight
    trace = result.trace
    single = (trace.times > 0.1) & (trace.times < 0.5)
    assert trace.normal_force[single, 0].mean() == pytest.approx(robot.weight, rel=0.2)
    assert trace.normal_force[single, 1].max() == 0.0
    # ... and so does the plan: the planned stance force agrees with MuJoCo's on average
    assert trace.normal_force_plan[single].mean() == pytest.approx(
        trace.normal_force[single, 0].mean(), rel=0.05)
    assert np.all(trace.stance[trace.times < solution.half_step.duration] == 0)
    # the left sole touches down at the planned impact (to the force average's resolution)
    (touchdown,) = m["touchdown_times_s"]
    assert touchdown == pytest.approx(solution.half_step.duration, abs=0.005)
    assert m["touchdown_offsets_s"] == [pytest.approx(touchdown - 0.58, abs=1e-12)]
    # the simulated torso follows the planned one
    assert m["max_torso_roll_deg"] == pytest.approx(m["planned_max_torso_roll_deg"], abs=3.0)
    # the figures name the settings they were made with
    title = settings_title(result)
    for text in ("Ts = 0.580 s", f"step {solution.half_step.step_length:.4f} m", "kp = 20",
                 "kd = 0.4", "mu = 0.7", "time step 0.25 ms", "2 half steps"):
        assert text in title, (text, title)


def _trace(times, normal_force):
    """Return a SimulationTrace of only times and normal forces (what touchdown_times reads)."""
    empty = np.zeros((times.size, 0))
    return SimulationTrace(times=times, pelvis=empty, pelvis_plan=empty, q=empty,
                           q_plan=empty, torque=empty, saturated=empty,
                           normal_force=normal_force, normal_force_plan=empty, soles=empty,
                           stance_sole_plan=empty, stance=empty)


def test_touchdowns_are_the_first_loaded_sample_of_the_landing_sole():
    times = np.arange(0.0, 1.5, 0.001)
    force = np.zeros((times.size, 2))
    force[times >= 0.52, 1] = 10.0    # the left sole lands early, at 0.52 s (k = 1)
    force[times < 0.6, 0] = 20.0      # the right sole carries until it lifts off
    force[times >= 1.25, 0] = 0.1     # k = 2: a load below 1 % of 20 N is no touchdown...
    force[times >= 1.3, 0] = 5.0      # ... until 1.3 s
    assert touchdown_times(_trace(times, force), 0.6, 3, 20.0) == [
        pytest.approx(0.52), pytest.approx(1.3)]
    force[:, 1] = 0.0  # a sole that never lands, and a trace that ends (a fall)
    assert touchdown_times(_trace(times[:1000], force[:1000]), 0.6, 4, 20.0) == [
        None, None, None]


@pytest.mark.slow
def test_feedforward_alone_falls(solution):
    """Without feedback the open-loop walk diverges and the verdict says so."""
    robot = solution.robot
    result = simulate_half_step(robot, solution.half_step, robot_to_urdf(robot), 2,
                                SimulationSettings(kp=0.0, kd=0.0))
    assert not result.walked
    assert result.metrics["fell"] and result.metrics["fell_at_s"] < 2 * 0.58
    assert result.trace.times[-1] == pytest.approx(result.metrics["fell_at_s"])


@pytest.mark.slow
def test_cli_simulate_writes_files_and_exit_codes(plan_dir, tmp_path, capsys):
    """`simulate` exits 0 when it walks (1 when it falls) and writes JSON and figures."""
    out = tmp_path / "walk"
    assert main(["simulate", str(plan_dir), "--steps", "2", "--out", str(out)]) == 0
    data = json.loads((out / "simulation.json").read_text())
    assert data["walked"] and data["steps"] == 2
    assert data["settings"]["kp"] == 20.0 and data["settings"]["contact"]["timestep"] == 0.00025
    for name in ("pelvis_path", "torso_attitude", "normal_forces", "tracking_error"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    assert "walked all 2 half steps" in capsys.readouterr().out
    fell = tmp_path / "fell"
    assert main(["simulate", str(plan_dir), "--steps", "2", "--kp", "0", "--kd", "0",
                 "--no-figures", "--out", str(fell)]) == 1
    assert json.loads((fell / "simulation.json").read_text())["fell"] is True


def test_bad_input_is_named(plan_dir, tmp_path, capsys):
    """Bad settings and a directory without a plan give exit code 2 and name the value."""
    assert main(["simulate", str(plan_dir), "--timestep", "-1", "--no-figures",
                 "--out", str(tmp_path / "x")]) == 2
    assert "timestep" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path), "--no-figures"]) == 2
    assert "plan directory" in capsys.readouterr().err
    with pytest.raises(Exception, match="parameters"):
        half_step_from_summary(spejbl(), {"step_duration": 0.58})


def test_summary_rebuilds_the_planned_half_step(solution, plan_dir):
    """summary.json holds what the simulation needs to rebuild the exact half step."""
    summary = json.loads((plan_dir / "summary.json").read_text())
    rebuilt = half_step_from_summary(solution.robot, summary)
    assert np.array_equal(rebuilt.knots, solution.half_step.knots)


@pytest.mark.slow
def test_planning_validates_in_simulation(solution):
    """A request with validate_in_simulation walks the verified gait; a fall is no success."""
    robot = solution.robot
    outcome = plan(robot, PlanRequest(validate_in_simulation=True), load_gait_options())
    assert outcome.success, outcome.message
    verdict = outcome.simulation
    assert verdict.walked and verdict.half_steps == VALIDATION_HALF_STEPS
    assert verdict.metrics["half_steps_completed"] == VALIDATION_HALF_STEPS
    assert verdict.message in outcome.message
    assert plan(robot, PlanRequest(), load_gait_options()).simulation is None
    fallen = validate_in_simulation(solution, 2, SimulationSettings(kp=0.0, kd=0.0))
    assert not fallen.walked and fallen.message.startswith("falls in simulation at ")
    assert fallen.metrics["fell_at_s"] < 2 * solution.half_step.duration


def test_summary_with_a_free_step_duration_rebuilds_the_half_step(solution):
    """A plan with Ts free stores 44 parameters, Ts last; it must agree with step_duration."""
    summary = {"parameters": [*solution.x.tolist(), solution.half_step.duration],
               "step_duration": solution.half_step.duration}
    rebuilt = half_step_from_summary(solution.robot, summary)
    assert rebuilt.q_final == pytest.approx(solution.half_step.q_final, abs=1e-12)
    summary["parameters"][-1] += 0.01
    with pytest.raises(ConfigError, match="Ts"):
        half_step_from_summary(solution.robot, summary)
