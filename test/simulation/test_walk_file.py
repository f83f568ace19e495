"""MuJoCo runs of walk files from their first row: standing still, the cyclic walk, bad files."""

from __future__ import annotations

import dataclasses
import functools
import json

from helpers import spejbl
import mujoco
import numpy as np
import pytest

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.gait.guess import initial_pose
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import contact_rule, double_support_dynamics
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.standing import standing_pose_for_gait
from spejbl_gait_planner.robot.urdf_export import robot_to_urdf, write_urdf
from spejbl_gait_planner.simulation.figures import marks
from spejbl_gait_planner.simulation.mujoco_model import (build_mujoco_biped, ContactSettings,
                                                         place_on_ground)
from spejbl_gait_planner.simulation.run import SimulationSettings
from spejbl_gait_planner.simulation.walk_file import (base_velocity, set_initial_state,
                                                      simulate_walk_directory,
                                                      simulate_walk_table, walk_reference)
from spejbl_gait_planner.solve.solver import solve
from spejbl_gait_planner.walk.walk_csv import (cyclic_walk_table, pose_quaternion,
                                               WalkFileError, WalkTable, write_cyclic_walk,
                                               write_walk_csv)

HALF_STEPS = 6


@functools.lru_cache(maxsize=1)
def solution():
    """Return the solved nominal cyclic gait (once per session)."""
    result = solve(spejbl(), load_gait_options())
    assert result.success
    return result


def standing_table(seconds: float) -> WalkTable:
    """Hold the standing pose still for ``seconds`` at 1 kHz, torques of the static load split.

    The torques are the Newton-Euler (RNEA) torques at zero velocity and acceleration with
    the weight shared between the two soles by the double-support rule.
    """
    robot, options = spejbl(), load_gait_options()
    pose = standing_pose_for_gait(robot, initial_pose(robot, options), options.constraints)
    zero = np.zeros(12)
    held = double_support_dynamics(robot, pose.q, zero, zero,
                                   contact_rule(robot, options.constraints))
    pelvis = frame_placements(robot, pose.q, ["pelvis"])["pelvis"]
    count = int(round(seconds * 1000)) + 1
    return WalkTable(
        t=np.arange(count) * 1e-3, phase=("standing",) * count, stance=("both",) * count,
        pelvis_position=np.tile(pelvis[:3, 3], (count, 1)),
        pelvis_orientation=np.tile(pose_quaternion(pelvis[:3, :3]), (count, 1)),
        q=np.tile(pose.q, (count, 1)), dq=np.zeros((count, 12)),
        tau=np.tile(held.torque[0], (count, 1)))


@pytest.fixture(scope="module")
def standing():
    """Simulate a 1.5 s standing walk file (held 1 s after the last row)."""
    robot = spejbl()
    table = standing_table(1.5)
    return table, simulate_walk_table(robot, table, robot_to_urdf(robot))


def test_standing_still_ends_standing_without_slip_or_drift(standing):
    """(a) Standing held still stays standing: no slip, no drift, the weight on both soles."""
    table, result = standing
    r = result.report
    assert r.ended_standing and not r.fell and r.fell_at_s is None
    assert r.walk_duration_s == pytest.approx(1.5) and r.simulated_time_s == pytest.approx(2.5)
    assert r.max_stance_slip_mm < 1.0
    assert abs(r.heading_drift_deg) < 0.5 and abs(r.lateral_drift_m) < 1e-3
    assert r.planned_distance_m == 0.0 and r.distance_m < 1e-3
    assert [p.phase for p in r.stance_phases] == ["standing", "hold"]
    assert r.impact_peak_body_weights == [] and r.final_max_pelvis_speed_m_s < 0.01
    # a mirror-symmetric pose: each sole carries half the weight
    assert r.final_normal_force_body_weights == pytest.approx([0.5, 0.5], abs=0.05)
    assert r.max_torso_pitch_deg == pytest.approx(r.planned_max_torso_pitch_deg, abs=0.5)
    assert r.max_torso_roll_deg < 0.5 and r.max_tracking_error_rad < 0.01
    assert json.loads(json.dumps(result.to_dict()))["ended_standing"] is True


def test_initial_state_is_the_first_row(standing):
    """(c) qpos/qvel are the first row; the pelvis body and both soles sit where it says."""
    robot = spejbl()
    biped = build_mujoco_biped(robot_to_urdf(robot), robot, ContactSettings())
    data = mujoco.MjData(biped.model)
    for table in (standing[0], cyclic_walk_table(solution(), 2)):
        set_initial_state(biped, data, table)
        x, y, z, w = table.pelvis_orientation[0]
        np.testing.assert_allclose(data.qpos[:3], table.pelvis_position[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.qpos[3:7], [w, x, y, z], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.qpos[biped.qpos_index], table.q[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.qvel[biped.dof_index], table.dq[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.qvel[:6], np.concatenate(base_velocity(table)),
                                   rtol=0, atol=1e-12)
        pelvis = table.pelvis_poses()[0]
        np.testing.assert_allclose(data.xpos[biped.pelvis_body], pelvis[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.xmat[biped.pelvis_body].reshape(3, 3), pelvis[:3, :3],
                                   atol=1e-12)
        # odom is the first right sole frame: it is the identity, the left sole on the ground
        right, left = biped.sole_bodies
        np.testing.assert_allclose(data.xpos[right], 0.0, atol=1e-9)
        assert abs(data.xpos[left][2]) < 1e-9
        stance = 0 if table.stance[0] in ("r", "both") else 1
        velocity = np.empty(6)
        mujoco.mj_objectVelocity(biped.model, data, mujoco.mjtObj.mjOBJ_BODY,
                                 biped.foot_bodies[stance], velocity, 0)
        assert np.abs(velocity).max() < 2e-3  # the finite difference keeps the stance foot
    # ... the standing walk starts exactly at rest
    set_initial_state(biped, data, standing[0])
    assert np.all(data.qvel == 0.0)
    # the cyclic walk: the finite difference is close to the stance-foot-at-rest velocity
    table = cyclic_walk_table(solution(), 2)
    set_initial_state(biped, data, table)
    estimate = data.qvel[:6].copy()
    place_on_ground(biped, data, table.pelvis_poses()[0], table.q[0], table.dq[0], stance=0)
    np.testing.assert_allclose(estimate, data.qvel[:6], atol=2e-3)
    assert np.abs(data.qvel[:6]).max() > 0.5  # it does not start at rest


def test_base_velocity_of_a_uniform_motion_is_exact():
    """The pelvis finite difference gives back a uniform translation and body rotation."""
    # (first row's dq nonzero: the robot moves; the finite difference applies)
    linear, angular = np.array([0.3, -0.1, 0.02]), np.array([0.4, -0.7, 1.1])
    t = np.array([0.0, 1e-3, 2e-3])
    rotations = []
    for time in t:
        quaternion = np.array([1.0, 0.0, 0.0, 0.0])
        mujoco.mju_quatIntegrate(quaternion, angular, time)
        rotations.append(np.array([*quaternion[1:], quaternion[0]]))
    table = WalkTable(t=t, phase=("p",) * 3, stance=("r",) * 3,
                      pelvis_position=np.array([0.1, 0.0, 0.2]) + t[:, None] * linear,
                      pelvis_orientation=np.array(rotations), q=np.zeros((3, 12)),
                      dq=np.full((3, 12), 0.1), tau=np.zeros((3, 12)))
    for rows in (table, dataclasses.replace(
            table, t=t[:2], phase=("p",) * 2, stance=("r",) * 2,
            pelvis_position=table.pelvis_position[:2],
            pelvis_orientation=table.pelvis_orientation[:2], q=table.q[:2], dq=table.dq[:2],
            tau=table.tau[:2])):
        found_linear, found_angular = base_velocity(rows)
        np.testing.assert_allclose(found_linear, linear, atol=1e-9)
        np.testing.assert_allclose(found_angular, angular, atol=1e-9)
    # joints at rest in the first row: the walk starts at rest, whatever the rounding
    at_rest = base_velocity(dataclasses.replace(table, dq=np.zeros((3, 12))))
    assert all(np.all(v == 0.0) for v in at_rest)


def test_the_reference_is_the_rows_at_their_times_and_post_impact_at_an_impact():
    """Samples at row times track the rows; at an impact the post-impact row applies."""
    table = cyclic_walk_table(solution(), 2)
    timestep = 0.00025
    reference = walk_reference(table, timestep, hold_s=0.1)
    impact = int(table.impacts[0])
    for row in (0, 1, 137, impact - 1, impact + 1, impact + 200):
        sample = int(round(table.t[row] / timestep))
        np.testing.assert_allclose(reference.q[sample], table.q[row], atol=1e-12)
        np.testing.assert_allclose(reference.dq[sample], table.dq[row], atol=1e-12)
        np.testing.assert_allclose(reference.tau[sample], table.tau[row], atol=1e-12)
    assert not np.allclose(table.dq[impact], table.dq[impact + 1])
    # between two rows the reference stays on the planned splines (first half step: right
    # stance, physical joints = the planned ones): q to the Hermite error, dq to the linear
    samples = np.arange(1, int(round(table.t[impact] / timestep)), 3)
    q, dq, _ = solution().half_step.sample(reference.times[samples])
    np.testing.assert_allclose(reference.q[samples], q, rtol=0, atol=5e-8)  # linear: 2e-5
    np.testing.assert_allclose(reference.dq[samples], dq, rtol=0, atol=1e-3)
    hold = reference.holding
    assert hold.sum() == int(round(0.1 / timestep)) + 1
    np.testing.assert_array_equal(reference.q[hold], np.broadcast_to(table.q[-1],
                                                                     reference.q[hold].shape))
    assert np.all(reference.dq[hold] == 0.0)


@pytest.mark.slow
def test_cli_simulates_a_walk_directory(tmp_path, capsys):
    """`simulate DIR` with DIR/walk.csv runs the walk file and writes summary.json + figures."""
    write_walk_csv(standing_table(0.3), tmp_path / "walk.csv")
    write_urdf(spejbl(), tmp_path / "robot.urdf")
    assert main(["simulate", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "simulation" / "summary.json").read_text())
    assert summary["ended_standing"] is True and summary["hold_s"] == 1.0
    assert summary["settings"]["kp"] == 20.0
    assert (tmp_path / "simulation" / "figures" / "pelvis_path.png").stat().st_size > 1000
    assert "ended standing" in capsys.readouterr().out


def test_a_malformed_walk_file_is_refused_naming_row_and_column(tmp_path, capsys):
    """(d) A bad value is refused naming its row and column; earlier results stay intact."""
    path = write_walk_csv(standing_table(0.01), tmp_path / "walk.csv")
    previous = tmp_path / "simulation" / "summary.json"
    previous.parent.mkdir()
    previous.write_text('{"ended_standing": true}\n')
    lines = path.read_text().splitlines()
    fields = lines[4].split(",")
    fields[15] = "nan"
    path.write_text("\n".join(lines[:4] + [",".join(fields)] + lines[5:]) + "\n")
    with pytest.raises(WalkFileError, match=r"row 4 \(file line 5\), column q_"):
        simulate_walk_directory(tmp_path, spejbl(), figures=False)
    assert main(["simulate", str(tmp_path), "--no-figures"]) == 2
    assert "row 4 (file line 5), column q_" in capsys.readouterr().err
    assert previous.read_text() == '{"ended_standing": true}\n'
    with pytest.raises(ConfigError, match="hold_s"):
        simulate_walk_table(spejbl(), standing_table(0.01), robot_to_urdf(spejbl()),
                            hold_s=-1.0)


def test_a_walk_without_torque_or_gains_falls_and_does_not_end_standing():
    """(d) Zero torques and zero gains: the robot collapses; the report says it fell."""
    robot = spejbl()
    table = standing_table(1.5)
    table = dataclasses.replace(table, tau=np.zeros_like(table.tau))
    result = simulate_walk_table(robot, table, robot_to_urdf(robot),
                                 SimulationSettings(kp=0.0, kd=0.0))
    r = result.report
    assert r.fell and not r.ended_standing and r.fell_at_s < 1.5
    assert result.trace.times[-1] == pytest.approx(r.fell_at_s)
    final = result.trace.pelvis[-1]
    settings = result.settings
    assert (final[2, 3] < settings.fall_height_fraction * table.pelvis_position[0, 2]
            or np.arccos(final[2, 2]) > settings.fall_tilt)


@pytest.mark.slow
def test_the_cyclic_walk_simulates_with_distances_of_the_file(tmp_path):
    """(b) Six half steps of the cyclic gait: walks, impacts at k Ts, distances as planned."""
    sol = solution()
    table = write_cyclic_walk(sol, HALF_STEPS, tmp_path / "walk.csv")
    write_urdf(sol.robot, tmp_path / "robot.urdf")
    result = simulate_walk_directory(tmp_path, sol.robot, figures=False)
    r = result.report
    assert not r.fell
    planned = float(np.linalg.norm(table.pelvis_position[-1, :2] - table.pelvis_position[0, :2]))
    assert r.planned_distance_m == pytest.approx(planned, abs=1e-12)
    assert r.planned_distance_m == pytest.approx(HALF_STEPS * sol.half_step.step_length,
                                                 rel=0.05)
    assert r.distance_m == pytest.approx(r.planned_distance_m, rel=0.1)
    assert abs(r.lateral_drift_m) < 0.05 and abs(r.heading_drift_deg) < 10.0
    duration = sol.half_step.duration
    assert r.walk_duration_s == pytest.approx(HALF_STEPS * duration)
    np.testing.assert_allclose(r.impact_times_s, duration * np.arange(1, HALF_STEPS),
                               atol=1e-9)
    assert min(r.impact_peak_body_weights) > 1.0  # each landing makes a force peak
    walk_phases = [p for p in r.stance_phases if p.phase == "cyclic"]
    assert [p.stance for p in walk_phases] == ["r", "l"] * (HALF_STEPS // 2)
    assert max(p.slip_mm for p in walk_phases) < 5.0
    assert r.max_walk_slip_mm == max(p.slip_mm for p in walk_phases)
    assert r.max_stance_slip_mm == max(r.max_walk_slip_mm, r.hold_slip_mm)
    assert r.max_torso_roll_deg == pytest.approx(r.planned_max_torso_roll_deg, abs=3.0)
    summary = json.loads((tmp_path / "simulation" / "summary.json").read_text())
    assert summary["distance_m"] == pytest.approx(r.distance_m)
    # the figures mark the file's impacts, each with the sole that lands (the new stance)
    marked = marks(result)
    assert [moment for moment, _ in marked.impacts] == r.impact_times_s
    assert [side for _, side in marked.impacts] == [1, 0] * (HALF_STEPS // 2 - 1) + [1]
    assert marked.title.startswith("walk file: ") and marked.weight == r.body_weight_N
