"""SIGTERM and SIGINT end the node within 2 s with exit code 0, idle or in the middle of a solve.

Each try starts ``python -m spejbl_gait_planner.ros.node`` (real planner) in a child process,
waits until its service answers, optionally starts a slow solve (SLSQP on a fine grid: many
seconds; the default SQP plans in a fraction of a second), sends the signal and measures the
time to the process's exit. A request cancelled by the shutdown must be answered like any
failure: ``success`` false, a message saying so, NaN metrics, and no error on the way out (no
traceback, no failed rosout publication). The figures go to ``build/reliability.json``
(README, "Reliability").
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
import signal
import threading
import time

from hardening_helpers import new_domain_id, NodeProcess, record_figures, RosSide, wait_for
import pytest
from ros_helpers import plan_gait_request
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.serving import CANCELLED_MESSAGE

TRIES = 20
#: A gait config whose solve takes many seconds, so that a signal lands in the middle of it.
SLOW_GAIT_YAML = 'grid_intervals: 120\nsolver:\n  method: slsqp\n'
#: Longest accepted time from the signal to the exit [s].
EXIT_WITHIN = 2.0
#: Time into a solve at which the signal is sent [s].
INTO_SOLVE = 0.5
CASES = list(itertools.islice(itertools.cycle(
    [(signal.SIGTERM, False), (signal.SIGTERM, True), (signal.SIGINT, False),
     (signal.SIGINT, True)]), TRIES))


def _try(directory: Path, domain: int, side: RosSide | None, sig: int, mid_solve: bool
         ) -> tuple[float, RosSide, str, object]:
    """One start, (solve,) signal and exit; (seconds to exit, side, stderr, response)."""
    slow = directory / 'gait_slow.yaml'
    directory.mkdir(parents=True, exist_ok=True)
    slow.write_text(SLOW_GAIT_YAML)
    process = NodeProcess(directory, domain, {'bag_directory': directory / 'bags',
                                              'gait_config': slow})
    side = side if side is not None else RosSide(process)
    client = side.node.create_client(PlanGait, process.service)
    try:
        assert client.wait_for_service(timeout_sec=60.0), 'the service never appeared'
        answered = threading.Event()
        future = None
        if mid_solve:
            future = client.call_async(plan_gait_request(record=True, publish=True))
            future.add_done_callback(lambda _: answered.set())
            wait_for(lambda: 'plan_gait: PlanRequest' in process.stderr, 30.0, 'the solve')
            time.sleep(INTO_SOLVE)
            assert not answered.is_set(), 'the solve ended before the signal'
        started = time.monotonic()
        process.process.send_signal(sig)
        code = process.process.wait(20.0)
        took = time.monotonic() - started
    finally:
        if process.alive():
            process.kill()
        side.node.destroy_client(client)
    stderr = process.stderr
    assert code == 0, f'exit code {code}: {stderr[-3000:]}'
    for bad in ('Traceback', 'rosout', '[ERROR]', 'never retrieved'):
        assert bad not in stderr, stderr[-3000:]
    response = None
    if mid_solve:
        assert answered.wait(5.0), 'the cancelled request was not answered'
        response = future.result()
        assert 'solve cancelled' in stderr
    return took, side, stderr, response


@pytest.mark.slow
def test_signals_end_the_node_quickly_and_cleanly(tmp_path: Path) -> None:
    domain = new_domain_id()
    side = None
    times: dict[str, list[float]] = {}
    try:
        for index, (sig, mid_solve) in enumerate(CASES):
            took, side, _, response = _try(tmp_path / f'try_{index:02d}', domain, side, sig,
                                           mid_solve)
            name = f"{signal.Signals(sig).name} {'mid-solve' if mid_solve else 'idle'}"
            times.setdefault(name, []).append(took)
            assert took <= EXIT_WITHIN, f'try {index} ({name}): {took:.2f} s'
            if response is not None:
                assert not response.success and response.message == CANCELLED_MESSAGE
                assert response.bag_path == ''  # not recorded while shutting down
                assert not response.trajectory.points
                assert math.isnan(response.metrics.cost)
                assert math.isnan(response.metrics.step_length)
                assert response.metrics.step_duration == pytest.approx(0.58)
    finally:
        if side is not None:
            side.close()
    assert sum(len(v) for v in times.values()) == TRIES
    record_figures('shutdown', tries=TRIES, exit_code_0=TRIES,
                   exit_within_s=EXIT_WITHIN,
                   slowest_exit_s={name: round(max(v), 2) for name, v in times.items()},
                   mean_exit_s={name: round(sum(v) / len(v), 2) for name, v in times.items()})


@pytest.mark.slow
def test_sigterm_during_the_simulation_check_cancels_it(tmp_path: Path) -> None:
    """A request with validate_in_simulation is cancelled mid-simulation: no success, no bag.

    The request is the node's default walk from rest to rest: the packaged gait plans in well
    under a second and its transitions in a few; the simulation of the whole walk (2 half
    steps, about 4 s of MuJoCo time and a 1 s hold) then takes a few seconds, and checks the
    cancel event at every time step. The time to the exit goes to the figures, not into an
    assertion.
    """
    bags = tmp_path / 'bags'
    process = NodeProcess(tmp_path, new_domain_id(), {'bag_directory': bags})
    side = RosSide(process)
    try:
        client = side.client()
        answered = threading.Event()
        future = client.call_async(plan_gait_request(validate_in_simulation=True, record=True,
                                                     publish=True))
        future.add_done_callback(lambda _: answered.set())
        wait_for(lambda: 'walking the gait in simulation' in process.stderr, 300.0,
                 'the simulation check')
        started = time.monotonic()
        process.process.send_signal(signal.SIGTERM)
        code = process.process.wait(20.0)
        took = time.monotonic() - started
        assert answered.wait(5.0), 'the cancelled request was not answered'
    finally:
        side.close()
        if process.alive():
            process.kill()
    process.assert_no_crash(code)
    response = future.result()
    assert not response.success and response.message == CANCELLED_MESSAGE, response.message
    assert 'simulation cancelled' in process.stderr
    assert response.bag_path == '' and not response.trajectory.points
    assert not response.metrics.simulated and math.isnan(response.metrics.cost)
    assert not bags.exists() or not any(bags.iterdir())  # nothing recorded
    record_figures('shutdown_in_simulation', exit_s=round(took, 2))
