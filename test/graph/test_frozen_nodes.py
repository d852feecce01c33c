"""
A frozen node recovers at once: SIGSTOP for 0.3 s in a realtime flight, then SIGCONT.

Real nodes over DDS. The sim holds the last command meanwhile (its command timeout
is 0.5 s: the motors do not idle), and once the node runs again it answers the
newest state (the controller) or the newest /clock (the trajectory node) within a
few messages: no backlog of the 75 states or references of the frozen 0.3 s is
answered late, and the flight goes on. Judged by each message's publish time (the
writer's source timestamp), not by when this test's observer got to it.
"""

import os
import signal
import time

import graph_harness as gh
import pytest
from quad_smc_nn.ros import topics

FREEZE = 0.3  # s wall (and sim: realtime)
# The sim must fly on while the node is frozen; once (a fresh-clone suite) it published
# no state during the 0.3 s, as if the machine itself had stalled: the freeze is then
# done again, up to this many times in all.
ATTEMPTS = 2
PERIOD = 0.004  # s, 250 Hz


def _published(observer, topic):
    """Return (publish time by the writer's clock ns, header stamp s) of a topic's messages."""
    sources = list(observer.published[topic])
    return [(src, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            for src, msg in zip(sources, observer.messages(topic)[:len(sources)])]


def _newest_before(records, wall_ns):
    """Return the newest stamp published before ``wall_ns`` (the sim's time then)."""
    return max(stamp for src, stamp in records if src <= wall_ns)


# What a node may still send of the frozen window once it runs again: the controller a
# few states in flight, each at most controller_node.state_timeout (0.1 s) old, as its
# contract allows (its DDS threads drain the frozen backlog while it already runs, and
# /clock drains with it: a fresh-clone suite saw one command for a state 0.072 s old);
# the trajectory node also the references of the last trajectory_node.backlog (0.1 s:
# 25 samples), which a lagging controller can still use.
# (+2: the tick it resumes on may be a sample or two past resumed_at).
ALLOWED = {'smc_nn_controller_node': (4, 0.1), 'trajectory_node': (4 + 25 + 2, 0.1)}
# How far past the state of the freeze a message in flight may be stamped: a command
# answers a state; a reference is published trajectory_node.lead (0.04 s) ahead of the
# /clock its poll read, and a poll frozen between that read and its publish sends the
# sample of stopped_at + lead once it runs again (seen in a fresh-clone suite).
IN_FLIGHT = {'smc_nn_controller_node': 2 * PERIOD, 'trajectory_node': 0.04 + 2 * PERIOD}


@pytest.mark.parametrize('node, topic', [('smc_nn_controller_node', topics.COMMAND),
                                         ('trajectory_node', topics.REFERENCE)])
def test_a_frozen_node_answers_the_newest_at_once(node, topic):
    domain = gh.next_domain()
    observer = gh.Observer(domain, [topics.ODOM, topics.COMMAND, topics.REFERENCE], sources=True)
    graph = gh.Graph(domain, {'graph.time_mode': 'realtime', 'sim.duration': 0.0,
                              'trajectory.kind': 'hover', 'sim_node.wait_for_subscribers': 2},
                     before_sim=lambda: observer.matched([topics.REFERENCE]))
    try:
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > 4.0, 90, 'four seconds of flight')
        pid = graph.processes[node].pid
        for attempt in range(ATTEMPTS):
            stopped_wall = time.time_ns()  # the writers' source timestamps are system time
            os.kill(pid, signal.SIGSTOP)
            time.sleep(FREEZE)  # the fault itself: the node is frozen this long
            resumed_wall = time.time_ns()
            os.kill(pid, signal.SIGCONT)
            seen = observer.last_stamp(topics.ODOM)
            gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > seen + 2.0, 30,
                        'two more seconds of flight')
            assert graph.alive(), {n: graph.output(n)[-3000:] for n, p in graph.processes.items()
                                   if p.poll() is not None}  # which died, and its last words
            # Judged by when each message was published (the writer's source timestamp),
            # not by when this observer got to it: the observer may lag on a busy machine.
            states = _published(observer, topics.ODOM)
            stopped_at = _newest_before(states, stopped_wall)
            resumed_at = _newest_before(states, resumed_wall)
            if resumed_at - stopped_at > 0.8 * FREEZE:
                break  # the sim flew on meanwhile: the fault is the node's alone
        assert resumed_at - stopped_at > 0.8 * FREEZE, (
            f'in {ATTEMPTS} freezes no state was seen published meanwhile '
            f'({stopped_at} .. {resumed_at}): the whole machine stalled, not the node')
        late = [stamp for src, stamp in sorted(_published(observer, topic)) if src >= resumed_wall]
        # What the node published after it resumed, in order: at most a few of the frozen
        # window (those its DDS threads delivered before the newer ones: on a busy machine
        # they drain the frozen backlog while the node already runs), then the newest on.
        allowed, backlog = ALLOWED[node]
        frozen = [s for s in late if stopped_at + 2 * PERIOD < s < resumed_at - 2 * PERIOD]
        evidence = (len(frozen), stopped_at, resumed_at, late[:12])
        assert len(frozen) <= allowed, evidence  # not the 75 samples of the frozen 0.3 s
        # The first few may also be the messages in flight when the node was stopped.
        in_flight = lambda s: stopped_at - 4 * PERIOD <= s <= stopped_at + IN_FLIGHT[node]  # noqa
        assert all(s >= resumed_at - backlog - 4 * PERIOD or in_flight(s)
                   for s in late[:allowed]), evidence
        assert all(s >= resumed_at - 4 * PERIOD for s in late[allowed:]), evidence
        sim_output = graph.output('quad_sim_node')
        assert 'motors idle' not in sim_output, sim_output[-2000:]
        # And it flies on: hovering at 1 m within 0.15 m.
        z = observer.last(topics.ODOM).pose.pose.position.z
        assert abs(z - 1.0) < 0.15, z
    finally:
        graph.stop()
        observer.close()
