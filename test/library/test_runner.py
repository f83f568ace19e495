"""A library on Dask: every entry verified and written, a killed worker, resume.

Two gaits (vx 0.3 m/s, wz 0 and 0.2 rad/s, Ts fixed) and the transitions between them,
on a LocalCluster of 2 workers whose worker holding the first gait is killed mid-task.
"""

import io
import threading

import numpy as np
import pytest

from spejbl_gait_planner.errors import ConfigError
from spejbl_gait_planner.library.runner import gait_order, run_library
from spejbl_gait_planner.library.spec import spec_from_mapping
from spejbl_gait_planner.library.store import INDEX_NAME, read_entries
from spejbl_gait_planner.studies.runner import make_client

from dask_helpers import kill_first_busy_worker

GRID = {"name": "pair", "vx": [0.3, 0.3, 0.1], "vy": [0.0, 0.0, 0.05], "wz": [0.0, 0.2, 0.2],
        "step_duration": 0.58, "max_solve_time": 60.0}


@pytest.fixture(scope="module")
def client():
    client = make_client(workers=2)
    yield client
    cluster = client.cluster
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def planned(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("library")
    spec = spec_from_mapping(GRID)
    killed, stop = [], threading.Event()
    killer = threading.Thread(target=kill_first_busy_worker, args=(client, killed, stop))
    stream = io.StringIO()
    try:
        killer.start()
        run = run_library(spec, out, client=client, progress=stream)
    finally:
        stop.set()
        killer.join()
    return spec, out, run, killed, stream.getvalue()


def test_a_killed_worker_loses_no_entry(planned):
    spec, out, run, killed, stream = planned
    assert len(killed) == 1 and run.failed == 0
    names = {entry.row["name"] for entry in read_entries(out, spec.fingerprint)}
    assert len(names) == 4 and names == {entry.row["name"] for entry in run.entries}
    assert str(killed[0]) not in {str(entry.row["worker_pid"]) for entry in run.entries}
    assert "died; the scheduler runs it again" in stream


def test_every_entry_is_verified_and_transitions_join_their_gaits(planned):
    spec, out, _, _, _ = planned
    entries = {e.row["name"]: e for e in read_entries(out, spec.fingerprint)}
    assert all(e.row["status"] == "feasible" for e in entries.values())
    for entry in entries.values():
        if entry.row["kind"] != "transition":
            assert float(entry.row["achieved_wz"]) == pytest.approx(float(entry.row["wz"]))
            continue
        source, target = entries[entry.row["source"]], entries[entry.row["target"]]
        # the file's samples: from A's right-stance start state to B's pre-impact state
        first = source.arrays["stance"] == 0
        np.testing.assert_allclose(entry.arrays["q"][0], source.arrays["q"][first][0],
                                   atol=1e-9)
        np.testing.assert_allclose(entry.arrays["dq"][0], source.arrays["dq"][first][0],
                                   atol=1e-9)
        right_b = target.arrays["stance"] == 0
        np.testing.assert_allclose(entry.arrays["q"][-1], target.arrays["q"][right_b][-1],
                                   atol=1e-9)
        np.testing.assert_allclose(entry.arrays["dq"][-1], target.arrays["dq"][right_b][-1],
                                   atol=1e-9)


def test_resume_plans_only_the_entry_a_killed_run_left_half_written(
        planned, client, tmp_path):
    spec, out, _, _, _ = planned
    for path in out.rglob("*"):
        if path.is_file():
            target = tmp_path / path.relative_to(out)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    index = tmp_path / INDEX_NAME
    lines = index.read_text().splitlines(keepends=True)
    last = next(k for k in range(len(lines) - 1, 0, -1) if lines[k].startswith("transition"))
    kept = lines[:last] + lines[last + 1:]
    index.write_text("".join(kept) + lines[last][:60])  # that row half written
    with pytest.raises(ConfigError, match="already holds"):
        run_library(spec, tmp_path, client=client, progress=None)
    run = run_library(spec, tmp_path, client=client, resume=True, progress=None)
    assert run.skipped == 3 and run.planned == 1 and run.failed == 0
    assert len(read_entries(tmp_path, spec.fingerprint)) == 4


def test_gaits_are_ordered_by_continuation():
    spec = spec_from_mapping({"vx": [0.0, 0.6, 0.1], "vy": [-0.1, 0.1, 0.05],
                              "wz": [-0.6, 0.6, 0.2]})
    order = gait_order(spec)
    assert order[0] == spec.root() and len(order) == 245
    position = {index: k for k, index in enumerate(order)}
    assert all(position[spec.parent(i)] < position[i] for i in order if i != spec.root())
