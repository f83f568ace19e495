"""Record one planning request and its outcome to a rosbag2 bag (MCAP storage).

A bag written by :func:`record_plan` holds these topics (type; QoS):

- ``/robot_description`` (``std_msgs/msg/String``, the URDF; latched),
- ``/gait_planner/plan_gait/request`` (``spejbl_gait_msgs/srv/PlanGait_Request``; volatile),
- ``/gait_planner/status`` (``std_msgs/msg/String``, the outcome's message; latched),
- ``/gait_planner/gait_metrics`` (``spejbl_gait_msgs/msg/GaitMetrics``; latched),
- ``/gait_planner/joint_trajectory`` (``trajectory_msgs/msg/JointTrajectory``; latched),
- ``/gait_planner/ground_reaction`` (``spejbl_gait_msgs/msg/GroundReactionProfile``; latched),
- ``/gait_planner/ground_reaction_samples`` (``spejbl_gait_msgs/msg/GroundReaction``;
  volatile),
- ``/joint_states`` (``sensor_msgs/msg/JointState`` with efforts; volatile),
- ``/tf`` (``tf2_msgs/msg/TFMessage``, odom -> pelvis; volatile).

("latched" = reliable, transient local, depth 1.) The first four are written for every
outcome, at the plan's stamp. The others need a solution: they are written whenever the
outcome carries one, also when it is infeasible (the metrics say ``feasible: false`` and the
status says why), so that a failed plan can be reviewed. The trajectory and the profile are
stamped with the plan's stamp; the ground-reaction samples at ``stamp + time_from_start``
along the half step; the joint states and the pelvis transforms along ``playback_steps``
consecutive half steps (right, left, right, ... stance) from the plan's stamp on, so that
``ros2 bag play`` with a robot_state_publisher shows the robot walking.

The node names its bags with :func:`plan_bag_name` and places them with
:func:`bag_path_in`, which accept only generated names directly inside the resolved bag
directory; :func:`remove_stale_partials` removes the hidden partial directories that a
killed process left behind.

Test hook: when the environment variable ``SPEJBL_GAIT_TEST_RECORD_DELAY`` holds a positive
number of seconds, :func:`record_plan` sleeps that long after each message it writes (at
most :data:`MAX_TEST_RECORD_DELAY` s). It exists only so that tests can kill a process in
the middle of a recording; leave it unset in normal use.
"""

from __future__ import annotations

import ctypes
import errno
import os
from pathlib import Path
import secrets
import re
import shutil
import time

from std_msgs.msg import String

from .errors import RecordingError
from .model import RobotModel
from .planning import PlanOutcome, PlanRequest
from .recorder import BagWriter
from .recorder.bag_writer import METADATA_FILE
from .ros_messages import (gait_metrics, ground_reaction_profile, ground_reactions,
                           joint_states_for_playback, joint_trajectory,
                           pelvis_poses_for_playback, plan_request_message, playback_samples,
                           transform_stamped_dict)
from .urdf_export import robot_to_urdf

#: Topic names of a recorded plan.
TOPIC_ROBOT_DESCRIPTION = '/robot_description'
TOPIC_REQUEST = '/gait_planner/plan_gait/request'
TOPIC_STATUS = '/gait_planner/status'
TOPIC_METRICS = '/gait_planner/gait_metrics'
TOPIC_TRAJECTORY = '/gait_planner/joint_trajectory'
TOPIC_GROUND_REACTION = '/gait_planner/ground_reaction'
TOPIC_GROUND_REACTION_SAMPLES = '/gait_planner/ground_reaction_samples'
TOPIC_JOINT_STATES = '/joint_states'
TOPIC_TF = '/tf'

LATCHED = 'reliable_transient_local'
VOLATILE = 'reliable_volatile'

_NS_PER_S = 1_000_000_000
_RENAME_EXCHANGE = 2  # linux/fs.h

#: Names of the bags the node writes: ``plan_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC, seq >= 1).
BAG_NAME_RE = re.compile(r'plan_\d{8}_\d{6}_\d{4,9}')
#: Hidden partial directories of such bags (see :class:`~.recorder.BagWriter`).
PARTIAL_NAME_RE = re.compile(r'\.plan_\d{8}_\d{6}_\d{4,9}\.[0-9a-f]{8}\.partial')
#: Largest bag sequence number (nine digits).
MAX_BAG_SEQUENCE = 999_999_999
#: Environment variable of the recording test hook (see the module docstring).
TEST_RECORD_DELAY_ENV = 'SPEJBL_GAIT_TEST_RECORD_DELAY'
#: Longest accepted delay of the test hook [s].
MAX_TEST_RECORD_DELAY = 60.0


def plan_bag_name(sequence: int, when: float | None = None) -> str:
    """Generate the name of a node bag: ``plan_<YYYYmmdd>_<HHMMSS>_<seq>`` (UTC).

    Args:
        sequence: the node's bag counter, in [1, :data:`MAX_BAG_SEQUENCE`].
        when: time of the plan [s since the epoch]; now if None.

    Returns:
        A name matching :data:`BAG_NAME_RE` (one path component, no separator).

    Raises:
        RecordingError: ``sequence`` is not an int in range or ``when`` is not a finite time.
    """
    if (isinstance(sequence, bool) or not isinstance(sequence, int)
            or not 1 <= sequence <= MAX_BAG_SEQUENCE):
        raise RecordingError(
            f'bag sequence must be an int in [1, {MAX_BAG_SEQUENCE}] (got {sequence!r})')
    try:
        stamp = time.strftime('%Y%m%d_%H%M%S',
                              time.gmtime(time.time() if when is None else when))
    except (TypeError, ValueError, OverflowError, OSError) as error:
        raise RecordingError(f'bag time must be a time since the epoch (got {when!r})') from error
    name = f'plan_{stamp}_{sequence:04d}'
    if not BAG_NAME_RE.fullmatch(name):  # e.g. a year beyond 9999
        raise RecordingError(f'bag time out of range (got {when!r})')
    return name


def resolve_bag_directory(directory: str | os.PathLike) -> Path:
    """Return the bag directory as an absolute, normalised path (``~`` and ``..`` resolved).

    Symbolic links are resolved too, so that every later check compares real paths.

    Raises:
        RecordingError: the value is not a non-empty path or holds a NUL character.
    """
    try:
        text = os.fspath(directory)
    except TypeError:
        raise RecordingError(f'bag directory must be a path (got {directory!r})') from None
    if not isinstance(text, str) or not text.strip() or '\0' in text:
        raise RecordingError(
            f'bag directory must be a non-empty path without NUL characters (got {text!r})')
    try:
        return Path(os.path.expanduser(text)).resolve()
    except (OSError, RuntimeError, ValueError) as error:
        raise RecordingError(f'cannot resolve the bag directory {text!r}: {error}') from error


def bag_path_in(directory: str | os.PathLike, name: str) -> Path:
    """Place the bag ``name`` directly inside the resolved ``directory``.

    Only generated names are accepted (:data:`BAG_NAME_RE`): nothing given here can point
    outside the directory (no separators, ``..``, NUL, absolute or hidden names).

    Returns:
        ``resolve_bag_directory(directory) / name``.

    Raises:
        RecordingError: ``name`` is not a generated bag name, or ``directory`` is invalid.
    """
    if not isinstance(name, str) or not BAG_NAME_RE.fullmatch(name):
        raise RecordingError(f'not a generated bag name: {name!r:.300}')
    root = resolve_bag_directory(directory)
    path = root / name
    if path.parent != root:  # cannot happen for a matching name; kept as a guard
        raise RecordingError(f'bag {name!r} would not be inside {root}')
    return path


def remove_stale_partials(directory: str | os.PathLike, max_age: float,
                          now: float | None = None) -> list[Path]:
    """Remove the hidden partial bag directories older than ``max_age`` seconds.

    Only real directories directly inside ``directory`` whose names match
    :data:`PARTIAL_NAME_RE` are removed (what a process killed while recording leaves);
    complete bags, younger partials (maybe still being written), symbolic links and
    everything else are left alone. A missing directory is not an error.

    Args:
        directory: the bag directory.
        max_age: minimum age (time since the last modification) [s].
        now: the current time [s since the epoch]; now if None.

    Returns:
        The directories removed.

    Raises:
        RecordingError: ``directory`` exists but cannot be listed.
    """
    root = resolve_bag_directory(directory)
    now = time.time() if now is None else now
    try:
        entries = list(os.scandir(root))
    except FileNotFoundError:
        return []
    except OSError as error:
        raise RecordingError(f'cannot list the bag directory {root}: {error}') from error
    removed = []
    for entry in entries:
        if not PARTIAL_NAME_RE.fullmatch(entry.name):
            continue
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            if now - entry.stat(follow_symlinks=False).st_mtime < max_age:
                continue
        except OSError:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        if not os.path.lexists(entry.path):
            removed.append(Path(entry.path))
    return removed


def _test_record_delay() -> float:
    """Delay of the test hook [s]: the variable's value, 0 when unset or invalid."""
    try:
        delay = float(os.environ.get(TEST_RECORD_DELAY_ENV, '') or 0.0)
    except ValueError:
        return 0.0
    return min(delay, MAX_TEST_RECORD_DELAY) if delay > 0 else 0.0


def record_plan(bag_dir: Path, request: PlanRequest, outcome: PlanOutcome, robot: RobotModel,
                stamp_ns: int | None = None, playback_steps: int = 4, *,
                sample_rate: float = 100.0, playback_rate: float = 100.0,
                stance_frame_id: str = 'r_sole', odom_frame_id: str = 'odom',
                base_frame_id: str = 'pelvis') -> Path:
    """Write a request and its outcome to the bag ``bag_dir`` (see the module docstring).

    The bag is written completely under a temporary name and then moved to ``bag_dir``. If
    ``bag_dir`` already holds a bag (a directory with ``metadata.yaml``, or an empty
    directory) it is replaced by an atomic exchange of the two directories (or, where the
    file system cannot exchange, two renames that restore the old bag on failure): at any
    moment ``bag_dir`` is the old bag or the new one, and a failure leaves the old one.

    Args:
        bag_dir: the final bag directory, e.g. ``out/bag``; its parent is created.
        request: the request as received.
        outcome: what :func:`~spejbl_gait_planner.planning.plan` returned for it.
        robot: the robot the plan was made for (its URDF is recorded).
        stamp_ns: stamp of the plan [ns since the epoch]; now if None.
        playback_steps: half steps of joint states and transforms, >= 1.
        sample_rate: sampling rate of the trajectory and the ground reaction [Hz].
        playback_rate: sampling rate of the joint states and transforms [Hz].
        stance_frame_id: frame of the trajectory, the ground reaction and the metrics.
        odom_frame_id: parent frame of the pelvis transforms.
        base_frame_id: child frame of the pelvis transforms (the URDF root link).

    Returns:
        ``bag_dir``.

    Raises:
        RecordingError: the messages cannot be built, the bag cannot be written, or
            ``bag_dir`` exists and is not a bag (then nothing is changed).
    """
    bag_dir = Path(bag_dir)
    stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
    try:
        messages = _messages(request, outcome, robot, stamp, playback_steps, sample_rate,
                             playback_rate, stance_frame_id, odom_frame_id, base_frame_id)
    except (ValueError, TypeError, AssertionError) as error:
        raise RecordingError(f'cannot build the messages of bag {bag_dir}: {error}') from error
    replace = bag_dir.exists() or bag_dir.is_symlink()
    if replace:
        _check_replaceable(bag_dir)
    custom = {'spejbl_gait_planner.success': str(bool(outcome.success)).lower(),
              'spejbl_gait_planner.message': outcome.message}
    if not replace:
        _write(bag_dir, messages, custom)
        return bag_dir
    try:
        bag_dir.parent.mkdir(parents=True, exist_ok=True)
        staging = bag_dir.with_name(f'.{bag_dir.name}.{secrets.token_hex(4)}.replace')
        staging.mkdir()
    except OSError as error:
        raise RecordingError(f'cannot prepare the replacement of {bag_dir}: {error}') from error
    try:
        fresh = _write(staging / bag_dir.name, messages, custom)
        _swap(fresh, bag_dir, staging)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return bag_dir


def _messages(request: PlanRequest, outcome: PlanOutcome, robot: RobotModel, stamp: int,
              playback_steps: int, sample_rate: float, playback_rate: float,
              stance_frame_id: str, odom_frame_id: str, base_frame_id: str
              ) -> list[tuple[int, int, str, str, object, str]]:
    """(stamp, order, topic, type, message, qos) of everything to record, in write order."""
    header = [
        (TOPIC_ROBOT_DESCRIPTION, 'std_msgs/msg/String', String(data=robot_to_urdf(robot)),
         LATCHED),
        (TOPIC_REQUEST, 'spejbl_gait_msgs/srv/PlanGait_Request', plan_request_message(request),
         VOLATILE),
        (TOPIC_STATUS, 'std_msgs/msg/String', String(data=outcome.message), LATCHED),
        (TOPIC_METRICS, 'spejbl_gait_msgs/msg/GaitMetrics',
         gait_metrics(outcome, stamp, stance_frame_id), LATCHED),
    ]
    solution = outcome.solution
    if solution is not None:
        header += [
            (TOPIC_TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory',
             joint_trajectory(solution, stance_frame_id, stamp, sample_rate), LATCHED),
            (TOPIC_GROUND_REACTION, 'spejbl_gait_msgs/msg/GroundReactionProfile',
             ground_reaction_profile(solution, stamp, stance_frame_id, sample_rate), LATCHED),
        ]
    records = [(stamp, order, *entry) for order, entry in enumerate(header)]
    if solution is None:
        return records
    order = len(records)
    for reaction in ground_reactions(solution, stance_frame_id, sample_rate):
        offset = reaction.time_from_start.sec * _NS_PER_S + reaction.time_from_start.nanosec
        records.append((stamp + offset, order, TOPIC_GROUND_REACTION_SAMPLES,
                        'spejbl_gait_msgs/msg/GroundReaction', reaction, VOLATILE))
    samples = playback_samples(solution, playback_steps, playback_rate)
    states = joint_states_for_playback(solution, playback_steps, playback_rate, stamp,
                                       samples=samples)
    poses = pelvis_poses_for_playback(solution, playback_steps, playback_rate, stamp,
                                      odom_frame_id, base_frame_id, samples=samples)
    for (state_stamp, state), (pose_stamp, pose) in zip(states, poses):
        records.append((state_stamp, order + 1, TOPIC_JOINT_STATES, 'sensor_msgs/msg/JointState',
                        state, VOLATILE))
        records.append((pose_stamp, order + 2, TOPIC_TF, 'tf2_msgs/msg/TFMessage',
                        {'transforms': [transform_stamped_dict(pose)]}, VOLATILE))
    records.sort(key=lambda record: (record[0], record[1]))
    return records


def _write(bag_dir: Path, messages: list, custom: dict[str, str]) -> Path:
    """Write the records to a new bag (atomic: BagWriter renames a complete bag into place)."""
    delay = _test_record_delay()
    with BagWriter(bag_dir, custom_data=custom) as bag:
        for stamp, _, topic, type_name, message, qos in messages:
            bag.write(topic, type_name, message, stamp, qos=qos)
            if delay:
                time.sleep(delay)
    return bag_dir


def _check_replaceable(bag_dir: Path) -> None:
    """Raise unless ``bag_dir`` is a real directory holding a bag (or nothing)."""
    if bag_dir.is_symlink() or not bag_dir.is_dir():
        raise RecordingError(f'{bag_dir} exists and is not a bag directory; not replacing it')
    try:
        entries = [entry.name for entry in bag_dir.iterdir()]
    except OSError as error:
        raise RecordingError(f'cannot inspect {bag_dir}: {error}') from error
    if entries and METADATA_FILE not in entries:
        raise RecordingError(f'{bag_dir} exists and holds no {METADATA_FILE} (not a rosbag2 '
                             f'bag); not replacing it')


def _exchange(first: Path, second: Path) -> bool:
    """Atomically exchange two paths with renameat2(RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    result = renameat2(at_fdcwd, os.fsencode(first), at_fdcwd, os.fsencode(second),
                       _RENAME_EXCHANGE)
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def _swap(fresh: Path, bag_dir: Path, staging: Path) -> None:
    """Put the complete bag ``fresh`` at ``bag_dir``; the old bag ends up in ``staging``."""
    try:
        if _exchange(fresh, bag_dir):
            return
        old = staging / '.previous'
        os.rename(bag_dir, old)
        try:
            os.rename(fresh, bag_dir)
        except OSError:
            os.rename(old, bag_dir)
            raise
    except OSError as error:
        raise RecordingError(f'cannot replace the bag {bag_dir}: {error}') from error


__all__ = ['BAG_NAME_RE', 'PARTIAL_NAME_RE', 'TOPIC_GROUND_REACTION',
           'TOPIC_GROUND_REACTION_SAMPLES', 'TOPIC_JOINT_STATES', 'TOPIC_METRICS',
           'TOPIC_REQUEST', 'TOPIC_ROBOT_DESCRIPTION', 'TOPIC_STATUS', 'TOPIC_TF',
           'TOPIC_TRAJECTORY', 'bag_path_in', 'plan_bag_name', 'record_plan',
           'remove_stale_partials', 'resolve_bag_directory']
