"""The feasible command region of a library: figures and the report of what is infeasible.

``command_region.png``: two panels, the vx-wz plane at vy = 0 and the vx-vy plane at
wz = 0; each gait of the plane a marker, J coloured where verified feasible, a cross where
not. ``report.txt``: the coverage counts and every infeasible gait and transition with why.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from spejbl_gait_planner.library.entries import Entry, FEASIBLE

FIGURE_NAME, REPORT_NAME = "command_region.png", "report.txt"


def _plane(gaits: Sequence[Entry], fixed: str) -> list[Entry]:
    return [e for e in gaits if abs(float(e.row[fixed])) < 1e-9]


def plot_region(entries: Sequence[Entry], directory: Path) -> Path:
    """Draw ``command_region.png`` into ``directory``; return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gaits = [e for e in entries if e.row["kind"] == "gait"]
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    feasible_costs = [float(e.row["cost"]) for e in gaits if e.row["status"] == FEASIBLE]
    limits = (min(feasible_costs), max(feasible_costs)) if feasible_costs else (0.0, 1.0)
    scatter = None
    for axis, (fixed, other, label) in zip(axes, (("vy", "wz", "wz [rad/s]"),
                                                  ("wz", "vy", "vy [m/s]"))):
        members = _plane(gaits, fixed)
        good = [e for e in members if e.row["status"] == FEASIBLE]
        bad = [e for e in members if e.row["status"] != FEASIBLE]
        if good:
            scatter = axis.scatter([float(e.row["vx"]) for e in good],
                                   [float(e.row[other]) for e in good],
                                   c=[float(e.row["cost"]) for e in good], cmap="viridis",
                                   vmin=limits[0], vmax=limits[1], s=120, edgecolors="k")
        if bad:
            axis.scatter([float(e.row["vx"]) for e in bad], [float(e.row[other]) for e in bad],
                         marker="x", c="red", s=80, label="infeasible")
            axis.legend(loc="upper right")
        axis.set_xlabel("vx [m/s]")
        axis.set_ylabel(label)
        axis.set_title(f"{fixed} = 0")
        axis.grid(True, alpha=0.3)
    if scatter is not None:
        figure.colorbar(scatter, ax=list(axes), label="J (N^2 m s; in place N^2 m^2)")
    path = Path(directory) / FIGURE_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def coverage_report(entries: Sequence[Entry]) -> str:
    """Return the coverage counts and every infeasible entry with its reason."""
    lines = []
    for kind in ("gait", "transition"):
        members = [e for e in entries if e.row["kind"] == kind]
        good = sum(e.row["status"] == FEASIBLE for e in members)
        lines.append(f"{kind}s: {good} of {len(members)} verified feasible")
    for e in entries:
        if e.row["status"] != FEASIBLE:
            reason = " ".join(str(e.row["reason"]).split())
            lines.append(f"{e.row['status']}: {e.row['name']}: {reason[:300]}")
    return "\n".join(lines) + "\n"


def write_report(entries: Sequence[Entry], directory: Path) -> Path:
    """Write ``report.txt`` into ``directory``; return its path."""
    path = Path(directory) / REPORT_NAME
    path.write_text(coverage_report(entries), encoding="utf-8")
    return path


__all__ = ["FIGURE_NAME", "REPORT_NAME", "coverage_report", "plot_region", "write_report"]
