"""PNG figures of a solved gait (paper figs. 3-6) drawn with matplotlib's Agg backend."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.solve.solver import GaitSolution


def pyplot():
    """Return ``matplotlib.pyplot`` on the Agg backend (imported only when drawing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def finish_figure(plt, figure, path: Path) -> Path:
    """Lay ``figure`` out, write it to the PNG ``path`` (atomically) and close it."""
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def save_figure(figure, path: Path) -> None:
    """Write ``figure`` to the PNG ``path`` atomically (through a hidden temporary file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    temporary.replace(path)


def _joint_grid(plt, times: np.ndarray, values: np.ndarray, lower: np.ndarray,
                upper: np.ndarray, title: str, path: Path, limit_colour: str) -> Path:
    """Draw one panel per joint with its two limit lines and save the figure."""
    figure, axes = plt.subplots(3, 4, figsize=(14, 8), sharex=True)
    for index, axis in enumerate(axes.ravel()):
        axis.plot(times, values[:, index])
        for limit in (lower[index], upper[index]):
            axis.axhline(limit, color=limit_colour, lw=0.8, ls="--")
        axis.set_title(JOINT_NAMES[index], fontsize=9)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    figure.suptitle(title)
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def plot_solution(solution: GaitSolution, directory: Path) -> list[Path]:
    """Write joint positions, normal force, CoP path and torque figures; return the paths."""
    plt = pyplot()
    ev = solution.report.evaluation
    robot = solution.robot
    directory = Path(directory)
    written = []
    written.append(_joint_grid(plt, ev.times, ev.q, robot.limits.lower, robot.limits.upper,
                               "Joint positions q(t) [rad] over the half step (paper fig. 4)",
                               directory / "joint_positions.png", "0.6"))

    figure, axis = plt.subplots(figsize=(7, 4))
    axis.plot(ev.times, ev.wrench[:, 2], label="normal force F_z")
    axis.axhline(robot.weight, color="k", ls="--", lw=0.8, label=f"weight {robot.weight:.2f} N")
    axis.plot(ev.times, np.hypot(ev.wrench[:, 0], ev.wrench[:, 1]), label="|tangential|")
    axis.plot(ev.times, solution.friction * ev.wrench[:, 2], ls=":", label="mu F_z")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("force on the stance foot [N]")
    axis.set_title("Ground reaction on the stance foot (paper fig. 3)")
    axis.legend()
    written.append(finish_figure(plt, figure, directory / "normal_force.png"))

    cop = center_of_pressure(ev.wrench[:, :3], ev.wrench[:, 3:])
    corners = np.vstack([robot.sole_corners, robot.sole_corners[:1]])
    figure, axis = plt.subplots(figsize=(5, 6))
    axis.plot(corners[:, 1], corners[:, 0], "k-", label="support polygon")
    axis.plot(cop[:, 1], cop[:, 0], "-", label="CoP")
    axis.plot(cop[0, 1], cop[0, 0], "go", label="t = 0")
    axis.plot(cop[-1, 1], cop[-1, 0], "rs", label="t = Ts")
    axis.set_xlabel("y (left) [m]")
    axis.set_ylabel("x (forward) [m]")
    axis.invert_xaxis()
    axis.set_aspect("equal")
    axis.set_title("CoP in the right sole frame (paper fig. 5)")
    axis.legend(fontsize=8)
    written.append(finish_figure(plt, figure, directory / "cop.png"))

    written.append(_joint_grid(plt, ev.times, ev.torque, -robot.limits.torque,
                               robot.limits.torque, "Joint torques [N m] and their limits",
                               directory / "torques.png", "r"))
    return written


def plot_sweep(velocities: Sequence[float], costs: Sequence[float], feasible: Sequence[bool],
               path: Path) -> Path:
    """J against average velocity (paper fig. 6); infeasible points are marked."""
    plt = pyplot()
    velocities = np.asarray(velocities, dtype=float)
    costs = np.asarray(costs, dtype=float)
    ok = np.asarray(feasible, dtype=bool)
    figure, axis = plt.subplots(figsize=(6, 4))
    axis.plot(velocities[ok], costs[ok], "o-", label="verified feasible")
    if (~ok).any():
        import matplotlib.transforms as transforms
        # no feasible gait: no cost to plot, so mark the velocity on the bottom edge
        bottom = transforms.blended_transform_factory(axis.transData, axis.transAxes)
        axis.plot(velocities[~ok], np.full((~ok).sum(), 0.03), "x", color="r",
                  transform=bottom, clip_on=False, label="no feasible gait found")
    axis.set_xlabel("average velocity [m/s]")
    axis.set_ylabel("J [N^2 m s]")
    axis.set_title("Criterion against walking speed (paper fig. 6)")
    axis.legend()
    figure.tight_layout()
    save_figure(figure, Path(path))
    plt.close(figure)
    return Path(path)
