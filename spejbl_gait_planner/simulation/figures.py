"""PNG figures of a MuJoCo walk: pelvis path, normal forces, joint tracking error."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from spejbl_gait_planner.walk.figures import pyplot, save_figure
from spejbl_gait_planner.robot.model import JOINT_NAMES


def _label(axis, xlabel: str, ylabel: str, title: str = "", **legend) -> None:
    """Label an axis and draw its legend (keyword arguments go to ``legend``)."""
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    if title:
        axis.set_title(title)
    axis.legend(**legend)


def _write(plt, figure, path: Path) -> Path:
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def plot_simulation(result: Any, directory: Path) -> list[Path]:
    """Write ``pelvis_path.png``, ``normal_forces.png`` and ``tracking_error.png``.

    Args:
        result: a ``simulation.SimulationResult`` (its ``trace`` and ``metrics``).
        directory: where the PNGs go (created).

    Returns:
        The paths written.
    """
    plt = pyplot()
    trace = result.trace
    times = trace.times

    figure, (top, side) = plt.subplots(2, 1, figsize=(9, 7))
    top.plot(trace.pelvis_plan[:, 0, 3], trace.pelvis_plan[:, 1, 3], "--", label="plan")
    top.plot(trace.pelvis[:, 0, 3], trace.pelvis[:, 1, 3], label="MuJoCo")
    _label(top, "x [m]", "y [m]", "pelvis path (top view)", loc="upper left")
    side.plot(times, trace.pelvis_plan[:, 2, 3], "--", label="plan")
    side.plot(times, trace.pelvis[:, 2, 3], label="MuJoCo")
    _label(side, "t [s]", "pelvis height [m]", loc="lower right")
    paths = [_write(plt, figure, directory / "pelvis_path.png")]

    weight = result.metrics["body_weight_N"]
    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(times, trace.normal_force[:, 0] / weight, label="right sole")
    axis.plot(times, trace.normal_force[:, 1] / weight, label="left sole")
    axis.axhline(1.0, color="grey", lw=0.8, ls="--")
    _label(axis, "t [s]", "normal force / body weight", "ground normal forces (1 ms average)",
           loc="upper right")
    paths.append(_write(plt, figure, directory / "normal_forces.png"))

    error = trace.q - trace.q_plan
    figure, axis = plt.subplots(figsize=(10, 4))
    for index in np.argsort(-np.abs(error).max(axis=0))[:4]:
        axis.plot(times, error[:, index], label=JOINT_NAMES[index], lw=0.8)
    axis.plot(times, np.abs(error).max(axis=1), color="k", lw=1.0, label="max |error|")
    _label(axis, "t [s]", "q - q_plan [rad]", "joint tracking error (four largest joints)",
           fontsize=8, loc="upper right")
    paths.append(_write(plt, figure, directory / "tracking_error.png"))
    return paths
