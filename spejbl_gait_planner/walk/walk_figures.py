"""PNG figures of a whole walk (standing -> cycle -> standing), matplotlib's Agg backend.

``joint_speeds.png``: the 12 joint speeds [rad/s] over the walk with their limits and the
phase boundaries; ``normal_forces.png``: both feet's normal forces [N] with the weight;
``cop.png``: each foot's centre of pressure [m] in its own sole frame (x forward, y left),
drawn where the foot carries at least :data:`COP_MIN_LOAD` of the weight.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.robot.model import JOINT_NAMES, RobotModel
from spejbl_gait_planner.walk.figures import finish_figure, pyplot
from spejbl_gait_planner.walk.plan_walk import PlannedWalk

#: Smallest normal force [fraction of the weight] at which a foot's CoP is drawn.
COP_MIN_LOAD = 0.02


def _boundaries(axis, walk: PlannedWalk) -> None:
    for phase in walk.phases[1:]:
        axis.axvline(phase.start_time, color="0.8", lw=0.6)


def foot_cops(walk: PlannedWalk, robot: RobotModel) -> dict[str, np.ndarray]:
    """Return each foot's CoP (N, 2) [m] in its sole frame; NaN where it is hardly loaded."""
    cops = {}
    for foot, wrench in (("right", walk.right_wrench), ("left", walk.left_wrench)):
        loaded = wrench[:, 2] >= COP_MIN_LOAD * robot.weight
        cop = np.full((wrench.shape[0], 2), np.nan)
        cop[loaded] = center_of_pressure(wrench[loaded, :3], wrench[loaded, 3:])
        cops[foot] = cop
    return cops


def plot_walk(walk: PlannedWalk, robot: RobotModel, directory: Path) -> list[Path]:
    """Write the three walk figures (module docstring) to ``directory``; return the paths."""
    plt = pyplot()
    directory = Path(directory)
    t = walk.table.t
    written = []

    figure, axes = plt.subplots(3, 4, figsize=(15, 8), sharex=True)
    for index, axis in enumerate(axes.ravel()):
        axis.plot(t, walk.table.dq[:, index], lw=0.8)
        limit = robot.limits.velocity[index]
        for value in (-limit, limit):
            axis.axhline(value, color="r", lw=0.8, ls="--")
        _boundaries(axis, walk)
        axis.set_title(JOINT_NAMES[index], fontsize=9)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    figure.suptitle("Joint speeds [rad/s] from standing through the cycle back to standing")
    written.append(finish_figure(plt, figure, directory / "joint_speeds.png"))

    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(t, walk.right_wrench[:, 2], label="right foot")
    axis.plot(t, walk.left_wrench[:, 2], label="left foot")
    axis.axhline(robot.weight, color="k", ls="--", lw=0.8, label=f"weight {robot.weight:.2f} N")
    _boundaries(axis, walk)
    axis.set_xlabel("t [s]")
    axis.set_ylabel("normal force [N]")
    axis.set_title("Normal force of each foot over the walk")
    axis.legend(fontsize=8)
    written.append(finish_figure(plt, figure, directory / "normal_forces.png"))

    cops = foot_cops(walk, robot)
    length, width = robot.config.foot_length, robot.config.foot_width
    figure, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for axis, column, label, edges in ((axes[0], 0, "x (forward)", (-length, 0.0)),
                                       (axes[1], 1, "y (left)", (-0.5 * width, 0.5 * width))):
        for foot in ("right", "left"):
            axis.plot(t, cops[foot][:, column], label=f"{foot} foot")
        for edge in edges:
            axis.axhline(edge, color="k", lw=0.8, ls="--")
        _boundaries(axis, walk)
        axis.set_ylabel(f"CoP {label} [m]")
        axis.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Centre of pressure of each foot in its sole frame (dashed: sole edges)")
    written.append(finish_figure(plt, figure, directory / "cop.png"))
    return written


__all__ = ["COP_MIN_LOAD", "foot_cops", "plot_walk"]
