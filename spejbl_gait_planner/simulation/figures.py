"""PNG figures of a MuJoCo walk against its plan: path, torso, normal forces, tracking.

Every figure is titled with the plan (Ts, step, speed), the controller (kp, kd) and the contact
(mu, soft-contact time constant and damping, time step) it was simulated with, and marks the
planned impacts (k Ts, dotted) and the simulated touchdowns (triangles). Frames: the walk
frame of :mod:`~spejbl_gait_planner.walk.chain` (REP 103: x forward, y left, z up).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.walk.figures import pyplot, save_figure

PLAN_STYLE = dict(color="k", ls="--", lw=1.0, zorder=3)
SIDE_COLOURS = ("tab:blue", "tab:orange")
SIDE_NAMES = ("right", "left")
#: The normal-force panels show up to this many body weights; higher impact peaks are
#: drawn at the top edge and labelled with their value.
FORCE_AXIS_LIMIT = 2.5


@dataclass(frozen=True)
class Marks:
    """What the figures mark on a simulation's time axis, and their title.

    Attributes:
        title: two lines naming the plan (or walk file), controller and contact settings.
        impacts: planned impact times [s] with the landing sole (0 right, 1 left).
        touchdowns: simulated touchdowns [s] with the landing sole (None: not detected).
        peaks: impact peaks [body weights], one per planned impact.
        mid_stance: sample times [s] in the middle of each stance phase.
        weight: body weight [N].
    """

    title: str
    impacts: list[tuple[float, int]]
    touchdowns: list[tuple[float | None, int]]
    peaks: list[float]
    mid_stance: np.ndarray
    weight: float


def _controller(settings: Any, friction: float | None) -> str:
    contact = settings.contact
    mu = "from the robot file" if friction is None else f"= {friction:g}"
    armature = ("from the robot file" if contact.armature is None
                else f"{contact.armature:g} kg m^2")
    return (f"PD: kp = {settings.kp:g} N m/rad, kd = {settings.kd:g} N m s/rad\n"
            f"MuJoCo contact: mu {mu}, time constant "
            f"{1e3 * contact.time_constant:g} ms, damping ratio {contact.damping_ratio:g}, "
            f"time step {1e3 * contact.timestep:g} ms, armature {armature}")


def settings_title(result: Any) -> str:
    """Return two lines naming the plan, controller and contact settings of a simulation."""
    m = result.metrics
    duration, step = m["step_duration_s"], m["planned_step_length_m"]
    return (f"plan: Ts = {duration:.3f} s, step {step:.4f} m, {step / duration:.3f} m/s, "
            f"{m['steps']} half steps | " + _controller(result.settings, m["contact_friction"]))


def marks(result: Any) -> Marks:
    """Return the marks of a periodic plan's simulation, or of a walk file's (``reference``)."""
    m, times = result.metrics, result.trace.times
    if hasattr(result, "reference"):  # a walk file: impacts where the file has them
        stance = result.trace.stance
        impacts = [(t, int(stance[min(np.searchsorted(times, t), times.size - 1)]) % 2)
                   for t in m["impact_times_s"]]
        edges = np.concatenate([[times[0]], [t for t, _ in impacts], [times[-1]]])
        title = (f"walk file: {m['walk_duration_s']:.2f} s + {m['hold_s']:g} s hold, "
                 f"{m['planned_distance_m']:.3f} m planned, {len(impacts)} impacts | "
                 + _controller(result.settings, result.settings.contact.friction))
        return Marks(title, impacts, [], list(m["impact_peak_body_weights"]),
                     0.5 * (edges[:-1] + edges[1:]), m["body_weight_N"])
    duration = m["step_duration_s"]
    impacts = [(k * duration, 1 if k % 2 == 1 else 0) for k in range(1, m["steps"])
               if k * duration <= times[-1]]
    touchdowns = [(moment, 1 if k % 2 == 1 else 0)
                  for k, moment in enumerate(m["touchdown_times_s"], start=1)]
    return Marks(settings_title(result), impacts, touchdowns,
                 list(m["impact_peak_body_weights"]),
                 (np.arange(m["steps"]) + 0.5) * duration, m["body_weight_N"])


def _impacts(axis, marked: Marks, side: int | None = None, y: float | None = None) -> None:
    """Mark the planned impacts (dotted lines) and the simulated touchdowns (triangles).

    Args:
        axis: the axis (time on x).
        marked: the marks of the simulation.
        side: only the touchdowns of this sole (0 right, 1 left); None: both.
        y: height of the triangles (default: the bottom of the axis).
    """
    for moment, _ in marked.impacts:
        axis.axvline(moment, color="grey", lw=0.7, ls=":", zorder=0)
    level = axis.get_ylim()[0] if y is None else y
    for moment, landing in marked.touchdowns:
        if moment is not None and side in (None, landing):
            axis.plot(moment, level, marker="^", color=SIDE_COLOURS[landing], ms=6,
                      clip_on=False, zorder=5)


def _legend(axis, impacts: bool = True, side: int | None = None) -> None:
    """Draw the legend right of the axis (off the traces), with the impact markers' keys.

    ``side`` keys the touchdowns of that sole only (0 right, 1 left; None: both).
    """
    from matplotlib.lines import Line2D

    handles, labels = axis.get_legend_handles_labels()
    if impacts:
        handles.append(Line2D([], [], color="grey", lw=0.7, ls=":"))
        labels.append("planned impact")
        for foot in (0, 1) if side is None else (side,):
            handles.append(Line2D([], [], ls="", marker="^", color=SIDE_COLOURS[foot]))
            labels.append(f"touchdown, {SIDE_NAMES[foot]} sole (MuJoCo)")
    axis.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                borderaxespad=0)


def _time_axis(axis, marked: Marks, ylabel: str, title: str) -> None:
    """Label a time axis, mark the impacts and touchdowns on it, and draw its legend."""
    axis.set_xlabel("t [s]")
    axis.set_ylabel(ylabel)
    axis.set_title(title, fontsize=10)
    _impacts(axis, marked)
    _legend(axis)


def _finish(plt, figure, marked: Marks, path: Path) -> Path:
    figure.suptitle(marked.title, fontsize=8.5)
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def _torso_angles(poses: np.ndarray) -> np.ndarray:
    """Return the roll and pitch (M, 2) [deg] of pelvis poses (M, 4, 4), R = Rz Ry Rx."""
    rotation = poses[:, :3, :3]
    roll = np.arctan2(rotation[:, 2, 1], rotation[:, 2, 2])
    pitch = np.arctan2(-rotation[:, 2, 0], np.hypot(rotation[:, 2, 1], rotation[:, 2, 2]))
    return np.degrees(np.column_stack([roll, pitch]))


def _pelvis_figure(plt, result: Any, marked: Marks, path: Path) -> Path:
    """Draw the top view (equal axes) with the stance soles, and the pelvis height."""
    trace = result.trace
    figure = plt.figure(figsize=(12, 6.5))
    grid = figure.add_gridspec(2, 1, height_ratios=[1.0, 1.6])
    top, side = figure.add_subplot(grid[0]), figure.add_subplot(grid[1])
    top.plot(trace.pelvis_plan[:, 0, 3], trace.pelvis_plan[:, 1, 3], label="pelvis, plan",
             **PLAN_STYLE)
    top.plot(trace.pelvis[:, 0, 3], trace.pelvis[:, 1, 3], color="tab:green",
             label="pelvis, MuJoCo")
    middle = np.searchsorted(trace.times, marked.mid_stance)
    middle = middle[middle < trace.times.size]
    for foot in (0, 1):
        stance = middle[trace.stance[middle] == foot]
        top.plot(trace.stance_sole_plan[stance, 0], trace.stance_sole_plan[stance, 1], "+",
                 color="k", ms=9, label="stance sole, plan" if foot == 0 else None)
        top.plot(trace.soles[stance, foot, 0], trace.soles[stance, foot, 1], "x",
                 color=SIDE_COLOURS[foot], ms=7, mew=1.5,
                 label=f"{SIDE_NAMES[foot]} sole at mid-stance, MuJoCo")
    y = np.concatenate([trace.pelvis[:, 1, 3], trace.pelvis_plan[:, 1, 3],
                        trace.soles[:, :, 1].ravel()])
    top.set_ylim(y.min() - 0.05, y.max() + 0.05)
    top.set_aspect("equal", adjustable="box")
    top.grid(alpha=0.3)
    top.set_xlabel("x [m] (walk frame)")
    top.set_ylabel("y [m]")
    top.set_title("top view (equal axes)", fontsize=10)
    _legend(top, impacts=False)
    side.plot(trace.times, trace.pelvis_plan[:, 2, 3], label="plan", **PLAN_STYLE)
    side.plot(trace.times, trace.pelvis[:, 2, 3], color="tab:green", label="MuJoCo")
    _time_axis(side, marked, "pelvis height z [m]", "pelvis height")
    return _finish(plt, figure, marked, path)


def _torso_figure(plt, result: Any, marked: Marks, path: Path) -> Path:
    """Draw the torso (pelvis) roll and pitch, planned and simulated, and their difference."""
    trace = result.trace
    plan, simulated = _torso_angles(trace.pelvis_plan), _torso_angles(trace.pelvis)
    figure, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True,
                                gridspec_kw={"height_ratios": [1.0, 1.0, 0.6]})
    for index, (axis, name) in enumerate(zip(axes, ("roll (about x)", "pitch (about y)"))):
        axis.plot(trace.times, plan[:, index], label="plan", **PLAN_STYLE)
        axis.plot(trace.times, simulated[:, index], color="tab:purple", label="MuJoCo")
        axis.axhline(0.0, color="grey", lw=0.6)
        axis.set_ylabel(f"torso {name} [deg]")
        worst_plan, worst = np.abs(plan[:, index]).max(), np.abs(simulated[:, index]).max()
        axis.set_title(f"torso {name.split()[0]}: max |plan| {worst_plan:.1f} deg, "
                       f"max |MuJoCo| {worst:.1f} deg", fontsize=10)
        _impacts(axis, marked)
        _legend(axis)
    deviation = axes[2]
    for index, name in enumerate(("roll", "pitch")):
        deviation.plot(trace.times, simulated[:, index] - plan[:, index], lw=0.9,
                       label=f"{name}, MuJoCo - plan")
    deviation.axhline(0.0, color="grey", lw=0.6)
    deviation.set_ylabel("deviation [deg]")
    _impacts(deviation, marked)
    _legend(deviation)
    axes[-1].set_xlabel("t [s]")
    return _finish(plt, figure, marked, path)


def _force_figure(plt, result: Any, marked: Marks, path: Path) -> Path:
    """Draw the normal force on each sole, planned beside simulated, in body weights."""
    trace = result.trace
    weight = marked.weight
    average = 1e3 * result.settings.force_average
    figure, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for foot, axis in enumerate(axes):
        planned = np.where(trace.stance == foot, trace.normal_force_plan, 0.0) / weight
        simulated = trace.normal_force[:, foot] / weight
        axis.plot(trace.times, simulated, color=SIDE_COLOURS[foot], lw=0.8,
                  label=f"MuJoCo ({average:g} ms average)")
        if np.isfinite(trace.normal_force_plan).any():  # a walk file plans no forces
            axis.plot(trace.times, planned, label="plan (stance sole; 0 in swing)",
                      **{**PLAN_STYLE, "lw": 1.3})
        axis.axhline(1.0, color="grey", lw=0.6, ls="-.")
        axis.set_ylim(-0.1, FORCE_AXIS_LIMIT)
        _label_peaks(axis, marked, foot)
        _impacts(axis, marked, side=foot, y=-0.1)
        axis.set_ylabel(f"{SIDE_NAMES[foot]} sole F_z / weight")
        _legend(axis, side=foot)
    axes[0].set_title(f"ground normal force (body weight {weight:.2f} N = 1; impact peaks "
                      f"above {FORCE_AXIS_LIMIT:g} labelled)", fontsize=10)
    axes[-1].set_xlabel("t [s]")
    return _finish(plt, figure, marked, path)


def _label_peaks(axis, marked: Marks, foot: int) -> None:
    """Write the impact peaks of ``foot`` that leave the axis at its top edge."""
    for (moment, landing), peak in zip(marked.impacts, marked.peaks):
        if landing == foot and peak > FORCE_AXIS_LIMIT:
            axis.annotate(f"peak {peak:.1f}", (moment, FORCE_AXIS_LIMIT),
                          xytext=(4, -9), textcoords="offset points", ha="left",
                          fontsize=7, color=SIDE_COLOURS[foot])


def _tracking_figure(plt, result: Any, marked: Marks, path: Path) -> Path:
    """Draw the tracking error q - q_plan of the four worst joints and the largest |error|."""
    trace = result.trace
    error = trace.q - trace.q_plan
    figure, axis = plt.subplots(figsize=(11, 4.5))
    for index in np.argsort(-np.abs(error).max(axis=0))[:4]:
        axis.plot(trace.times, error[:, index], label=JOINT_NAMES[index], lw=0.8)
    axis.plot(trace.times, np.abs(error).max(axis=1), color="k", lw=1.0, label="max |error|")
    _time_axis(axis, marked, "q - q_plan [rad]", "joint tracking error (four largest joints)")
    return _finish(plt, figure, marked, path)


#: The figures plot_simulation writes, by file stem.
FIGURES = {"pelvis_path": _pelvis_figure, "torso_attitude": _torso_figure,
           "normal_forces": _force_figure, "tracking_error": _tracking_figure}


def plot_simulation(result: Any, directory: Path) -> list[Path]:
    """Write the PNGs of :data:`FIGURES` (``<stem>.png``) into ``directory`` (created).

    Args:
        result: a ``simulation.run.SimulationResult`` or a walk file's
            ``simulation.walk_file.WalkSimulationResult`` (``trace``, ``metrics``,
            ``settings``).
        directory: where the PNGs go.

    Returns:
        The paths written.
    """
    plt, marked = pyplot(), marks(result)
    return [draw(plt, result, marked, Path(directory) / f"{stem}.png")
            for stem, draw in FIGURES.items()]
