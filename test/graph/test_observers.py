"""
No observer stops or slows the flight (SPEC 9).

A frozen or killed recorder, a reader that never reads, a full disk: real graphs through
quad_bringup over real DDS.

Realtime: the flight flies to its end at its pace (latency as unfrozen, no node dies) and
what the recorder lacks is counted exactly; exit 3. Lockstep: the flight waits for its
recorder and the bag holds every sample; exit 0.
"""

import glob
import os
import re
import signal
import subprocess
import sys
import time

from domains import next_domain
import pytest
from quad_smc_nn import procs
from quad_smc_nn.bag import reader
from quad_smc_nn.ros import topics, wire
import small_fs

BIN = os.path.dirname(sys.executable)
RATE = 250.0
# An unfrozen realtime flight here: state-to-command latency max 10-32 ms (130-160 ms on
# a loaded hour of the suite); with the recorder frozen and shared memory between the
# nodes it was 2.0 s, and the real-time factor 0.76-0.88. Far from both:
LATENCY_MAX_US = 600_000
RTF_MIN = 0.7  # (a loaded hour: 0.78 with a reader that never reads beside the flight)


def _env(domain):
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'AMENT_PREFIX_PATH': sys.prefix, 'ROS_DOMAIN_ID': str(domain)}


def _bringup(out, *args):
    domain = next_domain()
    argv = [os.path.join(BIN, 'quad_bringup'), 'run', '--out', str(out), '--quiet',
            '--no-plots', '--domain-id', str(domain), *args]
    return subprocess.Popen(argv, env=_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.05)


def _recorder(out):
    """Return the pid of this run's recorder (its command line names the bag)."""
    found = [p.pid for p in procs.processes()
             if 'mcap_recorder_node' in ' '.join(p.argv) and str(out) in ' '.join(p.argv)]
    assert len(found) == 1, found
    return found[0]


def _flying(out, proc):
    log = out / 'logs' / 'quad_sim_node.log'
    if proc.poll() is not None:
        raise AssertionError(f'quad_bringup ended early: {proc.communicate()[1]}')
    return log.exists() and 'flight starts' in log.read_text()


def _sim_line(out):
    text = (out / 'logs' / 'quad_sim_node.log').read_text()
    return [line for line in text.splitlines() if 'flight finished' in line][-1]


def _odom_stamps(bag):
    return {topics.sample_index(wire.header_stamp_ns(m.data), RATE)
            for m in reader.iter_raw(str(bag), topics=[topics.ODOM], ordered=False)}


def _recorded_missing(bag, topic):
    record = reader.record(str(bag))
    assert record is not None, 'the bag has no record of what it lacks'
    return sum(g['missing'] for g in record['gaps'] if g['topic'] == topic), record


def _fault(out, proc, action, at=2.0, hold=3.0):
    """Once the flight has flown ``at`` s wall, do ``action`` to the recorder."""
    _wait(lambda: _flying(out, proc), 120, 'the flight to start')
    time.sleep(at)  # the moment of the fault, mid-flight (the scenario, not a wait)
    pid = _recorder(out)
    if action == 'freeze':
        os.kill(pid, signal.SIGSTOP)
        time.sleep(hold)  # the fault itself: frozen this long
        os.kill(pid, signal.SIGCONT)
    else:
        os.kill(pid, signal.SIGKILL)


def _fly_with_fault(out, argv, action, at, hold=3.0, timeout=120):
    """Fly ``quad_bringup run`` with ``argv``, do ``action`` to its recorder; return it, stderr."""
    proc = _bringup(out, *argv)
    try:
        _fault(out, proc, action, at=at, hold=hold)
        _, stderr = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, stderr


def _latency_max_us(line):
    return int(re.search(r'max (\d+) us', line).group(1))


def _real_time_factor(line):
    return float(re.search(r'real-time factor ([\d.]+)', line).group(1))


def test_a_frozen_recorder_neither_stops_nor_slows_a_realtime_flight(tmp_path):
    out = tmp_path / 'run'
    # 7 s: through shared memory a freeze of 3 s was survived, one of 10 s held the sim.
    proc, stderr = _fly_with_fault(out, ('--time-mode', 'realtime', '--duration', '14',
                                         '--writer-history', '1'), 'freeze', at=2.0, hold=7.0)
    assert proc.returncode == 3, stderr  # flight complete, record incomplete
    line = _sim_line(out)
    # At its pace, answered through the freeze (shared memory held it 2 s at a time).
    assert 'flight finished at t = 14.000 s' in line and _real_time_factor(line) > RTF_MIN, line
    assert _latency_max_us(line) < LATENCY_MAX_US, line
    assert 'record incomplete: the record is incomplete:' in stderr
    # Counted exactly: what the bag lacks of /quad/odom is what its record says.
    bag = out / 'bag'
    missing = 14 * 250 + 1 - len(_odom_stamps(bag))
    counted, record = _recorded_missing(bag, topics.ODOM)
    assert missing > 250 and counted == missing, (missing, record)
    gap = [g for g in record['gaps'] if g['topic'] == topics.ODOM][0]
    assert 1.0 < gap['after_s'] < gap['before_s'] < 14.0 and not gap['to_end']
    assert 'INCOMPLETE' in subprocess.run([os.path.join(BIN, 'quad_bag'), 'info', str(bag)],
                                          capture_output=True, text=True).stdout
    assert 'metrics over what is there' in stderr  # the evaluation says the gap


def test_a_frozen_recorder_holds_a_lockstep_flight_which_misses_nothing(tmp_path):
    out = tmp_path / 'run'
    start = time.monotonic()
    proc, stderr = _fly_with_fault(out, ('--duration', '45', '--no-eval'), 'freeze', at=1.0,
                                   hold=5.0, timeout=240)
    assert proc.returncode == 0, stderr
    assert time.monotonic() - start > 5.0
    assert _odom_stamps(out / 'bag') == set(range(45 * 250 + 1))  # every state: 11,251
    record = reader.record(str(out / 'bag'))
    assert record['complete'] and not record['gaps'] or all(
        g['topic'] in (topics.PATH, topics.MARKERS) for g in record['gaps'])
    line = _sim_line(out)
    assert 'flight finished at t = 45.000 s' in line, line


def test_a_killed_recorder_does_not_stop_a_realtime_flight(tmp_path):
    out = tmp_path / 'run'
    proc, stderr = _fly_with_fault(out, ('--time-mode', 'realtime', '--duration', '8',
                                         '--no-eval'), 'kill', at=2.0)
    assert proc.returncode == 3, stderr
    assert 'flight finished at t = 8.000 s' in _sim_line(out)
    assert 'killed by SIGKILL' in stderr and 'not finalized' in stderr, stderr
    info = reader.summary(str(out / 'bag'))  # readable up to its last complete chunk
    assert not info['finalized'] and info['message_count'] > 0


NEVER_READS = (
    'import sys, time, rclpy\n'
    'from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy\n'
    'from nav_msgs.msg import Odometry\n'
    'from rosgraph_msgs.msg import Clock\n'
    'rclpy.init(); node = rclpy.create_node("never_reads")\n'
    'qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_ALL, '
    'reliability=ReliabilityPolicy.RELIABLE)\n'
    'node.create_subscription(Odometry, "/quad/odom", lambda m: None, qos)\n'
    'node.create_subscription(Clock, "/clock", lambda m: None, qos)\n'
    'print("subscribed", flush=True); time.sleep(600)\n')
# The sim's CPU beside a reader that never reads, over the same flight unobserved: 3.1 with
# Fast DDS's heartbeats piggybacked on the repairs (each answered by the same request, a
# repair loop), 1.25 without them (30 s flights, 2026-12-21; docs/graph.md, "Observers").
CPU_RATIO_MAX = 2.0


def _sim_cpu_s(out, proc):
    """Fly ``proc`` (a quad_bringup run into ``out``) to its end; return the sim's CPU s."""
    cpu = 0.0
    while proc.poll() is None:
        for p in procs.processes():
            if 'quad_sim_node' in ' '.join(p.argv) and str(out) in ' '.join(p.argv):
                try:
                    cpu = max(cpu, procs.cpu_seconds(p.pid))
                except (OSError, IndexError):
                    continue  # it ended meanwhile
        time.sleep(0.2)
    return cpu


def _realtime_flight(out, domain, seconds):
    argv = [os.path.join(BIN, 'quad_bringup'), 'run', '--out', str(out), '--quiet',
            '--no-eval', '--domain-id', str(domain), '--time-mode', 'realtime',
            '--duration', str(seconds)]
    proc = subprocess.Popen(argv, env=_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    cpu = _sim_cpu_s(out, proc)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    line = _sim_line(out)
    assert f'flight finished at t = {seconds:.3f} s' in line, line
    return cpu, line


def test_a_reader_that_never_reads_does_not_disturb_a_realtime_flight(tmp_path):
    # A foreign subscriber asking for reliable keep-all on every per-sample stream, whose
    # node is never spun: its middleware queue fills and it asks for what it lacks forever.
    domain = next_domain()
    alone, _ = _realtime_flight(tmp_path / 'alone', domain, 10)
    foreign = subprocess.Popen([sys.executable, '-c', NEVER_READS], env=_env(domain),
                               stdout=subprocess.PIPE, text=True)
    try:
        assert foreign.stdout.readline().strip() == 'subscribed'
        beside, line = _realtime_flight(tmp_path / 'beside', domain, 10)
    finally:
        foreign.kill()
        foreign.wait()
    # With keep-all writers it filled their histories: each publish then waited 0.1 s and
    # failed, and the sim died. Then the sim resent it the same samples in a loop.
    assert _real_time_factor(line) > RTF_MIN, line
    assert _latency_max_us(line) < LATENCY_MAX_US, line
    assert beside < CPU_RATIO_MAX * alone, f'the sim: {beside:.1f} s of CPU beside the ' \
        f'reader, {alone:.1f} s alone'


def _small_disk_run(tmp_path, *args):
    mount, copied = str(tmp_path / 'disk'), str(tmp_path / 'copied')
    domain = next_domain()
    argv = [os.path.join(BIN, 'quad_bringup'), 'run', '--out', f'{mount}/run', '--quiet',
            '--no-plots', '--domain-id', str(domain), *args]
    done = small_fs.run(argv, '6m', mount, copied, timeout=180, env=_env(domain))
    return done, os.path.join(copied, 'run')


def test_a_full_disk_in_realtime_leaves_the_flight_flying_and_a_readable_bag(tmp_path):
    done, run = _small_disk_run(tmp_path, '--time-mode', 'realtime', '--duration', '20',
                                '--no-space-check')
    assert done.returncode == 3, done.stderr
    assert 'No space left on device' in done.stderr and 'Traceback' not in done.stderr
    with open(os.path.join(run, 'logs', 'quad_sim_node.log')) as stream:
        assert 'flight finished at t = 20.000 s' in stream.read()  # flown to its end
    bag = os.path.join(run, 'bag')
    info = reader.summary(bag)
    assert info['finalized'] and info['record']['write_error']
    from rosbags.rosbag2 import Reader
    with Reader(bag) as rosbag:
        assert sum(1 for _ in rosbag.messages()) == info['message_count'] > 10000
    scenario = os.path.join(bag, 'scenario.yaml')
    assert not os.path.exists(scenario) or os.path.getsize(scenario) > 1000  # whole or none


def test_a_full_disk_in_lockstep_stops_the_flight_cleanly(tmp_path):
    done, run = _small_disk_run(tmp_path, '--duration', '30', '--no-space-check')
    assert done.returncode == 3, done.stderr
    assert 'the writing stopped (No space left on device' in done.stderr, done.stderr
    assert 'the flight was stopped' in done.stderr and 'Traceback' not in done.stderr
    bag = os.path.join(run, 'bag')
    info = reader.summary(bag)
    assert info['finalized'] and 0 < info['topics'][topics.ODOM]['count'] < 30 * 250


def test_too_little_free_space_is_refused_before_flying(tmp_path):
    done, run = _small_disk_run(tmp_path, '--duration', '60')
    assert done.returncode == 2, done.stderr
    assert re.search(r'has [\d.]+ MB free and the bag of this run needs about [\d.]+ MB',
                     done.stderr), done.stderr
    assert not os.path.exists(run)  # nothing was started, nothing written


@pytest.fixture(autouse=True)
def _no_leftovers(tmp_path):
    yield
    left = [p for p in procs.processes() if str(tmp_path) in ' '.join(p.argv)]
    assert not left, [p.argv for p in left]


@pytest.mark.parametrize('gate', [500, 30000])
def test_lockstep_waits_for_a_frozen_recorder_at_a_gate_or_before_it_exits(tmp_path, gate):
    # Nodes started by hand (graph_harness). The recorder is frozen for the last part of a
    # 10 s flight: with a gate every 500 samples the sim waits at the next one (8 s), with
    # none left before the end (30000) it waits before it exits. Either way it is still
    # there when the recorder thaws, and the bag holds every state.
    import bag_harness as bh
    import graph_harness as gh
    domain, bag = next_domain(), tmp_path / 'bag'
    recorder = bh.start_recorder(str(bag), gh.node_env(domain))
    observer = gh.Observer(domain, [topics.ODOM])
    params = {'graph.time_mode': 'lockstep', 'sim.duration': 10.0, 'trajectory.kind': 'hover',
              'sim_node.wait_for_subscribers': 3, 'sim_node.wait_for_recorder': True,
              'sim_node.on_finish': 'exit', 'sim_node.observer_gate': gate}
    try:
        with gh.Graph(domain, params) as graph:
            sim = graph.processes['quad_sim_node']
            gh.wait_for(lambda: observer.last_stamp(topics.ODOM) > 6.0, 120, '6 s of flight')
            os.kill(recorder.pid, signal.SIGSTOP)
            time.sleep(7.0)  # the fault itself: frozen this long (the flight needs < 1 s more)
            still_flying, reached = sim.poll() is None, observer.last_stamp(topics.ODOM)
            os.kill(recorder.pid, signal.SIGCONT)
            assert sim.wait(timeout=60) == 0, graph.output('quad_sim_node')
            log = graph.output('quad_sim_node')
    finally:
        observer.close()
        if recorder.poll() is None:
            os.kill(recorder.pid, signal.SIGCONT)
        output = bh.stop_recorder(recorder)
    assert still_flying, log  # it waited for the recorder (its exit's own wait is 5 s)
    if gate == 500:
        assert 7.9 < reached < 8.1, reached  # held at the gate of sample 2000
    else:
        assert reached == 10.0, reached  # flown, then held before the exit
    assert 'the flight waits for the readers of its streams' in log and 'went on after' in log
    assert _odom_stamps(bag) == set(range(10 * 250 + 1)), output


def test_no_process_of_the_graph_is_reached_through_shared_memory(tmp_path):
    # Through Fast DDS's shared-memory transport a frozen reader held its writers (2.0 s
    # at a time, not every time: the profile's UDP-only locators, quad_smc_nn/ros/dds.py).
    # A participant with a shared-memory locator runs a listening thread per port
    # ('dds.shm.<port>'; 'dds.shm.wdog' is the transport's watchdog, which stays).
    out = tmp_path / 'run'
    proc = _bringup(out, '--time-mode', 'realtime', '--duration', '6', '--no-eval')
    try:
        _wait(lambda: _flying(out, proc), 120, 'the flight to start')
        nodes = [p for p in procs.processes() if str(out) in ' '.join(p.argv)
                 and any(p.runs(n) for n in ('quad_sim_node', 'trajectory_node',
                                             'smc_nn_controller_node', 'mcap_recorder_node'))]
        assert len(nodes) == 4, [p.argv[:2] for p in nodes]
        listening = {}
        for node in nodes:
            for comm in glob.glob(f'/proc/{node.pid}/task/*/comm'):
                with open(comm) as stream:
                    name = stream.read().strip()
                if re.fullmatch(r'dds\.shm\.\d+', name):
                    listening.setdefault(node.argv[1], []).append(name)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert listening == {}, listening
