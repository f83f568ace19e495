"""Building blocks of the hardening tests: node processes, ROS clients, bag checks, figures.

The node under test always runs in a child process (``python -m spejbl_gait_planner.ros.node``,
or ``test/stub_plan_node.py`` where a plan must succeed in milliseconds) on a DDS domain id
drawn at random from a range that the other test modules do not use, and in a namespace of
its own (so that even a test run sharing the domain, e.g. another checkout on this machine,
cannot answer its requests); the clients live in this process in private rclpy contexts.
The figures that the README's "Reliability" section quotes are collected with
:func:`record_figures` in ``build/reliability.json``.
"""

from __future__ import annotations

import atexit
import ctypes
import fcntl
import hashlib
import json
import os
from pathlib import Path
import random
import re
import secrets
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from ros_helpers import FAST_GAIT_YAML, read_bag, REPO, ros_subprocess_env, worker_slot
from spejbl_gait_msgs.srv import PlanGait
import yaml

NODE_NAME = 'gait_planner'
FIGURES_FILE = REPO / 'build' / 'reliability.json'
STUB_LAUNCHER = Path(__file__).resolve().with_name('stub_plan_node.py')
#: Bag names the node generates (its documented layout, checked independently of the code).
BAG_NAME = re.compile(r'plan_\d{8}_\d{6}_\d{4,9}')
#: Hidden partial directories of a bag being written.
PARTIAL_NAME = re.compile(r'\.plan_\d{8}_\d{6}_\d{4,9}\.[0-9a-f]{8}\.partial')
#: Domain ids of the hardening tests: 2-56 without 42 (scripts/venv-env.sh's default for
#: interactive use) and the ids of the run's workers (conftest.py: ``make test``'s 57 and the
#: three after it per worker, for test_node.py); under pytest-xdist each worker draws from
#: its own residue class modulo the worker count.
_WORKER_INDEX, _WORKER_COUNT = worker_slot()
_FIRST_RUN_DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '57') or 57) - 4 * _WORKER_INDEX
_DOMAINS = [d for d in range(2, 57)
            if d != 42 and d % _WORKER_COUNT == _WORKER_INDEX
            and not _FIRST_RUN_DOMAIN <= d < _FIRST_RUN_DOMAIN + 4 * _WORKER_COUNT]
_DOMAIN_LOCK = threading.Lock()
_USED_DOMAINS: set[int] = set()
#: Node processes started by this test process (killed at exit if still running).
_STARTED: list[NodeProcess] = []
_PR_SET_PDEATHSIG = 1  # linux/prctl.h

#: A gait config for fast solves: a coarse grid and finite-difference gradients. Requests
#: with max_iterations 1-3 or max_solve_time 0.05-0.2 cost about 0.1-0.4 s on it.
FAST_GAIT = FAST_GAIT_YAML


def new_domain_id() -> int:
    """Draw a DDS domain id no other test of this run uses (random across runs)."""
    with _DOMAIN_LOCK:
        free = [d for d in _DOMAINS if d not in _USED_DOMAINS]
        domain = random.SystemRandom().choice(free)
        _USED_DOMAINS.add(domain)
        return domain


def write_fast_gait_config(directory: Path, text: str = FAST_GAIT) -> Path:
    """Write the fast gait config to ``directory/gait_fast.yaml`` and return its path."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / 'gait_fast.yaml'
    path.write_text(text)
    return path


# -- the node process -------------------------------------------------------------------------


def stop_process(process: subprocess.Popen, sig: int, timeout: float) -> int:
    """Send ``sig`` to a node process and wait for its exit code.

    A process still running after ``timeout`` seconds is killed and reaped, and the test
    fails.
    """
    if process.poll() is None:
        process.send_signal(sig)
    try:
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(10)
        pytest.fail(f'node did not exit within {timeout} s of signal {sig}')


class NodeProcess:
    """The gait_planner node in a child process; its stdout and stderr go to files.

    Args:
        directory: where ``node.stdout`` and ``node.stderr`` are written.
        domain_id: DDS domain of the process.
        parameters: ROS parameters (``-p name:=value``).
        stub_planner: run ``test/stub_plan_node.py`` (the real node with a planner that
            returns a verified-looking solution at once) instead of the real module.
        env: extra environment variables.
        preexec_fn: run in the child before exec (resource limits, signal dispositions).
        command: the node's command line up to and including ``--ros-args`` (default: the
            module, or the stub launcher).
    """

    def __init__(self, directory: Path, domain_id: int, parameters: dict[str, Any],
                 stub_planner: bool = False, env: dict[str, str] | None = None,
                 preexec_fn: Callable[[], None] | None = None,
                 command: list[str] | None = None) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.domain_id = domain_id
        self.namespace = f'/hardening_{os.getpid()}_{secrets.token_hex(4)}'
        self.parameters = dict(parameters)
        self.stdout_path = directory / 'node.stdout'
        self.stderr_path = directory / 'node.stderr'
        if command is not None:
            arguments = list(command)
        elif stub_planner:
            arguments = [sys.executable, str(STUB_LAUNCHER), '--ros-args']
            # the stub's solution is the unsolved initial walk: no transitions can be planned
            # from it, so the stub node serves bare cyclic walks unless told otherwise
            parameters = {'default_walk': 'cyclic', **parameters}
        else:
            arguments = [sys.executable, '-m', 'spejbl_gait_planner.ros.node', '--ros-args']
        arguments += ['-r', f'__ns:={self.namespace}']
        for name, value in parameters.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            arguments += ['-p', f'{name}:={text}']
        environment = ros_subprocess_env(domain_id)
        environment['PYTHONPATH'] = os.pathsep.join(
            [str(STUB_LAUNCHER.parent), environment['PYTHONPATH']])
        environment.update(env or {})

        def prepare() -> None:  # in the child: SIGTERM when the starting thread dies
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
            if preexec_fn is not None:
                preexec_fn()

        with open(self.stdout_path, 'w') as out, open(self.stderr_path, 'w') as err:
            self.process = subprocess.Popen(arguments, cwd=REPO, stdout=out, stderr=err,
                                            env=environment, preexec_fn=prepare)
        _STARTED.append(self)

    @property
    def node_name(self) -> str:
        """Fully qualified name of the node."""
        return f'{self.namespace}/{NODE_NAME}'

    @property
    def service(self) -> str:
        """Name of its plan_gait service."""
        return f'{self.node_name}/plan_gait'

    @property
    def pid(self) -> int:
        """Process id of the node."""
        return self.process.pid

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process.poll() is None

    def rss_bytes(self) -> int:
        """Resident set size of the node process (``VmRSS`` of /proc/<pid>/status) [bytes]."""
        status = Path(f'/proc/{self.pid}/status').read_text()
        match = re.search(r'^VmRSS:\s+(\d+)\s+kB', status, re.MULTILINE)
        assert match, status
        return int(match.group(1)) * 1024

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> int:
        """Send ``sig`` and wait for the exit code (kill and fail after ``timeout``)."""
        return stop_process(self.process, sig, timeout)

    def kill(self) -> int:
        """SIGKILL the process and reap it; returns the exit code (-9)."""
        if self.process.poll() is None:
            self.process.kill()
        return self.process.wait(10)

    @property
    def stderr(self) -> str:
        """Return what the node wrote to stderr so far."""
        return self.stderr_path.read_text(errors='replace')

    def assert_no_crash(self, code: int) -> None:
        """Exit code 0 and no traceback or internal error on stderr."""
        stderr = self.stderr
        assert code == 0, stderr[-5000:]
        for bad in ('Traceback', 'never retrieved', 'internal error', 'Segmentation'):
            assert bad not in stderr, stderr[-5000:]


@atexit.register
def _kill_leftovers() -> None:
    """Kill the node processes a failed test left running."""
    for process in _STARTED:
        if process.alive():
            process.kill()


# -- the test side ----------------------------------------------------------------------------


class RosSide:
    """A private rclpy context on the domain of ``target``, spinning ``nodes`` helper nodes.

    Each helper node may hold its own clients, so that several threads call the service as
    separate requesters.
    """

    def __init__(self, target: NodeProcess, nodes: int = 1) -> None:
        self.target = target
        self.context = Context()
        rclpy.init(context=self.context, domain_id=target.domain_id)
        tag = f'{os.getpid()}_{secrets.token_hex(3)}'
        self.nodes = [rclpy.create_node(f'hardening_client_{tag}_{i}',
                                        context=self.context) for i in range(nodes)]
        self.node = self.nodes[0]
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        for node in self.nodes:
            self.executor.add_node(node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self._parameters = AsyncParameterClient(self.node, target.node_name)

    def client(self, index: int = 0, wait: float = 60.0) -> Any:
        """Create a PlanGait client on helper node ``index`` and wait for the service."""
        client = self.nodes[index].create_client(PlanGait, self.target.service)
        assert client.wait_for_service(timeout_sec=wait), 'the service never appeared'
        return client

    @staticmethod
    def call(client: Any, request: PlanGait.Request, timeout: float) -> PlanGait.Response:
        """Call the service and wait for the answer (fails the test on a timeout)."""
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'no answer within {timeout} s to {request}'
        return future.result()

    def set_parameters(self, timeout: float = 20.0, **values: Any) -> None:
        """Set parameters of the node under test; assert that each was accepted."""
        assert self._parameters.wait_for_services(timeout_sec=timeout)
        future = self._parameters.set_parameters(
            [Parameter(name, value=value) for name, value in values.items()])
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'set_parameters {values} not answered'
        for name, result in zip(values, future.result().results):
            assert result.successful, f'{name}: {result.reason}'

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self.executor.shutdown(timeout_sec=5.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5.0)


def wait_for(predicate: Callable[[], bool], timeout: float, what: str,
             interval: float = 0.02) -> None:
    """Poll ``predicate`` every ``interval`` seconds; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(interval)


# -- bags -------------------------------------------------------------------------------------


def tree_digest(directory: Path) -> str:
    """SHA-256 over the relative paths, sizes and contents of every file below ``directory``."""
    digest = hashlib.sha256()
    for path in sorted(p for p in directory.rglob('*') if p.is_file()):
        digest.update(str(path.relative_to(directory)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def no_space_left(*paths: Path) -> None:
    """Stand-in for a write or flush of ``paths`` on a full disk: raise ENOSPC."""
    raise OSError(28, 'No space left on device', str(paths[0]))


def bag_digests(bag_root: Path) -> dict[str, str]:
    """Digest of every complete (non-hidden) bag directory directly inside ``bag_root``."""
    return {p.name: tree_digest(p) for p in sorted(bag_root.iterdir())
            if p.is_dir() and not p.name.startswith('.')}


def assert_bag_directory_sound(bag_root: Path) -> dict[str, int]:
    """Check what a bag directory holds after faults; return the messages per bag.

    Every visible entry must be a bag with a generated name, ``metadata.yaml`` and one MCAP
    file that rosbags' AnyReader reads to the end (with the types the bag carries) with the
    counts the metadata states; everything else must be a hidden partial directory.
    """
    counts: dict[str, int] = {}
    for entry in sorted(bag_root.iterdir()):
        if entry.name.startswith('.'):
            assert PARTIAL_NAME.fullmatch(entry.name) and entry.is_dir(), entry
            continue
        assert entry.is_dir() and not entry.is_symlink(), entry
        assert BAG_NAME.fullmatch(entry.name), entry.name
        assert sorted(p.name for p in entry.iterdir()) == sorted(
            ['metadata.yaml', f'{entry.name}_0.mcap']), entry
        info = yaml.safe_load((entry / 'metadata.yaml').read_text())
        messages = read_bag(entry)
        total = sum(len(items) for items in messages.values())
        assert total == info['rosbag2_bagfile_information']['message_count'] > 0, entry
        counts[entry.name] = total
    return counts


# -- figures ----------------------------------------------------------------------------------


def record_figures(section: str, **figures: Any) -> None:
    """Merge figures into ``build/reliability.json`` (under ``section``) and print them.

    The file collects what the README's "Reliability" section quotes; several test
    processes may write it (it is locked and replaced atomically).
    """
    FIGURES_FILE.parent.mkdir(parents=True, exist_ok=True)
    lock_path = FIGURES_FILE.with_suffix('.lock')
    with open(lock_path, 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            data = json.loads(FIGURES_FILE.read_text())
        except (OSError, ValueError):
            data = {}
        data.setdefault(section, {}).update(figures)
        data[section]['recorded_at'] = time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())
        temporary = FIGURES_FILE.with_name(f'.{FIGURES_FILE.name}.{os.getpid()}.tmp')
        temporary.write_text(json.dumps(data, indent=2, sort_keys=True) + '\n')
        os.replace(temporary, FIGURES_FILE)
    print(f'\n[reliability] {section}: {json.dumps(figures, sort_keys=True)}')
