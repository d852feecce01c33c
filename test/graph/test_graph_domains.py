"""Three graphs on three domain IDs at once do not see each other, and all three fly."""

import graph_harness as gh
from quad_smc_nn.ros import topics


def test_three_domains_do_not_interfere():
    duration, graphs = 12.0, []
    try:
        for kind in ('circle', 'spiral', 'lemniscate'):
            domain = gh.next_domain()
            observer = gh.Observer(domain, [topics.ODOM, topics.REFERENCE])
            graph = gh.Graph(domain, {'graph.time_mode': 'lockstep', 'sim.duration': duration,
                                      'trajectory.kind': kind,
                                      'sim_node.wait_for_subscribers': 2},
                             before_sim=lambda o=observer: o.matched([topics.REFERENCE]))
            graphs.append((kind, observer, graph))
        for kind, observer, graph in graphs:
            gh.wait_for(lambda o=observer: o.last_stamp(topics.ODOM) >= duration - 1e-6, 120,
                        f'the {kind} flight')
            names = {n for n in observer.node.get_node_names()  # as `ros2 node list`:
                     if not n.startswith('_')} - {'graph_observer'}  # hidden ones out
            assert names == set(gh.NODES), names
            publishers = observer.node.get_publishers_info_by_topic(topics.ODOM)
            assert len(publishers) == 1
            odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
            refs = gh.unique_by_stamp(observer.messages(topics.REFERENCE))
            assert len(odom) == int(duration * 250) + 1  # its own flight only
            assert gh.tracking_error(odom, refs, 10.0) < 0.05
    finally:
        for _, observer, graph in graphs:
            graph.stop()
            observer.close()
