"""The shipped SROS2 policy (config/sros2_policy.xml) covers every topic of the graph."""

import os
import xml.etree.ElementTree as ElementTree

from quad_smc_nn.ros import topics

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GRAPH_TOPICS = {topics.CLOCK, topics.ODOM, topics.REFERENCE, topics.COMMAND,
                topics.CONTROL_INPUTS, topics.DISTURBANCE, topics.TELEMETRY, topics.PATH,
                topics.MARKERS, topics.DIAGNOSTICS}


def _grants():
    tree = ElementTree.parse(os.path.join(ROOT, 'config', 'sros2_policy.xml'))
    grants = {}
    for profile in tree.getroot().iter('profile'):
        for block in profile.iter('topics'):
            for mode in ('publish', 'subscribe'):
                if block.get(mode) == 'ALLOW':
                    for topic in block.iter('topic'):
                        grants.setdefault((profile.get('node'), mode), set()).add(
                            '/' + topic.text)
    return tree.getroot(), grants


def test_the_policy_is_sros2_0_2_0_with_an_enclave_per_node():
    root, _ = _grants()
    assert root.tag == 'policy' and root.get('version') == '0.2.0'
    assert {e.get('path') for e in root.iter('enclave')} == {
        '/quad/sim', '/quad/trajectory', '/quad/controller', '/quad/recorder',
        '/quad/live_view'}


def test_every_graph_topic_has_its_publisher_and_the_recorder_records_it():
    _, grants = _grants()
    published = set().union(*(v for (node, mode), v in grants.items() if mode == 'publish'))
    assert GRAPH_TOPICS <= published
    assert GRAPH_TOPICS <= grants[('mcap_recorder_node', 'subscribe')]
    assert GRAPH_TOPICS <= grants[('live_view_node', 'subscribe')]  # it may watch them all
    assert not GRAPH_TOPICS & grants[('live_view_node', 'publish')]  # and command none
    # The command path: only the controller may command the sim.
    commanders = {node for (node, mode), v in grants.items()
                  if mode == 'publish' and topics.COMMAND in v}
    assert commanders == {'smc_nn_controller_node'}
