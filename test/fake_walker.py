"""A small fake of the ROS-free Walker (the walker contract) for the walker node's tests.

Phases: weight_shift and initiation (0.4 s each), half steps of ``HALF_STEP`` s towards the
latest command (clamped to |vx| <= 0.5 m/s, |vy| <= 0.1 m/s, |wz| <= 0.4 rad/s), then
termination and settle (0.4 s each). The joints follow ``q0 + A e(t) sin(w t + phi_j)``
with a smooth envelope e that is 0 at rest, so every window samples the same planned walk
and a walk ends at rest. Its "library" is a directory holding ``fake_library.yaml``
(``gaits: N``); a missing or unreadable one raises naming the file. Not collected by pytest.
"""

from __future__ import annotations

import math
from pathlib import Path
import time

import numpy as np
import yaml

from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.walker.commands import VelocityCommand
from spejbl_gait_planner.walker.odometry import Odometry
from spejbl_gait_planner.walker.walker import Decision, WalkState, WalkStatus, Window

LIBRARY_FILE = 'fake_library.yaml'
HALF_STEP, PHASE, RATE, AMPLITUDE, OMEGA = 0.4, 0.4, 100.0, 0.1, math.pi / 0.4
LIMITS = (0.5, 0.1, 0.4)
ZERO = VelocityCommand(0.0, 0.0, 0.0)


def write_fake_library(directory: Path) -> Path:
    """Write a fake library directory and return it."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / LIBRARY_FILE).write_text('gaits: 4\n')
    return directory


def _clamp(command: VelocityCommand) -> tuple[VelocityCommand, str]:
    values = [max(-limit, min(limit, v)) for v, limit in zip(
        (command.vx, command.vy, command.wz), LIMITS)]
    clamped = VelocityCommand(*(round(v, 3) for v in values))
    message = '' if clamped == VelocityCommand(*(round(v, 3) for v in (
        command.vx, command.vy, command.wz))) else f'clamped {command} to {clamped}'
    return clamped, message


class FakeWalker:
    """Follows the walker contract with a synthetic walk (module docstring)."""

    joint_names = tuple(JOINT_NAMES)

    @classmethod
    def from_library(cls, directory, *, start_command=(0.2, 0.0, 0.0), horizon=1.0,
                     point_rate=RATE) -> FakeWalker:
        path = Path(directory) / LIBRARY_FILE
        try:
            data = yaml.safe_load(path.read_text())
            if not isinstance(data, dict) or int(data['gaits']) < 1:
                raise ValueError(f'no gaits in {data!r:.60}')
        except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as error:
            raise GaitPlannerError(f'{path}: {type(error).__name__}: {error}') from error
        return cls(horizon, point_rate)

    def __init__(self, horizon: float, rate: float) -> None:
        self.horizon, self.rate = horizon, rate
        self.q0 = np.linspace(-0.2, 0.2, len(JOINT_NAMES))
        self.phi = np.linspace(0.0, math.pi, len(JOINT_NAMES))
        self.decisions: list[Decision] = []
        self._walk: list[tuple[float, float, str, VelocityCommand]] = []  # this walk's phases
        self._command, self._clamped, self._stop, self._version = ZERO, '', False, 0
        self._heading, self._xy, self._odom_t = 0.0, np.zeros(2), 0.0

    def _grid(self, t: float) -> float:
        return math.floor(t * self.rate + 1e-9) / self.rate

    def _end(self) -> float:
        return self._walk[-1][0] + self._walk[-1][1] if self._walk else -1.0

    def _standing(self, now: float) -> bool:
        return not self._walk or now >= self._end() and self._walk[-1][2] == 'settle'

    def _add(self, start, duration, phase, applied, gait=''):
        self._walk.append((start, duration, phase, applied))
        self.decisions.append(Decision(len(self.decisions), start, duration, phase, gait,
                                       '', '', self._command, 1e-5))
        self._version += 1

    def set_command(self, command: VelocityCommand, now: float) -> None:
        self._command = command
        _, self._clamped = _clamp(command)
        if self._standing(now) and not command.is_zero():
            self._odometry_to(now)
            self._walk, self._stop = [], False
            start = self._grid(now)
            self._add(start, PHASE, 'weight_shift', ZERO)
            self._add(start + PHASE, PHASE, 'initiation', _clamp(command)[0], 'start')

    def request_stop(self, now: float) -> None:
        if not self._standing(now):
            self._stop = True

    def advance(self, now: float) -> bool:
        version = self._version
        while self._walk and self._walk[-1][2] != 'settle' and self._end() < now + self.horizon:
            end = self._end()
            if self._stop or self._command.is_zero():
                self._add(end, PHASE, 'termination', ZERO)
                self._add(end + PHASE, PHASE, 'settle', ZERO)
            else:
                applied = _clamp(self._command)[0]
                self._add(end, HALF_STEP, f'gait_{applied.vx:g}_{applied.wz:g}', applied,
                          f'gait_{applied.vx:g}_{applied.wz:g}')
        return self._version != version

    def _envelope(self, t: np.ndarray) -> np.ndarray:
        """0 at rest, rising over the start phases and falling over the stop phases."""
        up = np.clip((t - self._walk[0][0]) / (2 * PHASE), 0.0, 1.0)
        down = np.ones_like(t)
        if self._walk[-1][2] == 'settle':
            down = np.clip((self._end() - t) / (2 * PHASE), 0.0, 1.0)
        return (3 * up ** 2 - 2 * up ** 3) * (3 * down ** 2 - 2 * down ** 3)

    def _sample(self, t: np.ndarray):
        def q(tt):
            e = self._envelope(tt)
            return self.q0 + AMPLITUDE * e[:, None] * np.sin(OMEGA * tt[:, None] + self.phi)
        h = 1e-4
        positions = q(t)
        velocities = (q(t + h) - q(t - h)) / (2 * h)
        accelerations = (q(t + h) - 2 * positions + q(t - h)) / h ** 2
        return positions, velocities, accelerations

    def window(self, now: float) -> Window | None:
        if self._standing(now):
            return None
        t0 = self._grid(now)
        end = min(now + self.horizon, self._end()) if self._walk[-1][2] == 'settle' \
            else now + self.horizon
        count = int(math.floor((end - t0) * self.rate + 1e-9)) + 1
        times = np.arange(count) / self.rate
        final = self._walk[-1][2] == 'settle' and abs(t0 + times[-1] - self._end()) < 1e-9
        positions, velocities, accelerations = self._sample(t0 + times)
        return Window(t0, times, positions, velocities, accelerations, self.joint_names, final,
                      self._version)

    def _phase_at(self, now: float):
        return next((p for p in self._walk if p[0] <= now < p[0] + p[1]), None)

    def status(self, now: float) -> WalkStatus:
        phase = None if self._standing(now) else self._phase_at(now)
        if phase is None:
            return WalkStatus(WalkState.STANDING, self._command, ZERO, '', 'standing', 0,
                              self._clamped)
        name = phase[2]
        state = {'weight_shift': 'starting', 'initiation': 'starting',
                 'termination': 'stopping', 'settle': 'stopping'}.get(name, 'walking')
        steps = sum(1 for p in self._walk if p[0] <= now and p[2] not in (
            'weight_shift', 'settle'))
        gait = name if state == 'walking' else ('start' if name == 'initiation' else '')
        return WalkStatus(WalkState(state), self._command, phase[3], gait, name, steps,
                          self._clamped)

    def _odometry_to(self, now: float) -> None:
        """Integrate the applied command of each phase from the last odometry time to now."""
        step = 1e-3
        t = self._odom_t
        while t < now:
            dt = min(step, now - t)
            phase = self._phase_at(t + 0.5 * dt)
            if phase is not None:
                c = phase[3]
                heading = self._heading + 0.5 * c.wz * dt
                rotation = np.array([[math.cos(heading), -math.sin(heading)],
                                     [math.sin(heading), math.cos(heading)]])
                self._xy = self._xy + rotation @ np.array([c.vx, c.vy]) * dt
                self._heading += c.wz * dt
            t += dt
        self._odom_t = max(self._odom_t, now)

    def odometry(self, now: float) -> Odometry:
        self._odometry_to(now)
        pose = np.eye(4)
        c, s = math.cos(self._heading), math.sin(self._heading)
        pose[:2, :2] = [[c, -s], [s, c]]
        pose[:2, 3], pose[2, 3] = self._xy, 0.2
        phase = self._phase_at(now)
        applied = phase[3] if phase is not None else ZERO
        return Odometry(pose, np.array([applied.vx, applied.vy, 0.0]),
                        np.array([0.0, 0.0, applied.wz]))

    def standing_positions(self) -> np.ndarray:
        return self.q0.copy()


def timed(function, *args):
    """Wall time of one call [s] (for decision benchmarks of the fake)."""
    started = time.perf_counter()
    function(*args)
    return time.perf_counter() - started
