"""Command scripts of a walk: a CSV of ``t_start, vx, vy, wz`` rows (issue 22 item 4).

Each row commands the robot's planar velocity from ``t_start`` [s] (walk time: 0 at the
first row of walk.csv) until the next row's t_start: vx [m/s] along the (turning) path, vy
[m/s] across it (left > 0), wz [rad/s] (counter-clockwise, to the left, > 0). The first row
has t_start = 0; t_start increases strictly; the last row is the stop (0, 0, 0) and only
the last one is. A row outside :data:`COMMAND_RANGES` is refused, naming its row and field.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
import math
from pathlib import Path

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.gait.stride import TurningCommand

#: The columns of a command file, in order.
COMMAND_FIELDS: tuple[str, ...] = ("t_start", "vx", "vy", "wz")
#: Accepted values [m/s, m/s, rad/s] of each command field (the SPEJBL's plausible range).
COMMAND_RANGES: dict[str, tuple[float, float]] = {
    "vx": (0.0, 1.0), "vy": (-0.2, 0.2), "wz": (-1.0, 1.0)}


class CommandFileError(GaitPlannerError, ValueError):
    """A command file is malformed; names the file, the row (1 = first data row), the field."""

    def __init__(self, path: str | Path, row: int | None, field: str | None,
                 reason: str) -> None:
        self.path, self.row, self.field, self.reason = str(path), row, field, reason
        where = "" if row is None else f" row {row}"
        where += "" if field is None else f" field '{field}'"
        super().__init__(f"command file {path}{where}: {reason}")


@dataclass(frozen=True)
class Command:
    """One row of a command script.

    Attributes:
        t_start: [s] walk time from which the command holds.
        vx, vy, wz: [m/s, m/s, rad/s] the commanded planar velocity (module docstring).
        row: its row in the file (1 = the first data row).
    """

    t_start: float
    vx: float
    vy: float
    wz: float
    row: int = 0

    @property
    def is_stop(self) -> bool:
        """Tell whether the command is the stop (0, 0, 0)."""
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0

    @property
    def key(self) -> tuple[float, float, float]:
        """Return (vx, vy, wz)."""
        return (self.vx, self.vy, self.wz)

    def turning(self) -> TurningCommand:
        """Return the stride command (vx prescribed)."""
        return TurningCommand(self.vx, self.vy, self.wz)


def _number(path: Path, row: int, field: str, text: str | None) -> float:
    if text is None or text.strip() == "":
        raise CommandFileError(path, row, field, "missing value")
    try:
        value = float(text)
    except ValueError:
        raise CommandFileError(path, row, field, f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise CommandFileError(path, row, field, f"must be finite, got {text!r}")
    low, high = COMMAND_RANGES.get(field, (0.0, math.inf))
    if not low <= value <= high:
        unit = "s" if field == "t_start" else ("rad/s" if field == "wz" else "m/s")
        raise CommandFileError(path, row, field,
                               f"{value:g} {unit} is outside [{low:g}, {high:g}] {unit}")
    return value


def check_commands(commands: list[Command], path: str | Path = "<commands>") -> list[Command]:
    """Check the order and the stop of ``commands`` (module docstring); return them.

    Raises:
        CommandFileError: naming the row and the field at fault.
    """
    if len(commands) < 2:
        raise CommandFileError(path, None, None, f"needs at least a walking command and the "
                               f"stop (0, 0, 0), got {len(commands)} row(s)")
    if commands[0].t_start != 0.0:
        raise CommandFileError(path, commands[0].row, "t_start",
                               f"the first command starts the walk: must be 0, got "
                               f"{commands[0].t_start:g} s")
    for before, after in zip(commands, commands[1:]):
        if after.t_start <= before.t_start:
            raise CommandFileError(path, after.row, "t_start",
                                   f"must increase: {after.t_start:g} s after "
                                   f"{before.t_start:g} s of row {before.row}")
    for command in commands[:-1]:
        if command.is_stop:
            raise CommandFileError(path, command.row, "vx",
                                   "only the last row may be the stop (0, 0, 0)")
    if not commands[-1].is_stop:
        raise CommandFileError(path, commands[-1].row, "vx",
                               f"the last row must be the stop (0, 0, 0), got "
                               f"{commands[-1].key}")
    return commands


def read_commands(path: str | Path) -> list[Command]:
    """Read and check a command file (CSV with the header ``t_start,vx,vy,wz``).

    Raises:
        CommandFileError: a missing column, a bad or out-of-range value, a t_start that does
            not increase, no final stop; naming the row and the field.
        OSError: the file cannot be read.
    """
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        header = [name.strip() for name in (reader.fieldnames or [])]
        missing = [name for name in COMMAND_FIELDS if name not in header]
        if missing:
            raise CommandFileError(path, None, missing[0],
                                   f"missing column (header {header}, expected "
                                   f"{list(COMMAND_FIELDS)})")
        commands = []
        for number, raw in enumerate(reader, start=1):
            cells = {(k or "").strip(): v for k, v in raw.items()}
            values = [_number(path, number, name, cells.get(name)) for name in COMMAND_FIELDS]
            commands.append(Command(*values, row=number))
    return check_commands(commands, path)


__all__ = ["COMMAND_FIELDS", "COMMAND_RANGES", "Command", "CommandFileError",
           "check_commands", "read_commands"]
