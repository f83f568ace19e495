"""Summaries and figures of a design study's rows (results.csv): tornado charts, J(v).

Per variant, the *free optimum* is the cheapest verified feasible free-velocity row over the
step-duration settings, and the *highest feasible speed* is the largest velocity among its
verified feasible rows: the prescribed speeds and the free optimum's own velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from spejbl_gait_planner.walk.figures import pyplot, save_figure

FREE = "free"


@dataclass(frozen=True)
class VariantSummary:
    """Headline of one variant.

    Attributes:
        name, parameter, level: as in results.csv (level nan unless one-at-a-time).
        free_feasible: the free optimum is verified feasible.
        cost, step_length, velocity, step_duration: of the free optimum (nan if none).
        binding: constraints binding at the free optimum.
        highest_speed: highest verified feasible speed [m/s] (nan when none).
        curve: (target velocity, J) of the feasible prescribed speeds, by velocity.
    """

    name: str
    parameter: str
    level: float
    free_feasible: bool
    cost: float
    step_length: float
    velocity: float
    step_duration: float
    binding: str
    highest_speed: float
    curve: tuple[tuple[float, float], ...]


def _number(text: Any) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _feasible(row: Mapping[str, str]) -> bool:
    return row["status"] != "failed" and row["feasible"] == "True"


def summarise(rows: Sequence[Mapping[str, str]]) -> list[VariantSummary]:
    """One summary per variant, in the order of first appearance."""
    by_variant: dict[str, list[Mapping[str, str]]] = {}
    for row in rows:
        by_variant.setdefault(row["variant"], []).append(row)
    summaries = []
    for name, group in by_variant.items():
        feasible = [r for r in group if _feasible(r)]
        free = min((r for r in feasible if r["target_velocity"] == FREE),
                   key=lambda r: _number(r["cost"]), default=None)
        best: dict[float, float] = {}
        for row in feasible:
            if row["target_velocity"] != FREE:
                velocity = _number(row["target_velocity"])
                best[velocity] = min(best.get(velocity, math.inf), _number(row["cost"]))
        speeds = [_number(r["velocity"]) for r in feasible]
        summaries.append(VariantSummary(
            name=name, parameter=group[0]["parameter"], level=_number(group[0]["level"]),
            free_feasible=free is not None,
            cost=_number(free["cost"]) if free else math.nan,
            step_length=_number(free["step_length"]) if free else math.nan,
            velocity=_number(free["velocity"]) if free else math.nan,
            step_duration=_number(free["step_duration"]) if free else math.nan,
            binding=free["binding"] if free else "",
            highest_speed=max(speeds) if speeds else math.nan,
            curve=tuple(sorted(best.items()))))
    return summaries


METRICS = (("cost", "J of the free optimum [N² m s]"),
           ("step_length", "half-step length of the free optimum [m]"),
           ("highest_speed", "highest verified feasible speed [m/s]"))


def tornado_data(summaries: Sequence[VariantSummary], metric: str
                 ) -> tuple[float, list[tuple[str, list[tuple[float, float]]]]]:
    """Nominal value and, per parameter, (level, value) pairs, largest swing first."""
    nominal = next((getattr(s, metric) for s in summaries if s.parameter == "nominal"),
                   math.nan)
    groups: dict[str, list[tuple[float, float]]] = {}
    for summary in summaries:
        if summary.parameter not in ("nominal", "*"):
            groups.setdefault(summary.parameter, []).append(
                (summary.level, getattr(summary, metric)))

    def swing(item):
        deltas = [abs(v - nominal) if math.isfinite(v) else math.inf for _, v in item[1]]
        return max(deltas, default=0.0)
    return nominal, sorted(groups.items(), key=swing, reverse=True)


def plot_tornado(summaries: Sequence[VariantSummary], metric: str, label: str,
                 path: Path) -> Path:
    """Horizontal bars from the nominal value to each level's value, one row per parameter.

    A level without a verified feasible free optimum is marked with a red cross at the
    nominal value.
    """
    plt = pyplot()
    nominal, groups = tornado_data(summaries, metric)
    height = max(3.0, 0.32 * len(groups) + 1.5)
    figure, axis = plt.subplots(figsize=(10, height))
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:purple")
    for row, (parameter, levels) in enumerate(reversed(groups)):
        ordered = sorted(levels)
        colour_of = {level: colours[min(i, len(colours) - 1)] for i, (level, _) in
                     enumerate(ordered)}
        # the longest bar first, so that a shorter one on the same side stays visible
        for level, value in sorted(ordered, key=lambda item: -abs(item[1] - nominal)
                                   if math.isfinite(item[1]) else 0.0):
            colour = colour_of[level]
            if not math.isfinite(value):
                axis.plot([nominal], [row], "x", color="tab:red", ms=9)
                axis.annotate(f"{level:.4g}: none", (nominal, row), fontsize=7,
                              color="tab:red", xytext=(6, -3), textcoords="offset points")
                continue
            axis.barh(row, value - nominal, left=nominal, color=colour, alpha=0.75,
                      height=0.7)
            axis.annotate(f"{level:.4g}", (value, row), fontsize=7, va="center",
                          ha="left" if value >= nominal else "right")
    axis.set_yticks(range(len(groups)))
    axis.set_yticklabels([p for p, _ in reversed(groups)], fontsize=8)
    if math.isfinite(nominal):
        axis.axvline(nominal, color="black", lw=1)
    axis.set_xlabel(label + (f" (nominal {nominal:.4g})" if math.isfinite(nominal) else ""))
    axis.set_title("one at a time: each parameter at its levels (blue: lower, orange: higher)")
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def plot_curves(summaries: Sequence[VariantSummary], path: Path,
                columns: int = 4) -> Path:
    """J against prescribed velocity, one panel per parameter (nominal in grey in each)."""
    plt = pyplot()
    nominal = next((s for s in summaries if s.parameter == "nominal"), None)
    panels: dict[str, list[VariantSummary]] = {}
    for summary in summaries:
        if summary.parameter != "nominal":
            key = summary.parameter if summary.parameter != "*" else "variants"
            panels.setdefault(key, []).append(summary)
    if not panels and nominal is not None:
        panels["nominal"] = []
    count = max(len(panels), 1)
    columns = min(columns, count)
    rows = math.ceil(count / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3 * rows),
                                squeeze=False, sharex=True)
    for axis, (title, members) in zip(axes.ravel(), panels.items()):
        for summary, style in [(nominal, dict(color="grey", lw=2))] + [
                (m, {}) for m in members]:
            if summary is None:
                continue
            text = "nominal" if summary is nominal else (
                f"{summary.level:.4g}" if math.isfinite(summary.level) else summary.name)
            line, = axis.plot([v for v, _ in summary.curve], [j for _, j in summary.curve],
                              "o-", ms=3, label=text, **style)
            if summary.free_feasible:
                axis.plot([summary.velocity], [summary.cost], "*", ms=9,
                          color=line.get_color())
        axis.set_title(title, fontsize=8)
        axis.ticklabel_format(axis="y", useOffset=False)
        axis.legend(fontsize=6)
        axis.grid(alpha=0.3)
    for axis in axes.ravel()[len(panels):]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("v [m/s]")
    for axis in axes[:, 0]:
        axis.set_ylabel("J [N² m s]")
    figure.suptitle("J(v) per variant (stars: free optimum; missing points: no verified gait)")
    figure.tight_layout(rect=(0, 0, 1, 1 - 0.4 / (3 * rows)))
    save_figure(figure, path)
    plt.close(figure)
    return path


def write_summary_table(summaries: Sequence[VariantSummary], path: Path) -> Path:
    """Write summary.json: the per-variant headline (non-finite numbers as null)."""
    from spejbl_gait_planner.walk.results import summary_json, write_atomic

    data = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in vars(s).items()} for s in summaries]
    write_atomic(path, summary_json({"variants": json.loads(json.dumps(data))}))
    return path


def plot_study(rows: Sequence[Mapping[str, str]], directory: Path) -> list[Path]:
    """Write the study's figures and summary.json into ``directory``; return the paths."""
    directory = Path(directory)
    summaries = summarise(rows)
    paths = [write_summary_table(summaries, directory / "summary.json"),
             plot_curves(summaries, directory / "j_of_v.png")]
    if any(s.parameter not in ("nominal", "*") for s in summaries):
        for metric, label in METRICS:
            paths.append(plot_tornado(summaries, metric, label,
                                      directory / f"tornado_{metric}.png"))
    return paths
