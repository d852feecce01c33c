"""
Benchmark of the graph in lockstep (SPEC 11); prints one JSON document.

- ``lockstep``: real-time factor (sim s / wall s, the sim's own final log line) of
  the three nodes in lockstep, for each ``--rates`` control rate (1 kHz physics;
  the physics rate is raised to the control rate above it), ``--repeat`` runs
  each: median, min, max and every run;
- ``ping_pong``: the DDS round trip between two processes of this machine, with
  the graph's executor (``quad_smc_nn.ros.runtime.make_executor``), spin_once loop and QoS, an
  Odometry out and a JointState back, measured in the same run: the physical bound
  of one lockstep cycle (state out, command back); ``ping_pong_cdr_bytes``: the same
  with the bytes codec the graph uses (``quad_smc_nn/ros/wire.py``);
- ``lockstep_rtf_recorded`` (unless ``--no-recorder``): the same flights with
  ``mcap_recorder_node`` recording every topic, flown right after each one without
  (side by side), every bag checked to hold every sample of every per-sample stream;
  ``ratio_of_medians`` is the recorded factor over the unrecorded one; with
  ``--batch-recorder`` also ``<rate>_hz_batch_only``, the same with the recorder kept
  under SCHED_BATCH (``idle:=false``), flown after each pair: what SCHED_IDLE buys;
- ``budget``: per control cycle, the wall time a real-time factor of ``--target``
  allows, and what remains of it after the measured round trip (p50);
- ``realtime`` (``--realtime S``, 0 to skip): the sim's state-to-command latency
  p50/p99/max (us) over a realtime flight of S seconds at the default rates.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and its own
ROS_DOMAIN_ID from ``--domain`` upwards (default 90; 90-101 stay clear of tests).

Usage: ``.venv/bin/python benchmarks/bench_lockstep.py [--repeat 5] [--duration 20]
[--rates 250 1000] [--realtime 10] [--domain 90]``
"""

import argparse
import json
import os
from pathlib import Path
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Optional, Sequence

from common import env, PAPER, stop
from quad_smc_nn.ros.parameters import ros_args

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
NODES = ('trajectory_node', 'smc_nn_controller_node', 'quad_sim_node')
RTF = re.compile(r'real-time factor ([0-9.]+)')


def spread(values) -> dict:
    """Return median, min, max and the values, rounded."""
    return {'median': round(statistics.median(values), 3), 'min': round(min(values), 3),
            'max': round(max(values), 3), 'runs': [round(v, 3) for v in values]}


def flight(domain: int, params: dict, timeout: float, bag: Optional[str] = None,
           recorder_params: Sequence[str] = ()) -> str:
    """
    Run the three nodes until the sim exits; return the sim's output.

    With ``bag`` a recorder (``mcap_recorder_node``, as the orchestrator starts it) records
    every topic to that folder, and the sim waits for it before it flies; it is stopped
    (SIGINT: it finalizes the bag) after the others.
    """
    merged = {'sim_node.on_finish': 'exit', **PAPER, **params}
    recorder = None
    if bag is not None:
        merged['sim_node.wait_for_recorder'] = 'true'
        recorder = subprocess.Popen(
            [str(VENV / 'bin' / 'mcap_recorder_node'), '--ros-args', '-p', f'output:={bag}',
             '-p', 'discovery_period:=0.05',
             *[a for p in recorder_params for a in ('-p', p)]], env=env(domain),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    others = [subprocess.Popen([str(VENV / 'bin' / node), *ros_args(merged)], env=env(domain),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for node in NODES[:2]]
    try:
        if recorder is not None:  # as the orchestrator: the recorder hears the controller first
            _await_recorder(domain)
        sim = subprocess.run([str(VENV / 'bin' / NODES[2]), *ros_args(merged)], env=env(domain),
                             capture_output=True, text=True, timeout=timeout)
    finally:
        stop(others)
        if recorder is not None:
            recorder.send_signal(signal.SIGINT)
            recorder.wait(timeout=60)
    return sim.stdout + sim.stderr


def _await_recorder(domain: int, timeout: float = 60.0):
    """Wait until the recorder subscribes the controller's and the reference's topics."""
    from bringup_scripts.orchestrator import EARLY_TOPICS, Observer, RECORDER
    observer = Observer(domain)
    try:
        deadline = time.monotonic() + timeout
        while not all(RECORDER in observer.subscribers(t) for t in EARLY_TOPICS):
            if time.monotonic() > deadline:
                raise RuntimeError(f'the recorder did not subscribe {EARLY_TOPICS}')
            time.sleep(0.02)
    finally:
        observer.close()


def lockstep_rtf(domain: int, rate: float, duration: float, recorded: bool = False,
                 recorder_params: Sequence[str] = ()) -> float:
    """
    Return the real-time factor of one lockstep flight at a control rate.

    ``recorded``: with the recorder on; the bag must then hold every sample of every
    per-sample stream (checked as the orchestrator checks it), or this raises.
    """
    params = {'graph.time_mode': 'lockstep', 'sim.duration': f'{duration:.1f}',
              'sim.control_rate': f'{rate:.1f}',
              'sim.physics_rate': f'{max(1000.0, rate):.1f}'}
    with tempfile.TemporaryDirectory(prefix='bench_lockstep_') as folder:
        bag = os.path.join(folder, 'bag') if recorded else None
        out = flight(domain, params, duration * 5 + 60, bag, recorder_params)
        if recorded:
            from bringup_scripts.bag_check import check_samples
            from quad_smc_nn.core.params import SimParams
            check_samples(bag, SimParams(duration=duration, control_rate=rate,
                                         physics_rate=max(1000.0, rate)), 'lockstep')
    found = RTF.findall(out)
    if not found:
        raise RuntimeError(f'no real-time factor in the sim output:\n{out[-2000:]}')
    return float(found[-1])


def realtime_latency(domain: int, duration: float) -> dict:
    """Return the sim's state-to-command latency p50/p99/max (us) of a realtime flight."""
    params = {'graph.time_mode': 'realtime', 'sim.duration': f'{duration:.1f}'}
    cmd = [sys.executable, __file__, '--role', 'diagnostics', '--count', str(int(duration))]
    watcher = subprocess.Popen(cmd, env=env(domain), stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    flight(domain, params, duration * 3 + 60)
    out, _ = watcher.communicate(timeout=30.0)
    return json.loads(out)


# Child processes --------------------------------------------------------------------------

def _spin_until(rclpy, executor, condition, timeout: float):
    deadline = time.monotonic() + timeout
    while rclpy.ok() and not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)


def role_pong(raw: bool):
    """Answer every Odometry on /bench/ping with a JointState of its stamp on /bench/pong."""
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from rclpy.serialization import deserialize_message
    from quad_smc_nn.ros import topics, wire
    from quad_smc_nn.ros.runtime import make_executor
    rclpy.init()
    node = rclpy.create_node('bench_pong')
    qos = topics.qos(topics.ODOM)
    pub = node.create_publisher(JointState, '/bench/pong', qos)
    # The graph's command as a message object (the object path of the comparison).
    reply = deserialize_message(wire.rotor_speeds_to_joint_state_cdr((1.0, 2.0, 3.0, 4.0), 0),
                                JointState)

    def answer(msg):
        if raw:
            pub.publish(wire.rotor_speeds_to_joint_state_cdr(
                (1.0, 2.0, 3.0, 4.0), wire.odometry_cdr_to_state(msg)[0]))
            return
        reply.header.stamp = msg.header.stamp
        pub.publish(reply)
    node.create_subscription(Odometry, '/bench/ping', answer, qos, raw=raw)
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, Exception):  # noqa: B902 - stopping
        pass
    rclpy.try_shutdown()


def role_ping(count: int, raw: bool):
    """Send ``count`` Odometry pings one at a time; print the round trips (us) as JSON."""
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from rclpy.serialization import deserialize_message
    from quad_smc_nn.ros import messages, topics, wire
    from quad_smc_nn.ros.runtime import make_executor
    rclpy.init()
    node = rclpy.create_node('bench_ping')
    qos = topics.qos(topics.ODOM)
    pub = node.create_publisher(Odometry, '/bench/ping', qos)
    state = [0.01 * i for i in range(12)]
    rtts, sent = [], [0.0, 0]
    # The graph's state as a message object (the object path of the comparison).
    odometry = deserialize_message(wire.state_to_odometry_cdr(state, 0.0)[0], Odometry)

    def send():
        sent[1] += 1
        if raw:
            msg = wire.state_to_odometry_cdr(state, sent[1] * 0.004)[0]
        else:
            msg = odometry
            msg.header.stamp = messages.stamp(sent[1] * 0.004)
        sent[0] = time.perf_counter()
        pub.publish(msg)

    def back(msg):
        ns = (wire.joint_state_cdr_to_rotor_speeds(msg, 1e9, JointState)[0] if raw
              else messages.nanoseconds(msg.header.stamp))
        if ns != int(round(sent[1] * 0.004 * 1e9)):
            return
        rtts.append((time.perf_counter() - sent[0]) * 1e6)
        if len(rtts) < count:
            send()
    sub = node.create_subscription(JointState, '/bench/pong', back, qos, raw=raw)
    executor = make_executor()
    executor.add_node(node)
    _spin_until(rclpy, executor, lambda: pub.get_subscription_count() and
                sub.get_publisher_count(), 30.0)
    _spin_until(rclpy, executor, lambda: False, 0.5)
    start = time.monotonic()
    send()
    last = 0
    while rclpy.ok() and len(rtts) < count and time.monotonic() - start < 120.0:
        executor.spin_once(timeout_sec=0.1)
        if len(rtts) == last and time.perf_counter() - sent[0] > 0.5:
            send()  # a lost ping (should not happen: reliable)
        last = len(rtts)
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(rtts[min(100, len(rtts) // 10):]))  # drop the warm-up


def role_diagnostics(count: int):
    """Print the latency values of the sim's last /diagnostics of a flight as JSON."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from quad_smc_nn.ros import topics
    from quad_smc_nn.ros.runtime import make_executor
    rclpy.init()
    node = rclpy.create_node('bench_diagnostics')
    found = {}

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name.startswith('quad_sim_node'):
                values = {kv.key: kv.value for kv in status.values}
                if values.get('state') == 'finished':
                    found.update(values)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                             topics.qos(topics.DIAGNOSTICS))
    executor = make_executor()
    executor.add_node(node)
    _spin_until(rclpy, executor, lambda: bool(found), count * 3 + 60)
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({k: float(found[f'latency_{k}_us']) if found.get(f'latency_{k}_us')
                      else None for k in ('p50', 'p99', 'max')}
                     | {'samples': int(found.get('latency_samples', 0))}))


def ping_pong(domain: int, count: int, raw: bool = False) -> dict:
    """Return round-trip statistics (us) between two processes (raw: CDR bytes)."""
    flag = ['--raw'] if raw else []
    pong = subprocess.Popen([sys.executable, __file__, '--role', 'pong', *flag],
                            env=env(domain))
    try:
        out = subprocess.run([sys.executable, __file__, '--role', 'ping', '--count', str(count),
                              *flag],
                             env=env(domain), capture_output=True, text=True, timeout=180.0)
    finally:
        pong.terminate()
        pong.wait(timeout=10.0)
    rtts = sorted(json.loads(out.stdout))
    pick = lambda q: round(rtts[min(len(rtts) - 1, int(q * len(rtts)))], 1)  # noqa: E731
    return {'samples': len(rtts), 'p50_us': pick(0.5), 'p90_us': pick(0.9),
            'p99_us': pick(0.99), 'min_us': round(rtts[0], 1)}


def main():
    """Run the benchmark and print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--rates', type=float, nargs='+', default=[250.0, 1000.0])
    parser.add_argument('--pings', type=int, default=3000)
    parser.add_argument('--realtime', type=float, default=10.0)
    parser.add_argument('--target', type=float, default=8.0)
    parser.add_argument('--domain', type=int, default=90)
    parser.add_argument('--batch-recorder', action='store_true',
                        help='also fly each run with the recorder under SCHED_BATCH only '
                        '(idle:=false), beside the default (SCHED_IDLE while it keeps up)')
    parser.add_argument('--recorder', action=argparse.BooleanOptionalAction, default=True,
                        help='also fly each run with the recorder on (default)')
    parser.add_argument('--role', choices=('pong', 'ping', 'diagnostics'))
    parser.add_argument('--count', type=int, default=3000)
    parser.add_argument('--raw', action='store_true')
    args = parser.parse_args()
    if args.role == 'pong':
        return role_pong(args.raw)
    if args.role == 'ping':
        return role_ping(args.count, args.raw)
    if args.role == 'diagnostics':
        return role_diagnostics(args.count)

    result = {'cpus': os.cpu_count(), 'python_optimize': sys.flags.optimize,
              'duration_s': args.duration, 'repeat': args.repeat}
    rtts, raw_rtts = [], []
    raw_codec = True  # the graph's per-sample messages are CDR bytes (quad_smc_nn.ros.wire)
    lockstep, recorded = {}, {}
    for rate in args.rates:
        runs, with_recorder, with_batch = [], [], []
        for i in range(args.repeat):
            runs.append(lockstep_rtf(args.domain, rate, args.duration))
            if args.recorder:  # side by side: each flight without, then with the recorder
                with_recorder.append(lockstep_rtf(args.domain, rate, args.duration, True))
            if args.batch_recorder:
                with_batch.append(lockstep_rtf(args.domain, rate, args.duration, True,
                                               ['idle:=false']))
            if i % 2 == 0:  # round trips interleaved with the flights (the machine is shared)
                rtts.append(ping_pong(args.domain + 1, args.pings // 2))
                if raw_codec:
                    raw_rtts.append(ping_pong(args.domain + 1, args.pings // 2, raw=True))
        lockstep[f'{rate:g}_hz'] = spread(runs)
        if with_recorder:
            recorded[f'{rate:g}_hz'] = spread(with_recorder) | {
                'ratio_of_medians': round(statistics.median(with_recorder)
                                          / statistics.median(runs), 3),
                'ratio_per_pair': [round(r / n, 3) for r, n in zip(with_recorder, runs)]}
        if with_batch:
            recorded[f'{rate:g}_hz_batch_only'] = spread(with_batch) | {
                'ratio_of_medians': round(statistics.median(with_batch)
                                          / statistics.median(runs), 3),
                'ratio_per_pair': [round(r / n, 3) for r, n in zip(with_batch, runs)]}
    result['lockstep_rtf'] = lockstep
    if recorded:
        result['lockstep_rtf_recorded'] = recorded
    result['ping_pong'] = {k: round(statistics.median(r[k] for r in rtts), 1)
                           for k in rtts[0]} | {'runs_p50_us': [r['p50_us'] for r in rtts]}
    if raw_rtts:  # the same with the graph's CDR bytes (no rclpy message objects)
        result['ping_pong_cdr_bytes'] = {k: round(statistics.median(r[k] for r in raw_rtts), 1)
                                         for k in raw_rtts[0]}
    rtt = result['ping_pong']['p50_us']
    result['budget'] = {}
    for rate in args.rates:
        cycle = 1e6 / (rate * args.target)
        measured = lockstep[f'{rate:g}_hz']['median']
        result['budget'][f'{rate:g}_hz'] = {
            'cycle_at_target_us': round(cycle, 1), 'round_trip_p50_us': rtt,
            'left_for_python_us': round(cycle - rtt, 1),
            'measured_cycle_us': round(1e6 / (rate * measured), 1),
            'measured_minus_round_trip_us': round(1e6 / (rate * measured) - rtt, 1),
            'rtf_bound_round_trip_only': round(1e6 / (rate * rtt), 2)}
    if args.realtime > 0:
        result['realtime_latency_us'] = realtime_latency(args.domain + 2, args.realtime)
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
