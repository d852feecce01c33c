"""
Benchmark of mcap_recorder_node: loss-free message rate and CPU share; prints JSON.

For each ``--rates`` total rate (messages per second over all topics) a fresh
``mcap_recorder_node`` records a publisher process that sends the graph's message
types as the graph serializes them (``quad_smc_nn.ros.wire``: odom, rotor command,
telemetry, control inputs, reference, /clock) with the graph's QoS
(``quad_smc_nn.ros.topics.qos``) for ``--seconds`` wall seconds, pre-serialized so the
publisher is not the bottleneck,
and waits until the reliable ones are acknowledged. Per rate:

- ``sent``/``recorded``/``lost`` per topic (the bag counted with
  ``quad_smc_nn.bag.reader.summary``); ``lost_reliable`` excludes /clock (best effort by ROS
  convention, so a loss there is allowed but still reported);
- ``achieved_rate``: messages the publisher actually sent per second of its loop
  (``publisher_limited`` when under 95 % of the requested rate);
- ``recorder_cpu``: the recorder's utime + stime (/proc/<pid>/stat) over the window
  from the first message sent to the last one acknowledged, over that wall time
  (1.0 = one full core).

``max_lossless_rate`` is the highest requested rate with no message lost on any topic
(and ``max_lossless_rate_reliable`` ignoring /clock). Every process runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of ``--domain`` .. +3.

Usage: ``.venv/bin/python benchmarks/bench_recorder.py [--rates 1000 2000 4000 8000 16000]
[--seconds 5] [--executor events] [--domain 82]``
"""

import argparse
import json
import os
from pathlib import Path
import platform
import signal
import subprocess
import sys
import tempfile
import time

from common import stop  # noqa: I100 (benchmarks/)
from quad_smc_nn.bag.reader import summary
from quad_smc_nn.core.trajectories import Circle
from quad_smc_nn.procs import cpu_seconds
from quad_smc_nn.ros import topics, wire
from quad_smc_nn.ros.parameters import ros_args

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
# topic -> (type name, reliable, the CDR bytes of sample i); /clock is best effort (ROS's QoS).
TELEMETRY = wire.TelemetryEncoder(('stamp', 'eps_z', 'w_z', 'u1'))
MESSAGES = {
    topics.ODOM: ('nav_msgs/msg/Odometry', True,
                  lambda i: wire.state_to_odometry_cdr([0.001 * i] * 12, i * 0.004)[0]),
    topics.COMMAND: ('sensor_msgs/msg/JointState', True,
                     lambda i: wire.rotor_speeds_to_joint_state_cdr((800.0,) * 4, i * 4_000_000)),
    topics.TELEMETRY: ('std_msgs/msg/Float64MultiArray', True,
                       lambda i: TELEMETRY({'gains': (1.0, 40.0), 'demand': (19.6,)}, i * 0.004)),
    topics.CONTROL_INPUTS: ('geometry_msgs/msg/WrenchStamped', True,
                            lambda i: wire.inputs_to_wrench_cdr((19.6, 0.0, 0.0, 0.0), 0.45,
                                                                i * 0.004)),
    topics.REFERENCE: ('trajectory_msgs/msg/MultiDOFJointTrajectory', True,
                       lambda i: wire.reference_to_trajectory_cdr(Circle().sample(i * 0.004),
                                                                  i * 0.004)),
    topics.CLOCK: ('rosgraph_msgs/msg/Clock', False, lambda i: wire.clock_cdr(i * 0.004)),
}


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_recorder: {text}', file=sys.stderr, flush=True)


def env(domain: int) -> dict:
    """Return the environment of a benchmark process in ``domain``."""
    out = dict(os.environ)
    out.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=str(VENV), PYTHONUNBUFFERED='1',
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get(
                   'PYTHONPATH')])))
    return out


def publish(rate: float, seconds: float) -> None:
    """Publish the known messages at ``rate`` in total (the child process); print JSON."""
    import rclpy
    from rclpy.duration import Duration
    from quad_smc_nn.bag.reader import message_class
    from quad_smc_nn.ros.topics import qos
    rclpy.init()
    node = rclpy.create_node('bench_recorder_publisher')
    publishers = {t: node.create_publisher(message_class(MESSAGES[t][0]), t, qos(t))
                  for t in MESSAGES}
    deadline = time.monotonic() + 30.0
    while not all(p.get_subscription_count() for p in publishers.values()):
        if time.monotonic() > deadline:
            raise SystemExit('no subscriber matched every publisher within 30 s')
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.3)  # let the recorder finish subscribing (QoS adaptation, channels)
    per_topic = rate / len(MESSAGES)
    count = max(1, int(round(per_topic * seconds)))
    payloads = {t: [encode(i) for i in range(count)] for t, (_, _, encode) in MESSAGES.items()}
    print('start', flush=True)
    start = time.monotonic()
    for i in range(count):
        for topic, publisher in publishers.items():
            publisher.publish(payloads[topic][i])
        delay = start + (i + 1) / per_topic - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    loop = time.monotonic() - start
    acked = all(publisher.wait_for_all_acked(Duration(seconds=20))
                for topic, publisher in publishers.items() if MESSAGES[topic][1])
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps({'sent': {t: count for t in MESSAGES}, 'loop_s': loop,
                      'acked': acked}), flush=True)


def measure(rate: float, seconds: float, domain: int, executor: str, folder: str) -> dict:
    """Record one rate; return its entry."""
    bag = os.path.join(folder, f'bag_{int(rate)}')
    recorder = subprocess.Popen(
        [os.path.join(os.path.dirname(sys.executable), 'mcap_recorder_node'),
         *ros_args({'output': bag, 'discovery_period': 0.1, 'executor': executor})],
        cwd=ROOT, env=env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    child = subprocess.Popen([sys.executable, __file__, '--child-publish', str(rate),
                              str(seconds)], cwd=ROOT, env=env(domain),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cpu0 = wall0 = None
    result = None
    try:
        deadline = time.monotonic() + seconds + 90.0
        for line in child.stdout:
            if line.strip() == 'start':
                cpu0, wall0 = cpu_seconds(recorder.pid), time.monotonic()
            elif line.startswith('{'):
                cpu1, wall1 = cpu_seconds(recorder.pid), time.monotonic()
                result = json.loads(line)
            if time.monotonic() > deadline:
                break
        child.wait(timeout=30.0)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        recorder.send_signal(signal.SIGINT)
        try:
            output = recorder.communicate(timeout=30.0)[0]
        except subprocess.TimeoutExpired:
            stop([recorder])
            output = 'the recorder did not exit within 30 s of SIGINT'
    if result is None or cpu0 is None:
        return {'rate': rate, 'error': 'publisher failed', 'publisher_stderr':
                child.stderr.read()[-2000:], 'recorder_output': output[-2000:]}
    info = summary(bag)
    recorded = {t: info['topics'].get(t, {}).get('count', 0) for t in result['sent']}
    lost = {t: result['sent'][t] - recorded[t] for t in result['sent']}
    sent_total = sum(result['sent'].values())
    return {
        'rate': rate, 'seconds': seconds, 'sent_total': sent_total,
        'achieved_rate': round(sent_total / result['loop_s'], 1),
        'publisher_limited': sent_total / result['loop_s'] < 0.95 * rate,
        'acked': result['acked'], 'sent': result['sent'], 'recorded': recorded,
        'lost': lost, 'lost_total': sum(lost.values()),
        'lost_reliable': sum(v for t, v in lost.items() if MESSAGES[t][1]),
        'recorder_cpu': {'cpu_s': round(cpu1 - cpu0, 3), 'wall_s': round(wall1 - wall0, 3),
                         'share': round((cpu1 - cpu0) / (wall1 - wall0), 3)},
        'bag_bytes': info['size_bytes'], 'finalized': info['finalized'],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--rates', type=float, nargs='+', default=[1000.0, 2000.0, 4000.0,
                                                                   8000.0, 16000.0],
                        help='total message rates (all topics), msg/s')
    parser.add_argument('--seconds', type=float, default=5.0, help='wall seconds per rate')
    parser.add_argument('--executor', default='events', choices=('events', 'single'),
                        help="the recorder's executor parameter")
    parser.add_argument('--domain', type=int, default=82, help='first ROS_DOMAIN_ID')
    parser.add_argument('--child-publish', nargs=2, type=float, metavar=('RATE', 'SECONDS'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_publish:
        publish(*args.child_publish)
        return

    entries = []
    with tempfile.TemporaryDirectory(prefix='bench_recorder_') as folder:
        for i, rate in enumerate(args.rates):
            log(f'{rate:g} msg/s for {args.seconds:g} s (domain {args.domain + i % 4})')
            entries.append(measure(rate, args.seconds, args.domain + i % 4, args.executor,
                                   folder))
    ok = [e['rate'] for e in entries if e.get('lost_total') == 0 and e.get('acked')]
    ok_reliable = [e['rate'] for e in entries if e.get('lost_reliable') == 0 and e.get('acked')]
    print(json.dumps({
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'processor': platform.machine(),
                    'load_avg': [round(x, 2) for x in os.getloadavg()]},
        'executor': args.executor, 'topics': list(MESSAGES),
        'max_lossless_rate': max(ok) if ok else None,
        'max_lossless_rate_reliable': max(ok_reliable) if ok_reliable else None,
        'rates': entries,
    }, indent=2))


if __name__ == '__main__':
    main()
