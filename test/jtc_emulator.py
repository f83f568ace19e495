"""What a ROS 2 Jazzy joint_trajectory_controller commands for the messages it receives.

Written from the source of ros2_controllers' ``jazzy`` branch, release line 4.x from 4.17.0
on (the third-party report of 4.43.1 quoted in ``docs/jtc_merging.md`` shows the same
behaviour), read and not copied:
``joint_trajectory_controller/src/joint_trajectory_controller.cpp``
(``topic_callback``, ``validate_trajectory_msg``, ``add_new_trajectory_msg``, ``update``,
``sort_to_local_joint_order``, ``read_state_from_state_interfaces``) and
``joint_trajectory_controller/src/trajectory.cpp`` (``Trajectory::update``,
``set_point_before_trajectory_msg``, ``sample``, ``interpolate_between_points``). Neither the
project's ``requirements.lock`` nor the package lists carry a ros2_controllers wheel (the
ROS wheels are rclpy and the message packages), so the release is named from the source.
Not collected by pytest (no ``test_`` prefix).

The behaviour, per control tick at ``time`` with the measured ``period`` (``update``):

1. A message is validated when it arrives (``topic_callback``, the rules of
   :mod:`jtc_rules`, the clock at arrival) and, if accepted, put in a one-slot buffer; the
   next tick at or after its arrival replaces the active trajectory with it (the last one
   received wins), its columns sorted to the controller's joint order. Nothing is merged:
   ``allow_trajectory_replacement`` does not exist in Jazzy.
2. On the first tick of a trajectory the controller records the point before it
   (``set_point_before_trajectory_msg``): with ``open_loop_control`` its last command and
   the time of the tick that wrote it (``last_commanded_time_``), else the measured state at
   this tick. A stamp of 0 becomes this tick's time. The trajectory's clock starts at
   ``time`` and then adds each tick's ``period`` (#1395).
3. The command written at a tick is the trajectory sampled one nominal update period ahead,
   at ``traj_time + 1 / update_rate`` (#1306); it is stored as the last command, dated
   ``time``. :attr:`JazzyJtcEmulator.setpoint_time` is the time it is the setpoint for.
4. ``Trajectory::sample`` at ``t``: before the first point, the spline from the point
   before the trajectory to the first point; between two points, the spline between them;
   after the last, the last point (empty velocities and accelerations as zeros). A spline
   is linear with positions only, cubic with positions and velocities at both ends,
   quintic with accelerations too; it is linear when ``t`` is clamped to its ends.

Closed loop (``open_loop_control: false``) reads the state of an ideal position servo: the
positions and velocities last commanded, no accelerations. Not emulated: partial goals,
integration of velocity-only goals, continuous joints' wraparound, tolerances, the action
interface and speed scaling (at 1.0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from jtc_rules import ControllerConfig, rejection
import numpy as np
from trajectory_msgs.msg import JointTrajectory

_NS_PER_S = 1_000_000_000
INTERPOLATIONS = ('splines', 'none')


def _ns(seconds: float) -> int:
    return int(round(float(seconds) * _NS_PER_S))


@dataclass(frozen=True)
class TrajectoryPoint:
    """One point in the controller's joint order; None for a field the message left empty."""

    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def filled(self) -> TrajectoryPoint:
        """Return the point with empty velocities and accelerations as zeros."""
        zeros = np.zeros_like(self.positions)
        return TrajectoryPoint(self.positions,
                               zeros if self.velocities is None else self.velocities,
                               zeros if self.accelerations is None else self.accelerations)


def spline_point(t_a: int, a: TrajectoryPoint, t_b: int, b: TrajectoryPoint,
                 t: int) -> TrajectoryPoint:
    """``interpolate_between_points``: the spline from ``a`` at ``t_a`` to ``b`` at ``t_b``.

    Times in ns. Linear, cubic or quintic by the fields both ends have (module docstring); a
    time outside [t_a, t_b] is clamped and the spline then linear.
    """
    T = (t_b - t_a) / _NS_PER_S
    s = (t - t_a) / _NS_PER_S
    velocity = a.velocities is not None and b.velocities is not None
    acceleration = a.accelerations is not None and b.accelerations is not None
    if s < 0.0 or s > T:
        s = min(max(s, 0.0), T)
        velocity = acceleration = False
    p0, p1 = a.positions, b.positions
    c = [p0] + [np.zeros_like(p0)] * 5
    if not velocity and not acceleration:
        if T != 0.0:
            c[1] = (p1 - p0) / T
    elif velocity and not acceleration:
        v0, v1 = a.velocities, b.velocities
        c[1] = v0
        if T != 0.0:
            c[2] = (3.0 * (p1 - p0) - (2.0 * v0 + v1) * T) / T**2
            c[3] = (2.0 * (p0 - p1) + (v0 + v1) * T) / T**3
    elif velocity and acceleration:
        v0, v1, a0, a1 = a.velocities, b.velocities, a.accelerations, b.accelerations
        c[1], c[2] = v0, 0.5 * a0
        if T != 0.0:
            c[3] = (20.0 * (p1 - p0) - (12.0 * v0 + 8.0 * v1) * T
                    - (3.0 * a0 - a1) * T**2) / (2.0 * T**3)
            c[4] = (30.0 * (p0 - p1) + (16.0 * v0 + 14.0 * v1) * T
                    + (3.0 * a0 - 2.0 * a1) * T**2) / (2.0 * T**4)
            c[5] = (12.0 * (p1 - p0) - 6.0 * (v0 + v1) * T
                    + (a1 - a0) * T**2) / (2.0 * T**5)
    else:  # accelerations without velocities: the source leaves every output at zero
        c[0] = np.zeros_like(p0)
    position = sum(c[k] * s**k for k in range(6))
    speed = sum(k * c[k] * s**(k - 1) for k in range(1, 6))
    accel = sum(k * (k - 1) * c[k] * s**(k - 2) for k in range(2, 6))
    return TrajectoryPoint(position, speed, accel)


class Trajectory:
    """One received message as ``Trajectory`` holds it (``trajectory.cpp``)."""

    def __init__(self, stamp_ns: int, times_ns: Sequence[int],
                 points: Sequence[TrajectoryPoint]) -> None:
        self.start_ns = stamp_ns
        self.times_ns = np.asarray(times_ns, dtype=np.int64)
        self.points = list(points)
        self.sampled_already = False
        self.before_ns = 0
        self.before = points[0]

    def set_point_before(self, time_ns: int, point: TrajectoryPoint) -> None:
        """``set_point_before_trajectory_msg``."""
        self.before_ns, self.before = time_ns, point

    def sample(self, t: int, interpolation: str) -> tuple[TrajectoryPoint | None, bool]:
        """``Trajectory::sample`` at ``t`` [ns]: (the point or None, before the last point)."""
        if not self.sampled_already:
            if self.start_ns == 0:
                self.start_ns = t
            self.sampled_already = True
        if t < self.before_ns:
            return None, True
        absolute = self.start_ns + self.times_ns
        if t < absolute[0]:
            if interpolation == 'none':
                return self.before, True
            return spline_point(self.before_ns, self.before, int(absolute[0]),
                                self.points[0], t), True
        i = int(np.searchsorted(absolute, t, side='right')) - 1
        if i < len(self.points) - 1:
            if interpolation == 'none':
                return self.points[i + 1], True
            return spline_point(int(absolute[i]), self.points[i], int(absolute[i + 1]),
                                self.points[i + 1], t), True
        return self.points[-1].filled(), False


def _field(values: Sequence[float], order: list[int]) -> np.ndarray | None:
    return np.asarray(values, dtype=float)[order] if len(values) else None


def trajectory_from_message(message: JointTrajectory, joints: Sequence[str]) -> Trajectory:
    """``sort_to_local_joint_order``: the message's points in the order of ``joints``."""
    order = [list(message.joint_names).index(name) for name in joints]
    stamp = message.header.stamp.sec * _NS_PER_S + message.header.stamp.nanosec
    times = [p.time_from_start.sec * _NS_PER_S + p.time_from_start.nanosec
             for p in message.points]
    points = [TrajectoryPoint(_field(p.positions, order), _field(p.velocities, order),
                              _field(p.accelerations, order)) for p in message.points]
    return Trajectory(stamp, times, points)


class JazzyJtcEmulator:
    """A Jazzy joint_trajectory_controller on a position interface (module docstring).

    Args:
        joints: the controller's joints, in its order.
        period: the nominal update period 1 / update_rate [s].
        open_loop_control: start a new trajectory from the last command (true) or from the
            measured state (false, an ideal servo).
        interpolation: ``interpolation_method``, ``splines`` or ``none``.
        initial_positions: (J,) the joints' positions at activation [rad] (zeros if None);
            the controller holds them until a message arrives.
        config: the validation parameters (jtc_rules); default: ``joints``, command
            interface ``position``, ``allow_nonzero_velocity_at_trajectory_end: false``.
    """

    def __init__(self, joints: Sequence[str], period: float = 0.01, *,
                 open_loop_control: bool = True, interpolation: str = 'splines',
                 initial_positions: np.ndarray | None = None,
                 config: ControllerConfig | None = None) -> None:
        if interpolation not in INTERPOLATIONS or not period > 0.0:
            raise ValueError(f'interpolation must be one of {INTERPOLATIONS} and period > 0, '
                             f'got {interpolation!r} and {period!r}')
        self.joints = tuple(joints)
        self.config = config or ControllerConfig(joints=self.joints,
                                                 command_interfaces=('position',))
        if self.config.allow_partial_joints_goal or \
                self.config.allow_integration_in_goal_trajectories:
            raise ValueError('partial goals and integration are not emulated')
        self.update_period_ns = _ns(period)
        self.open_loop_control = open_loop_control
        self.interpolation = interpolation
        q = np.zeros(len(self.joints)) if initial_positions is None else \
            np.array(initial_positions, dtype=float)
        # on_activate: the state interfaces (position, velocity) as the last command, and a
        # trajectory holding the positions
        self.last_command = TrajectoryPoint(q, np.zeros_like(q), None)
        self.last_command_ns = 0
        self.trajectory: Trajectory | None = Trajectory(
            0, [0], [TrajectoryPoint(q, np.zeros_like(q), np.zeros_like(q))])
        self.written = self.last_command.filled()
        self.setpoint_time = 0.0
        self.traj_time_ns = 0
        self.previous_tick_ns: int | None = None
        self.pending: list[tuple[int, JointTrajectory]] = []
        self.rejections: list[str] = []

    def receive(self, message: JointTrajectory, arrival: float) -> str | None:
        """``topic_callback`` at ``arrival`` [s of ROS time]: the rejection reason, or None."""
        arrival_ns = _ns(arrival)
        reason = rejection(message, self.config, arrival_ns)
        if reason is not None:
            self.rejections.append(reason)
            return reason
        self.pending.append((arrival_ns, message))
        return None

    def tick(self, now: float) -> np.ndarray:
        """``update`` at ``now`` [s of ROS time]: return the positions written [rad].

        The velocities and accelerations of the command are :attr:`velocities` and
        :attr:`accelerations`; :attr:`setpoint_time` is ``now`` + the update period.
        """
        time_ns = _ns(now)
        if self.previous_tick_ns is not None and time_ns <= self.previous_tick_ns:
            raise ValueError(f'ticks must increase: {now!r} after '
                             f'{self.previous_tick_ns / _NS_PER_S!r}')
        period_ns = time_ns - (self.previous_tick_ns or time_ns)
        self.previous_tick_ns = time_ns
        arrived = [entry for entry in self.pending if entry[0] <= time_ns]
        if arrived:
            self.pending = [entry for entry in self.pending if entry[0] > time_ns]
            self.trajectory = trajectory_from_message(max(arrived, key=lambda e: e[0])[1],
                                                      self.joints)
        trajectory = self.trajectory
        if trajectory is not None:
            if not trajectory.sampled_already:
                if self.open_loop_control:
                    if self.last_command_ns == 0:
                        self.last_command_ns = time_ns
                    trajectory.set_point_before(self.last_command_ns, self.last_command)
                else:
                    measured = TrajectoryPoint(self.written.positions, self.written.velocities)
                    trajectory.set_point_before(time_ns, measured)
                self.traj_time_ns = time_ns
            else:
                self.traj_time_ns += period_ns
            trajectory.sample(self.traj_time_ns, self.interpolation)
            command, _ = trajectory.sample(self.traj_time_ns + self.update_period_ns,
                                           self.interpolation)
            if command is not None:
                self.written = command.filled()
                self.last_command = command
                self.last_command_ns = time_ns
                self.setpoint_time = (time_ns + self.update_period_ns) / _NS_PER_S
        return self.written.positions.copy()

    @property
    def velocities(self) -> np.ndarray:
        """Return the velocities of the last command written [rad/s]."""
        return self.written.velocities.copy()

    @property
    def accelerations(self) -> np.ndarray:
        """Return the accelerations of the last command written [rad/s^2]."""
        return self.written.accelerations.copy()


def run(emulator: JazzyJtcEmulator, messages: Sequence[tuple[float, JointTrajectory]],
        ticks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deliver ``(arrival, message)`` pairs and tick at ``ticks`` [s], in time order.

    Returns:
        (setpoint times (T,) [s], commanded positions (T, J) [rad]) of the ticks.
    """
    order = sorted(messages, key=lambda m: m[0])
    times, positions, k = [], [], 0
    for now in ticks:
        while k < len(order) and order[k][0] <= now:
            emulator.receive(order[k][1], order[k][0])
            k += 1
        positions.append(emulator.tick(float(now)))
        times.append(emulator.setpoint_time)
    return np.array(times), np.array(positions)
