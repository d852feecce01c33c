"""
Reliability: kill -9 each node mid-flight, and a controller restarted mid-flight.

Through quad_bringup: a non-zero exit naming the culprit, and a bag that holds every
state up to the fault (finalized unless the recorder itself was killed; then readable
unfinalized, missing at most its open chunk and what was in flight to it: what an
observer received in the last REPAIR_WINDOW before the kill). test_bringup.py has the
controller kill's exit code; these add the other nodes and the bag's content against an
observer's.
Without the orchestrator (graph_harness.Graph): a new controller in the same domain
takes control again, in lockstep and in realtime.
"""

import os
import re
import signal
import subprocess
import time

import graph_harness as gh
import pytest
from quad_smc_nn import procs
from quad_smc_nn.bag import reader, writer
from quad_smc_nn.ros import messages, topics, wire

NODES = ('smc_nn_controller_node', 'trajectory_node', 'quad_sim_node', 'mcap_recorder_node')
PERIOD_NS = 4_000_000  # 250 Hz
# s wall: ten heartbeats of the profile's reliable writers (a lost sample's repair).
REPAIR_WINDOW = 0.5


def _pid_of(out, node):
    """Return the pid of a run's child whose command line names the node and the run."""
    for p in procs.processes():
        text = ' '.join(p.argv)
        if (str(out) in text and 'quad_bringup' not in text
                and (p.runs(node) or any(arg.endswith(f'{node}.node') for arg in p.argv))):
            return p.pid
    return None


def _bag_odom_stamps(path):
    return [messages.nanoseconds(msg.header.stamp) for _, _, _, _, msg in
            reader.read_messages(path, [topics.ODOM])]


def _stamps_before(records, deadline):
    """Return the distinct header stamps (ns) of raw messages received before ``deadline``."""
    return {wire.header_stamp_ns(data) for w, data in records if w < deadline}


@pytest.mark.parametrize('node', NODES)
def test_kill_9_mid_flight_names_the_culprit_and_keeps_the_bag(tmp_path, node):
    out, domain = tmp_path / 'run', gh.next_domain()
    observer = gh.Observer(domain, [topics.ODOM, topics.COMMAND])
    env = gh.node_env(domain)
    proc = subprocess.Popen([str(gh.VENV / 'bin' / 'quad_bringup'), 'run', '--duration', '120',
                             '--out', str(out), '--no-eval', '--quiet'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Long enough for the recorder to have written whole chunks (about 1.4 s each).
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > 6.0, 120, 'the flight to reach 6 s')
        pid = gh.wait_for(lambda: _pid_of(out, node), 10, f'the pid of {node}')
        os.kill(pid, signal.SIGKILL)
        killed_at = time.monotonic()
        _, stderr = proc.communicate(timeout=90)
    finally:
        gh.stop_bringup(proc)
        observer.close()
    # A node of the flight killed: the flight failed (1); the recorder: the record is
    # incomplete and lockstep, which waits for it, stopped the flight (3).
    assert proc.returncode == (3 if node == 'mcap_recorder_node' else 1), stderr
    assert (node if node != 'mcap_recorder_node' else 'the recorder') in stderr, stderr
    assert 'SIGKILL' in stderr, stderr
    seen = sorted(_stamps_before(observer.records[topics.ODOM], killed_at))
    assert seen and seen[-1] > 6e9
    # What a killed writer had sent but the recorder had not yet received (or was waiting to
    # have repaired: one 50 ms heartbeat, quad_smc_nn/ros/fastdds_profile.xml) dies with it:
    # of the killed node's streams, what the observer had REPAIR_WINDOW (ten heartbeats)
    # before the kill must be in the bag; of the other nodes' streams, everything it had.

    def kept(topic, writer):
        return _stamps_before(observer.records[topic],
                              killed_at - (REPAIR_WINDOW if node == writer else 0.0))

    info = reader.summary(str(out / 'bag'))
    stamps = sorted(set(_bag_odom_stamps(str(out / 'bag'))))
    # Every state in the bag, from t = 0 without a gap.
    assert stamps[0] == 0 and all(b - a == PERIOD_NS for a, b in zip(stamps, stamps[1:]))
    if node != 'mcap_recorder_node':
        assert info['finalized'], info
        assert kept(topics.ODOM, 'quad_sim_node') <= set(stamps)
        commands = sorted({messages.nanoseconds(m.header.stamp) for *_, m in
                           reader.read_messages(str(out / 'bag'), [topics.COMMAND])})
        assert commands[0] == 0 and all(b - a == PERIOD_NS for a, b in
                                        zip(commands, commands[1:]))
        assert kept(topics.COMMAND, 'smc_nn_controller_node') <= set(commands)
        return
    assert not info['finalized'], info
    lost = [s for s in seen if s > stamps[-1]]
    assert set(seen) - set(stamps) == set(lost)  # what is lost is the tail only
    total = sum(len(raw.data) for raw in reader.iter_raw(str(out / 'bag')))
    per_state = total / len(stamps)  # bytes recorded per control sample, every topic
    # The open chunk, and what was in flight to the recorder: what the observer received
    # in the last REPAIR_WINDOW before the kill.
    in_flight = len(set(seen) - kept(topics.ODOM, node))
    assert len(lost) <= writer.DEFAULT_CHUNK_SIZE / per_state + in_flight, (
        len(lost), per_state, in_flight)


def _restart(mode):
    domain = gh.next_domain()
    observer = gh.Observer(domain, [topics.ODOM, topics.REFERENCE, topics.DIAGNOSTICS])
    params = {'graph.time_mode': mode, 'sim.duration': 0.0, 'trajectory.kind': 'hover',
              'sim_node.wait_for_subscribers': 2}
    graph = gh.Graph(domain, params, before_sim=lambda: observer.matched([topics.REFERENCE]))
    second = None
    try:
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > 4.0, 90, 'the flight to reach 4 s')
        controller = graph.processes['smc_nn_controller_node']
        controller.kill()
        controller.wait()
        killed = observer.last_stamp(topics.ODOM)
        if mode == 'lockstep':  # the sim waits, resending the state every 0.1 s
            gh.wait_for(lambda: int(observer.diagnostics('quad_sim_node').get(
                'lockstep_resends', 0)) >= 3, 30, 'the sim to resend the state')
            assert observer.last_stamp(topics.ODOM) - killed < 0.05
        else:  # realtime: no command for command_timeout (0.5 s sim): motors idle
            gh.wait_for(lambda: observer.diagnostics('quad_sim_node').get('motors_idle')
                        == 'True', 30, 'the motors to idle')
        restart = observer.last_stamp(topics.ODOM)
        second = gh.Graph(domain, params, nodes=('smc_nn_controller_node',))
        gh.wait_for(lambda: observer.diagnostics('smc_nn_controller_node').get(
            'holding_position') == 'False' and int(observer.diagnostics(
                'smc_nn_controller_node').get('commands', 0)) > 0, 90,
            'the new controller to track (its references matched)')
        tracking = observer.last_stamp(topics.ODOM)
        gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > max(restart, tracking) + 4.0, 90,
                    'the flight to go on under the new controller')
        if mode == 'realtime':
            assert observer.diagnostics('quad_sim_node').get('motors_idle') == 'False'
        assert graph.processes['quad_sim_node'].poll() is None and second.alive()
        odom = gh.unique_by_stamp(observer.messages(topics.ODOM))
        refs = gh.unique_by_stamp(observer.messages(topics.REFERENCE))
        # Tracks again: hovering at 1 m, within 0.1 m over the last 1.5 s.
        error = gh.tracking_error(odom, refs, observer.last_stamp(topics.ODOM) - 1.5)
        assert error < 0.1, (error, observer.diagnostics('quad_sim_node'),
                             observer.diagnostics('smc_nn_controller_node'),
                             second.output('smc_nn_controller_node')[-3000:])
    finally:
        if second is not None:
            second.stop()
        graph.stop()
        observer.close()
    for text in (graph.output('quad_sim_node'), second.output('smc_nn_controller_node')):
        assert 'Traceback' not in text, text


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_restarted_controller_takes_control_again(mode):
    _restart(mode)


# SPEC 4's roll drag a2 p^2 = -(Kfax/Ix) p^2 pushes a negative roll rate further down: with
# Kfax at the top of its range (the sim's plant only) the vehicle spins up until its state
# is no longer finite, as test_mutation_offline.py shows for the offline core.
@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_diverging_sim_says_so_in_one_line_and_exits_1(mode):
    params = {'graph.time_mode': mode, 'sim.duration': 30.0, 'trajectory.kind': 'circle'}
    with gh.Graph(gh.next_domain(), params,
                  per_node={'quad_sim_node': {'vehicle.kfax': 1.0}}) as graph:
        sim = graph.processes['quad_sim_node']
        gh.wait_for(lambda: sim.poll() is not None, 120, 'the sim to stop')
        output = graph.output('quad_sim_node')
    assert sim.returncode == 1, output[-2000:]
    fatal = [x for x in output.splitlines() if '[FATAL]' in x]
    assert len(fatal) == 1, output[-3000:]
    assert re.search(r'the flight diverged \(its state is no longer finite\) after '
                     r't = \d+\.\d{3} s$', fatal[0]), output[-3000:]
    assert 'Traceback' not in output, output[-2000:]
