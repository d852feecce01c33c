"""
Benchmark of the graph in realtime (SPEC 11); prints one JSON document.

For each ``--rates`` control rate (1 kHz physics, raised to the control rate above
it) the three nodes fly ``--seconds`` sim seconds with ``graph.time_mode:=realtime``
while an observer node in this process records /quad/odom, /quad/rotor_command,
/clock and /diagnostics with their DDS timestamps (rclpy MessageInfo: the writer's
``source_timestamp``, the observer's ``received_timestamp``, both the system clock of
this machine). One entry per rate:

- ``latency_us``: state-to-command latency p50/p99/max, measured two ways:
  ``sim_diagnostics`` (the sim's final /diagnostics report: odom publish to command
  arrival at the sim, over its last 5000 samples) and ``observer`` (every sample:
  the command's reception at the observer minus the odom's source timestamp at the
  sim, matched by header stamp); ``controller_us`` is the controller's share (the
  command's source timestamp minus the odom's);
- ``clock_jitter_us``: deviation from the physics period of consecutive /clock
  messages (one period apart in stamp): ``at_source`` from their source timestamps
  (the physics thread's own pacing) and ``at_observer`` (the inter-arrival in wall
  time at the observer), p50/p99/max; ``overruns`` from the sim's diagnostics;
- ``lost``: odom published (the sim's ``samples`` + the first state) against
  commands received (the sim's counters; ``commands_lost`` leaves out the answer to
  the last state, which arrives after the final report), and the stamps missing from
  the observer's record (odom, commands, /clock; /clock is best effort by ROS
  convention).

With ``--no-observer`` nothing in this process subscribes (the observer's own Python
callbacks take about half a core at 1 kHz, on the same 2 cores): the entry then has the
sim's final line and ``latency_us.sim_whole_flight``, the sim's histogram of every
state-to-command latency of the flight (10 us bins: p50, p99, max, n).

``ping_pong_cdr_bytes`` (``--pings``, 0 to skip): the DDS round trip between two
processes with the graph's executor, QoS and CDR bytes (``bench_lockstep.ping_pong``),
measured before and after the flights in the same run; each entry's
``p99_over_ping_pong_p99`` is its state-to-command p99 (the sim's whole-flight
histogram without an observer, else its diagnostics) over the ping-pong p99 (the
median of the two measurements): a state-to-command latency is one round trip plus
the controller's work.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and its own
ROS_DOMAIN_ID ``--domain`` or the next (default 80, alternating per flight). ``--priorities``
flies each rate once per ``graph.realtime_priority`` (SCHED_FIFO for every thread of
the three nodes when > 0), one after the other in the same run.

Usage: ``.venv/bin/python benchmarks/bench_realtime.py [--seconds 20] [--rates 250 1000]
[--domain 80] [--no-observer] [--priorities 0 50] [--pings 2000]``
"""

import argparse
import json
import os
from pathlib import Path
import platform
import re
import statistics
import struct
import subprocess
import sys
import threading
import time

from bench_lockstep import ping_pong
from common import env, PAPER, stop
import numpy as np
from quad_smc_nn.ros.parameters import ros_args

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
NODES = ('trajectory_node', 'smc_nn_controller_node', 'quad_sim_node')
TOPICS = ('/quad/odom', '/quad/rotor_command', '/clock', '/diagnostics')
FINAL_LATENCY = re.compile(r'latency p50 (\d+) us, p99 (\d+) us, max (\d+) us over (\d+) states')


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_realtime: {text}', file=sys.stderr, flush=True)


def quantiles(values) -> dict:
    """Return n, p50, p99 and max of values (in us), rounded; None if empty."""
    if len(values) == 0:
        return None
    values = np.asarray(values, dtype=float)
    return {'n': int(values.size), 'p50': round(float(np.percentile(values, 50)), 1),
            'p99': round(float(np.percentile(values, 99)), 1),
            'max': round(float(values.max()), 1)}


def header_ns(data: bytes) -> int:
    """Return the stamp (ns) of a CDR message that starts with a Time (Header, Clock)."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


class Observer:
    """An rclpy node in its own context that records raw messages with their MessageInfo."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from quad_smc_nn.ros import topics
        from quad_smc_nn.bag.reader import message_class
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('bench_realtime_observer', context=self.context)
        types = {'/quad/odom': 'nav_msgs/msg/Odometry',
                 '/quad/rotor_command': 'sensor_msgs/msg/JointState',
                 '/clock': 'rosgraph_msgs/msg/Clock',
                 '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
        self.records = {topic: [] for topic in TOPICS}
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        # /clock is offered best effort; a deep reader queue so this reader drops none.
        deep_best_effort = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.subscriptions = {}
        for topic in TOPICS:
            store = self.records[topic]
            # (MessageInfo callbacks: rclpy 7.1.6's EventsExecutor does not pass them.)
            self.subscriptions[topic] = self.node.create_subscription(
                message_class(types[topic]), topic,
                lambda data, info, store=store: store.append(
                    (data, info['source_timestamp'], info['received_timestamp'])),
                deep_best_effort if topic == topics.CLOCK else deep, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.cpu_start = None
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        self.cpu_start = time.thread_time()
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):  # noqa: B902 - shutting down
            pass
        self.cpu = time.thread_time() - self.cpu_start

    def matched(self) -> bool:
        """Whether odom, command and /clock have a publisher."""
        return all(self.subscriptions[t].get_publisher_count() > 0 for t in TOPICS[:3])

    def final_diagnostics(self) -> dict:
        """Return the key/values of the sim's newest diagnostics status."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message
        for data, _, _ in reversed(list(self.records['/diagnostics'])):
            for status in deserialize_message(data, DiagnosticArray).status:
                if status.name.startswith('quad_sim_node'):
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def close(self):
        """Shut the observer down; return the CPU seconds of its spin thread."""
        self.context.try_shutdown()
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        return getattr(self, 'cpu', None)


def first_by_stamp(records) -> dict:
    """Return stamp ns -> (source ts, received ts) of the first message of each stamp."""
    out = {}
    for data, source, received in records:
        out.setdefault(header_ns(data), (source, received))
    return out


def analyse(obs: Observer, diag: dict, rate: float, physics: float, seconds: float) -> dict:
    """Return the latency, jitter and loss figures of one flight."""
    odom = first_by_stamp(obs.records['/quad/odom'])
    command = first_by_stamp(obs.records['/quad/rotor_command'])
    clock = first_by_stamp(obs.records['/clock'])
    clock.pop(0, None)  # the sim's /clock = 0 while it waits for the graph
    common = sorted(set(odom) & set(command))
    latency = [(command[s][1] - odom[s][0]) / 1e3 for s in common]
    controller = [(command[s][0] - odom[s][0]) / 1e3 for s in common]
    period_ns = round(1e9 / physics)
    stamps = np.array(sorted(clock), dtype=np.int64)
    source = np.array([clock[s][0] for s in stamps], dtype=np.int64)
    received = np.array([clock[s][1] for s in stamps], dtype=np.int64)
    # Consecutive physics steps only: a /clock lost on the way is loss, not jitter.
    step = np.abs(np.diff(stamps) - period_ns) < period_ns // 10
    at_source = np.abs(np.diff(source)[step] - period_ns) / 1e3
    at_observer = np.abs(np.diff(received)[step] - period_ns) / 1e3
    samples = int(round(seconds * rate))
    odom_lost_at_observer = max(0, samples + 1 - len(odom))
    expected_clock = int(round(seconds * physics))
    published = int(diag['samples']) + 1 if diag.get('samples') else None
    received_count = int(diag['commands_received']) if diag.get('commands_received') else None
    return {
        'observer_received': {t: len(obs.records[t]) for t in TOPICS},
        'latency_us': {
            'sim_diagnostics': {
                'n': int(diag['latency_samples']) if diag.get('latency_samples') else None,
                **{k: float(diag[f'latency_{k}_us']) if diag.get(f'latency_{k}_us') else None
                   for k in ('p50', 'p99', 'max')}},
            'observer': quantiles(latency),
            'controller_us': quantiles(controller)},
        'clock_jitter_us': {'period_us': period_ns / 1e3, 'at_source': quantiles(at_source),
                            'at_observer': quantiles(at_observer),
                            'overruns': int(diag.get('overruns') or 0)},
        'lost': {
            'odom_published': published, 'commands_received': received_count,
            # The final report goes out with the last state, before its answer arrives.
            'commands_lost': (published - 1 - received_count
                              if published is not None and received_count is not None
                              else None),
            'commands_rejected': int(diag.get('commands_rejected') or 0),
            'command_timeouts': int(diag.get('command_timeouts') or 0),
            'observer_odom_missing': odom_lost_at_observer,
            'observer_commands_missing': sum(1 for s in odom if s not in command),
            'observer_clock_missing': max(0, expected_clock - len(stamps))},
    }


def flight(domain: int, rate: float, seconds: float, observe: bool, timeout: float,
           priority: int = 0) -> dict:
    """Fly the graph in realtime at one control rate; return its entry."""
    physics = max(1000.0, rate)
    params = {**PAPER, 'graph.time_mode': 'realtime', 'graph.realtime_priority': priority,
              'sim.control_rate': f'{rate:.1f}',
              'sim.physics_rate': f'{physics:.1f}', 'sim.duration': f'{seconds:.1f}',
              'sim_node.on_finish': 'exit',
              'sim_node.wait_for_subscribers': 2 if observe else 1}
    obs = Observer(domain) if observe else None
    cpu0 = time.process_time()
    others = [subprocess.Popen([str(VENV / 'bin' / node), *ros_args(params)], env=env(domain),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for node in NODES[:2]]
    sim_out = ''
    try:
        sim = subprocess.Popen([str(VENV / 'bin' / NODES[2]), *ros_args(params)],
                               env=env(domain), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        try:
            sim_out, _ = sim.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim_out, _ = sim.communicate()
            log(f'{rate:g} Hz: the sim did not finish within {timeout:g} s')
        time.sleep(0.5)  # the final /diagnostics and the last commands
    finally:
        stop(others)
    entry = {'control_hz': rate, 'physics_hz': physics, 'sim_s': seconds,
             'realtime_priority': priority, 'sim_exit_code': sim.returncode}
    final = [line for line in sim_out.splitlines() if 'flight finished' in line]
    entry['sim_final_line'] = final[-1].split('] ', 2)[-1] if final else None
    if obs is None:
        found = FINAL_LATENCY.search(entry['sim_final_line'] or '')
        if found:
            entry['latency_us'] = {'sim_whole_flight': {
                'n': int(found.group(4)), 'p50': float(found.group(1)),
                'p99': float(found.group(2)), 'max': float(found.group(3))}}
        entry['note'] = ("no observer: the sim's final line only (its whole-flight latency "
                         'histogram, 10 us bins)')
        return entry
    diag = obs.final_diagnostics()
    thread_cpu = obs.close()
    entry.update(analyse(obs, diag, rate, physics, seconds))
    entry['observer_cpu_s'] = round(thread_cpu if thread_cpu is not None
                                    else time.process_time() - cpu0, 3)
    entry['sim_diagnostics'] = diag
    return entry


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seconds', type=float, default=20.0, help='sim seconds per rate')
    parser.add_argument('--rates', type=float, nargs='+', default=[250.0, 1000.0],
                        help='control rates, Hz')
    parser.add_argument('--domain', type=int, default=80, help='first ROS_DOMAIN_ID')
    parser.add_argument('--no-observer', action='store_true',
                        help="no observer node (the sim's final line only)")
    parser.add_argument('--priorities', type=int, nargs='+', default=[0],
                        help='graph.realtime_priority values flown at each rate, side by side '
                        '(0: the default scheduler; e.g. 0 50)')
    parser.add_argument('--pings', type=int, default=2000,
                        help='round trips of the ping-pong, before and after the flights '
                        '(0: none)')
    args = parser.parse_args()

    pings = []
    if args.pings:
        log(f'ping-pong (CDR bytes), {args.pings} round trips')
        pings.append(ping_pong(args.domain + 2, args.pings, raw=True))
    entries = []
    cases = [(rate, priority) for rate in args.rates for priority in args.priorities]
    for i, (rate, priority) in enumerate(cases):
        domain = args.domain + i % 2  # two, alternating: each flight's nodes are gone first
        log(f'{rate:g} Hz control, realtime_priority {priority}, {args.seconds:g} s sim '
            f'(domain {domain})')
        entries.append(flight(domain, rate, args.seconds, not args.no_observer,
                              timeout=3.0 * args.seconds + 60.0, priority=priority))
    result = {
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'processor': platform.machine(),
                    'load_avg': [round(x, 2) for x in os.getloadavg()]},
        'target': 'SPEC 11: 1 kHz control, state-to-command latency p99 < 1 ms, no lost '
                  'messages; issue 18: p99 at most 3x the ping-pong p99',
        'realtime': entries,
    }
    if args.pings:
        log(f'ping-pong (CDR bytes) again, {args.pings} round trips')
        pings.append(ping_pong(args.domain + 2, args.pings, raw=True))
        p99 = statistics.median(p['p99_us'] for p in pings)
        result['ping_pong_cdr_bytes'] = {'runs': pings, 'p99_us_median': p99}
        for entry in entries:
            latency = entry.get('latency_us') or {}
            flight_p99 = (latency.get('sim_whole_flight') or latency.get('sim_diagnostics')
                          or {}).get('p99')
            entry['p99_over_ping_pong_p99'] = (round(flight_p99 / p99, 2)
                                               if flight_p99 and p99 else None)
    result['machine']['load_avg_after'] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
