"""Faults for tests on a Dask cluster: kill a worker in the middle of its task."""

import os
import signal
import time


def kill_first_busy_worker(client, killed: list, stop) -> None:
    """Kill (SIGKILL) the process of the first worker seen running a task for >= 0.5 s.

    Appends the killed process id to ``killed``; returns early when ``stop`` is set.
    """
    pids = client.run(os.getpid)
    busy_since = {}
    while not stop.is_set():
        for address, keys in client.processing().items():
            if keys:
                started = busy_since.setdefault(address, time.monotonic())
                if time.monotonic() - started >= 0.5 and address in pids:
                    os.kill(pids[address], signal.SIGKILL)
                    killed.append(pids[address])
                    return
            else:
                busy_since.pop(address, None)
        time.sleep(0.1)
