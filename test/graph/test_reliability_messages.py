"""
Reliability: bad messages published into a running graph (lockstep and realtime).

Commands that are non-finite, negative, above w_max, of the wrong length or with wrong
names (rejected, whoever sends them); well-formed commands from a publisher other than
the controller (refused: one commander); references with NaN or a wrong number of
points; states stamped for another sample. Each is handled as docs/graph.md says:
counted on the sim's or the controller's /diagnostics, the flight goes on and tracks,
and no node raises.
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
    """Return the stamp of the newest real state (the test's fake ones: at 0 s and 1000 s)."""
    from rclpy.serialization import deserialize_message
    for _, data in reversed(list(observer.records[topics.ODOM])):
        t = messages.seconds(deserialize_message(data, Odometry).header.stamp)
        if 0.0 < t < 500.0:
            return t
    return -1.0


def _paced(observer, publisher, msg):
    """
    Publish one message, then await two more samples of flight.

    The sim keeps the newest few commands and the controller the newest few references
    (a burst beyond that depth is dropped by DDS, uncounted); two samples later the
    node has taken this one.
    """
    sent = _sim_time(observer)
    publisher.publish(msg)
    gh.wait_for(lambda: _sim_time(observer) >= sent + 2.0 / 250.0, 30, 'two more samples')


def _counter(observer, node, key):
    return int(observer.diagnostics(node).get(key, 0) or 0)


SIM, CTL = 'quad_sim_node', 'smc_nn_controller_node'


def _counts(observer):
    """Return the bad-message counters on the newest diagnostics, keyed like ``sent``."""
    return {'rejected': _counter(observer, SIM, 'commands_rejected'),
            'refused': _counter(observer, SIM, 'commands_refused'),
            'references': _counter(observer, CTL, 'references_rejected'),
            'future': _counter(observer, CTL, 'future_states')}


def _usable(ref_msg):
    if len(ref_msg.points) != 1 or not ref_msg.points[0].velocities:
        return False
    return math.isfinite(ref_msg.points[0].transforms[0].translation.x)


def _send_round(observer, commands, references, states, sent):
    """Publish one copy of each bad message, paced, counting them into ``sent``."""
    now = _sim_time(observer)
    period = 1.0 / 250.0
    for _, speeds, names in BAD_COMMANDS:
        _paced(observer, commands, _command(speeds, now, names))
        sent['rejected'] += 1
    for t in (1000.0, 0.0, now - 1.0, now):  # well formed, from another source
        _paced(observer, commands, _command((HOVER,) * 4, t))
        sent['refused'] += 1
    for k in (1, 2, 3):
        for msg in _references(now + k * period):
            _paced(observer, references, msg)
            sent['references'] += 1
    _paced(observer, states, oracles.state_to_odometry([0.0] * 12, 1000.0))  # future
    _paced(observer, states, oracles.state_to_odometry([0.0] * 12, 0.0))  # past
    sent['future'] += 1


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
        sent = {'rejected': 0, 'refused': 0, 'references': 0, 'future': 0}
        _send_round(observer, commands, references, states, sent)
        # A fake state from the future is answered by no command; the sim's next state may
        # supersede it before the controller takes it (keep-last 1 in both modes: the
        # newest state wins), so at least one of them is seen.
        need = {k: REPEAT * v for k, v in sent.items()}
        need['future'] = 1
        if mode == 'lockstep':  # every bad message of REPEAT rounds is counted
            for _ in range(REPEAT - 1):
                _send_round(observer, commands, references, states, sent)
        else:
            # Realtime: the sim and controller read keep-last (the newest wins), and the
            # controller's own commands and the trajectory's references keep coming, so a
            # bad message may be superseded before it is taken (more so on a loaded hour).
            # Rounds go on until REPEAT rounds' worth is counted, at most 4 x REPEAT.
            while (not all(v >= need[k] for k, v in _counts(observer).items())
                   and sent['rejected'] < 4 * need['rejected']):
                _send_round(observer, commands, references, states, sent)
        gh.wait_for(lambda: all(v >= need[k] for k, v in _counts(observer).items()), 30,
                    lambda: f'the counters to reach {need} ({sent} sent): {_counts(observer)}')
        injected = _sim_time(observer)
        gh.wait_for(lambda: _sim_time(observer) > injected + 2.0, 60, 'the flight to go on')
        assert graph.alive()
        counts = _counts(observer)  # two seconds on: every bad message is counted by now
        for key in ('rejected', 'refused', 'references'):  # each counted once, none twice
            assert need[key] <= counts[key] <= sent[key], (key, counts, sent)
        assert need['future'] <= counts['future'] <= sent['future'], (counts, sent)
        # A state from the future is not taken as the newest: no sample counts as skipped
        # for it (the sim flew this many).
        assert _counter(observer, CTL, 'superseded_states') <= _counter(observer, SIM, 'samples')
        assert observer.diagnostics(SIM)['last_rejection'], 'a reason'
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
