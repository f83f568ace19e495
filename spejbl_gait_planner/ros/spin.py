"""Run a node until SIGINT or SIGTERM, then stop it cleanly (the node's ``main``).

The signals only set a flag (rclpy's own handlers are off): the main thread waits for it
while a multi-threaded executor spins in another thread, then calls the node's ``stop()``
(which cancels a running request and lets its answer go out) and shuts down, all while the
context is still valid (so nothing logs to an invalid rosout).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Any, Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from spejbl_gait_planner.errors import GaitPlannerError


def spin_until_signal(make_node: Callable[[], Any], name: str,
                      args: list[str] | None = None, exit_process: bool = True) -> int:
    """Make the node, spin it until SIGINT or SIGTERM; returns the exit code (0 = clean).

    Args:
        make_node: builds the node (after ``rclpy.init``); it has ``stop()``.
        name: the node's name, in error messages.
        args: command-line arguments (``--ros-args ...``); None = ``sys.argv``.
        exit_process: end the process at once with the exit code: everything is closed and
            the ROS logging finalised by then, and the interpreter's own teardown (the DDS
            participant and the imported libraries) would take about a second.

    A configuration error (``GaitPlannerError``, an invalid parameter, an unreadable file)
    is printed as ``<name>: error: ...`` with exit code 1.
    """
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: BLE001 - e.g. malformed --ros-args
        print(f'{name}: error: {error}', file=sys.stderr)
        return 1
    node = executor = spinner = None
    code = 0
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, name='executor', daemon=True)
        spinner.start()
        while not stop.wait(0.1) and spinner.is_alive():
            pass
    except (GaitPlannerError, ParameterException, OSError) as error:
        print(f'{name}: error: {error}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.stop()
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if spinner is not None:
            spinner.join(timeout=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if exit_process:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code
