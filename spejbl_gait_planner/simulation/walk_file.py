"""Simulate a walk file (``walk.csv``, format in docs/walks.md) in MuJoCo from its first row.

The MuJoCo model is :func:`~spejbl_gait_planner.simulation.mujoco_model.build_mujoco_biped` of
the walk directory's ``robot.urdf`` (or of the robot model's URDF). The initial state is the
file's first row exactly: the free joint gets the row's pelvis pose, the joints its ``q`` and
``dq``; the base velocity is the one-sided finite difference of the first rows' pelvis poses
(second order when the first three rows are evenly spaced and before any impact, first order
otherwise), or exactly zero when the walk starts at rest (all ``dq`` of the first row zero:
with a sole on the ground and the joints still, the pelvis is still); nothing set by hand.
The joints then track the file with the controller of :mod:`~spejbl_gait_planner.simulation.run`
(:func:`~spejbl_gait_planner.simulation.controller.joint_command`): between two rows the
reference ``q`` is the cubic Hermite interpolant of the rows' ``q`` and ``dq``, ``dq`` and
``tau`` are linear; at an impact (two rows with one t) the post-impact row applies from that
instant. After the last row the controller holds it for ``hold_s``: its ``q`` and ``tau``,
with zero reference velocity.

World frame: the file's odom frame (REP 103, z up, ground z = 0). Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
import threading

import mujoco
import numpy as np

from spejbl_gait_planner.errors import Cancelled, ConfigError
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel
from spejbl_gait_planner.simulation.controller import control_step
from spejbl_gait_planner.simulation.mujoco_model import (build_mujoco_biped, foot_normal_forces,
                                                         MujocoBiped)
from spejbl_gait_planner.simulation.run import SimulationSettings, SimulationTrace
from spejbl_gait_planner.walk.walk_path import planned_path_length
from spejbl_gait_planner.simulation.walk_report import walk_report, WalkSimulationReport
from spejbl_gait_planner.walk.walk_csv import read_walk_csv, WalkTable

#: Name of the walk file in a walk directory, and of the output folder.
WALK_FILE, OUTPUT_DIR = "walk.csv", "simulation"
#: Default time the last row is held after the walk [s].
HOLD_S = 1.0
#: Numerical tolerance [s] on time comparisons.
TIME_EPS = 1e-9


@dataclass
class WalkReference:
    """The file's reference at the M simulation samples (sample i at ``times[i]``).

    Attributes:
        times: (M,) [s], the file's time (starts at the first row's t).
        q, dq, tau: (M, 12) reference joint positions, velocities and torques.
        row: (M,) index of the row at or before each sample (the post-impact row at an
            impact instant; the last row during the hold).
        pelvis: (M, 4, 4) planned pelvis poses (position interpolated linearly, orientation
            of ``row``).
        holding: (M,) the sample lies after the last row.
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    row: np.ndarray
    pelvis: np.ndarray
    holding: np.ndarray


@dataclass
class WalkSimulationResult:
    """A simulated walk file: the report, the settings, and the time series.

    Attributes:
        report: verdict and figures of merit.
        settings: the controller, contact and fall settings used.
        trace: the time series (``trace.stance``: 0 right, 1 left, 2 both, per the file).
        reference: the file's reference at the samples.
    """

    report: WalkSimulationReport
    settings: SimulationSettings
    trace: SimulationTrace
    reference: WalkReference

    @property
    def metrics(self) -> dict:
        """Return the report as a JSON-ready dict (what the figures read)."""
        return self.report.to_dict()

    def to_dict(self) -> dict:
        """JSON-ready summary: the report and the settings."""
        from dataclasses import asdict

        return {**self.report.to_dict(), "settings": asdict(self.settings)}


def check_hold(hold_s: float) -> float:
    """Return ``hold_s`` [s] as a float, or raise ConfigError naming it."""
    if (isinstance(hold_s, bool) or not isinstance(hold_s, (int, float))
            or not math.isfinite(hold_s) or hold_s < 0.0):
        raise ConfigError("hold_s", hold_s, "must be a finite number >= 0 [s]")
    return float(hold_s)


def walk_reference(table: WalkTable, timestep: float, hold_s: float) -> WalkReference:
    """Sample the file's joint trajectory at every ``timestep`` [s], then hold the last row."""
    t = table.t
    walk_steps = int(round((t[-1] - t[0]) / timestep))
    count = walk_steps + int(round(hold_s / timestep)) + 1
    times = t[0] + np.arange(count) * timestep
    holding = np.arange(count) >= walk_steps
    last = len(table) - 1
    row = np.minimum(np.searchsorted(t, times + TIME_EPS, side="right") - 1, last)
    row[holding] = last
    q = np.repeat(table.q[-1:], count, axis=0)
    dq = np.zeros((count, 12))
    tau = np.repeat(table.tau[-1:], count, axis=0)
    moving = ~holding & (row < last)
    a = row[moving]
    b = a + 1
    h = (t[b] - t[a])[:, None]
    s = np.clip((times[moving, None] - t[a, None]) / h, 0.0, 1.0)
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    q[moving] = (h00 * table.q[a] + h10 * h * table.dq[a] + h01 * table.q[b]
                 + h11 * h * table.dq[b])
    dq[moving] = (1 - s) * table.dq[a] + s * table.dq[b]
    tau[moving] = (1 - s) * table.tau[a] + s * table.tau[b]
    poses = table.pelvis_poses()
    pelvis = poses[row].copy()
    pelvis[moving, :3, 3] = ((1 - s) * table.pelvis_position[a]
                             + s * table.pelvis_position[b])
    return WalkReference(times=times, q=q, dq=dq, tau=tau, row=row, pelvis=pelvis,
                         holding=holding)


def _rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix (angle < pi)."""
    rotation_vector = np.empty(3)
    quaternion = np.empty(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation).ravel())
    mujoco.mju_quat2Vel(rotation_vector, quaternion, 1.0)
    return rotation_vector


def base_velocity(table: WalkTable) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis velocity at the first row: zero at rest, else the poses' finite difference.

    Returns:
        The linear velocity (3,) [m/s] of the pelvis origin in odom and the angular velocity
        (3,) [rad/s] in the pelvis frame (MuJoCo's free-joint ``qvel`` convention).
    """
    if len(table) < 2 or table.t[1] == table.t[0] or not np.any(table.dq[0]):
        return np.zeros(3), np.zeros(3)  # at rest: a sole on the ground, the joints still
    poses = table.pelvis_poses()[:3]
    step = table.t[1] - table.t[0]
    first = (poses[1, :3, 3] - poses[0, :3, 3],
             _rotation_log(poses[0, :3, :3].T @ poses[1, :3, :3]))
    even = (len(table) >= 3 and table.t[2] > table.t[1]
            and abs((table.t[2] - table.t[1]) - step) <= 1e-9 * step)
    if not even:
        return first[0] / step, first[1] / step
    second = (poses[2, :3, 3] - poses[0, :3, 3],
              _rotation_log(poses[0, :3, :3].T @ poses[2, :3, :3]))
    return ((4.0 * first[0] - second[0]) / (2.0 * step),
            (4.0 * first[1] - second[1]) / (2.0 * step))


def set_initial_state(biped: MujocoBiped, data: mujoco.MjData, table: WalkTable) -> None:
    """Set ``qpos``/``qvel`` from the first row and the base finite difference; run forward."""
    x, y, z, w = table.pelvis_orientation[0]
    data.qpos[:] = 0.0
    data.qpos[:3] = table.pelvis_position[0]
    data.qpos[3:7] = (w, x, y, z)
    data.qpos[biped.qpos_index] = table.q[0]
    data.qvel[:] = 0.0
    data.qvel[:3], data.qvel[3:6] = base_velocity(table)
    data.qvel[biped.dof_index] = table.dq[0]
    mujoco.mj_forward(biped.model, data)


def _pose(data: mujoco.MjData, body: int) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = data.xmat[body].reshape(3, 3)
    pose[:3, 3] = data.xpos[body]
    return pose


def simulate_walk_table(robot: RobotModel, table: WalkTable, urdf: str,
                        settings: SimulationSettings | None = None,
                        hold_s: float = HOLD_S,
                        cancel: threading.Event | None = None) -> WalkSimulationResult:
    """Simulate the walk ``table`` in MuJoCo from its first row, then hold its last row.

    Args:
        robot: the robot the walk was made for (limits, weight, contact).
        table: the walk (:func:`~spejbl_gait_planner.walk.walk_csv.read_walk_csv`).
        urdf: URDF text of the same robot, with the sole collision boxes.
        settings: controller, contact and fall settings (default: SimulationSettings()).
        hold_s: how long the last row is held after the walk [s].
        cancel: checked before every time step; when set, the simulation stops.

    Raises:
        ConfigError: invalid settings or ``hold_s``, or a URDF whose mass differs from the
            robot's.
        Cancelled: ``cancel`` was set.
    """
    settings = settings if settings is not None else SimulationSettings()
    settings.validate()
    hold_s = check_hold(hold_s)
    biped = build_mujoco_biped(urdf, robot, settings.contact)
    model, data = biped.model, mujoco.MjData(biped.model)
    reference = walk_reference(table, model.opt.timestep, hold_s)
    set_initial_state(biped, data, table)
    count = reference.times.size
    pelvis, velocity = np.empty((count, 4, 4)), np.zeros((count, 3))
    q, torque = np.empty((count, 12)), np.zeros((count, 12))
    saturated, normal = np.zeros(count, bool), np.zeros((count, 2))
    soles = np.empty((count, 2, 3))
    lowest = float(table.pelvis_position[:, 2].min())
    qpos_index, dof_index, limit = biped.qpos_index, biped.dof_index, biped.torque_limit

    def record(i: int) -> None:
        pelvis[i] = _pose(data, biped.pelvis_body)
        velocity[i] = data.qvel[:3]
        q[i] = data.qpos[qpos_index]
        normal[i] = foot_normal_forces(biped, data)
        soles[i] = data.xpos[list(biped.sole_bodies)]

    record(0)
    last, fell_at = count - 1, None
    for i in range(count - 1):
        if cancel is not None and cancel.is_set():
            raise Cancelled(f"walk simulation cancelled at {reference.times[i]:.3f} s")
        torque[i], saturated[i] = control_step(
            model, data, qpos_index, dof_index, reference.tau[i], reference.q[i],
            reference.dq[i], settings.kp, settings.kd, limit)
        record(i + 1)
        if settings.fallen(pelvis[i + 1], lowest, data.qpos):
            fell_at, last = float(reference.times[i + 1]), i + 1
            break
    window = max(1, int(round(settings.force_average / model.opt.timestep)))
    kernel = np.ones(window) / window
    normal[:last + 1] = np.column_stack([np.convolve(normal[:last + 1, side], kernel,
                                                     mode="same") for side in range(2)])
    torque[last], saturated[last] = torque[max(last - 1, 0)], saturated[max(last - 1, 0)]
    keep = slice(0, last + 1)
    stance_code = np.array([{"r": 0, "l": 1, "both": 2}[s] for s in table.stance])
    trace = SimulationTrace(
        times=reference.times[keep], pelvis=pelvis[keep], pelvis_plan=reference.pelvis[keep],
        q=q[keep], q_plan=reference.q[keep], torque=torque[keep], saturated=saturated[keep],
        normal_force=normal[keep], soles=soles[keep], stance=stance_code[reference.row[keep]],
        # walk.csv holds no planned contact forces or sole positions: not drawn
        normal_force_plan=np.full(last + 1, np.nan),
        stance_sole_plan=np.full((last + 1, 3), np.nan))
    report = walk_report(trace, velocity[keep], table, reference.row[keep],
                         reference.holding[keep], robot.weight,
                         settings, hold_s, fell_at, planned_path_length(robot, table))
    return WalkSimulationResult(report=report, settings=settings, trace=trace,
                                reference=reference)


def is_walk_directory(path: str | os.PathLike[str]) -> bool:
    """Return whether ``path`` is a directory holding a walk file ``walk.csv``."""
    return (Path(path) / WALK_FILE).is_file()


def simulate_walk_directory(walk_dir: str | os.PathLike[str], robot: RobotModel | None = None,
                            settings: SimulationSettings | None = None, hold_s: float = HOLD_S,
                            out_dir: str | os.PathLike[str] | None = None,
                            figures: bool = True) -> WalkSimulationResult:
    """Simulate ``walk_dir/walk.csv``; write ``summary.json`` and figures into ``out_dir``.

    The URDF is ``walk_dir/robot.urdf`` when present, else the robot's own. ``robot`` is the
    model the walk was made with (default: the packaged SPEJBL robot file, as
    :func:`~spejbl_gait_planner.simulation.run.simulate_plan` takes it). ``out_dir`` defaults
    to ``walk_dir/simulation``.

    Raises:
        ConfigError: no walk file, unreadable files, invalid settings.
        WalkFileError: a malformed walk file (names the row and column).
    """
    from spejbl_gait_planner.robot.urdf_export import robot_to_urdf

    walk_dir = Path(walk_dir)
    if not is_walk_directory(walk_dir):
        raise ConfigError("walk_dir", str(walk_dir), f"holds no {WALK_FILE}")
    if robot is None:
        robot = build_robot_model(load_robot_config())
    try:
        table = read_walk_csv(walk_dir / WALK_FILE)
        urdf_path = walk_dir / "robot.urdf"
        urdf = (urdf_path.read_text(encoding="utf-8") if urdf_path.is_file()
                else robot_to_urdf(robot))
    except OSError as error:
        raise ConfigError("walk_dir", str(walk_dir), f"cannot be read: {error}") from error
    result = simulate_walk_table(robot, table, urdf, settings, hold_s)
    write_walk_simulation(result, Path(out_dir) if out_dir is not None
                          else walk_dir / OUTPUT_DIR, figures)
    return result


def write_walk_simulation(result: WalkSimulationResult, out: Path, figures: bool = True
                          ) -> None:
    """Write ``summary.json`` (atomically) and, with ``figures``, ``figures/*.png`` to ``out``."""
    from spejbl_gait_planner.walk.results import summary_json, write_atomic

    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "summary.json", summary_json(result.to_dict()))
    if figures:
        from spejbl_gait_planner.simulation.figures import plot_simulation
        plot_simulation(result, out / "figures")


__all__ = ["HOLD_S", "WalkReference", "WalkSimulationResult", "base_velocity", "check_hold",
           "is_walk_directory", "set_initial_state", "simulate_walk_directory",
           "simulate_walk_table", "walk_reference", "write_walk_simulation"]
