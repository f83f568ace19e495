"""A walk: the planned half step chained with itself by the leg exchange E (ROS-free).

The core plans one half step with the right foot in stance; its world frame is the stance
sole frame ``r_sole``. Half step k of a walk (k = 0, 1, ...) has the right foot in stance
when k is even and the left foot when k is odd. A left-stance half step is the mirror image
of the planned one: the physical joint values are ``E q(t)``, ``E dq(t)``, ``E ddq(t)`` and
torques ``E tau(t)`` (E the leg exchange, eq. 14). The stance sole of half step k + 1 is
placed by composing the step transform: ``S_(k+1) = S_k @ T_k`` with ``T_k`` the pose of the
new stance sole in the old one at the impact (the planned ``step`` for even k, its sagittal
mirror for odd k) and ``S_0`` the start pose (the identity: the odom frame is the initial
right sole frame). The pelvis pose in odom is ``S_k @ P_k(t)`` with ``P_k`` the pelvis pose
in the stance sole frame from forward kinematics (mirrored for odd k).

Every half step is sampled at the same local times (:func:`sample_times` of Ts, both ends
included), so an impact instant k Ts appears exactly once, as the last sample of half step
k - 1: the pre-impact state. The post-impact velocities of half step k start right after.
The trajectory for controllers, the playback and the recorded joint states all come from
:func:`walk_samples`; the physics simulation samples the same chaining at its own clock with
:func:`walk_at_times`, where a boundary k Ts belongs to the start of half step k (after the
impact).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator
from spejbl_gait_planner.robot.frames import mirror_transform
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import GaitSolution

#: Largest accepted sampling rate of walks [Hz].
MAX_SAMPLE_RATE = 10000.0
#: Largest number of half steps of one walk.
MAX_HALF_STEPS = 10000
#: A sample closer than this to the end of a half step is replaced by the end itself [s]
#: (keeps the times strictly increasing after rounding to nanoseconds).
END_MERGE_TOLERANCE = 1e-6


def check_rate(name: str, rate: float) -> float:
    """Return ``rate`` [Hz] as a float, or raise ValueError naming it and its range."""
    rate = float(rate)
    if not math.isfinite(rate) or not 0.0 < rate <= MAX_SAMPLE_RATE:
        raise ValueError(f'{name} must be in (0, {MAX_SAMPLE_RATE:g}] Hz, got {rate!r}')
    return rate


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Return the times 0, 1/rate, 2/rate, ... and the end ``duration`` [s], increasing.

    Args:
        duration: length of the interval [s], > 0.
        rate: sampling rate [Hz].
    """
    rate = check_rate('sample rate', rate)
    count = int(math.floor(duration * rate + 1e-9))
    times = np.arange(count + 1, dtype=float) / rate
    if duration - times[-1] < END_MERGE_TOLERANCE and count > 0:
        times[-1] = duration
    else:
        times = np.append(times, duration)
    return times


def sample_half_step(solution: GaitSolution, times: np.ndarray) -> GridEvaluation:
    """Sample the solution's half step at ``times`` in [0, Ts] (splines and RNEA).

    The evaluator has its own Pinocchio data, so it never disturbs a solve running in
    another thread.
    """
    times = np.asarray(times, dtype=float)
    half_step = solution.half_step
    if times.ndim != 1 or times.size == 0 or times.min() < 0.0 or (
            times.max() > half_step.duration + 1e-12):
        raise ValueError(f'times must be a non-empty (N,) array in [0, {half_step.duration}]'
                         f' s, got {times.shape=}')
    return GridEvaluator(solution.robot, half_step.duration, times).evaluate(half_step)


@dataclass(frozen=True)
class Walk:
    """Consecutive half steps sampled in time (see the module docstring).

    Attributes:
        times: (N,) time since the start of the walk [s], strictly increasing, from 0 to
            ``half_steps * step_duration``; every impact instant k Ts is one sample.
        half_step_index: (N,) index k of the half step of each sample (counted from the
            first half step of the whole walk, so odd k is left stance); an impact instant
            belongs to the half step it ends.
        position, velocity, acceleration, effort: (N, 12) physical joint values [rad],
            [rad/s], [rad/s^2], [N m] in URDF joint order.
        pelvis: (N, 4, 4) pose of the pelvis frame in the odom frame [m].
        stance_sole: (N, 4, 4) pose of the stance sole in the odom frame [m].
        end_sole: (4, 4) pose in odom of the stance sole of the half step after the last.
        half_step: the planned half step sampled at the local times (right stance, its own
            sole frame), from which every half step of the walk is made.
        step_duration: Ts [s].
    """

    times: np.ndarray
    half_step_index: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray
    pelvis: np.ndarray
    stance_sole: np.ndarray
    end_sole: np.ndarray
    half_step: GridEvaluation
    step_duration: float

    @property
    def half_steps(self) -> int:
        """Return the number of half steps of the walk."""
        return int(self.half_step_index[-1] - self.half_step_index[0] + 1)

    @property
    def duration(self) -> float:
        """Return the duration of the walk [s]."""
        return float(self.times[-1])


def check_half_steps(half_steps: int) -> int:
    """Return ``half_steps`` as an int, or raise ValueError naming it and its range."""
    if isinstance(half_steps, bool) or not isinstance(half_steps, (int, np.integer)) or not (
            1 <= half_steps <= MAX_HALF_STEPS):
        raise ValueError(f'half_steps must be an int in [1, {MAX_HALF_STEPS}], '
                         f'got {half_steps!r}')
    return int(half_steps)


def walk_samples(solution: GaitSolution, half_steps: int, rate: float,
                 first_half_step: int = 0, start_sole: np.ndarray | None = None) -> Walk:
    """Sample ``half_steps`` consecutive half steps, each at ``rate`` (module docstring).

    Args:
        solution: the solved (right-stance) half step.
        half_steps: number of half steps, >= 1.
        rate: sampling rate within each half step [Hz].
        first_half_step: index of the first half step (its parity sets the stance leg);
            a walk continued after another one passes the other's next index.
        start_sole: pose in odom of the first stance sole (default: the identity).
    """
    half_steps = check_half_steps(half_steps)
    rate = check_rate('walk rate', rate)
    if isinstance(first_half_step, bool) or not isinstance(first_half_step, (int, np.integer)) \
            or first_half_step < 0:
        raise ValueError(f'first_half_step must be an int >= 0, got {first_half_step!r}')
    duration = solution.half_step.duration
    local = sample_times(duration, rate)
    half_step = sample_half_step(solution, local)
    robot = solution.robot
    exchange = robot.exchange
    data = robot.new_data()
    pelvis_right = np.array([frame_placements(robot, q, ['pelvis'], data=data)['pelvis']
                             for q in half_step.q])
    pelvis_left = np.array([mirror_transform(pose) for pose in pelvis_right])
    sides = {0: (half_step.q, half_step.dq, half_step.ddq, half_step.torque, pelvis_right),
             1: tuple(values @ exchange.T for values in (half_step.q, half_step.dq,
                                                         half_step.ddq, half_step.torque))
             + (pelvis_left,)}

    sole = np.eye(4) if start_sole is None else np.asarray(start_sole, dtype=float)
    if sole.shape != (4, 4):
        raise ValueError(f'start_sole must be a 4x4 transform, got {sole.shape=}')
    step = solution.half_step.step
    parts: dict[str, list[np.ndarray]] = {name: [] for name in (
        'times', 'index', 'position', 'velocity', 'acceleration', 'effort', 'pelvis',
        'stance')}
    for k in range(half_steps):
        index = first_half_step + k
        keep = slice(0, None) if k == 0 else slice(1, None)  # the impact instant once
        position, velocity, acceleration, effort, in_sole = sides[index % 2]
        count = local[keep].size
        parts['times'].append(k * duration + local[keep])
        parts['index'].append(np.full(count, index))
        parts['position'].append(position[keep])
        parts['velocity'].append(velocity[keep])
        parts['acceleration'].append(acceleration[keep])
        parts['effort'].append(effort[keep])
        parts['pelvis'].append(sole @ in_sole[keep])
        parts['stance'].append(np.broadcast_to(sole, (count, 4, 4)))
        sole = sole @ (step if index % 2 == 0 else mirror_transform(step))
    joined = {name: np.concatenate(values) for name, values in parts.items()}
    return Walk(times=joined['times'], half_step_index=joined['index'],
                position=joined['position'], velocity=joined['velocity'],
                acceleration=joined['acceleration'], effort=joined['effort'],
                pelvis=joined['pelvis'], stance_sole=joined['stance'], end_sole=sole,
                half_step=half_step, step_duration=float(duration))


def next_walk(solution: GaitSolution, walk: Walk, rate: float) -> Walk:
    """Return the walk that continues ``walk``: as many half steps, from the next one on.

    It starts at the next half step's index and stance sole (``walk.end_sole``), at
    ``rate`` [Hz]; its first sample is the same instant as ``walk``'s last one.
    """
    return walk_samples(solution, walk.half_steps, rate,
                        first_half_step=int(walk.half_step_index[-1]) + 1,
                        start_sole=walk.end_sole)


@dataclass(frozen=True)
class WalkSamples:
    """The planned walk sampled at given times.

    Attributes:
        times: (N,) [s] from the start of the walk.
        half_step_index: (N,) index k of the half step each sample belongs to.
        local_times: (N,) time since the start of that half step [s].
        position, velocity, effort: (N, 12) physical joint values [rad], [rad/s] and planned
            torques [N m] in q1..q12 order (mirrored by E in left-stance half steps).
        pelvis: (N, 4, 4) pelvis poses in the walk frame.
        stance_sole: (N, 4, 4) pose of the stance sole in the walk frame.
        normal_force: (N,) planned ground normal force on the stance sole [N] (the swing
            sole carries none; the impact is an impulse at k Ts, not a force).
    """

    times: np.ndarray
    half_step_index: np.ndarray
    local_times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    pelvis: np.ndarray
    stance_sole: np.ndarray
    normal_force: np.ndarray


def stance_sole_poses(step: np.ndarray, steps: int) -> np.ndarray:
    """Poses S_0 .. S_steps (steps + 1, 4, 4) of the stance soles in the walk frame.

    Args:
        step: pose (4x4) of the new stance (left) sole in r_sole at the planned impact.
        steps: number of half steps.
    """
    soles = [np.eye(4)]
    for k in range(check_half_steps(steps)):
        soles.append(soles[-1] @ (step if k % 2 == 0 else mirror_transform(step)))
    return np.array(soles)


def walk_at_times(robot: RobotModel, half_step: HalfStep, steps: int,
                  times: np.ndarray) -> WalkSamples:
    """Sample ``steps`` chained half steps at arbitrary ``times`` (e.g. a simulator's clock).

    Args:
        robot: the biped.
        half_step: the planned (right-stance) half step.
        steps: number of half steps, >= 1.
        times: sample times (N,) in [0, steps * Ts] [s]; a time on a boundary k Ts belongs
            to the start of half step k (after the impact), except t = steps * Ts.

    Raises:
        ValueError: bad ``steps`` or times outside the walk.
    """
    steps = check_half_steps(steps)
    times = np.asarray(times, dtype=float)
    duration = half_step.duration
    if times.size and (times.min() < 0.0 or times.max() > steps * duration * (1 + 1e-12)):
        raise ValueError(f"times must lie in [0, {steps * duration:g}] s, got "
                         f"[{times.min():g}, {times.max():g}]")
    index = np.minimum(np.floor(times / duration + 1e-12).astype(int), steps - 1)
    local = np.clip(times - index * duration, 0.0, duration)
    unique, inverse = np.unique(np.round(local, 12), return_inverse=True)
    evaluation = GridEvaluator(robot, duration, unique).evaluate(half_step)
    exchange = robot.exchange
    mirrored = (index % 2 == 1)[:, None]

    def physical(values: np.ndarray) -> np.ndarray:
        values = values[inverse]
        return np.where(mirrored, values @ exchange.T, values)

    data = robot.new_data()
    pelvis_in_stance = np.array([frame_placements(robot, q, ["pelvis"], data=data)["pelvis"]
                                 for q in evaluation.q])[inverse]
    mirrored_pelvis = np.array([mirror_transform(pose) for pose in pelvis_in_stance])
    pelvis_in_stance = np.where(mirrored[:, :, None], mirrored_pelvis, pelvis_in_stance)
    stance = stance_sole_poses(half_step.step, steps)[index]
    return WalkSamples(times=times, half_step_index=index, local_times=local,
                       position=physical(evaluation.q), velocity=physical(evaluation.dq),
                       effort=physical(evaluation.torque),
                       pelvis=stance @ pelvis_in_stance, stance_sole=stance,
                       normal_force=evaluation.wrench[inverse, 2])


__all__ = ['END_MERGE_TOLERANCE', 'MAX_HALF_STEPS', 'MAX_SAMPLE_RATE', 'Walk',
           'WalkSamples', 'check_half_steps', 'check_rate', 'next_walk', 'sample_half_step',
           'sample_times', 'stance_sole_poses', 'walk_at_times', 'walk_samples']
