"""The Jazzy joint_trajectory_controller emulation (``jtc_emulator.py``) and streamed windows.

(a) inside its points a message is executed as the spline through them: a quintic (points
with accelerations) or a cubic (without) is reproduced exactly; (b) a first point that lies
ahead is joined by the spline from the last command, dated by the tick that wrote it;
(c) streaming a walk with velocity jumps: windows whose first point lies 100 ms after their
arrival cut the corners at the jumps, windows stamped at their send time (first point on the
100 Hz grid at or before arrival) are followed within 0.01 rad farther than 20 ms from a
jump, for a synthetic walk (10 rad/s jumps) and for a planned walk (``walk_helpers``).
Messages are built by
:func:`~spejbl_gait_planner.ros.trajectory_window.joint_trajectory_window`; the validation
is that of ``jtc_rules.py``. No ROS graph: the message classes only.
"""

from __future__ import annotations

from jtc_emulator import JazzyJtcEmulator, run
from jtc_rules import ControllerConfig
import numpy as np
import pytest
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.ros.trajectory_window import joint_trajectory_window

#: ROS time of walker time 0 [s].
EPOCH = 1000.0
PERIOD = 0.01
STREAMING = ControllerConfig(joints=tuple(JOINT_NAMES), command_interfaces=('position',),
                             allow_nonzero_velocity_at_trajectory_end=True)


def _ns(seconds: float) -> int:
    """Return ``seconds`` of ROS time in integer nanoseconds."""
    return int(round(seconds * 1e9))


def polynomial(coefficients: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position, velocity, acceleration (N, J) of per-joint polynomials (J, degree + 1)."""
    t = np.asarray(t, dtype=float)[:, None]
    powers = np.arange(coefficients.shape[1])
    q = (coefficients[None] * t[..., None] ** powers).sum(-1)
    dq = (coefficients[None, :, 1:] * powers[1:] * t[..., None] ** (powers[1:] - 1)).sum(-1)
    c2 = coefficients[None, :, 2:] * powers[2:] * (powers[2:] - 1)
    ddq = (c2 * t[..., None] ** (powers[2:] - 2)).sum(-1)
    return q, dq, ddq


def hermite(t0: float, start: tuple, t1: float, end: tuple, t: np.ndarray) -> np.ndarray:
    """Positions at ``t`` of the lowest-degree polynomial matching the given end derivatives.

    ``start``/``end`` hold (q, dq[, ddq]) arrays (J,); solved as a linear system.
    """
    n = len(start) + len(end)
    rows, rhs = [], []
    for time, values in ((t0, start), (t1, end)):
        for order, value in enumerate(values):
            rows.append([0.0 if k < order else np.prod(range(k - order + 1, k + 1))
                         * time ** (k - order) for k in range(n)])
            rhs.append(value)
    coefficients = np.linalg.solve(np.array(rows), np.array(rhs))  # (n, J)
    return np.stack([sum(coefficients[k] * s**k for k in range(n)) for s in t])


def message(t0: float, times, q, dq, ddq=None):
    """Return a window message at ROS time ``EPOCH + t0`` (ddq None: no accelerations)."""
    msg = joint_trajectory_window(_ns(EPOCH + t0), times, q, dq,
                                  np.zeros_like(q) if ddq is None else ddq, JOINT_NAMES)
    if ddq is None:
        for point in msg.points:
            point.accelerations = []
    return msg


@pytest.fixture(scope='module')
def quintic() -> np.ndarray:
    """Per-joint quintic coefficients (12, 6)."""
    return np.random.default_rng(3).normal(size=(12, 6)) * [0.3, 1.0, 2.0, 3.0, 3.0, 2.0]


# -- (a) inside the points ---------------------------------------------------------------------


@pytest.mark.parametrize('accelerations', [True, False])
def test_a_message_is_executed_as_its_spline_inside_its_points(quintic, accelerations):
    coefficients = quintic if accelerations else quintic[:, :4]
    times = np.array([0.0, 0.23, 0.5, 0.81, 1.2])
    q, dq, ddq = polynomial(coefficients, times)
    ticks = EPOCH + 0.5 + np.arange(0, 1.3, PERIOD) + 0.0037  # off the points' grid
    emulator = JazzyJtcEmulator(JOINT_NAMES, PERIOD, initial_positions=q[0], config=STREAMING)
    msg = message(0.5, times, q, dq, ddq if accelerations else None)
    assert emulator.receive(msg, EPOCH + 0.49) is None
    setpoints, commanded = run(emulator, [], ticks)
    assert np.allclose(setpoints, ticks + PERIOD)  # the command is the sample one period on
    inside = setpoints < EPOCH + 0.5 + times[-1]
    expected, _, _ = polynomial(coefficients, setpoints[inside] - EPOCH - 0.5)
    assert np.abs(commanded[inside] - expected).max() < 1e-9
    assert np.allclose(commanded[~inside], q[-1])  # then it holds the last point
    assert np.allclose(emulator.velocities, dq[-1])


def test_a_stamp_of_zero_starts_at_the_tick_that_takes_the_message(quintic):
    times = np.array([0.0, 0.4, 0.9])
    q, dq, ddq = polynomial(quintic, times)
    emulator = JazzyJtcEmulator(JOINT_NAMES, PERIOD, initial_positions=q[0], config=STREAMING)
    emulator.tick(EPOCH)
    msg = message(1.0, times, q, dq, ddq)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
    emulator.receive(msg, EPOCH + 0.003)
    emulator.tick(EPOCH + 0.01)  # takes it: its time 0 is this tick
    commanded = emulator.tick(EPOCH + 0.02)
    assert np.allclose(commanded, polynomial(quintic, [0.02])[0][0], atol=1e-12)


def test_the_rules_of_jtc_rules_reject_at_arrival_and_keep_the_active_trajectory(quintic):
    times = np.array([0.0, 0.4])
    q, dq, ddq = polynomial(quintic, times)
    emulator = JazzyJtcEmulator(JOINT_NAMES, PERIOD, initial_positions=q[0])
    moving = message(0.0, times, q, dq, ddq)
    assert 'Velocity of last trajectory point' in emulator.receive(moving, EPOCH)
    stopped = message(0.0, times, q, np.zeros_like(dq), ddq)
    assert 'ends in the past' in emulator.receive(stopped, EPOCH + 0.41)
    assert np.allclose(emulator.tick(EPOCH + 0.5), q[0])  # still holding
    assert len(emulator.rejections) == 2


# -- (b) a first point ahead ---------------------------------------------------------------------


@pytest.mark.parametrize('accelerations', [True, False])
def test_a_first_point_ahead_is_joined_by_a_spline_from_the_last_command(quintic,
                                                                         accelerations):
    times = np.array([0.0, 0.3])
    q, dq, ddq = polynomial(quintic, times + 0.5)
    q0 = np.linspace(-0.2, 0.2, 12)
    emulator = JazzyJtcEmulator(JOINT_NAMES, PERIOD, initial_positions=q0,
                                config=STREAMING)
    emulator.tick(EPOCH + 0.19)
    emulator.tick(EPOCH + 0.20)  # the last command before the message: holding q0 at rest
    emulator.receive(message(0.5, times, q, dq, ddq if accelerations else None),
                     EPOCH + 0.205)
    ticks = EPOCH + 0.21 + PERIOD * np.arange(29)
    setpoints, commanded = run(emulator, [], ticks)
    ahead = setpoints < EPOCH + 0.5
    rest = (q0, np.zeros(12), np.zeros(12))
    end = (q[0], dq[0], ddq[0]) if accelerations else (q[0], dq[0])
    # the point before the message is the last command, dated by its tick (0.20 s)
    expected = hermite(0.20, rest if accelerations else rest[:2], 0.5, end,
                       setpoints[ahead] - EPOCH)
    assert ahead.sum() == 28
    assert np.abs(commanded[ahead] - expected).max() < 1e-9
    assert np.abs(commanded[~ahead] - q[0]).max() < 1e-9  # the first point, on time


def test_closed_loop_and_no_interpolation_variants(quintic):
    times = np.array([0.0, 0.3])
    q, dq, ddq = polynomial(quintic, times)
    q0 = np.zeros(12)
    msg = message(0.5, times, q, dq, ddq)
    closed = JazzyJtcEmulator(JOINT_NAMES, PERIOD, open_loop_control=False,
                              initial_positions=q0, config=STREAMING)
    none = JazzyJtcEmulator(JOINT_NAMES, PERIOD, interpolation='none', initial_positions=q0,
                            config=STREAMING)
    for emulator in (closed, none):
        emulator.tick(EPOCH + 0.2)
        emulator.receive(msg, EPOCH + 0.205)
    # closed loop: from the measured state (position, velocity) at the tick, a cubic
    expected = hermite(0.21, (q0, np.zeros(12)), 0.5, (q[0], dq[0]), [0.22])[0]
    assert np.abs(closed.tick(EPOCH + 0.21) - expected).max() < 1e-9
    assert np.allclose(none.tick(EPOCH + 0.21), q0)  # 'none' holds the point before
    assert np.allclose(none.tick(EPOCH + 0.50), q[1])  # then forwards the next point


# -- (c) streaming a walk with velocity jumps ---------------------------------------------------


def synthetic_plan() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return a walk-like plan at 1 kHz: rest, 6 swings of 0.355 s with 10 rad/s jumps, rest.

    Returns (times, q, dq, ddq, jump times); a jump instant holds the pre-jump state.
    """
    start, duration, swings, rest = 300, 355, 6, 400  # [ms]
    scale = np.linspace(0.3, 1.0, 12)
    ms = np.arange(start + duration * swings + rest)
    after = np.clip(ms - start, 1, duration * swings)
    u = (after - duration * ((after - 1) // duration)) / duration  # 1 at a jump: pre-jump
    moving = ((ms > start) & (ms <= start + duration * swings))[:, None]
    t, jumps = ms / 1000.0, (start + duration * np.arange(swings + 1)) / 1000.0
    duration = duration / 1000.0
    # a quintic Hermite from (0, +5 rad/s, 0) to (0, -5 rad/s, 0) in each swing
    h1 = u - 6 * u**3 + 8 * u**4 - 3 * u**5
    h3 = -4 * u**3 + 7 * u**4 - 3 * u**5
    d1 = 1 - 18 * u**2 + 32 * u**3 - 15 * u**4
    d3 = -12 * u**2 + 28 * u**3 - 15 * u**4
    a1 = (-36 * u + 96 * u**2 - 60 * u**3) / duration
    a3 = (-24 * u + 84 * u**2 - 60 * u**3) / duration
    q = np.where(moving, (5.0 * duration * (h1 - h3))[:, None] * scale, 0.0)
    dq = np.where(moving, (5.0 * (d1 - d3))[:, None] * scale, 0.0)
    ddq = np.where(moving, (5.0 * (a1 - a3))[:, None] * scale, 0.0)
    return t, q, dq, ddq, jumps


def planned_walk() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the synthetic planned walk of ``walk_helpers`` (3 half steps) at its 1 kHz rows.

    Returns (times, q, dq, ddq, impact times); an impact instant holds the pre-impact row.
    """
    from walk_helpers import synthetic_walk
    walk = synthetic_walk(3)
    t = walk.table.t - walk.table.t[0]
    pre = np.flatnonzero(np.diff(t) == 0.0)
    keep = np.setdiff1d(np.arange(len(t)), pre + 1)
    return t[keep], walk.table.q[keep], walk.table.dq[keep], walk.ddq[keep], t[pre]


def stream(plan, stamp_of, send_phase: float = 0.0, horizon: float = 1.0,
           rate: float = 20.0, latency: float = 0.002, phase: float = 0.004):
    """Stream ``plan`` in windows sent at ``rate``; return (setpoint times, errors (T,)).

    Windows are sent at s = ``send_phase`` + k / ``rate``; one sent at s (walker time)
    arrives at s + ``latency``, is stamped ``stamp_of(s)`` (on the 10 ms grid) and holds the
    plan's points on the 100 Hz grid and its jump instants from there over ``horizon``
    (clipped at the end of the plan). The controller
    ticks at 100 Hz, ``phase`` after the grid; the error is the largest joint's deviation
    of the command from the plan at the time the command is the setpoint for.
    """
    t, q, dq, ddq, jumps = plan
    grid = np.isclose(t * 100.0, np.round(t * 100.0), rtol=0.0, atol=1e-6)
    points = np.flatnonzero(grid | np.isin(t, jumps))
    messages = []
    for s in np.arange(send_phase, t[-1] - 0.2, 1.0 / rate):
        t0 = round(stamp_of(s), 2)
        rows = points[(t[points] >= t0 - 1e-9) & (t[points] <= t0 + horizon + 1e-9)]
        messages.append((EPOCH + s + latency, joint_trajectory_window(
            _ns(EPOCH + t0), t[rows] - t0, q[rows], dq[rows], ddq[rows], JOINT_NAMES)))
    emulator = JazzyJtcEmulator(JOINT_NAMES, PERIOD, initial_positions=q[0],
                                config=STREAMING)
    ticks = EPOCH + phase + np.arange(0.0, t[-1] + 0.2, PERIOD)
    setpoints, commanded = run(emulator, messages, ticks)
    assert emulator.rejections == []
    at = np.clip(setpoints - EPOCH, 0.0, t[-1])
    reference = np.stack([np.interp(at, t, q[:, j]) for j in range(q.shape[1])], axis=1)
    return at, np.abs(commanded - reference).max(axis=1)


def far_from(times: np.ndarray, jumps: np.ndarray, margin: float) -> np.ndarray:
    """Return True where ``times`` lie farther than ``margin`` [s] from every jump."""
    return np.abs(times[:, None] - jumps[None, :]).min(axis=1) > margin


def _check_streaming(plan, report: dict[str, float]) -> None:
    """Stream ``plan`` both ways at three phases of the sender's clock; check and report."""
    jumps = plan[4]
    ahead_before, ahead_far, sent_far, sent_all = [], [], [], []
    for send_phase in (0.0, 0.01, 0.02):
        at, error = stream(plan, lambda s: s + 0.1, send_phase)
        before = np.zeros(len(at), dtype=bool)
        for jump in jumps:
            before |= (at > jump - 0.1) & (at <= jump)
        ahead_before.append(error[before].max())
        ahead_far.append(error[far_from(at, jumps, 0.02)].max())
        at, error = stream(plan, lambda s: np.floor(round(s * 100.0, 6)) / 100.0, send_phase)
        sent_far.append(error[far_from(at, jumps, 0.02)].max())
        sent_all.append(error.max())
    report.update(ahead_before_jump=float(max(ahead_before)), ahead_far=float(max(ahead_far)),
                  sent_far=float(max(sent_far)), sent_all=float(max(sent_all)))
    print(report)
    assert report['ahead_before_jump'] > 0.1  # corners cut
    assert report['sent_far'] <= 0.01  # followed


def test_c_windows_stamped_at_send_time_follow_a_synthetic_walk():
    _check_streaming(synthetic_plan(), {'plan': 'synthetic'})


@pytest.mark.slow
def test_c_windows_stamped_at_send_time_follow_a_planned_walk():
    _check_streaming(planned_walk(), {'plan': 'walk_helpers.synthetic_walk(3)'})


def test_window_message_stamps_the_first_point_and_checks_its_input():
    q = np.arange(24.0).reshape(2, 12)
    msg = joint_trajectory_window(_ns(EPOCH + 0.123456789), [0.0, 0.01], q, -q, 2 * q, JOINT_NAMES)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1000, 123456789)
    assert msg.points[1].time_from_start.nanosec == 10_000_000
    assert list(msg.points[1].accelerations) == (2 * q[1]).tolist()
    with pytest.raises(ValueError, match='stamp_ns > 0'):
        joint_trajectory_window(0, [0.0, 0.01], q, q, q, JOINT_NAMES)
    with pytest.raises(ValueError, match=r'\(2, 12\)'):
        joint_trajectory_window(_ns(1.0), [0.0, 0.01], q[:, :3], q, q, JOINT_NAMES)
