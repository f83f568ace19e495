"""The node's bag directory: generated bag names, partial directories and their clean-up.

ROS-free: a bag ``<directory>/plan_<YYYYmmdd>_<HHMMSS>_<seq>`` is first written in a hidden
sibling ``.<name>.<random>.partial`` (:func:`partial_path`) and renamed when complete, so a
process killed while recording leaves only such a directory, which
:func:`remove_stale_partials` removes at the next start-up.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import secrets
import shutil
import threading
import time

from spejbl_gait_planner.errors import RecordingError

#: Names of the bags the node writes: ``plan_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC, seq >= 1).
BAG_NAME_RE = re.compile(r'plan_\d{8}_\d{6}_\d{4,9}')
#: Hidden partial directories of such bags.
PARTIAL_NAME_RE = re.compile(r'\.plan_\d{8}_\d{6}_\d{4,9}\.[0-9a-f]{8}\.partial')
#: Largest bag sequence number (nine digits).
MAX_BAG_SEQUENCE = 999_999_999


def plan_bag_name(sequence: int, when: float | None = None) -> str:
    """Generate the name of a node bag: ``plan_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC).

    Args:
        sequence: the node's bag counter, in [1, :data:`MAX_BAG_SEQUENCE`].
        when: time of the plan [s since the epoch]; now if None.

    Raises:
        RecordingError: ``sequence`` is not an int in range or ``when`` is not a finite time.
    """
    if (isinstance(sequence, bool) or not isinstance(sequence, int)
            or not 1 <= sequence <= MAX_BAG_SEQUENCE):
        raise RecordingError(
            f'bag sequence must be an int in [1, {MAX_BAG_SEQUENCE}] (got {sequence!r})')
    try:
        stamp = time.strftime('%Y%m%d_%H%M%S', time.gmtime(time.time() if when is None else when))
    except (TypeError, ValueError, OverflowError, OSError) as error:
        raise RecordingError(f'bag time must be a time since the epoch (got {when!r})') from error
    name = f'plan_{stamp}_{sequence:04d}'
    if not BAG_NAME_RE.fullmatch(name):  # e.g. a year beyond 9999
        raise RecordingError(f'bag time out of range (got {when!r})')
    return name


def resolve_bag_directory(directory: str | os.PathLike) -> Path:
    """Return the bag directory as an absolute real path (``~``, ``..``, links resolved).

    Raises:
        RecordingError: the value is not a non-empty path or holds a NUL character.
    """
    try:
        text = os.fspath(directory)
    except TypeError:
        raise RecordingError(f'bag directory must be a path (got {directory!r})') from None
    if not isinstance(text, str) or not text.strip() or '\0' in text:
        raise RecordingError(
            f'bag directory must be a non-empty path without NUL characters (got {text!r})')
    try:
        return Path(os.path.expanduser(text)).resolve()
    except (OSError, RuntimeError, ValueError) as error:
        raise RecordingError(f'cannot resolve the bag directory {text!r}: {error}') from error


def bag_path_in(directory: str | os.PathLike, name: str) -> Path:
    """Place the generated bag name ``name`` (:data:`BAG_NAME_RE`) directly inside ``directory``.

    Raises:
        RecordingError: ``name`` is not a generated bag name, or ``directory`` is invalid.
    """
    if not isinstance(name, str) or not BAG_NAME_RE.fullmatch(name):
        raise RecordingError(f'not a generated bag name: {name!r:.300}')
    return resolve_bag_directory(directory) / name


def remove_stale_partials(directory: str | os.PathLike, max_age: float,
                          now: float | None = None) -> list[Path]:
    """Remove the partial bag directories older than ``max_age`` [s] from ``directory``.

    Only real directories whose names match :data:`PARTIAL_NAME_RE` are removed; complete
    bags, younger partials, symbolic links and everything else stay. A missing directory is
    not an error. Returns the directories removed.

    Raises:
        RecordingError: ``directory`` exists but cannot be listed.
    """
    root = resolve_bag_directory(directory)
    now = time.time() if now is None else now
    try:
        entries = list(os.scandir(root))
    except FileNotFoundError:
        return []
    except OSError as error:
        raise RecordingError(f'cannot list the bag directory {root}: {error}') from error
    removed = []
    for entry in entries:
        try:
            if (not PARTIAL_NAME_RE.fullmatch(entry.name)
                    or not entry.is_dir(follow_symlinks=False)
                    or now - entry.stat(follow_symlinks=False).st_mtime < max_age):
                continue
        except OSError:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        if not os.path.lexists(entry.path):
            removed.append(Path(entry.path))
    return removed


def partial_path(bag_dir: Path) -> Path:
    """Return a new name ``.<name>.<8 hex digits>.partial`` next to ``bag_dir`` to write it in."""
    return bag_dir.with_name(f'.{bag_dir.name}.{secrets.token_hex(4)}.partial')


class BagNamer:
    """Hands out new bag paths: generated names, numbered from 1, never an existing path.

    Thread-safe: concurrent callers get distinct paths.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._sequence = 0

    def next_path(self, directory: str | os.PathLike, when: float | None = None) -> Path:
        """Return a new bag path directly inside the resolved ``directory``.

        Args:
            directory: the bag directory (``~`` expanded, links resolved).
            when: time of the plan [s since the epoch]; now if None.

        Raises:
            RecordingError: the directory is invalid or the counter overflowed.
        """
        root = resolve_bag_directory(directory)
        when = time.time() if when is None else when
        with self._lock:
            while True:
                self._sequence += 1
                candidate = bag_path_in(root, plan_bag_name(self._sequence, when))
                if not (candidate.exists() or candidate.is_symlink()):
                    return candidate
