"""Summaries and figures of a design study's rows (results.csv): tornado charts, J(v).

Per variant, the *free optimum* is the cheapest verified feasible free-velocity row over the
step-duration settings, and the *highest feasible speed* is the largest velocity among its
verified feasible rows: the prescribed speeds and the free optimum's own velocity. A tornado
chart colours each level by its side of the parameter's nominal value (blue below, orange
above), so it needs the nominal values (:func:`nominal_levels` of the study).
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence, Tuple

from spejbl_gait_planner.walk.figures import pyplot, save_figure

FREE = "free"
#: (nominal value, relative) of a parameter, by label: ``relative`` levels are factors of
#: the nominal value (their nominal level is 1).
NominalLevels = Mapping[str, Tuple[float, bool]]
#: Colours of a tornado bar by the level's side of the nominal (unknown: no nominal given).
SIDE_COLOURS = {"lower": "tab:blue", "higher": "tab:orange", "unknown": "tab:gray"}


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
        restarted_from: the prescribed speed whose solution the free optimum was re-solved
            from, because that gave a lower J ('' when the first free solve was kept).
        attempts: (target velocity, achieved velocity, J) of the last attempt at each
            prescribed speed without a verified gait (where a solve returned), by target.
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
    restarted_from: str = ""
    attempts: tuple[tuple[float, float, float], ...] = ()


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
        attempts = sorted(
            (_number(r["target_velocity"]), _number(r["velocity"]), _number(r["cost"]))
            for r in group if r["target_velocity"] != FREE and not _feasible(r)
            and r["status"] != "failed" and math.isfinite(_number(r["velocity"]))
            and math.isfinite(_number(r["cost"])))
        summaries.append(VariantSummary(
            name=name, parameter=group[0]["parameter"], level=_number(group[0]["level"]),
            free_feasible=free is not None,
            cost=_number(free["cost"]) if free else math.nan,
            step_length=_number(free["step_length"]) if free else math.nan,
            velocity=_number(free["velocity"]) if free else math.nan,
            step_duration=_number(free["step_duration"]) if free else math.nan,
            binding=free["binding"] if free else "",
            highest_speed=max(speeds) if speeds else math.nan,
            curve=tuple(sorted(best.items())),
            restarted_from=free.get("restarted_from", "") if free else "",
            attempts=tuple(attempts)))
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


def nominal_levels(parameters: Sequence[Any]) -> dict[str, tuple[float, bool]]:
    """(nominal value, relative) by label of a study's parameters (``StudyParameter``)."""
    return {p.label: (float(p.nominal), bool(p.relative)) for p in parameters}


@dataclass(frozen=True)
class TornadoBar:
    """One level's bar of a tornado chart.

    Attributes:
        row: the parameter's row (0 at the bottom: the smallest swing).
        parameter, level: the parameter and its level (a factor when relative).
        value: the metric at that level (nan: no verified free optimum).
        side: ``lower`` or ``higher`` than the nominal level, ``unknown`` without one.
        text: the level as labelled (``×1.3`` for a factor).
        colour: ``SIDE_COLOURS[side]``.
    """

    row: int
    parameter: str
    level: float
    value: float
    side: str
    text: str
    colour: str


def tornado_bars(summaries: Sequence[VariantSummary], metric: str,
                 nominals: NominalLevels | None = None) -> tuple[float, list[TornadoBar]]:
    """Nominal value of the metric and the bars of every level (see :func:`plot_tornado`).

    A parameter missing from ``nominals`` is taken as relative (nominal level 1) when its
    variants are named ``label*factor``, else its side is ``unknown``.
    """
    nominal, groups = tornado_data(summaries, metric)
    names = {s.parameter: s.name for s in summaries}
    bars = []
    for row, (parameter, levels) in enumerate(reversed(groups)):
        if nominals is not None and parameter in nominals:
            reference, relative = nominals[parameter]
            reference = 1.0 if relative else reference
        else:
            relative = names.get(parameter, "").startswith(f"{parameter}*")
            reference = 1.0 if relative else math.nan
        for level, value in levels:
            side = ("unknown" if not math.isfinite(reference)
                    else "lower" if level < reference else "higher")
            text = f"×{level:.4g}" if relative else f"{level:.4g}"
            bars.append(TornadoBar(row, parameter, level, value, side, text, SIDE_COLOURS[side]))
    return nominal, bars


def plot_tornado(summaries: Sequence[VariantSummary], metric: str, label: str,
                 path: Path, nominals: NominalLevels | None = None) -> Path:
    """Horizontal bars from the nominal value to each level's value, one row per parameter.

    A bar is blue when its level is below the parameter's nominal value, orange above (see
    :func:`tornado_bars`); scale levels are labelled ``×factor``. A level without a verified
    feasible free optimum is marked with a red cross at the nominal value.
    """
    plt = pyplot()
    nominal, bars = tornado_bars(summaries, metric, nominals)
    rows = sorted({(bar.row, bar.parameter) for bar in bars})
    height = max(3.0, 0.32 * len(rows) + 1.5)
    figure, axis = plt.subplots(figsize=(10, height))
    # each level in its own band of the parameter's row, in the order of the levels
    for row, _ in rows:
        members = sorted((bar for bar in bars if bar.row == row), key=lambda b: b.level)
        band = 0.8 / len(members)
        for index, bar in enumerate(members):
            y = row + (index - 0.5 * (len(members) - 1)) * band
            if not math.isfinite(bar.value):
                axis.plot([nominal], [y], "x", color="tab:red", ms=7)
                axis.annotate(f"{bar.text}: none", (nominal, y), fontsize=7,
                              color="tab:red", xytext=(6, -3), textcoords="offset points")
                continue
            width = bar.value - nominal
            if abs(width) <= 1e-9 * max(abs(nominal), 1.0):  # round-off, not a change
                width = 0.0
            axis.barh(y, width, left=nominal, color=bar.colour, alpha=0.8,
                      height=0.9 * band)
            axis.annotate(bar.text, (nominal + width, y), fontsize=7, va="center",
                          xytext=(3 if width >= 0 else -3, 0), textcoords="offset points",
                          ha="left" if width >= 0 else "right")
    axis.set_yticks([row for row, _ in rows])
    axis.set_yticklabels([parameter for _, parameter in rows], fontsize=8)
    axis.margins(x=0.12)
    axis.ticklabel_format(axis="x", useOffset=False)
    swing = max((abs(b.value - nominal) for b in bars if math.isfinite(b.value)), default=0.0)
    if math.isfinite(nominal) and swing <= 1e-6 * max(abs(nominal), 1.0):
        axis.set_xlim(nominal - 0.05 * max(abs(nominal), 1e-3),
                      nominal + 0.05 * max(abs(nominal), 1e-3))  # no level changes it
    if math.isfinite(nominal):
        axis.axvline(nominal, color="black", lw=1)
    axis.set_xlabel(label + (f" (nominal {nominal:.4g})" if math.isfinite(nominal) else ""))
    axis.set_title("one at a time: each parameter at its levels (blue: below its nominal "
                   "value, orange: above; ×: a factor of it)", fontsize=9)
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path


def _draw_attempts(axis, summary: VariantSummary, colour: str, top: float) -> None:
    """Hollow markers at the last attempts of speeds without a verified gait.

    Each at the velocity it reached, dotted to its target; one whose J is above ``top`` (the
    panel's upper limit: an infeasible iterate's J can be several times a gait's) sits on the
    top edge as a hollow triangle.
    """
    for target, velocity, cost in summary.attempts:
        above = cost > top
        y = top if above else cost
        axis.plot([velocity, target], [y, y], ":", color=colour, lw=1, clip_on=False)
        axis.plot([velocity], [y], "^" if above else "o", ms=6, mfc="none", color=colour,
                  clip_on=False, zorder=3)


def _draw_panel(axis, nominal: VariantSummary | None, members: Sequence[VariantSummary],
                relative: bool) -> None:
    """One panel of :func:`plot_curves`: J(v) of the nominal and of a parameter's levels."""
    drawn = [(s, dict(color="grey", lw=2)) for s in [nominal] if s is not None] + [
        (m, {}) for m in members]
    feasible = [j for s, _ in drawn for _, j in s.curve] + [
        s.cost for s, _ in drawn if s.free_feasible]
    attempted = [j for s, _ in drawn for _, _, j in s.attempts]
    low, high = min(feasible or attempted or [0.0]), max(feasible or attempted or [1.0])
    pad = max(0.12 * (high - low), 0.02 * abs(high), 1e-3)
    low, high = low - pad, high + pad
    for summary, style in drawn:
        text = "nominal" if summary is nominal else (
            (f"×{summary.level:.4g}" if relative else f"{summary.level:.4g}")
            if math.isfinite(summary.level) else summary.name)
        line, = axis.plot([v for v, _ in summary.curve], [j for _, j in summary.curve],
                          "o-", ms=3, label=text, **style)
        if summary.free_feasible:
            axis.plot([summary.velocity], [summary.cost], "*", ms=10,
                      color=line.get_color(), clip_on=False, zorder=3)
        _draw_attempts(axis, summary, line.get_color(), high)
    axis.set_ylim(low, high)
    axis.margins(x=0.08)
    axis.ticklabel_format(axis="y", useOffset=False)
    axis.legend(fontsize=6)
    axis.grid(alpha=0.3)


def plot_curves(summaries: Sequence[VariantSummary], path: Path,
                columns: int = 4) -> Path:
    """J against prescribed velocity, one panel per parameter (nominal in grey in each).

    Stars: free optima; hollow markers: last attempts at speeds without a verified gait (see
    :func:`_draw_attempts`). Scale levels are labelled ``×factor``.
    """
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
        relative = any(m.name.startswith(f"{m.parameter}*") for m in members)
        _draw_panel(axis, nominal, members, relative)
        axis.set_title(title, fontsize=8)
    for axis in axes.ravel()[len(panels):]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("v [m/s]")
    for axis in axes[:, 0]:
        axis.set_ylabel("J [N² m s]")
    figure.suptitle("J(v) per variant. Stars: free optimum. Hollow: the last attempt at a "
                    "speed with no verified gait, at the velocity it reached, dotted to its "
                    "target (▲ on the top edge: J above the panel)", fontsize=9)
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


def plot_study(rows: Sequence[Mapping[str, str]], directory: Path,
               nominals: NominalLevels | None = None) -> list[Path]:
    """Write the study's figures and summary.json into ``directory``; return the paths.

    ``nominals``: the parameters' nominal values (:func:`nominal_levels`), which colour the
    tornado charts' bars.
    """
    directory = Path(directory)
    summaries = summarise(rows)
    paths = [write_summary_table(summaries, directory / "summary.json"),
             plot_curves(summaries, directory / "j_of_v.png")]
    if any(s.parameter not in ("nominal", "*") for s in summaries):
        for metric, label in METRICS:
            paths.append(plot_tornado(summaries, metric, label,
                                      directory / f"tornado_{metric}.png", nominals))
    return paths
