"""The library file: a directory a user can read without our code (docs/library.md).

``DIR/library.json`` (format, name, fingerprint, the grid, counts), ``DIR/index.csv`` (one
row per entry, ``entries.INDEX_FIELDS``; floats as their repr) and one NumPy ``.npz`` per
entry with arrays (``DIR/gaits/<name>.npz``, ``DIR/transitions/<name>.npz``; an infeasible
transition has none). Each row carries its file's SHA-256. An entry's file is written
atomically before its row is appended and synced, so a killed run leaves at most a
half-written last row, which ``--resume`` drops; reading a library refuses a truncated
index, a missing, corrupt or altered file, naming the entry.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.library.entries import Entry, INDEX_FIELDS
from spejbl_gait_planner.library.spec import LibrarySpec
from spejbl_gait_planner.walk.results import write_atomic

FORMAT = "spejbl-gait-library/1"
MANIFEST_NAME, INDEX_NAME = "library.json", "index.csv"
#: Arrays every entry file holds.
REQUIRED_ARRAYS = ("x", "t", "q", "dq", "tau", "joint_names")


class LibraryFileError(ConfigError):
    """A library directory that is not complete and intact; names the entry."""

    def __init__(self, entry: str, path: Path, reason: str) -> None:
        super().__init__(f"library entry {entry}", str(path), reason)
        self.entry = entry


def _cell(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def entry_path(kind: str, name: str) -> str:
    """Return an entry file's path relative to the library directory."""
    return f"{'gaits' if kind == 'gait' else 'transitions'}/{name}.npz"


def manifest(spec: LibrarySpec, counts: dict[str, int] | None = None) -> dict[str, Any]:
    """Return library.json's content."""
    return {"format": FORMAT, "name": spec.name, "fingerprint": spec.fingerprint,
            "axes": dict(zip(("vx", "vy", "wz"), map(list, spec.axes))),
            "step_duration": spec.step_duration,
            "step_duration_bounds": spec.step_duration_bounds,
            "gait_config": spec.gait_config, "entries": counts or {}}


def write_manifest(directory: Path, spec: LibrarySpec, counts: dict[str, int] | None = None
                   ) -> None:
    """Write library.json atomically."""
    directory.mkdir(parents=True, exist_ok=True)
    write_atomic(directory / MANIFEST_NAME, json.dumps(manifest(spec, counts), indent=2) + "\n")


class IndexWriter:
    """Writes entry files and appends their rows to index.csv, each synced to disk."""

    def __init__(self, directory: Path, keep: Iterable[dict[str, str]]) -> None:
        """Start index.csv anew with the header and the rows to ``keep`` (atomically)."""
        self.directory = directory
        for sub in ("gaits", "transitions"):
            (directory / sub).mkdir(parents=True, exist_ok=True)
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=INDEX_FIELDS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(keep)
        write_atomic(directory / INDEX_NAME, buffer.getvalue())
        self._stream = (directory / INDEX_NAME).open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._stream, fieldnames=INDEX_FIELDS,
                                      lineterminator="\n")

    def write(self, entry: Entry) -> dict[str, str]:
        """Write the entry's file (if it has its arrays), then its row; return the row."""
        row = dict(entry.row)
        arrays = entry.arrays
        if all(key in arrays for key in REQUIRED_ARRAYS):  # else a failed solve: no file
            relative = entry_path(row["kind"], row["name"])
            buffer = io.BytesIO()
            np.savez_compressed(buffer, **arrays)
            data = buffer.getvalue()
            path = self.directory / relative
            temporary = path.with_suffix(".npz.part")
            temporary.write_bytes(data)
            os.replace(temporary, path)
            row.update(file=relative, sha256=hashlib.sha256(data).hexdigest())
        cells = {key: _cell(row.get(key, "")) for key in INDEX_FIELDS}
        self._writer.writerow(cells)
        self._stream.flush()
        os.fsync(self._stream.fileno())
        return cells

    def close(self) -> None:
        """Close index.csv."""
        self._stream.close()


def read_index(directory: Path, tolerate_truncation: bool = False) -> list[dict[str, str]]:
    """Return index.csv's rows.

    Raises:
        LibraryFileError: other columns, or a truncated last row (unless tolerated: then it
            is dropped, as ``--resume`` does after a killed run), naming the entry.
    """
    path = directory / INDEX_NAME
    if not path.is_file():
        raise LibraryFileError("index", path, f"no {INDEX_NAME}: not a library directory")
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        partial = text[text.rfind("\n") + 1:]
        if not tolerate_truncation:
            name = next(csv.reader([partial]), ["?", "?"])
            raise LibraryFileError(repr(name[1] if len(name) > 1 else partial[:40]), path,
                                   "its row is truncated (the run was interrupted; "
                                   "continue it with --resume)")
        text = text[:text.rfind("\n") + 1]
    reader = csv.DictReader(text.splitlines(keepends=True))
    if reader.fieldnames is None or tuple(reader.fieldnames) != INDEX_FIELDS:
        raise LibraryFileError("index", path, f"has other columns than {list(INDEX_FIELDS)}")
    rows = []
    for line, row in enumerate(reader, start=2):
        if None in row or None in row.values():
            raise LibraryFileError(repr(row.get("name")), path,
                                   f"line {line} has the wrong number of fields")
        rows.append(row)
    return rows


def load_arrays(directory: Path, row: dict[str, str]) -> dict[str, np.ndarray]:
    """Return an entry's arrays after checking its file's SHA-256 and contents.

    Raises:
        LibraryFileError: the file is missing, altered, corrupt, or lacks an array, naming
            the entry.
    """
    name = repr(row["name"])
    path = directory / row["file"]
    try:
        data = path.read_bytes()
    except OSError as error:
        raise LibraryFileError(name, path, f"its file cannot be read: {error}") from error
    digest = hashlib.sha256(data).hexdigest()
    if digest != row["sha256"]:
        raise LibraryFileError(name, path, f"its file is corrupt or truncated (SHA-256 "
                                           f"{digest[:12]}..., index.csv says "
                                           f"{row['sha256'][:12]}...)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except (OSError, ValueError) as error:
        raise LibraryFileError(name, path, f"its file is not a valid .npz: {error}") from error
    missing = [key for key in REQUIRED_ARRAYS if key not in arrays]
    if missing:
        raise LibraryFileError(name, path, f"its file lacks the arrays {missing}")
    samples = arrays["t"].shape[0]
    for key in ("q", "dq", "tau"):
        if arrays[key].shape != (samples, 12):
            raise LibraryFileError(name, path, f"array {key} has shape {arrays[key].shape}, "
                                               f"expected ({samples}, 12)")
    return arrays


def read_entries(directory: Path, spec_fingerprint: str | None = None,
                 tolerate_truncation: bool = False) -> list[Entry]:
    """Return every entry of a library directory, each file checked (``load_arrays``).

    Raises:
        LibraryFileError: no manifest, another format or library (fingerprint), a
            truncated index, a duplicated entry or a bad file, naming the entry.
    """
    directory = Path(directory)
    path = directory / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise LibraryFileError("manifest", path, f"cannot be read: {error}") from error
    if data.get("format") != FORMAT:
        raise LibraryFileError("manifest", path, f"format {data.get('format')!r}, expected "
                                                 f"{FORMAT!r}")
    if spec_fingerprint is not None and data.get("fingerprint") != spec_fingerprint:
        raise LibraryFileError("manifest", path, f"holds another library (fingerprint "
                                                 f"{data.get('fingerprint')}, this one "
                                                 f"{spec_fingerprint})")
    entries, seen = [], set()
    for row in read_index(directory, tolerate_truncation):
        if row["name"] in seen:
            raise LibraryFileError(repr(row["name"]), directory / INDEX_NAME,
                                   "appears twice in index.csv")
        seen.add(row["name"])
        entries.append(Entry(row, load_arrays(directory, row) if row["file"] else {}))
    return entries


__all__ = ["FORMAT", "INDEX_NAME", "IndexWriter", "LibraryFileError", "MANIFEST_NAME",
           "REQUIRED_ARRAYS", "entry_path", "load_arrays", "manifest", "read_entries",
           "read_index", "write_manifest"]
