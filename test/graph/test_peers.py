"""
Which command publishers the sim asks for their time mode, and how (quad_smc_nn.ros.peers).

The names without ROS; the question over real DDS, to a service that drops a reply.
"""

from collections import namedtuple
import time

from domains import next_domain
from quad_smc_nn.ros.peers import named_peers, PeerParameter, UNNAMED, UNNAMED_GRACE

Info = namedtuple('Info', 'node_name node_namespace')
CONTROLLER = Info('smc_nn_controller_node', '/')
NAMESPACED = Info('controller', '/quad')
UNKNOWN = Info(UNNAMED, '_NODE_NAMESPACE_UNKNOWN_')


def test_named_publishers_are_asked_by_their_full_names():
    assert named_peers([CONTROLLER, NAMESPACED], 10.0, 0.0) == (
        ['/smc_nn_controller_node', '/quad/controller'], 0.0)


def test_a_publisher_not_named_yet_is_waited_for_and_never_asked_by_the_placeholder():
    peers, since = named_peers([UNKNOWN, CONTROLLER], 10.0, 0.0)
    assert peers is None and since == 10.0  # wait: its name comes in a moment
    peers, since = named_peers([UNKNOWN, CONTROLLER], 10.0 + UNNAMED_GRACE / 2, since)
    assert peers is None and since == 10.0  # the grace counts from the first sighting
    assert named_peers([CONTROLLER, NAMESPACED], 10.2, since)[0] == [
        '/smc_nn_controller_node', '/quad/controller']  # named now: asked


def test_a_publisher_that_stays_unnamed_is_left_out_after_the_grace():
    peers, since = named_peers([UNKNOWN, CONTROLLER], 10.0 + UNNAMED_GRACE, 10.0)
    assert peers == ['/smc_nn_controller_node'] and since == 10.0
    assert named_peers([UNKNOWN], 10.0 + UNNAMED_GRACE, 10.0)[0] == []


def test_a_question_whose_reply_is_lost_is_asked_again():
    import rclpy
    from rcl_interfaces.msg import ParameterValue
    from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes,
                                    ListParameters, SetParameters, SetParametersAtomically)
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.task import Future
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain())
    try:
        peer = rclpy.create_node('peer', context=context, start_parameter_services=False)
        asker = rclpy.create_node('asker', context=context, start_parameter_services=False)
        requests, never = [], Future()

        async def answer(request, response):
            requests.append(list(request.names))
            if len(requests) == 1:
                await never  # the first reply is lost
            response.values = [ParameterValue(type=4, string_value='lockstep')]
            return response

        peer.create_service(GetParameters, '/peer/get_parameters', answer,
                            callback_group=ReentrantCallbackGroup())  # the lost one waits
        for kind, name in ((DescribeParameters, 'describe_parameters'),
                           (GetParameterTypes, 'get_parameter_types'),
                           (ListParameters, 'list_parameters'),
                           (SetParameters, 'set_parameters'),
                           (SetParametersAtomically, 'set_parameters_atomically')):
            peer.create_service(kind, f'/peer/{name}', lambda request, response: response)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(peer)
        executor.add_node(asker)
        question = PeerParameter(asker, '/peer', 'graph.time_mode', timeout=5.0, retry=0.25)
        start = time.monotonic()
        while not question.poll() and time.monotonic() - start < 10.0:
            executor.spin_once(timeout_sec=0.02)
        elapsed = time.monotonic() - start
        assert question.value == 'lockstep', (question.value, requests, elapsed)
        assert question.questions == 2 and requests == [['graph.time_mode']] * 2
        assert elapsed < 2.5  # asked again after 0.25 s, not given up after 5 s
    finally:
        rclpy.try_shutdown(context=context)
