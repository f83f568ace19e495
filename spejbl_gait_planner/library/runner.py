"""Plan a library on Dask distributed and stream its entries to the library directory.

One Dask task per gait and per transition. A gait's task takes its continuation parent's
result as an argument (``LibrarySpec.parent``: the warm start), a transition's the results of
its two gaits, so Dask runs them as soon as those are done, on a ``LocalCluster`` of worker
processes (default) or on the scheduler at an address (``studies.runner.dask_client``). The
client writes each entry as it arrives (``store.IndexWriter``), so a killed run loses no
finished entry and ``resume`` plans only what is missing. A worker that dies loses only the
tasks it held: the scheduler runs them again (each named on the progress stream); a task
that raises is retried once, then recorded as ``failed`` (planned again on resume).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import sys
import time
from typing import Any, TextIO

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.library.entries import (Entry, FAILED, failed_entry, plan_gait,
                                                 plan_pair)
from spejbl_gait_planner.library.spec import gait_name, LibrarySpec, transition_name
from spejbl_gait_planner.library.store import (INDEX_NAME, IndexWriter, MANIFEST_NAME,
                                               read_entries, write_manifest)
from spejbl_gait_planner.studies.runner import (check_scheduler_address, check_workers,
                                                dask_client, ProgressBar, RetryNotices)


@dataclass
class LibraryRun:
    """What a run did.

    Attributes:
        entries: every entry of the library at the end (resumed ones included).
        skipped: entries already done (resume); planned: entries planned now.
        failed: tasks that raised; elapsed: wall time [s].
        retried: entries whose worker died while holding them (once per death).
    """

    entries: list[Entry]
    skipped: int
    planned: int
    failed: int
    elapsed: float
    retried: list[str]


def gait_order(spec: LibrarySpec) -> list[tuple[int, int, int]]:
    """Return the grid indices with every parent before its children (continuation)."""
    depth: dict[tuple[int, int, int], int] = {}

    def level(index: tuple[int, int, int]) -> int:
        if index not in depth:
            parent = spec.parent(index)
            depth[index] = 0 if parent is None else level(parent) + 1
        return depth[index]

    return sorted(spec.indices(), key=lambda index: (level(index), index))


def _kept(spec: LibrarySpec, out: Path, resume: bool) -> dict[str, Entry]:
    """Check the output folder without writing to it; return the entries already done."""
    if (out / INDEX_NAME).exists() and not resume:
        raise ConfigError("--out", str(out), f"already holds {INDEX_NAME}; pass --resume to "
                                             "continue that library, or choose another folder")
    if not (resume and (out / INDEX_NAME).exists() and (out / MANIFEST_NAME).exists()):
        return {}
    entries = read_entries(out, spec.fingerprint, tolerate_truncation=True)
    return {entry.row["name"]: entry for entry in entries if entry.row["status"] != FAILED}


def run_library(spec: LibrarySpec, out: Path, *, scheduler: str | None = None,
                workers: int | None = None, resume: bool = False, client: Any = None,
                progress: TextIO | None = sys.stderr) -> LibraryRun:
    """Plan every entry not yet done and stream it to ``out`` (module docstring).

    Raises:
        ConfigError: bad workers, address or output folder, a resumed library that is not
            this one or is damaged (naming the entry), or an unreachable cluster; nothing is
            written then.
    """
    from distributed import as_completed

    started = time.monotonic()
    out = Path(out)
    check_workers(workers)
    check_scheduler_address(scheduler)
    kept = _kept(spec, out, resume)
    order = gait_order(spec)
    pairs = spec.neighbour_pairs()
    names = {index: gait_name(spec.command(index)) for index in order}
    total = len(order) + len(pairs)
    if len(kept) == total:
        if progress is not None:
            progress.write(f"nothing left to plan: all {total} entries are in {out}\n")
        return LibraryRun(list(kept.values()), len(kept), 0, 0,
                          time.monotonic() - started, [])
    failed, notices, writer, written = 0, None, None, dict(kept)
    with dask_client(client, scheduler, workers) as client:  # nothing written if it fails
        try:
            write_manifest(out, spec)
            writer = IndexWriter(out, [entry.row for entry in kept.values()])
            tag = f"{spec.name}-{spec.fingerprint}"
            sources: dict[tuple[int, int, int], Any] = {}
            futures: dict[Any, tuple[str, str, Any]] = {}
            for index in order:
                name, command = names[index], spec.command(index)
                if name in kept:
                    sources[index] = kept[name]
                    continue
                parent = spec.parent(index)
                future = client.submit(plan_gait, spec, command,
                                       None if parent is None else sources[parent],
                                       retries=1, key=f"{tag}-{name}")
                sources[index] = future
                futures[future] = ("gait", name, command)
            for a, b in pairs:
                name = transition_name(names[a], names[b])
                if name in kept:
                    continue
                future = client.submit(plan_pair, spec, sources[a], sources[b], retries=1,
                                       key=f"{tag}-{name}")
                futures[future] = ("transition", name, spec.command(a))
            notices = RetryNotices(client, {f.key: v[1] for f, v in futures.items()}, progress)
            bar = ProgressBar(total, len(kept), progress)
            for future in as_completed(list(futures)):
                kind, name, command = futures.pop(future)
                try:
                    entry = future.result()
                except Exception as error:  # noqa: BLE001 - a task's own failure is an entry
                    entry = failed_entry(kind, name, command, error)
                    failed += 1
                future.release()
                entry.row.update(writer.write(entry))
                written[name] = entry
                bar.step(entry.row["status"] != "feasible")
        finally:
            if notices is not None:
                notices.close()
            if writer is not None:
                writer.close()
    counts: dict[str, int] = {}
    for entry in written.values():
        key = f"{entry.row['kind']}_{entry.row['status']}"
        counts[key] = counts.get(key, 0) + 1
    write_manifest(out, spec, counts)
    return LibraryRun(list(written.values()), len(kept), len(written) - len(kept) - failed,
                      failed, time.monotonic() - started,
                      list(notices.retried) if notices is not None else [])


__all__ = ["LibraryRun", "gait_order", "run_library"]
