"""Chain walk phases (single support, double support, standing still) into one walk table.

Every phase is given as planned, in the right-stance convention of the core: its frame is the
right sole frame ``r_sole`` (REP 103, ground z = 0), a single-support phase has the right foot
in stance, a double-support phase has the left sole fixed where it lies in r_sole. The chain
places each phase in the odom frame (the first right sole of the walk):

- the running *reference sole* S (4x4 in odom; the identity at the start) and a mirror flag
  (False at the start). A phase is drawn in the reference sole's frame; when the flag is set
  it is the mirror image of the planned phase (joint values E q, E dq, E ddq, E tau with E
  the leg exchange, pelvis ``mirror_transform(P)``, the feet's wrenches exchanged and
  mirrored), exactly as :mod:`~spejbl_gait_planner.walk.chain` mirrors left-stance half steps;
- after a single-support phase that ends with the swing sole at T (its pose in the stance
  sole frame, from forward kinematics of the last sample), the *next single-support* phase
  has the other foot in stance: S becomes S @ T (S @ mirror(T) when mirrored) and the flag
  flips. A double-support phase keeps the frame of the last single-support phase before it
  (the settle after a landing: both soles where they are), or of the first one after it
  (the weight shift before the first half step).

Rows are sampled at ``rate`` (1 kHz) within each phase, both ends included. Phases join end
to start as in :func:`~spejbl_gait_planner.walk.standing_walks.join_tables`: an equal state
is kept once, a velocity change (an impact) gives two rows with the same t, pre- then
post-impact. Units: SI (s, m, rad, N, N m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from spejbl_gait_planner.gait.double_support_phase import DoubleSupportSamples
from spejbl_gait_planner.robot.double_support import ContactRule, double_support_dynamics
from spejbl_gait_planner.robot.dynamics import inverse_dynamics_batch
from spejbl_gait_planner.robot.frames import mirror_transform
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.chain import sample_times
from spejbl_gait_planner.walk.standing_walks import join_tables, JOIN_TOLERANCE
from spejbl_gait_planner.walk.walk_csv import pose_quaternion, WALK_RATE, WalkTable

#: Sign pattern that mirrors a sole wrench (force, moment) about the sagittal plane.
_WRENCH_MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


@dataclass(frozen=True)
class SingleSupportPhase:
    """A single-support phase: a right-stance half step (``sample(times) -> q, dq, ddq``).

    Attributes:
        name: the phase name in the walk file (e.g. ``cyclic``, ``initiation``).
        half_step: anything with ``duration`` [s] and ``sample(times)`` (e.g. a HalfStep).
    """

    name: str
    half_step: object


@dataclass(frozen=True)
class StillPhase:
    """Both soles on the ground, the joints held still at ``q`` for ``duration`` [s].

    The torques and both wrenches are the contact rule's split at rest.
    """

    name: str
    q: np.ndarray
    duration: float


Phase = Union[SingleSupportPhase, DoubleSupportSamples, StillPhase]


@dataclass(frozen=True)
class PhaseSpan:
    """Where a phase lies in the chained walk.

    Attributes:
        name: phase name; stance: ``r``, ``l`` or ``both``.
        start_time, duration: [s] in walk time.
        mirrored: drawn as the mirror image of the planned phase.
        first_row, last_row: its first and last rows in the table (inclusive).
    """

    name: str
    stance: str
    start_time: float
    duration: float
    mirrored: bool
    first_row: int
    last_row: int


@dataclass(frozen=True)
class ChainedWalk:
    """A chained walk: the walk-file table and what the file does not hold.

    Attributes:
        table: the rows (walk-file format).
        ddq: (N, 12) joint accelerations [rad/s^2].
        right_wrench, left_wrench: (N, 6) ground on each foot at its sole origin, in its
            sole axes (force [N] then moment [N m]); zero for a foot in the air.
        spans: one per phase, in order.
        end_sole: pose (4, 4) in odom of the reference sole after the last phase.
    """

    table: WalkTable
    ddq: np.ndarray
    right_wrench: np.ndarray
    left_wrench: np.ndarray
    spans: tuple[PhaseSpan, ...]
    end_sole: np.ndarray


@dataclass
class _Sampled:
    """One phase sampled in its planned (right-stance) convention."""

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    pelvis: np.ndarray  # (N, 4, 4) in the phase frame
    right: np.ndarray  # (N, 6)
    left: np.ndarray  # (N, 6)
    stance: str  # planned: "r" or "both"


def _pelvis(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    data = robot.new_data()
    return np.array([frame_placements(robot, row, ["pelvis"], data)["pelvis"] for row in q])


def _sample(robot: RobotModel, phase: Phase, rule: ContactRule, rate: float) -> _Sampled:
    if isinstance(phase, SingleSupportPhase):
        times = sample_times(float(phase.half_step.duration), rate)
        q, dq, ddq = (np.asarray(v, dtype=float) for v in phase.half_step.sample(times))
        tau, wrench = inverse_dynamics_batch(robot, q, dq, ddq)
        return _Sampled(times, q, dq, ddq, tau, _pelvis(robot, q), wrench,
                        np.zeros_like(wrench), "r")
    if isinstance(phase, StillPhase):
        q = np.asarray(phase.q, dtype=float)
        zero = np.zeros(12)
        held = double_support_dynamics(robot, q, zero, zero, rule, strict=True)
        times = sample_times(float(phase.duration), rate)
        count = times.size
        return _Sampled(times, np.tile(q, (count, 1)), np.zeros((count, 12)),
                        np.zeros((count, 12)), np.tile(held.torque[0], (count, 1)),
                        np.tile(_pelvis(robot, q[None])[0], (count, 1, 1)),
                        np.tile(held.right_wrench[0], (count, 1)),
                        np.tile(held.left_wrench[0], (count, 1)), "both")
    if isinstance(phase, DoubleSupportSamples):
        dynamics = phase.dynamics
        return _Sampled(np.asarray(phase.times, dtype=float), phase.q, phase.dq, phase.ddq,
                        dynamics.torque, phase.pelvis, dynamics.right_wrench,
                        dynamics.left_wrench, "both")
    raise TypeError(f"not a walk phase: {type(phase).__name__} ({phase!r:.80})")


def _name(phase: Phase) -> str:
    return phase.phase.name if isinstance(phase, DoubleSupportSamples) else phase.name


@dataclass(frozen=True)
class Placement:
    """Where one phase is drawn in odom.

    Attributes:
        sole: (4, 4) pose in odom of the reference sole the phase is drawn in.
        mirrored: drawn as the mirror image of the planned phase.
        start_time, duration: [s] in walk time.
    """

    sole: np.ndarray
    mirrored: bool
    start_time: float
    duration: float


class PhaseChain:
    """Chain walk phases one at a time (module docstring), keeping (sole, mirrored, pending).

    :meth:`place` only places a phase (cheap: no sampling but the swing sole's landing pose);
    :meth:`append` places and samples it into rows; :meth:`walk` joins the rows appended.

    Args:
        robot: the biped; rule: the contact rule of the still phases' load split.
        rate: sampling rate of the rows [Hz] (double-support samples keep their own grid).
    """

    def __init__(self, robot: RobotModel, rule: ContactRule, rate: float = WALK_RATE) -> None:
        self.robot, self.rule, self.rate = robot, rule, rate
        self.sole, self.mirrored = np.eye(4), False
        self.pending: tuple[np.ndarray, bool] | None = None
        self.time = 0.0
        self._tables: list[WalkTable] = []
        self._extras: list[tuple] = []
        self._spans: list[PhaseSpan] = []
        self._row = 0

    def _enter(self, phase: Phase) -> None:
        if isinstance(phase, SingleSupportPhase) and self.pending is not None:
            self.sole, self.mirrored = self.pending

    def _leave(self, phase: Phase, swing: np.ndarray | None) -> None:
        if isinstance(phase, SingleSupportPhase):
            if swing is None:
                q_end = np.asarray(phase.half_step.sample(
                    np.array([float(phase.half_step.duration)]))[0], dtype=float)[-1]
                swing = frame_placements(self.robot, q_end, ["l_sole"])["l_sole"]
            self.pending = (self.sole @ (mirror_transform(swing) if self.mirrored else swing),
                            not self.mirrored)

    def place(self, phase: Phase, duration: float, swing: np.ndarray | None = None
              ) -> Placement:
        """Place a phase after the phases before it, without sampling.

        Args:
            phase: the phase.
            duration: its duration [s].
            swing: the swing sole's pose (4, 4) in the stance sole frame at the end of a
                single-support phase, if known (else from forward kinematics of its end).
        """
        self._enter(phase)
        placement = Placement(self.sole, self.mirrored, self.time, float(duration))
        self._leave(phase, swing)
        self.time += float(duration)
        return placement

    def stand(self) -> None:
        """Start a new walk where the robot stands: the next half step keeps the frame."""
        self.pending = None

    def append(self, phase: Phase) -> PhaseSpan:
        """Place and sample ``phase`` into rows; return its span.

        Raises:
            DoubleSupportError: no admissible load split of a still phase.
        """
        robot = self.robot
        sampled = _sample(robot, phase, self.rule, self.rate)
        single = isinstance(phase, SingleSupportPhase)
        self._enter(phase)
        sole, mirrored = self.sole, self.mirrored
        pelvis = (np.array([mirror_transform(p) for p in sampled.pelvis]) if mirrored
                  else sampled.pelvis)
        pelvis = sole @ pelvis
        exchange = robot.exchange
        q, dq, ddq, tau = ((v @ exchange.T) if mirrored else v
                           for v in (sampled.q, sampled.dq, sampled.ddq, sampled.tau))
        right, left = ((sampled.left * _WRENCH_MIRROR, sampled.right * _WRENCH_MIRROR)
                       if mirrored else (sampled.right, sampled.left))
        stance = sampled.stance if sampled.stance == "both" else ("l" if mirrored else "r")
        count = sampled.times.size
        start = self.time
        self._tables.append(WalkTable(
            t=start + sampled.times, phase=(_name(phase),) * count, stance=(stance,) * count,
            pelvis_position=pelvis[:, :3, 3].copy(),
            pelvis_orientation=np.array([pose_quaternion(p[:3, :3]) for p in pelvis]),
            q=q, dq=dq, tau=tau))
        extras = self._extras
        skip = bool(extras) and float(np.abs(dq[0] - extras[-1][0][-1]).max()) <= JOIN_TOLERANCE
        extras.append((dq, ddq, right, left, skip))
        first = self._row - 1 if skip else self._row
        self._row = first + count
        span = PhaseSpan(_name(phase), stance, start, float(sampled.times[-1]), mirrored,
                         first, self._row - 1)
        self._spans.append(span)
        self.time = start + float(sampled.times[-1])
        self._leave(phase, frame_placements(robot, sampled.q[-1], ["l_sole"])["l_sole"]
                    if single else None)
        return span

    def walk(self) -> ChainedWalk:
        """Return the walk of the phases appended so far.

        Raises:
            WalkFileError: a phase does not start where the previous one ends (names both).
        """
        if not self._tables:
            raise ValueError("a walk needs at least one phase")
        table = join_tables(self._tables)
        extras = self._extras

        def joined(index: int) -> np.ndarray:
            return np.concatenate([part[index][1:] if part[4] else part[index]
                                   for part in extras])

        ddq, right, left = joined(1), joined(2), joined(3)
        if len(table) != ddq.shape[0]:  # the join dropped other rows than this chain
            raise AssertionError(f"{len(table)} rows but {ddq.shape[0]} accelerations")
        end = self.pending[0] if self.pending is not None else self.sole
        return ChainedWalk(table=table, ddq=ddq, right_wrench=right, left_wrench=left,
                           spans=tuple(self._spans), end_sole=end)


def chain_phases(robot: RobotModel, phases: Sequence[Phase], rule: ContactRule,
                 rate: float = WALK_RATE) -> ChainedWalk:
    """Chain ``phases`` into one walk in odom (module docstring; :class:`PhaseChain`).

    Args:
        robot: the biped.
        phases: single-support, sampled double-support and still phases, in walk order.
        rule: the contact rule of the still phases' load split.
        rate: sampling rate of the rows [Hz] (double-support samples keep their own grid).

    Raises:
        WalkFileError: a phase does not start where the previous one ends (names both).
        DoubleSupportError: no admissible load split of a still phase.
    """
    if not phases:
        raise ValueError("a walk needs at least one phase")
    chain = PhaseChain(robot, rule, rate)
    for phase in phases:
        chain.append(phase)
    return chain.walk()


__all__ = ["ChainedWalk", "Phase", "PhaseChain", "PhaseSpan", "Placement",
           "SingleSupportPhase", "StillPhase", "chain_phases"]
