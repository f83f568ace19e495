"""Importing the package runs BLAS on one thread unless the caller chose a thread count."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from ros_helpers import REPO

PROBE = ('import json, sys\n'
         'import numpy\n'  # numpy first: the old environment-variable way missed this order
         'import spejbl_gait_planner\n'
         'from threadpoolctl import threadpool_info\n'
         'print(json.dumps([i["num_threads"] for i in threadpool_info()'
         ' if i["user_api"] == "blas"]))\n')


def _blas_threads(**variables: str) -> list[int]:
    env = {k: v for k, v in os.environ.items()
           if k not in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')}
    env.update(variables)
    result = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True,
                            cwd=REPO, env=env, timeout=120, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_importing_the_package_after_numpy_limits_blas_to_one_thread() -> None:
    threads = _blas_threads()
    assert threads and set(threads) == {1}


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason='one core: BLAS runs one thread anyway')
def test_a_thread_count_chosen_by_the_caller_is_kept() -> None:
    assert set(_blas_threads(OPENBLAS_NUM_THREADS='2')) == {2}
