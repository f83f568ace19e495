"""Building blocks of the ROS-layer tests: quick solutions, a bag reader, message comparison."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, get_types_from_msg, Stores
from spejbl_gait_msgs.msg import GaitRequest
from spejbl_gait_msgs.srv import PlanGait
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.solve.solver import GaitSolution
from spejbl_gait_planner.solve.verification import verify

REPO = Path(__file__).resolve().parent.parent
MSG_DEFS = REPO / 'msg_defs'


def worker_slot() -> tuple[int, int]:
    """Return (index, count) of this pytest-xdist worker; (0, 1) without xdist.

    Tests that draw DDS domain ids take those of their worker's residue class modulo the
    count, so that two workers never start nodes on one domain.
    """
    count = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or 1)
    return int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:] or 0) % count, count


#: A coarse, short solve (a few seconds; it ends without a verified feasible gait, but with a
#: solution). The gradient mode is explicit so that the test does not depend on the default.
FAST_GAIT_YAML = """\
grid_intervals: 12
solver:
  max_iterations: 40
  gradient: finite-difference
"""


def guess_solution(robot: RobotModel, options: GaitOptions | None = None) -> GaitSolution:
    """Make a GaitSolution of the deterministic initial walk, verified, without solving.

    It is a complete half step (splines, impact, dense evaluation) in a few milliseconds; it
    is not feasible, which does not matter for conversion and recording tests.
    """
    options = options if options is not None else load_gait_options()
    parameters = initial_parameters(robot, options)
    half_step = build_half_step(robot, parameters, options.step_duration)
    friction = robot.config.friction_coefficient
    report = verify(robot, half_step, options, friction)
    return GaitSolution(robot=robot, options=options, friction=friction,
                        x=parameters.to_vector(), half_step=half_step, report=report,
                        iterations=0, solve_time=0.0, converged=False,
                        solver_message='initial guess, not solved')


def typestore() -> Any:
    """Build a rosbags Jazzy typestore with spejbl_gait_msgs parsed from msg_defs/msg."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in sorted((MSG_DEFS / 'msg').glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'spejbl_gait_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def plan_gait_request(**fields: Any) -> PlanGait.Request:
    """Return a PlanGait request whose GaitRequest holds ``fields``."""
    return PlanGait.Request(request=GaitRequest(**fields))


def read_bag(bag_dir: Path, store: Any = None) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a bag, deserialised by rosbags: topic -> [(log time [ns], message)].

    With ``store`` the messages are decoded by that typestore (independent of the bag);
    without, by ``AnyReader`` from the types the bag itself carries (no registration by hand).
    """
    messages: dict[str, list[tuple[int, Any]]] = {}
    with (AnyReader([Path(bag_dir)]) if store is None else Reader(bag_dir)) as reader:
        decode = reader.deserialize if store is None else store.deserialize_cdr
        for connection in reader.connections:
            messages.setdefault(connection.topic, [])
        for connection, stamp, raw in reader.messages():
            messages[connection.topic].append((stamp, decode(raw, connection.msgtype)))
    return messages


def bag_connections(bag_dir: Path) -> dict[str, Any]:
    """Return the rosbags connections of a bag by topic (type, message count, QoS)."""
    with Reader(bag_dir) as reader:
        return {c.topic: c for c in reader.connections}


def assert_same(written: Any, read: Any, where: str = 'msg') -> None:
    """Assert that an rclpy message (or a dict) equals a message read back, field by field.

    Floats compare exactly (NaN equals NaN): a bag must hold the very values published.
    """
    if isinstance(written, dict):
        items = written.items()
    elif hasattr(written, 'get_fields_and_field_types'):
        items = ((name, getattr(written, name)) for name in written.get_fields_and_field_types())
    else:
        raise TypeError(f'{where}: cannot compare {written!r}')
    for name, value in items:
        other = read[name] if isinstance(read, dict) else getattr(read, name)
        path = f'{where}.{name}'
        if isinstance(value, dict) or hasattr(value, 'get_fields_and_field_types'):
            assert_same(value, other, path)
        elif (isinstance(value, (list, tuple)) and value
              and (isinstance(value[0], dict) or hasattr(value[0], 'get_fields_and_field_types'))):
            assert len(value) == len(other), path
            for index, (a, b) in enumerate(zip(value, other)):
                assert_same(a, b, f'{path}[{index}]')
        elif isinstance(value, float):
            assert (value == other) or (math.isnan(value) and math.isnan(other)), (
                f'{path}: wrote {value!r}, read {other!r}')
        elif isinstance(value, (str, bool, int)):
            assert value == other, f'{path}: wrote {value!r}, read {other!r}'
        else:
            np.testing.assert_array_equal(np.asarray(value), np.asarray(other), err_msg=path)


def ros_subprocess_env(domain_id: int) -> dict[str, str]:
    """Environment of a child ROS process: this one's (library path etc.), own domain id."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    pythonpath = [str(REPO)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join(pythonpath)
    return env
