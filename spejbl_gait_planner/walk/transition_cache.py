"""The initiation and termination of the current cyclic gait, planned once (ROS-free).

The node solves the cyclic half step of every request anew (a fraction of a second; the
solve is deterministic, so the same request gives the same gait, bit for bit), but the
transitions around it cost several times more
(:func:`~spejbl_gait_planner.walk.transitions.plan_initiation` and
:func:`~spejbl_gait_planner.walk.transitions.plan_termination`). :class:`TransitionCache`
keeps those of one cyclic gait, keyed by the robot, the options and the gait itself (its
parameter vector, Ts and friction coefficient), so that a second walk request with the same
gait costs only the cyclic solve and the walk building. A transition that cannot be planned
is kept too: the same error is raised again without planning.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
from typing import Any, Callable, Hashable

from spejbl_gait_planner.errors import Cancelled, GaitPlannerError
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.walk.transitions import plan_initiation, plan_termination

TransitionPlanner = Callable[[RobotModel, GaitOptions, GaitSolution], Any]
"""``planner(robot, options, cyclic) -> plan`` (like ``plan_initiation``)."""


@dataclass(frozen=True)
class Transitions:
    """The transitions of one cyclic gait.

    Attributes:
        initiation, termination: the plans (``half_step``, ``double_support``, ``report``,
            ``cost``), as :func:`~spejbl_gait_planner.walk.plan_walk.assemble_walk` takes them.
        reused: they come from the cache (planned for an earlier request).
    """

    initiation: Any
    termination: Any
    reused: bool


def gait_key(options: GaitOptions, cyclic: GaitSolution) -> Hashable:
    """Return what identifies a cyclic gait: the options, its variables, Ts and friction."""
    return (options, cyclic.x.tobytes(), float(cyclic.half_step.duration),
            float(cyclic.friction))


class TransitionCache:
    """The transitions of the last cyclic gait asked for (module docstring); thread-safe.

    Args:
        initiation, termination: the planners (default: the transitions module's).

    Attributes:
        planned: how many times the transitions were planned (not taken from the cache).
    """

    def __init__(self, initiation: TransitionPlanner = plan_initiation,
                 termination: TransitionPlanner = plan_termination) -> None:
        self._planners = (initiation, termination)
        self._lock = threading.Lock()
        self._robot: RobotModel | None = None
        self._key: Hashable = None
        self._result: tuple[Any, Any] | GaitPlannerError | None = None
        self.planned = 0

    def transitions(self, robot: RobotModel, options: GaitOptions, cyclic: GaitSolution,
                    cancel: threading.Event | None = None) -> Transitions:
        """Return the initiation and termination of ``cyclic``, planned or from the cache.

        Args:
            robot: the biped; options: the options the cycle was planned with.
            cyclic: the verified cyclic gait.
            cancel: checked before each transition is planned.

        Raises:
            Cancelled: ``cancel`` was set (nothing is cached).
            GaitPlannerError: a transition cannot be planned (the planner's error, also
                when it comes from the cache).
        """
        key = gait_key(options, cyclic)
        with self._lock:
            if self._robot is robot and self._key == key and self._result is not None:
                if isinstance(self._result, GaitPlannerError):
                    raise self._result
                return Transitions(*self._result, reused=True)
            plans = []
            try:
                for planner in self._planners:
                    if cancel is not None and cancel.is_set():
                        raise Cancelled('transition planning cancelled')
                    plans.append(planner(robot, options, cyclic))
            except GaitPlannerError as error:
                self._store(robot, key, error)
                raise
            self._store(robot, key, (plans[0], plans[1]))
            return Transitions(plans[0], plans[1], reused=False)

    def _store(self, robot: RobotModel, key: Hashable, result: Any) -> None:
        self._robot, self._key, self._result = robot, key, result
        self.planned += 1


__all__ = ['TransitionCache', 'TransitionPlanner', 'Transitions', 'gait_key']
