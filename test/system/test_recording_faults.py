"""Recording faults: the plan is still answered, and no bag is ever lost or half written.

Faults are injected into a node running in a child process: a bag directory that cannot be
created (under a regular file, or a regular file itself), a file-size limit
(RLIMIT_FSIZE, SIGXFSZ ignored) that makes a write fail in the middle of a bag, and SIGKILL
in the middle of a recording (slowed down by ``test/slow_recorder_node.py``, which feeds the
real writer its records with a pause after each). Where a successful plan is needed in
milliseconds the node runs with the stub planner of ``test/stub_plan_node.py``; the rest of
the node (service, conversion, recording) is the real one. The bag naming and the clean-up
of stale partial directories are also tested directly with hostile input.
"""

from __future__ import annotations

import os
from pathlib import Path
import resource
import signal
import subprocess
import sys
import time
from typing import Any

from hardening_helpers import (assert_bag_directory_sound, bag_digests, BAG_NAME,
                               new_domain_id, NodeProcess, PARTIAL_NAME, record_figures, REPO,
                               RosSide, wait_for, write_fast_gait_config)
import pytest
from ros_helpers import plan_gait_request
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.errors import RecordingError
from spejbl_gait_planner.ros.bag_directory import (bag_path_in, BAG_NAME_RE, PARTIAL_NAME_RE,
                                                   plan_bag_name, remove_stale_partials,
                                                   resolve_bag_directory)
from spejbl_gait_planner.ros.recording import write_plan_bag
from std_msgs.msg import String
from stub_plan_node import STUB_MESSAGE

#: File-size limit of the node in the mid-write test [bytes]: a bag of a refused request
#: (about 14 kB of MCAP) fits, a bag with a trajectory (about 100 kB) does not.
FILE_SIZE_LIMIT = 40_000
#: The node of the SIGKILL test: the real one, its writer fed one record each 0.5 s.
SLOW_RECORDER = [sys.executable, str(REPO / 'test' / 'slow_recorder_node.py'), '0.5',
                 '--ros-args']
GOOD = plan_gait_request(record=True, publish=True)
REFUSED = plan_gait_request(record=True, step_duration=-1.0)
_FIGURES: dict[str, str] = {}


def _assert_plan_without_bag(response: PlanGait.Response) -> str:
    """Check a full plan whose recording failed (said in the message, no bag path)."""
    assert response.success, response.message
    assert response.trajectory.points and response.ground_reaction.samples
    assert response.message.startswith(f'{STUB_MESSAGE}; recording failed: '), response.message
    assert response.bag_path == ''
    return response.message.split('recording failed: ', 1)[1]


def _limit_file_size() -> None:
    """Run in the node's child before exec: small RLIMIT_FSIZE, SIGXFSZ ignored."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT, FILE_SIZE_LIMIT))


@pytest.fixture()
def serve():
    """Start node processes (each with a test side and a client) for one test.

    At the end of the test the sides are closed and the nodes still running are killed.
    """
    started: list[tuple[NodeProcess, RosSide]] = []

    def start(directory: Path, parameters: dict[str, Any],
              **kwargs: Any) -> tuple[NodeProcess, RosSide, Any]:
        node = NodeProcess(directory, new_domain_id(), parameters, **kwargs)
        started.append((node, RosSide(node)))
        return node, started[-1][1], started[-1][1].client()

    yield start
    for node, side in started:
        side.close()
        if node.alive():
            node.kill()


# -- unwritable bag directory -----------------------------------------------------------------


@pytest.mark.slow
def test_unwritable_bag_directory_still_returns_the_plan(tmp_path: Path, serve) -> None:
    bags = tmp_path / 'bags'
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    node, side, client = serve(tmp_path, {'bag_directory': bags}, stub_planner=True)
    first = side.call(client, GOOD, 30.0)
    second = side.call(client, REFUSED, 30.0)
    assert first.success and first.bag_path and second.bag_path
    before = bag_digests(bags)
    assert len(before) == 2

    reasons = []
    for directory in (blocker / 'bags', blocker):  # under a regular file; the file itself
        side.set_parameters(bag_directory=str(directory))
        reasons.append(_assert_plan_without_bag(side.call(client, GOOD, 30.0)))
    assert blocker.read_text() == 'not a directory'
    assert 'Not a directory' in reasons[0] or 'File exists' in reasons[0], reasons

    side.set_parameters(bag_directory=str(bags))
    assert bag_digests(bags) == before
    third = side.call(client, GOOD, 30.0)
    assert third.success and Path(third.bag_path).parent == bags
    assert len(assert_bag_directory_sound(bags)) == 3
    node.assert_no_crash(node.stop())
    _FIGURES['bag directory under a regular file'] = reasons[0].replace(str(tmp_path), '<tmp>')
    _FIGURES['bag directory is a regular file'] = reasons[1].replace(str(tmp_path), '<tmp>')


# -- a write that fails midway ----------------------------------------------------------------


@pytest.mark.slow
def test_file_size_limit_midway_keeps_earlier_bags(tmp_path: Path, serve) -> None:
    bags = tmp_path / 'bags'
    node, side, client = serve(tmp_path, {'bag_directory': bags}, stub_planner=True,
                               preexec_fn=_limit_file_size)
    small = side.call(client, REFUSED, 30.0)
    assert not small.success and Path(small.bag_path).parent == bags, small.message
    before = bag_digests(bags)

    reason = _assert_plan_without_bag(side.call(client, GOOD, 30.0))
    assert 'File too large' in reason, reason
    assert bag_digests(bags) == before  # the earlier bag is untouched
    assert not [p for p in bags.iterdir() if p.name.startswith('.')]  # partial removed
    again = side.call(client, REFUSED, 30.0)  # the node keeps serving and recording
    assert again.bag_path and Path(again.bag_path).parent == bags
    assert len(assert_bag_directory_sound(bags)) == 2
    node.assert_no_crash(node.stop())
    _FIGURES['write fails midway (RLIMIT_FSIZE 40 kB)'] = reason.replace(str(tmp_path), '<tmp>')


# -- SIGKILL in the middle of a recording -----------------------------------------------------


@pytest.mark.slow
def test_sigkill_mid_recording_leaves_earlier_bags_readable(tmp_path: Path, serve) -> None:
    bags = tmp_path / 'bags'
    parameters = {'bag_directory': bags, 'gait_config': write_fast_gait_config(tmp_path)}
    first, side, client = serve(tmp_path / 'first', parameters)
    for request in (plan_gait_request(record=True, max_iterations=1), REFUSED,
                    plan_gait_request(record=True, max_iterations=2)):
        assert side.call(client, request, 60.0).bag_path
    first.assert_no_crash(first.stop())
    before = bag_digests(bags)
    counts = assert_bag_directory_sound(bags)
    assert len(before) == 3 and min(counts.values()) > 0

    slow, _, slow_client = serve(tmp_path / 'slow', parameters, command=SLOW_RECORDER)
    slow_client.call_async(plan_gait_request(record=True, max_iterations=1))

    def in_progress() -> bool:  # the writer has opened its MCAP file in a partial directory
        return any(p.name.startswith('.') and any(p.rglob('*.mcap')) for p in bags.iterdir())

    wait_for(in_progress, 60.0, 'a recording in progress')
    time.sleep(1.2)  # a few messages written, hundreds to go (0.5 s after each)
    assert slow.kill() == -signal.SIGKILL
    (partial,) = [p for p in bags.iterdir() if p.name.startswith('.')]
    assert PARTIAL_NAME.fullmatch(partial.name) and not list(partial.rglob('metadata.yaml'))
    assert bag_digests(bags) == before
    assert assert_bag_directory_sound(bags) == counts  # every earlier bag reads to the end

    # A restarted node removes partial directories older than 10 minutes, nothing else.
    old = time.time() - 3600.0
    os.utime(partial, (old, old))
    young = bags / '.plan_20240101_000000_0001.0123abcd.partial'
    young.mkdir()
    decoys = [bags / '.keep', bags / '.plan_x.0123abcd.partial']
    outside = tmp_path / 'outside'
    outside.mkdir()
    (outside / 'precious').write_text('keep me')
    link = bags / '.plan_20240101_000000_0002.0123abcd.partial'
    link.symlink_to(outside)
    for path in decoys:
        path.mkdir()
    for path in decoys + [link]:
        os.utime(path, (old, old), follow_symlinks=False)
    third, third_side, client = serve(tmp_path / 'third', parameters)
    assert not partial.exists()
    assert young.is_dir() and link.is_symlink() and all(p.is_dir() for p in decoys)
    assert (outside / 'precious').read_text() == 'keep me'
    assert f'removed {bags.resolve() / partial.name}' in third.stderr
    response = third_side.call(client, REFUSED, 30.0)
    assert response.bag_path and bag_digests(bags).items() >= before.items()
    third.assert_no_crash(third.stop())
    _FIGURES['SIGKILL mid-recording'] = (
        f'{len(before)} earlier bags intact and readable; the partial directory stayed '
        'hidden and was removed at the next start-up')


def test_record_figures_of_the_fault_cases() -> None:
    """Runs last in this module: writes the fault cases observed above (if any ran)."""
    if _FIGURES:
        record_figures('recording_faults', **_FIGURES)


# -- naming and clean-up, directly ------------------------------------------------------------


HOSTILE_NAMES = ['../../etc', '/etc/passwd', '..', '.', '', 'plan_20240101_000000_0001/..',
                 'plan_20240101_000000_0001\0', 'a\0b', 'plan_' + 'x' * 5000,
                 'plan_20240101_000000_0001/../../x', '.plan_20240101_000000_0001',
                 'plan_20240101_000000_0001 ', 'PLAN_20240101_000000_0001', '~root',
                 'plan_20240101_000000_' + '9' * 300, None, 7, b'plan_20240101_000000_0001']


@pytest.mark.parametrize('name', HOSTILE_NAMES, ids=lambda n: repr(n)[:30])
def test_hostile_bag_names_are_refused(name: object, tmp_path: Path) -> None:
    with pytest.raises(RecordingError):
        bag_path_in(tmp_path, name)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_generated_bag_names_are_single_safe_components(tmp_path: Path) -> None:
    for sequence, when in ((1, 0.0), (9999, 1.7e9), (10000, 1.7e9), (999_999_999, 4e9)):
        name = plan_bag_name(sequence, when)
        assert BAG_NAME_RE.fullmatch(name) and BAG_NAME.fullmatch(name), name
        assert bag_path_in(tmp_path, name) == tmp_path.resolve() / name
    assert plan_bag_name(3, 86400.0) == 'plan_19700102_000000_0003'
    for sequence in (0, -1, 10 ** 9, True, 1.0, '1', None):
        with pytest.raises(RecordingError):
            plan_bag_name(sequence)  # type: ignore[arg-type]
    for when in (float('nan'), float('inf'), 1e20, -1e20, 'now'):
        with pytest.raises(RecordingError):
            plan_bag_name(1, when)  # type: ignore[arg-type]


def test_bag_directory_is_resolved(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / 'real').mkdir()
    (tmp_path / 'link').symlink_to(tmp_path / 'real')
    monkeypatch.setenv('HOME', str(tmp_path))
    root = tmp_path.resolve()
    assert resolve_bag_directory(f'{tmp_path}/a/b/../../bags') == root / 'bags'
    assert resolve_bag_directory('~/x/../bags') == root / 'bags'
    assert resolve_bag_directory(tmp_path / 'link' / '..' / 'link') == root / 'real'
    monkeypatch.chdir(tmp_path)
    assert resolve_bag_directory('rel/../bags') == root / 'bags'
    for bad in ('', '   ', f'{tmp_path}/a\0b', None, 3):
        with pytest.raises(RecordingError):
            resolve_bag_directory(bad)  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['link', 'real']


def test_partial_pattern_matches_the_writer_and_cleanup_is_selective(tmp_path: Path) -> None:
    name = plan_bag_name(12, 1.7e9)
    seen = []

    def records():  # looks at the writer's directory, then makes it abort
        seen.extend(tmp_path.iterdir())
        yield (0, '/t', String(), 'no such qos')

    with pytest.raises(RecordingError, match='no such qos'):
        write_plan_bag(tmp_path / name, records(), {})
    (partial,) = seen
    assert PARTIAL_NAME_RE.fullmatch(partial.name) and PARTIAL_NAME.fullmatch(partial.name)
    assert list(tmp_path.iterdir()) == []

    now = time.time()
    stale = tmp_path / f'.{name}.00ff00ff.partial'
    fresh = tmp_path / f'.{plan_bag_name(13, 1.7e9)}.11ff00ff.partial'
    file_named_partial = tmp_path / f'.{plan_bag_name(14, 1.7e9)}.22ff00ff.partial'
    bag = tmp_path / name
    for directory in (stale, fresh, bag, tmp_path / '.other.partial'):
        directory.mkdir()
    (stale / 'x_0.mcap').write_bytes(b'half')
    file_named_partial.write_text('a file')
    for path in tmp_path.iterdir():
        if path != fresh:
            os.utime(path, (now - 3600, now - 3600))
    assert remove_stale_partials(tmp_path, 600.0, now=now) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [fresh.name, bag.name, '.other.partial', file_named_partial.name])
    assert remove_stale_partials(tmp_path / 'missing', 600.0) == []
    (tmp_path / 'plain').write_text('x')
    with pytest.raises(RecordingError):
        remove_stale_partials(tmp_path / 'plain', 600.0)


def test_bag_directory_is_ros_free() -> None:
    code = ('import sys; import spejbl_gait_planner.ros.bag_directory; '
            'ros = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosbags")]; '
            'print(ros); sys.exit(bool(ros))')
    result = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
