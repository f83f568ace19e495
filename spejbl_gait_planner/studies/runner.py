"""Run a design study on Dask distributed and stream its rows to ``results.csv``.

One Dask task is one variant (:mod:`~spejbl_gait_planner.studies.tasks`). The rows of a
finished task are appended to ``results.csv`` at once, so an interrupted study resumes where
it stopped (``resume``); a study with nothing left to run needs no cluster.

Dask runs on a ``LocalCluster`` of worker processes on this machine (loopback only) unless a
scheduler address is given. The worker count and the address are checked, and the cluster is
reached, before anything is written to the output folder. A worker that dies loses only the
tasks it held: the scheduler gives them to another worker (up to
``distributed.scheduler.allowed-failures`` deaths per task), and each such task is named on
the progress stream; a task that raises is retried once, then recorded as ``failed`` (not
done on resume).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
import json
import os
from pathlib import Path
import sys
import threading
import time
from typing import Any, Callable, Iterator, TextIO

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.studies.results_file import (cell, MANIFEST_NAME, read_rows,
                                                      ResultsWriter, RESULTS_NAME, row_key)
from spejbl_gait_planner.studies.study import Study
from spejbl_gait_planner.studies.tasks import (expected_keys, failed_rows, make_task,
                                               solve_variant, STATUS_FAILED)

#: How long to try to reach a scheduler given by address.
CONNECT_TIMEOUT = "30s"
#: An example of a scheduler address, shown in messages.
ADDRESS_EXAMPLE = "tcp://127.0.0.1:8786"


def check_workers(workers: Any) -> int | None:
    """Return the LocalCluster's worker count (None: the number of cores).

    Raises:
        ConfigError: ``workers`` is not an integer >= 1.
    """
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", workers, "must be an integer >= 1 (worker processes "
                                                "of the LocalCluster)")
    return workers


def check_scheduler_address(address: Any) -> str | None:
    """Return a Dask scheduler address whose scheme and port Dask can use (None: none).

    Raises:
        ConfigError: the address is empty, has a scheme Dask has no transport for (e.g. the
            dashboard's ``http://``) or a port that is not a number.
    """
    if address is None:
        return None
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    if not isinstance(address, str) or not address.strip():
        raise ConfigError("--scheduler", address, f"must be an address like {ADDRESS_EXAMPLE}")
    scheme, location = parse_address(address.strip())
    if scheme not in backends:
        raise ConfigError("--scheduler", address,
                          f"unknown address scheme '{scheme}': a Dask scheduler listens on "
                          f"{', '.join(sorted(backends))}, e.g. {ADDRESS_EXAMPLE} (the "
                          "dashboard's http:// address is not the scheduler's)")
    if not location:
        raise ConfigError("--scheduler", address, f"has no host; e.g. {ADDRESS_EXAMPLE}")
    if scheme in ("tcp", "tls"):
        try:
            parse_host_port(location, 8786)
        except ValueError:
            raise ConfigError("--scheduler", address,
                              f"has no valid host:port; e.g. {ADDRESS_EXAMPLE}") from None
    return address.strip()


class ProgressBar:
    """A one-line text progress bar of finished variants (redrawn on a terminal)."""

    def __init__(self, total: int, done: int, stream: TextIO | None) -> None:
        """Start at ``done`` of ``total`` variants."""
        self.total, self.done, self.failed, self.stream = total, done, 0, stream
        self.started = time.monotonic()
        self.interactive = stream is not None and hasattr(stream, "isatty") and stream.isatty()
        self.show()

    def step(self, failed: bool) -> None:
        """Count one finished variant."""
        self.done += 1
        self.failed += int(failed)
        self.show()

    def show(self) -> None:
        """Draw the bar."""
        if self.stream is None:
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        text = (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} variants"
                f", {self.failed} failed, {time.monotonic() - self.started:6.0f} s")
        self.stream.write(("\r" + text) if self.interactive else (text + "\n"))
        if self.interactive and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


class RetryNotices:
    """Names each task the scheduler runs again because a worker died while holding it.

    Listens to the scheduler's ``remove-worker`` events (topic ``all``) from a worker that
    was not closed on purpose, and writes one line per task of this study it held.

    Attributes:
        retried: variant names, in the order their tasks were given to another worker (a
            name appears once per death).
    """

    def __init__(self, client, variants: dict[str, str], stream: TextIO | None) -> None:
        """Subscribe on ``client``; ``variants`` maps task keys to variant names."""
        self.client, self.variants, self.stream = client, variants, stream
        self.retried: list[str] = []
        self._lock = threading.Lock()
        client.subscribe_topic("all", self._event)

    def _event(self, event: tuple[float, Any]) -> None:
        _, message = event
        if not isinstance(message, dict) or message.get("action") != "remove-worker" \
                or message.get("expected"):
            return
        for key in sorted(str(k) for k in message.get("processing-tasks", ())):
            name = self.variants.get(key)
            if name is None:
                continue
            with self._lock:
                self.retried.append(name)
                attempt = self.retried.count(name) + 1
            if self.stream is not None:
                interactive = hasattr(self.stream, "isatty") and self.stream.isatty()
                self.stream.write(f"{chr(10) if interactive else ''}variant {name}: its "
                                  f"worker {message.get('worker', '?')} died; the scheduler "
                                  f"runs it again (attempt {attempt})\n")
                self.stream.flush()

    def close(self) -> None:
        """Stop listening."""
        self.client.unsubscribe_topic("all")


def _manifest(study: Study) -> dict[str, Any]:
    return {"name": study.name, "design": study.design, "fingerprint": study.fingerprint,
            "variants": len(study.variants), "speeds": list(study.speeds),
            "step_durations": study.step_durations,
            "step_duration_bounds": study.step_duration_bounds,
            "parameters": [{"label": p.label, "target": p.target, "paths": list(p.paths),
                            "nominal": p.nominal, "relative": p.relative}
                           for p in study.parameters]}


def _done_rows(study: Study, out: Path, resume: bool) -> list[dict[str, str]]:
    """Check the output folder, without writing to it, and return the rows already done."""
    manifest_path, results_path = out / MANIFEST_NAME, out / RESULTS_NAME
    if results_path.exists() and not resume:
        raise ConfigError("--out", str(out), f"already holds {RESULTS_NAME}; pass --resume to "
                                             "continue that study, or choose another folder")
    if not (resume and results_path.exists()):
        return []
    if manifest_path.exists():
        previous = json.loads(manifest_path.read_text(encoding="utf-8"))
        if previous.get("fingerprint") != study.fingerprint:
            raise ConfigError("--resume", str(out), "the folder holds another study "
                              f"(fingerprint {previous.get('fingerprint')}, this one "
                              f"{study.fingerprint})")
    rows = [row for row in read_rows(results_path) if row["status"] != STATUS_FAILED]
    have = {row_key(row) for row in rows}
    complete = {v.name for v in study.variants if expected_keys(study, v) <= have}
    return [row for row in rows if row["variant"] in complete]


def _write_manifest(study: Study, out: Path) -> None:
    from spejbl_gait_planner.walk.results import write_atomic

    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / MANIFEST_NAME, json.dumps(_manifest(study), indent=2) + "\n")


def make_client(scheduler: str | None = None, workers: int | None = None):
    """Return a Dask client of the scheduler at ``scheduler``, or of a new LocalCluster.

    The LocalCluster has ``workers`` single-threaded worker processes (default: the number
    of cores) and listens on 127.0.0.1 only (its dashboard too, on a free port).

    Raises:
        ConfigError: ``workers`` or the address is invalid (see :func:`check_workers` and
            :func:`check_scheduler_address`); nothing is started then.
    """
    workers = check_workers(workers)
    scheduler = check_scheduler_address(scheduler)
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    import logging

    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           silence_logs=logging.ERROR)
    return Client(cluster)


@contextmanager
def dask_client(client: Any, scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """Yield ``client``, or a client of :func:`make_client` that is closed afterwards.

    A client made here is closed on exit, with its LocalCluster; a caller's is left open.

    Raises:
        ConfigError: the cluster cannot be started or reached (names ``--scheduler``);
            nothing is written then.
    """
    if client is not None:
        yield client
        return
    try:
        client = make_client(scheduler, workers)
    except (OSError, TimeoutError) as error:
        raise ConfigError("--scheduler", scheduler, f"cannot start or reach the Dask "
                                                    f"cluster: {error}") from error
    try:
        yield client
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass
class StudyRun:
    """What a run did.

    Attributes:
        rows: every row of results.csv at the end (resumed ones included).
        skipped: variants already done (resume).
        solved: variants run now.
        failed: variants whose task failed.
        elapsed: wall time [s].
        retried: variants whose worker died while holding them (once per death), each run
            again by the scheduler.
    """

    rows: list[dict[str, str]]
    skipped: int
    solved: int
    failed: int
    elapsed: float
    retried: list[str]


def run_study(study: Study, out: Path, *, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, client=None,
              progress: TextIO | None = sys.stderr,
              on_row_batch: Callable[[list[dict[str, Any]]], None] | None = None) -> StudyRun:
    """Run every variant not yet done and stream its rows to ``out/results.csv``.

    The worker count and the scheduler address are checked, the output folder is read and
    the cluster is reached before anything is written; a study with nothing left to run
    (``resume``) needs no cluster and writes nothing.

    Args:
        study: the validated study.
        out: output folder (results.csv, study.json).
        scheduler: address of a running Dask scheduler (default: a new LocalCluster).
        workers: worker processes of the LocalCluster (default: the number of cores).
        resume: keep the complete variants of an earlier run of the same study.
        client: an existing Dask client to use (then ``scheduler``/``workers`` are ignored).
        progress: stream of the progress bar and notices (None: silent).
        on_row_batch: called with the rows of each finished variant (after they are written).

    Raises:
        ConfigError: bad workers, address or output folder, or the cluster cannot be
            started or reached (nothing is written then).
    """
    from distributed import as_completed

    started = time.monotonic()
    out = Path(out)
    check_workers(workers)
    check_scheduler_address(scheduler)
    kept = _done_rows(study, out, resume)
    done = {row["variant"] for row in kept}
    pending = [(index, v) for index, v in enumerate(study.variants) if v.name not in done]
    if not pending:
        if progress is not None:
            progress.write(f"nothing left to run: all {len(study.variants)} variants of "
                           f"study {study.name} are in {out / RESULTS_NAME}\n")
            progress.flush()
        return StudyRun(rows=kept, skipped=len(done), solved=0, failed=0,
                        elapsed=time.monotonic() - started, retried=[])
    failed, notices, writer = 0, None, None
    with dask_client(client, scheduler, workers) as client:  # nothing written if it fails
        try:
            _write_manifest(study, out)
            writer = ResultsWriter(out / RESULTS_NAME, kept)
            keys = {f"{study.name}-{study.fingerprint}-{index}": variant
                    for index, variant in pending}
            notices = RetryNotices(client, {key: v.name for key, v in keys.items()}, progress)
            bar = ProgressBar(len(study.variants), len(done), progress)
            futures = {client.submit(solve_variant, make_task(study, variant), retries=1,
                                     key=key): variant for key, variant in keys.items()}
            for future in as_completed(list(futures)):
                variant = futures.pop(future)
                try:
                    rows = future.result()
                except Exception as error:  # noqa: BLE001 - a task's own failure becomes rows
                    rows = failed_rows(study, variant, error)
                    failed += 1
                future.release()
                writer.write(rows)
                if on_row_batch is not None:
                    on_row_batch(rows)
                bar.step(rows[0]["status"] == STATUS_FAILED)
        finally:
            if notices is not None:
                notices.close()
            if writer is not None:
                writer.close()
    return StudyRun(rows=read_rows(out / RESULTS_NAME), skipped=len(done),
                    solved=len(pending) - failed, failed=failed,
                    elapsed=time.monotonic() - started,
                    retried=list(notices.retried) if notices is not None else [])


def run_serially(study: Study) -> list[dict[str, Any]]:
    """Every variant's rows, solved one after another in this process (the reference)."""
    return [{k: cell(v) for k, v in row.items()}
            for variant in study.variants for row in solve_variant(make_task(study, variant))]


def run_study_command(study_file: Path, out: Path, *, scheduler: str | None = None,
                      workers: int | None = None, resume: bool = False) -> int:
    """``spejbl-gait study``: validate, run, write the figures and print the headline.

    Returns:
        0 when every variant ran (or nothing was left to run), 1 when some task failed (its
        rows say why).

    Raises:
        ConfigError: the worker count, the scheduler address, the study file, a variant or
            the output folder is invalid, or the cluster cannot be reached (nothing has run
            and nothing is written then).
    """
    from spejbl_gait_planner.studies.figures import nominal_levels, plot_study, summarise
    from spejbl_gait_planner.studies.study import load_study

    check_workers(workers)
    check_scheduler_address(scheduler)
    study = load_study(study_file)
    where = scheduler or f"a LocalCluster of {workers or os.cpu_count()} worker processes"
    durations = (", ".join(f"{d:g}" for d in study.step_durations) if study.step_durations
                 else f"variable in {list(study.step_duration_bounds)}")
    print(f"study {study.name}: {study.design}, {len(study.parameters)} parameters, "
          f"{len(study.variants)} variants x (free + {len(study.speeds)} speeds) x Ts "
          f"{durations} s, on {where}", file=sys.stderr)
    run = run_study(study, Path(out), scheduler=scheduler, workers=workers, resume=resume,
                    progress=sys.stderr)
    figures = plot_study(run.rows, Path(out) / "figures", nominal_levels(study.parameters))
    print(f"{'variant':<44} {'J':>8} {'d [m]':>7} {'v [m/s]':>7} {'v max':>6}  binding")
    for summary in summarise(run.rows):
        restarted = (f" (re-solved from {float(summary.restarted_from):g} m/s)"
                     if summary.restarted_from else "")
        print(f"{summary.name[:44]:<44} {summary.cost:8.4g} {summary.step_length:7.4f} "
              f"{summary.velocity:7.3f} {summary.highest_speed:6.3f}  {summary.binding}"
              f"{restarted}")
    print(f"{run.solved} variants solved, {run.skipped} already done, {run.failed} failed, "
          f"in {run.elapsed:.0f} s; {out}/{RESULTS_NAME}, figures: "
          f"{', '.join(p.name for p in figures)}", file=sys.stderr)
    return 0 if run.failed == 0 else 1
