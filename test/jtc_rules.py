"""The checks of ros2_controllers' ``JointTrajectoryController::validate_trajectory_msg``.

Written from the rules of the Jazzy source (read, not copied), as a function of the
controller's parameters; see ``test_jtc_conformance.py`` for the rule list. Not collected by
pytest (no ``test_`` prefix).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from trajectory_msgs.msg import JointTrajectory
import yaml

#: ``std::numeric_limits<float>::epsilon()``, JTC's threshold of a "zero" end velocity.
FLOAT_EPSILON = 1.1920929e-07
_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class ControllerConfig:
    """The JTC parameters that its trajectory validation depends on."""

    joints: tuple[str, ...]
    command_interfaces: tuple[str, ...]
    allow_partial_joints_goal: bool = False
    allow_nonzero_velocity_at_trajectory_end: bool = False
    allow_integration_in_goal_trajectories: bool = False

    @classmethod
    def from_yaml(cls, path: Path, controller: str,
                  command_interfaces: Sequence[str] | None = None) -> ControllerConfig:
        """Read ``controller``'s parameters from a controllers YAML.

        Args:
            path: the YAML file.
            controller: the controller's name in it.
            command_interfaces: replace the file's command interfaces (optional).
        """
        parameters = yaml.safe_load(path.read_text())[controller]['ros__parameters']
        return cls(
            joints=tuple(parameters['joints']),
            command_interfaces=tuple(command_interfaces or parameters['command_interfaces']),
            allow_partial_joints_goal=bool(parameters.get('allow_partial_joints_goal', False)),
            allow_nonzero_velocity_at_trajectory_end=bool(
                parameters.get('allow_nonzero_velocity_at_trajectory_end', False)),
            allow_integration_in_goal_trajectories=bool(
                parameters.get('allow_integration_in_goal_trajectories', False)))


def _stamp_ns(stamp: Any) -> int:
    return stamp.sec * _NS_PER_S + stamp.nanosec


def _field_size(count: int, values: Sequence[float], name: str, index: int,
                allow_empty: bool) -> str | None:
    if allow_empty and len(values) == 0:
        return None
    if len(values) != count:
        return (f'Mismatch between joint_names size ({count}) and {name} ({len(values)}) at '
                f'point #{index}.')
    return None


def rejection(trajectory: JointTrajectory, config: ControllerConfig, now_ns: int) -> str | None:
    """Return why the controller rejects ``trajectory`` at time ``now_ns``, None if it accepts.

    Args:
        trajectory: the message as received.
        config: the controller's parameters.
        now_ns: the controller's clock when the message arrives [ns since the epoch].
    """
    names = list(trajectory.joint_names)
    points = trajectory.points
    if not config.allow_partial_joints_goal and len(names) != len(config.joints):
        return "Joints on incoming trajectory don't match the controller joints."
    if not names:
        return 'Empty joint names on incoming trajectory.'
    if not points:
        return 'Empty trajectory received.'
    for name in names:
        if name not in config.joints:
            return f"Incoming joint {name} doesn't match the controller's joints."
    if not config.allow_nonzero_velocity_at_trajectory_end:
        for name, velocity in zip(names, points[-1].velocities):
            if abs(velocity) > FLOAT_EPSILON:
                return f'Velocity of last trajectory point of joint {name} is not zero: ' \
                       f'{velocity:.15f}'
    start = _stamp_ns(trajectory.header.stamp)
    if start != 0 and start + _stamp_ns(points[-1].time_from_start) < now_ns:
        return (f'Received trajectory with non-zero start time ({start / _NS_PER_S:f}) that '
                f'ends in the past')
    previous = 0
    effort_interface = 'effort' in config.command_interfaces
    for i, point in enumerate(points):
        at = _stamp_ns(point.time_from_start)
        if i > 0 and at <= previous:
            return f'Time between points {i - 1} and {i} is not strictly increasing'
        previous = at
        if config.allow_integration_in_goal_trajectories:
            if not (point.positions or point.velocities or point.accelerations):
                return 'The given trajectory has no position, velocity, or acceleration points.'
            checks = [(point.positions, 'positions'), (point.velocities, 'velocities'),
                      (point.accelerations, 'accelerations')]
            for values, name in checks:
                reason = _field_size(len(names), values, name, i, True)
                if reason:
                    return reason
        else:
            for values, name, allow_empty in ((point.positions, 'positions', False),
                                              (point.velocities, 'velocities', True),
                                              (point.accelerations, 'accelerations', True)):
                reason = _field_size(len(names), values, name, i, allow_empty)
                if reason:
                    return reason
        if effort_interface:
            reason = _field_size(len(names), point.effort, 'effort', i, True)
            if reason:
                return reason
        elif len(point.effort) > 0:
            return ("Trajectories with effort fields are only supported for controllers "
                    "using the 'effort' command interface.")
    return None
