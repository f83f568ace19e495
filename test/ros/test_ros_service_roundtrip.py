"""A PlanGait service call goes through DDS (rclpy, Fast DDS) and comes back intact."""

import threading
import uuid

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from spejbl_gait_msgs.msg import GaitRequest
from spejbl_gait_msgs.srv import PlanGait

TIMEOUT_S = 20.0


def _echo_handler(request, response):
    """Answer with the request's fields echoed into message, metrics and ground reaction."""
    response.success = True
    fields = request.request
    response.message = (f'step_duration={fields.step_duration:.3f} '
                        f'mu={fields.friction_coefficient:.2f}')
    response.metrics.step_duration = fields.step_duration
    response.metrics.iterations = fields.max_iterations
    response.trajectory.joint_names = ['r_ankle_roll', 'l_ankle_roll']
    response.ground_reaction.header.frame_id = 'r_sole'
    response.bag_path = 'recorded' if fields.record else ''
    return response


def _request():
    return PlanGait.Request(request=GaitRequest(step_duration=0.58, friction_coefficient=0.7,
                                                max_iterations=17, record=True))


def _check_response(response):
    assert response is not None
    assert response.success
    assert response.message == 'step_duration=0.580 mu=0.70'
    assert response.metrics.step_duration == pytest.approx(0.58)
    assert response.metrics.iterations == 17
    assert list(response.trajectory.joint_names) == ['r_ankle_roll', 'l_ankle_roll']
    assert response.ground_reaction.header.frame_id == 'r_sole'
    assert response.bag_path == 'recorded'


def _call(client, request):
    """Call the service asynchronously and wait (outside the executor) for the answer."""
    assert client.wait_for_service(timeout_sec=TIMEOUT_S), 'service never appeared'
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _: done.set())
    assert done.wait(TIMEOUT_S), 'no response within the timeout'
    return future.result()


def _unique_service_name():
    return f'/test_{uuid.uuid4().hex[:12]}/plan_gait'


def test_plan_gait_roundtrip_two_nodes_one_context():
    context = Context()
    rclpy.init(context=context)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    nodes = []
    spinner = None
    try:
        server = rclpy.create_node('plan_gait_test_server', context=context)
        client_node = rclpy.create_node('plan_gait_test_client', context=context)
        nodes += [server, client_node]
        name = _unique_service_name()
        server.create_service(PlanGait, name, _echo_handler)
        client = client_node.create_client(PlanGait, name)
        executor.add_node(server)
        executor.add_node(client_node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()

        _check_response(_call(client, _request()))
        # A second call on the same client works as well.
        second = _call(client, PlanGait.Request(request=GaitRequest(step_duration=0.4)))
        assert second.message.startswith('step_duration=0.400')
    finally:
        executor.shutdown(timeout_sec=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        if spinner is not None:
            spinner.join(timeout=5.0)
    assert not context.ok()
    assert spinner is None or not spinner.is_alive()


def test_plan_gait_roundtrip_between_two_contexts():
    """Server and client in separate contexts: two DDS participants that discover each other."""
    contexts = [Context(), Context()]
    executors = []
    nodes = []
    spinners = []
    try:
        for context in contexts:
            rclpy.init(context=context)
            executors.append(MultiThreadedExecutor(num_threads=2, context=context))
        server = rclpy.create_node('plan_gait_server_a', context=contexts[0])
        client_node = rclpy.create_node('plan_gait_client_b', context=contexts[1])
        nodes += [server, client_node]
        name = _unique_service_name()
        server.create_service(PlanGait, name, _echo_handler)
        client = client_node.create_client(PlanGait, name)
        for executor, node in zip(executors, nodes):
            executor.add_node(node)
            spinners.append(threading.Thread(target=executor.spin, daemon=True))
            spinners[-1].start()

        _check_response(_call(client, _request()))
    finally:
        for executor in executors:
            executor.shutdown(timeout_sec=5.0)
        for node in nodes:
            node.destroy_node()
        for context in contexts:
            rclpy.try_shutdown(context=context)
        for spinner in spinners:
            spinner.join(timeout=5.0)
    assert not any(context.ok() for context in contexts)
