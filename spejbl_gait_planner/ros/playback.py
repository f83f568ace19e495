"""Playback schedule of a walk: which samples are due when, repeated when looping.

ROS-free: the node asks :meth:`WalkPlayer.due` at each timer tick and publishes the samples
returned. A looping player continues the walk with the same chaining code
(:func:`~spejbl_gait_planner.walk.chain.walk_samples`, from the next half step and the next stance
sole on), so the robot keeps walking forward instead of jumping back.
"""

from __future__ import annotations

from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.walk.chain import Walk, walk_samples

_NS_PER_S = 1_000_000_000


class WalkPlayer:
    """The samples of a walk of ``half_steps`` half steps at ``rate``, from ``start_ns`` on.

    Args:
        solution: the planned half step.
        half_steps: half steps of one repetition, >= 1.
        rate: sampling rate [Hz].
        start_ns: time of the first sample [ns since the epoch].
    """

    def __init__(self, solution: GaitSolution, half_steps: int, rate: float,
                 start_ns: int) -> None:
        self._solution = solution
        self._half_steps = half_steps
        self._rate = rate
        self.repetitions = 1
        self._start(walk_samples(solution, half_steps, rate), start_ns, 0)

    def _start(self, walk: Walk, start_ns: int, first: int) -> None:
        self.walk = walk
        self._stamps = [start_ns + int(round(t * _NS_PER_S)) for t in walk.times]
        self._next = first

    @property
    def finished(self) -> bool:
        """Return True when every sample of the current repetition has been returned."""
        return self._next >= len(self._stamps)

    def due(self, now_ns: int, loop: bool) -> list[tuple[int, Walk, int]]:
        """Return the samples due by ``now_ns`` as (stamp [ns], walk, sample index).

        With ``loop`` a finished repetition is followed by the next one: it starts at the
        last one's end (its first sample, the same instant as that end, is skipped).
        """
        out: list[tuple[int, Walk, int]] = []
        while True:
            while not self.finished and self._stamps[self._next] <= now_ns:
                out.append((self._stamps[self._next], self.walk, self._next))
                self._next += 1
            if not self.finished or not loop:
                return out
            walk = self.walk
            self._start(walk_samples(self._solution, self._half_steps, self._rate,
                                     first_half_step=int(walk.half_step_index[-1]) + 1,
                                     start_sole=walk.end_sole), self._stamps[-1], 1)
            self.repetitions += 1
