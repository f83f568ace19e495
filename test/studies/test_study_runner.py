"""Studies on Dask: same rows as serial plans, a killed worker, resume, external scheduler.

Every cluster is on 127.0.0.1 with two single-threaded worker processes. The studies are tiny
and end on iteration budgets (their wall-clock safety net is far away), so that their results
do not depend on the machine's load: two clusters give the same verdicts, and the same numbers
for every converged row. Nothing here depends on where a failing solve stops (its iteration
count, its message), which differs with the CPU's round-off.
"""

import contextlib
import io
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

from spejbl_gait_planner.cli.main import main
from spejbl_gait_planner.errors import ConfigError, EXIT_BAD_INPUT, EXIT_OK
from spejbl_gait_planner.studies.study import load_study, study_from_mapping
from spejbl_gait_planner.studies.results_file import read_rows, ResultsWriter, RESULTS_NAME
from spejbl_gait_planner.studies.runner import make_client, run_serially, run_study
from spejbl_gait_planner.studies.tasks import expected_keys, RESULT_FIELDS, TIMING_FIELDS

from dask_helpers import kill_first_busy_worker

#: Every test here starts or uses a Dask cluster and solves converged plans (a few seconds each).
pytestmark = pytest.mark.slow

GRID = {'name': 'grid2x2', 'design': 'grid',
        'parameters': [{'robot': 'foot.length', 'values': [0.17, 0.178]},
                       {'robot': 'segments.pelvis.com[2]', 'values': [0.05, 0.07]}],
        'speeds': [0.3], 'solver': {'max_iterations': 400, 'point_iteration_budget': 400}}
#: GRID with a speed that has no gait at Ts = 0.58 s: its solves (the warm-started jump,
#: then the continuation's) end where they stall or at the point's budget of 200 iterations.
GAP = {**GRID, 'name': 'gap2x2', 'speeds': [0.3, 0.5],
       'solver': {'max_iterations': 400, 'point_iteration_budget': 200}}
#: A heavier torso: the SQP's first free optimum can be a costlier local optimum than the
#: gait it finds at 0.3 m/s from there.
PELVIS = {'name': 'pelvis', 'design': 'one_at_a_time', 'speeds': [0.3],
          'parameters': [{'label': 'pelvis mass', 'robot': 'segments.pelvis.mass',
                          'scale': [0.8, 1.3]}],
          'solver': {'max_iterations': 400, 'point_iteration_budget': 400}}


def _study_file(tmp_path, data=GRID):
    import yaml

    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _key(row):
    return (row['variant'], row['target_velocity'], row['step_duration_setting'])


def _same_rows(actual, expected, tolerance=None):
    """Assert equal keys, verdicts and binding sets, and numbers equal to the solver's tolerance.

    SLSQP stops when J changes by less than its tolerance (1e-8 of the scaled J), so the last
    bits of round-off, which differ with a process's history, can change the SQP's path (its
    iteration count) and move J by ~1e-8 and the margins along flat directions by ~1e-5 of
    their value. Timing columns, iteration counts and messages (which quote the solve time)
    are not compared. ``tolerance`` (relative) replaces those for every number when given.
    """
    actual, expected = sorted(actual, key=_key), sorted(expected, key=_key)
    assert [_key(r) for r in actual] == [_key(r) for r in expected]
    for got, want in zip(actual, expected):
        for name in RESULT_FIELDS:
            if name in TIMING_FIELDS or name in ('message', 'iterations'):
                continue
            a, b = str(got[name]), str(want[name])
            if name in ('cost', 'step_length', 'velocity', 'step_duration') \
                    or name.startswith('margin_'):
                rel = tolerance or (1e-6 if not name.startswith('margin_') else 1e-3)
                assert float(a) == pytest.approx(float(b), rel=rel, abs=1e-9,
                                                 nan_ok=True), (_key(got), name)
            else:
                assert a == b, (_key(got), name)


def _same_verdicts(actual, expected):
    """Assert the same rows, each with the same status and feasibility."""
    def verdict(row):
        return (*_key(row), row['status'], row['feasible'])
    assert sorted(map(verdict, actual)) == sorted(map(verdict, expected))


@pytest.fixture(scope='module')
def client():
    client = make_client(workers=2)
    yield client
    cluster = client.cluster
    client.close()
    cluster.close()


@pytest.fixture(scope='module')
def grid():
    return study_from_mapping(GRID)


@pytest.fixture(scope='module')
def serial_rows(grid):
    return run_serially(grid)


def test_cluster_gives_the_same_rows_as_serial_plans(client, grid, serial_rows, tmp_path):
    run = run_study(grid, tmp_path, client=client, progress=None)
    assert (run.solved, run.failed, run.skipped) == (4, 0, 0)
    assert len(run.rows) == 4 * 2
    assert {(r['variant'], r['target_velocity'], r['step_duration_setting'])
            for r in run.rows} == set().union(*(expected_keys(grid, v) for v in grid.variants))
    _same_rows(run.rows, serial_rows)
    # the work was spread over both worker processes
    assert len({r['worker_pid'] for r in run.rows}) == 2
    assert all(r['worker_pid'] != str(os.getpid()) for r in run.rows)
    # converged, verified gaits with J > 0, which the parameters change
    assert all(r['feasible'] == 'True' and float(r['cost']) > 0 for r in run.rows)
    assert len({r['cost'] for r in run.rows}) == 8


def test_resume_skips_finished_variants(client, grid, serial_rows, tmp_path):
    run_study(grid, tmp_path, client=client, progress=None)
    results = tmp_path / RESULTS_NAME
    lines = results.read_text().splitlines(keepends=True)
    first = read_rows(results)[0]['variant']
    keep = [line for line in lines[1:] if line.startswith(f'"{first}",')]
    assert len(keep) == 2
    # a run killed while appending: one finished variant and half a row of the next
    results.write_text(lines[0] + ''.join(keep) + lines[-1][:40])
    ran = []
    run = run_study(grid, tmp_path, client=client, resume=True, progress=None,
                    on_row_batch=lambda rows: ran.append(rows[0]['variant']))
    assert run.skipped == 1 and run.solved == 3
    assert first not in ran and len(ran) == 3
    _same_rows(run.rows, serial_rows)
    assert results.read_text().startswith(lines[0] + ''.join(keep))
    # all done: a second resume submits nothing and needs no cluster at all
    again = run_study(grid, tmp_path, scheduler='tcp://127.0.0.1:1', resume=True,
                      progress=None)
    assert (again.skipped, again.solved) == (4, 0)
    _same_rows(again.rows, serial_rows)


def test_existing_results_are_not_overwritten_and_resume_checks_the_study(
        client, grid, tmp_path):
    (tmp_path / RESULTS_NAME).write_text('keep me\n')
    with pytest.raises(ConfigError, match='--resume'):
        run_study(grid, tmp_path, client=client, progress=None)
    assert (tmp_path / RESULTS_NAME).read_text() == 'keep me\n'
    (tmp_path / RESULTS_NAME).unlink()
    small = study_from_mapping({**GRID, 'speeds': []})
    run_study(small, tmp_path, client=client, progress=None)
    with pytest.raises(ConfigError, match='another study'):
        run_study(grid, tmp_path, client=client, resume=True, progress=None)


def test_a_study_whose_worker_is_killed_mid_task_completes(grid, tmp_path):
    # tasks long enough (a few seconds) to be caught running
    study = study_from_mapping({**GRID, 'name': 'killed',
                                'solver': {'max_iterations': 50,
                                           'point_iteration_budget': 300}})
    client = make_client(workers=2)
    killed, stop = [], threading.Event()
    killer = threading.Thread(target=kill_first_busy_worker, args=(client, killed, stop))
    stream = io.StringIO()
    try:
        killer.start()
        run = run_study(study, tmp_path, client=client, progress=stream)
    finally:
        stop.set()
        killer.join()
        cluster = client.cluster
        client.close()
        cluster.close()
    assert len(killed) == 1
    assert run.failed == 0 and run.solved == 4
    assert all(row['status'] == 'ok' for row in run.rows)
    assert {(r['variant'], r['target_velocity']) for r in run.rows} == {
        (v.name, t) for v in study.variants for t in ('free', '0.3')}
    assert str(killed[0]) not in {row['worker_pid'] for row in run.rows}
    # the user is told, one line per task the dead worker held, which variant runs again
    _assert_retries_announced(run, stream, study)


def _start(args, log):
    return subprocess.Popen([sys.executable, '-m', 'distributed.cli.' + args[0], *args[1:]],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def test_a_separate_scheduler_and_two_workers_give_identical_rows(client, serial_rows,
                                                                  tmp_path):
    gap = study_from_mapping(GAP)
    with _separate_cluster(tmp_path) as address:
        assert address.startswith('tcp://127.0.0.1:')
        run = run_study(gap, tmp_path / 'out', scheduler=address, progress=None)
    assert run.failed == 0
    assert len({r['worker_pid'] for r in run.rows}) == 2
    assert len(run.rows) == 4 * 3 and {r['status'] for r in run.rows} == {'ok'}
    # The LocalCluster, whose workers ran other studies before, gives the same verdicts, and
    # the same numbers for every converged row, prescribed speeds included. An infeasible row
    # ends where its solves stall or the point's budget runs out, which depends on the CPU's
    # round-off (one machine stopped at 122 of 200 iterations): none of its details are
    # compared, only its verdict.
    local = run_study(gap, tmp_path / 'local', client=client, progress=None)
    _same_verdicts(run.rows, local.rows)
    _same_rows([r for r in run.rows if r['feasible'] == 'True'],
               [r for r in local.rows if r['feasible'] == 'True'], tolerance=1e-9)
    # the reachable speed converges as in serial plans; 0.5 m/s has no gait at Ts = 0.58 s
    _same_rows([r for r in run.rows if r['target_velocity'] != '0.5'], serial_rows)
    for row in (r for r in run.rows if r['target_velocity'] == '0.5'):
        assert row['feasible'] == 'False' and row['violated'], row['message']


@contextlib.contextmanager
def _separate_cluster(tmp_path, workers=2):
    """Start a ``dask scheduler`` and ``workers`` ``dask worker`` processes on 127.0.0.1.

    Yields the scheduler's address; every process is stopped (SIGTERM to its group) after.
    """
    scheduler_file = tmp_path / 'scheduler.json'
    log = (tmp_path / 'dask.log').open('w')
    processes = [_start(['dask_scheduler', '--host', '127.0.0.1', '--port', '0',
                         '--no-dashboard', '--scheduler-file', str(scheduler_file)], log)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        for _ in range(workers):
            processes.append(_start(['dask_worker', '--scheduler-file', str(scheduler_file),
                                     '--host', '127.0.0.1', '--nthreads', '1',
                                     '--no-dashboard'], log))
        from distributed import Client

        address = json.loads(scheduler_file.read_text())['address']
        with Client(address, timeout='60s') as probe:
            probe.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            process.wait(timeout=30)
        log.close()


def test_a_worker_of_a_separate_scheduler_killed_mid_task_is_named_and_its_variant_rerun(
        tmp_path):
    study = study_from_mapping({**GRID, 'name': 'killed_separate',
                                'solver': {'max_iterations': 50,
                                           'point_iteration_budget': 300}})
    from distributed import Client

    stream = io.StringIO()
    killed, stop = [], threading.Event()
    with _separate_cluster(tmp_path) as address:
        with Client(address, timeout='60s') as watcher:
            killer = threading.Thread(target=kill_first_busy_worker,
                                      args=(watcher, killed, stop))
            killer.start()
            try:
                run = run_study(study, tmp_path / 'out', scheduler=address, progress=stream)
            finally:
                stop.set()
                killer.join()
    assert len(killed) == 1
    assert run.failed == 0 and run.solved == 4
    assert all(row['status'] == 'ok' for row in run.rows)
    assert str(killed[0]) not in {row['worker_pid'] for row in run.rows}
    _assert_retries_announced(run, stream, study)


def test_rows_survive_a_round_trip_through_the_csv(grid, serial_rows, tmp_path):
    path = Path(tmp_path) / RESULTS_NAME
    writer = ResultsWriter(path, [])
    writer.write(serial_rows)
    writer.close()
    assert read_rows(path) == serial_rows  # exact: repr of every float


def test_cli_runs_a_study_on_a_given_scheduler(client, serial_rows, tmp_path, capsys):
    import yaml

    study_file = tmp_path / 'grid.yaml'
    study_file.write_text(yaml.safe_dump(GRID))
    out = tmp_path / 'out'
    assert main(['study', str(study_file), '--out', str(out), '--scheduler',
                 client.scheduler.address]) == EXIT_OK
    captured = capsys.readouterr()
    assert '4/4 variants' in captured.err and '4 variants solved' in captured.err
    _same_rows(read_rows(out / RESULTS_NAME), serial_rows)
    assert (out / 'figures' / 'j_of_v.png').stat().st_size > 1000
    assert main(['study', str(study_file), '--out', str(out), '--scheduler',
                 client.scheduler.address, '--resume']) == EXIT_OK
    assert '0 variants solved, 4 already done' in capsys.readouterr().err


def test_an_unreachable_scheduler_is_refused_and_nothing_is_written(
        grid, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr('spejbl_gait_planner.studies.runner.CONNECT_TIMEOUT', '2s')
    with pytest.raises(ConfigError, match='cannot start or reach'):
        run_study(grid, tmp_path / 'out', scheduler='tcp://127.0.0.1:1', progress=None)
    assert not (tmp_path / 'out').exists()
    # through the command line: exit 2, and a folder that exists keeps only what it held
    out = tmp_path / 'kept'
    out.mkdir()
    (out / 'notes.txt').write_text('mine\n')
    assert main(['study', str(_study_file(tmp_path)), '--out', str(out), '--scheduler',
                 'tcp://127.0.0.1:1']) == EXIT_BAD_INPUT
    assert "'--scheduler'" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ['notes.txt']


@pytest.mark.parametrize('address, reason', [
    ('http://127.0.0.1:8787', "unknown address scheme 'http'"),
    ('tcp://127.0.0.1:port', 'no valid host:port'),
    ('tcp://', 'has no host'),
])
def test_a_scheduler_address_dask_cannot_use_is_refused_before_anything_is_written(
        grid, tmp_path, capsys, address, reason):
    out = tmp_path / 'out'
    assert main(['study', str(_study_file(tmp_path)), '--out', str(out), '--scheduler',
                 address]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert reason in error and repr(address) in error and 'Traceback' not in error
    assert not out.exists()
    with pytest.raises(ConfigError, match=reason):
        run_study(grid, out, scheduler=address, progress=None)
    assert not out.exists()


@pytest.mark.parametrize('workers', ['0', '-1'])
def test_a_worker_count_below_one_is_refused_before_anything_is_written(
        grid, tmp_path, capsys, workers):
    out = tmp_path / 'out'
    assert main(['study', str(_study_file(tmp_path)), '--out', str(out), '--workers',
                 workers]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "'--workers'" in error and f'(got {workers})' in error and '>= 1' in error
    assert not out.exists()
    with pytest.raises(ConfigError, match='--workers'):
        run_study(grid, out, workers=int(workers), progress=None)
    assert not out.exists()


def test_resuming_a_complete_study_needs_no_cluster_and_redraws_the_figures(
        client, tmp_path):
    study_file = _study_file(tmp_path)
    out = tmp_path / 'out'
    run_study(load_study(study_file), out, client=client, progress=None)
    results = (out / RESULTS_NAME).read_bytes()
    # the command line in its own process (no Dask client in it): LocalCluster and
    # scheduler alike (that one unreachable: nothing needs it)
    for extra in ([], ['--workers', '2'], ['--scheduler', 'tcp://127.0.0.1:1']):
        shutil.rmtree(out / 'figures', ignore_errors=True)
        done = subprocess.run([sys.executable, '-m', 'spejbl_gait_planner.cli.main', 'study',
                               str(study_file), '--out', str(out), '--resume', *extra],
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == EXIT_OK, done.stderr
        assert 'nothing left to run: all 4 variants' in done.stderr
        assert '0 variants solved, 4 already done, 0 failed' in done.stderr
        assert 'Traceback' not in done.stderr
        assert (out / 'figures' / 'j_of_v.png').stat().st_size > 1000
        assert (out / 'figures' / 'summary.json').exists()
        assert (out / RESULTS_NAME).read_bytes() == results


def test_a_free_optimum_is_no_costlier_than_its_variants_prescribed_speeds(client, tmp_path):
    study = study_from_mapping(PELVIS)
    run = run_study(study, tmp_path, client=client, progress=None)
    assert run.failed == 0 and len(run.rows) == 3 * 2
    for variant in study.variants:
        free, = [r for r in run.rows if r['variant'] == variant.name
                 and r['target_velocity'] == 'free']
        speed, = [r for r in run.rows if r['variant'] == variant.name
                  and r['target_velocity'] == '0.3']
        assert free['feasible'] == speed['feasible'] == 'True', (free, speed)
        # the free optimum is a minimum over every velocity, 0.3 m/s included
        assert float(free['cost']) <= float(speed['cost']) * (1 + 1e-6), variant.name
        assert free['restarted_from'] in ('', '0.3') and speed['restarted_from'] == ''
        if free['restarted_from']:
            # the re-solve from the 0.3 m/s gait was kept because it is cheaper
            first = float(free['message'].split('(from the initial walk: J = ')[1][:-1])
            assert float(free['cost']) < first
            assert 're-solved from the 0.3 m/s solution' in free['message']


def _assert_retries_announced(run, stream, study) -> None:
    """One line per task a dead worker held names the variant that runs again."""
    notices = [line for line in stream.getvalue().splitlines() if ' died' in line]
    assert run.retried and len(notices) == len(run.retried), stream.getvalue()
    for name, line in zip(run.retried, notices):
        assert name in {v.name for v in study.variants}
        assert line.startswith(f'variant {name}: its worker tcp://127.0.0.1:')
        assert 'runs it again' in line
