"""results.csv of a study: read back (a killed run's half line dropped) and appended to.

Every float is written as its ``repr``, so a row read back equals the row written.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, TextIO

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.studies.tasks import RESULT_FIELDS

MANIFEST_NAME, RESULTS_NAME = "study.json", "results.csv"


def cell(value: Any) -> str:
    """One value as results.csv holds it (floats exactly, as their repr)."""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_rows(path: Path) -> list[dict[str, str]]:
    """Rows of a results.csv (an incomplete last line, as a killed run may leave, dropped)."""
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as stream:
        text = stream.read()
    complete = text if text.endswith("\n") else text[:text.rfind("\n") + 1]
    reader = csv.DictReader(complete.splitlines(keepends=True))
    if reader.fieldnames is not None and tuple(reader.fieldnames) != RESULT_FIELDS:
        raise ConfigError(str(path), reader.fieldnames,
                          f"has other columns than this planner writes: {list(RESULT_FIELDS)}")
    return [row for row in reader if None not in row.values() and None not in row]


def row_key(row: Mapping[str, Any]) -> tuple[str, str, str]:
    """(variant, target velocity or 'free', Ts setting): what identifies a row."""
    return (row["variant"], row["target_velocity"], row["step_duration_setting"])


class ResultsWriter:
    """Appends rows to results.csv, each batch flushed and synced to disk."""

    def __init__(self, path: Path, keep: Iterable[dict[str, str]]) -> None:
        """Start the file anew with the header and the rows to ``keep`` (atomically)."""
        from spejbl_gait_planner.walk.results import write_atomic
        import io

        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=RESULT_FIELDS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(keep)
        write_atomic(path, buffer.getvalue())
        self._stream: TextIO = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._stream, fieldnames=RESULT_FIELDS,
                                      lineterminator="\n")

    def write(self, rows: Sequence[dict[str, Any]]) -> None:
        """Append the rows of one variant and sync them to disk."""
        self._writer.writerows([{k: cell(v) for k, v in row.items()} for row in rows])
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Close the file."""
        self._stream.close()
