"""PNG figures of a MuJoCo walk: pelvis path, normal forces, joint tracking error."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .figures import _pyplot, _save
from .model import JOINT_NAMES

if TYPE_CHECKING:  # pragma: no cover - typing only
    from .simulation import SimulationResult


def plot_simulation(result: SimulationResult, directory: Path) -> list[Path]:
    """Write ``pelvis_path.png``, ``normal_forces.png`` and ``tracking_error.png``.

    Returns:
        The paths written.
    """
    plt = _pyplot()
    trace = result.trace
    times = trace.times
    paths = []

    figure, (top, side) = plt.subplots(2, 1, figsize=(9, 7))
    top.plot(trace.pelvis_plan[:, 0, 3], trace.pelvis_plan[:, 1, 3], "--", label="plan")
    top.plot(trace.pelvis[:, 0, 3], trace.pelvis[:, 1, 3], label="MuJoCo")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("pelvis path (top view)")
    top.legend(loc="upper left")
    side.plot(times, trace.pelvis_plan[:, 2, 3], "--", label="plan")
    side.plot(times, trace.pelvis[:, 2, 3], label="MuJoCo")
    side.set_xlabel("t [s]")
    side.set_ylabel("pelvis height [m]")
    side.legend(loc="lower right")
    figure.tight_layout()
    paths.append(directory / "pelvis_path.png")
    _save(figure, paths[-1])
    plt.close(figure)

    weight = result.metrics["body_weight_N"]
    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(times, trace.normal_force[:, 0] / weight, label="right sole")
    axis.plot(times, trace.normal_force[:, 1] / weight, label="left sole")
    axis.axhline(1.0, color="grey", lw=0.8, ls="--")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("normal force / body weight")
    axis.set_title("ground normal forces")
    axis.legend(loc="upper right")
    figure.tight_layout()
    paths.append(directory / "normal_forces.png")
    _save(figure, paths[-1])
    plt.close(figure)

    error = trace.q - trace.q_plan
    figure, axis = plt.subplots(figsize=(10, 4))
    for index in np.argsort(-np.abs(error).max(axis=0))[:4]:
        axis.plot(times, error[:, index], label=JOINT_NAMES[index], lw=0.8)
    axis.plot(times, np.abs(error).max(axis=1), color="k", lw=1.0, label="max |error|")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("q - q_plan [rad]")
    axis.set_title("joint tracking error (four largest joints)")
    axis.legend(fontsize=8, loc="upper right")
    figure.tight_layout()
    paths.append(directory / "tracking_error.png")
    _save(figure, paths[-1])
    plt.close(figure)
    return paths
