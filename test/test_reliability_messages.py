"""
Reliability: bad messages published into a running graph (lockstep and realtime).

Commands that are non-finite, negative, above w_max, of the wrong length or with wrong
names; references with NaN or a wrong number of points; states and commands stamped for
another sample. Each is handled as docs/graph.md says: counted on the sim's or the
controller's /diagnostics, the flight goes on and tracks, and no node raises.
"""

import math

import graph_harness as gh
import message_oracles as oracles
from nav_msgs.msg import Odometry
import pytest
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros import messages, topics
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

REPEAT = 3  # copies of each bad message
HOVER = 800.0  # rad/s, about the hover speed of the default vehicle


def _command(speeds, t, names=topics.ROTOR_NAMES):
    msg = oracles.rotor_speeds_to_joint_state((0.0,) * 4, messages.stamp(t))
    msg.name, msg.velocity = list(names), [float(w) for w in speeds]
    return msg


BAD_COMMANDS = [
    ('not finite', (math.nan, HOVER, HOVER, HOVER), topics.ROTOR_NAMES),
    ('infinite', (HOVER, math.inf, HOVER, HOVER), topics.ROTOR_NAMES),
    ('negative', (HOVER, HOVER, -1.0, HOVER), topics.ROTOR_NAMES),
    ('above w_max', (HOVER, HOVER, HOVER, 1e5), topics.ROTOR_NAMES),
    ('three speeds', (HOVER, HOVER, HOVER), topics.ROTOR_NAMES),
    ('five speeds', (HOVER,) * 5, topics.ROTOR_NAMES),
    ('wrong names', (HOVER,) * 4, ('m1', 'm2', 'm3', 'm4')),
    ('no names', (HOVER,) * 4, ()),
]


def _references(t):
    """Return bad references stamped t: NaN, no point, two points, no velocity."""
    zero = ((0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    good = oracles.reference_to_trajectory(Reference((0.0, 0.0, 1.0), *zero), t)
    nan = oracles.reference_to_trajectory(Reference((math.nan, 0.0, 1.0), *zero), t)
    empty = oracles.reference_to_trajectory(Reference((0.0, 0.0, 1.0), *zero), t)
    empty.points = []
    two = oracles.reference_to_trajectory(Reference((0.0, 0.0, 1.0), *zero), t)
    two.points = [good.points[0], good.points[0]]
    bare = oracles.reference_to_trajectory(Reference((0.0, 0.0, 1.0), *zero), t)
    bare.points = [MultiDOFJointTrajectoryPoint(transforms=good.points[0].transforms)]
    return [nan, empty, two, bare]


def _sim_time(observer):
    """Return the stamp of the newest real state (the test's own fake ones are far off)."""
    from rclpy.serialization import deserialize_message
    for _, data in reversed(list(observer.records[topics.ODOM])):
        t = messages.seconds(deserialize_message(data, Odometry).header.stamp)
        if t < 500.0:
            return t
    return -1.0


def _counter(observer, node, key):
    return int(observer.diagnostics(node).get(key, 0) or 0)


def _usable(ref_msg):
    if len(ref_msg.points) != 1 or not ref_msg.points[0].velocities:
        return False
    return math.isfinite(ref_msg.points[0].transforms[0].translation.x)


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_bad_messages_are_counted_and_the_flight_goes_on(mode):
    domain = gh.next_domain()
    observer = gh.Observer(domain, [topics.ODOM, topics.REFERENCE, topics.DIAGNOSTICS])
    graph = gh.Graph(domain, {'graph.time_mode': mode, 'sim.duration': 0.0,
                              'trajectory.kind': 'hover', 'sim_node.wait_for_subscribers': 2},
                     before_sim=lambda: observer.matched([topics.REFERENCE]))
    try:
        commands = observer.publisher(JointState, topics.COMMAND)
        references = observer.publisher(MultiDOFJointTrajectory, topics.REFERENCE)
        states = observer.publisher(Odometry, topics.ODOM)
        gh.wait_for(lambda: commands.get_subscription_count() > 0
                    and states.get_subscription_count() > 0, 30, 'the sim and controller')
        gh.wait_for(lambda: _sim_time(observer) > 3.0, 90, 'the flight to reach t = 3 s')
        start = _sim_time(observer)
        period = 1.0 / 250.0
        sent = {'rejected': 0, 'ignored': 0, 'references': 0, 'future': 0}
        for _ in range(REPEAT):
            now = _sim_time(observer)
            for _, speeds, names in BAD_COMMANDS:
                commands.publish(_command(speeds, now, names))
                sent['rejected'] += 1
            if mode == 'lockstep':  # valid speeds for another sample: ignored
                for t in (1000.0, 0.0, now - 1.0):
                    commands.publish(_command((HOVER,) * 4, t))
                    sent['ignored'] += 1
            for k in (1, 2, 3):
                for msg in _references(now + k * period):
                    references.publish(msg)
                    sent['references'] += 1
            states.publish(oracles.state_to_odometry([0.0] * 12, 1000.0))  # from the future
            states.publish(oracles.state_to_odometry([0.0] * 12, 0.0))  # from the past
            sent['future'] += 1
        sim, ctl = 'quad_sim_node', 'smc_nn_controller_node'
        gh.wait_for(lambda: _counter(observer, sim, 'commands_rejected') >= sent['rejected']
                    and _counter(observer, sim, 'commands_ignored') >= sent['ignored']
                    and _counter(observer, ctl, 'references_rejected') >= sent['references']
                    and _counter(observer, ctl, 'future_states') >= sent['future'],
                    30, f'the counters to reach {sent}')
        assert _counter(observer, sim, 'commands_rejected') == sent['rejected']
        assert _counter(observer, ctl, 'references_rejected') == sent['references']
        assert _counter(observer, ctl, 'future_states') == sent['future']
        assert observer.diagnostics(sim)['last_rejection'], 'a reason'
        injected = _sim_time(observer)
        gh.wait_for(lambda: _sim_time(observer) > injected + 2.0, 60, 'the flight to go on')
        assert graph.alive()
        odom = [m for m in gh.unique_by_stamp(observer.messages(topics.ODOM))
                if messages.seconds(m.header.stamp) < 500.0]
        refs = [m for m in gh.unique_by_stamp(observer.messages(topics.REFERENCE)) if _usable(m)]
        error = gh.tracking_error(odom, refs, start)
        assert error < 0.3, error  # hovering at 1 m: still close after the bad messages
    finally:
        graph.stop()
        observer.close()
    for node in gh.NODES:
        assert 'Traceback' not in graph.output(node), graph.output(node)
