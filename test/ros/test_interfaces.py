"""The spejbl_gait_msgs interfaces import and survive a CDR round trip unchanged."""

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3, Wrench
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from spejbl_gait_msgs.msg import (GaitMetrics, GaitRequest, GroundReaction,
                                  GroundReactionProfile, PhaseMetrics)
from spejbl_gait_msgs.srv import PlanGait
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

JOINTS = ['r_ankle_roll', 'r_ankle_pitch', 'r_knee', 'l_knee', 'l_ankle_pitch', 'l_ankle_roll']


def _header(frame_id='r_sole'):
    header = Header(frame_id=frame_id)
    header.stamp.sec = 1_700_000_000
    header.stamp.nanosec = 123_456_789
    return header


def _ground_reaction(i):
    return GroundReaction(
        time_from_start=Duration(sec=0, nanosec=10_000_000 * (i + 1)),
        stance_frame_id='r_sole',
        wrench=Wrench(force=Vector3(x=0.5 + i, y=-0.25, z=20.9 - i),
                      torque=Vector3(x=0.01, y=-0.02 * i, z=0.003)),
        center_of_pressure=Point(x=0.04 + 0.001 * i, y=-0.01, z=0.0),
    )


def _profile():
    return GroundReactionProfile(header=_header(),
                                 samples=[_ground_reaction(i) for i in range(5)])


def _phase(name='initiation'):
    return PhaseMetrics(name=name, stance='r', start_time=1.2, duration=0.58, feasible=True,
                        cost=7.87, constraints=['torque', 'cop'], margins=[0.44, 0.021],
                        margin_units=['N m', 'm'])


def _metrics():
    return GaitMetrics(
        header=_header('odom'), feasible=True, step_duration=0.58, step_length=0.081,
        velocity=0.14, cost=12.5, mean_normal_force=20.98, max_abs_torque=0.95,
        max_abs_joint_velocity=3.2, min_torque_margin=0.05, min_velocity_margin=0.3,
        min_joint_limit_margin=0.2, min_cop_margin=0.004, min_friction_margin=1.5,
        min_impact_friction_margin=0.01, min_clearance=0.002, cyclic_residual=1e-9,
        iterations=42, solve_time_s=3.25, simulated=True, simulation_walked=True,
        simulation_message='walked 6 half steps', walk='rest_to_rest', half_steps=2,
        phases=[_phase('weight_shift'), _phase()])


def _trajectory():
    trajectory = JointTrajectory(header=_header('base_link'), joint_names=list(JOINTS))
    for k in range(3):
        point = JointTrajectoryPoint(
            positions=[0.1 * k + 0.01 * j for j in range(len(JOINTS))],
            velocities=[-0.2 * k] * len(JOINTS),
            accelerations=[1.5] * len(JOINTS),
            effort=[0.3 * j for j in range(len(JOINTS))],
        )
        point.time_from_start.nanosec = 100_000_000 * k
        trajectory.points.append(point)
    return trajectory


def _gait_request():
    return GaitRequest(step_duration=0.58, step_duration_min=0.4, step_duration_max=0.7,
                       constrain_velocity=True, target_velocity=0.2, friction_coefficient=0.7,
                       max_iterations=200, max_solve_time=60.0, half_steps=6,
                       validate_in_simulation=True, publish=True, record=True,
                       walk='rest_to_rest')


def _request():
    return PlanGait.Request(request=_gait_request())


def _response():
    return PlanGait.Response(success=True, message='converged: 42 iterations',
                             trajectory=_trajectory(), ground_reaction=_profile(),
                             metrics=_metrics(), bag_path='out/plan/bag')


CASES = {
    'GroundReaction': (GroundReaction, lambda: _ground_reaction(3)),
    'GroundReactionProfile': (GroundReactionProfile, _profile),
    'GaitMetrics': (GaitMetrics, _metrics),
    'PhaseMetrics': (PhaseMetrics, _phase),
    'GaitRequest': (GaitRequest, _gait_request),
    'PlanGait.Request': (PlanGait.Request, _request),
    'PlanGait.Response': (PlanGait.Response, _response),
}


@pytest.mark.parametrize('name', sorted(CASES))
def test_round_trip_through_cdr(name):
    msg_type, make = CASES[name]
    original = make()
    assert original != msg_type(), 'the test message must differ from the default'
    data = serialize_message(original)
    assert isinstance(data, bytes) and len(data) > 0
    restored = deserialize_message(data, msg_type)
    assert restored == original
    # No byte comparison of re-serialised data: the rmw's CDR alignment padding is not
    # zeroed, so serialising the same message twice can differ in the padding bytes.
    assert deserialize_message(serialize_message(restored), msg_type) == original


def test_nested_arrays_survive():
    restored = deserialize_message(serialize_message(_response()), PlanGait.Response)
    assert list(restored.trajectory.joint_names) == JOINTS
    assert len(restored.trajectory.points) == 3
    assert list(restored.trajectory.points[2].positions) == pytest.approx(
        [0.2 + 0.01 * j for j in range(len(JOINTS))])
    assert [s.wrench.force.x for s in restored.ground_reaction.samples] == pytest.approx(
        [0.5, 1.5, 2.5, 3.5, 4.5])
    assert restored.metrics.iterations == 42
    assert [p.name for p in restored.metrics.phases] == ['weight_shift', 'initiation']
    assert list(restored.metrics.phases[1].margins) == pytest.approx([0.44, 0.021])


def test_service_type_names():
    assert PlanGait.Request.__module__.startswith('spejbl_gait_msgs.srv')
    assert GaitMetrics.__module__.startswith('spejbl_gait_msgs.msg')
    assert GaitRequest.__module__.startswith('spejbl_gait_msgs.msg')
    # The service embeds the request message (as moveit_msgs/GetMotionPlan does), so that
    # bags record a msg type that every reader resolves.
    assert PlanGait.Request.get_fields_and_field_types() == {
        'request': 'spejbl_gait_msgs/GaitRequest'}
    assert {'step_duration', 'step_duration_min', 'step_duration_max', 'constrain_velocity',
            'target_velocity', 'friction_coefficient', 'max_iterations', 'max_solve_time',
            'half_steps', 'validate_in_simulation', 'publish', 'record', 'walk'} == set(
                GaitRequest.get_fields_and_field_types())
    assert {'simulated', 'simulation_walked', 'simulation_message', 'walk', 'half_steps',
            'phases'} <= set(GaitMetrics.get_fields_and_field_types())
    assert GaitMetrics.get_fields_and_field_types()['phases'] == (
        'sequence<spejbl_gait_msgs/PhaseMetrics>')
    assert set(PlanGait.Response.get_fields_and_field_types()) == {
        'success', 'message', 'trajectory', 'ground_reaction', 'metrics', 'bag_path'}


def test_interface_comments_promise_nothing_reserved() -> None:
    """Every field the interfaces document works: no comment calls one reserved or refused.

    The request's variable Ts, its simulation check and the metrics' simulation verdict all
    work (test_node.py serves them), so a comment saying otherwise misleads a user.
    """
    from pathlib import Path
    import re

    root = Path(__file__).resolve().parents[2] / 'msg_defs'
    files = sorted(p for p in root.rglob('*') if p.suffix in ('.msg', '.srv', '.txt', '.xml'))
    assert len(files) >= 6, files
    stale = re.compile(r'reserved|refused until|not (yet )?(supported|available)', re.I)
    found = [f'{path.relative_to(root)}:{number}: {line.strip()}'
             for path in files
             for number, line in enumerate(path.read_text().splitlines(), 1)
             if stale.search(line)]
    assert found == [], '\n'.join(found)
