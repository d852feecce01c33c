"""Which command publishers the sim asks for their time mode (quad_smc_nn.ros.peers), no ROS."""

from collections import namedtuple

from quad_smc_nn.ros.peers import named_peers, UNNAMED, UNNAMED_GRACE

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
