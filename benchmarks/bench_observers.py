"""
Observers against the flight (issue 27, SPEC 9); prints one JSON document.

Side by side in one run, each a ``quad_bringup run`` of the default scenario:

- ``realtime``: a flight of ``--realtime`` s unfrozen, then one whose recorder is frozen
  (SIGSTOP) ``--freeze`` s from ``--at`` s wall into the flight: exit code, the sim's
  state-to-command latency p50/p99/max, real-time factor and overruns, the vehicle's
  RMSE 3D after 10 s (the evaluation of what is there), the states in the bag and the
  recorder's gap line;
- ``foreign`` (in ``realtime``): the same flight beside a foreign subscriber that asks
  for reliable keep-all on /quad/odom and /clock and is never spun (it never reads),
  with the graph's CPU seconds (its four node processes, from ``/proc``) beside those of
  the unfrozen flight;
- ``lockstep``: the same for a lockstep flight of ``--lockstep`` s: exit code, wall time,
  the distinct odometry stamps in the bag;
- ``full_disk`` (unless ``--no-disk``): realtime and lockstep flights recording onto a
  ``--disk`` tmpfs in a mount namespace of their own (``unshare``): the recorder's line
  when the disk filled, where the flight ended, and what each reader reads of the bag.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID
``--domain`` (default 95; 90-101 stay clear of the tests).

Usage: ``.venv/bin/python benchmarks/bench_observers.py [--realtime 30] [--lockstep 60]
[--freeze 10] [--at 8] [--disk 6m]``
"""

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from common import env
from quad_smc_nn import procs
from quad_smc_nn.bag import reader
from quad_smc_nn.ros import topics, wire

BIN = os.path.dirname(sys.executable)
DISK_SCRIPT = """size=$1; mnt=$2; out=$3; shift 3
mount -t tmpfs -o size="$size" tmpfs "$mnt" || exit 97
"$@"; rc=$?
cp -a "$mnt/." "$out/" 2>/dev/null
exit $rc
"""


def _argv(out, domain, *args):
    return [os.path.join(BIN, 'quad_bringup'), 'run', '--out', out, '--quiet', '--no-plots',
            '--domain-id', str(domain), *args]


def _freeze(out, proc, at, hold):
    """Freeze the run's recorder ``hold`` s, ``at`` s wall after its flight started."""
    log = os.path.join(out, 'logs', 'quad_sim_node.log')
    while not (os.path.exists(log) and 'flight starts' in open(log).read()):
        if proc.poll() is not None:
            return
        time.sleep(0.05)
    time.sleep(at)
    pid = [p.pid for p in procs.processes()
           if 'mcap_recorder_node' in ' '.join(p.argv) and out in ' '.join(p.argv)][0]
    os.kill(pid, signal.SIGSTOP)
    time.sleep(hold)
    os.kill(pid, signal.SIGCONT)


def _sim_figures(run_dir):
    text = open(os.path.join(run_dir, 'logs', 'quad_sim_node.log')).read()
    line = [x for x in text.splitlines() if 'flight finished' in x]
    if not line:
        return {'flight_finished': None}
    line = line[-1]
    pick = lambda pattern: re.search(pattern, line).group(1)  # noqa: E731
    return {'flight_finished_at_s': float(pick(r'at t = ([\d.]+) s')),
            'real_time_factor': float(pick(r'real-time factor ([\d.]+)')),
            'overruns': int(pick(r'overruns (\d+)')),
            'latency_p50_us': int(pick(r'p50 (\d+) us')),
            'latency_p99_us': int(pick(r'p99 (\d+) us')),
            'latency_max_us': int(pick(r'max (\d+) us'))}


def _bag_figures(run_dir):
    bag = os.path.join(run_dir, 'bag')
    info = reader.summary(bag)
    odom = reader.iter_raw(bag, topics=[topics.ODOM], ordered=False)
    stamps = {wire.header_stamp_ns(m.data) for m in odom}
    record = info['record'] or {'complete': None, 'gaps': [], 'write_error': ''}
    missing = {}
    for gap in record['gaps']:
        missing[gap['topic']] = missing.get(gap['topic'], 0) + gap['missing']
    figures = {'finalized': info['finalized'], 'messages': info['message_count'],
               'odom_stamps': len(stamps), 'record_complete': record['complete'],
               'missing_by_topic': missing, 'write_error': record['write_error']}
    metrics = os.path.join(run_dir, 'eval', os.listdir(os.path.join(run_dir, 'eval'))[0],
                           'metrics.json') if os.path.isdir(os.path.join(run_dir, 'eval')) else ''
    if metrics and os.path.exists(metrics):
        tracking = json.load(open(metrics))['tracking']
        figures['rmse_3d_after_10s_m'] = (tracking['after_transient'] or {}).get('rmse_3d')
    return figures


def _lines(stderr):
    return [x for x in stderr.splitlines() if 'record incomplete' in x or 'stopped' in x
            or 'writing stopped' in x]


NEVER_READS = """import time, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
rclpy.init(); node = rclpy.create_node('never_reads')
qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_ALL,
                 reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(Odometry, '/quad/odom', lambda m: None, qos)
node.create_subscription(Clock, '/clock', lambda m: None, qos)
print('subscribed', flush=True); time.sleep(3600)
"""
NODES = ('quad_sim_node', 'smc_nn_controller_node', 'trajectory_node', 'mcap_recorder_node')


def _cpu_s(pid):
    """User + system CPU seconds of process ``pid`` (or None once it has ended)."""
    try:
        return procs.cpu_seconds(pid)
    except (OSError, IndexError):
        return None


def _graph_cpu(out, proc):
    """Sample the graph's node processes until ``proc`` ends; return CPU seconds by node."""
    last = {}
    while proc.poll() is None:
        for p in procs.processes():
            line = ' '.join(p.argv)
            names = [n for n in NODES if n in line]
            if out in line and names:
                cpu = _cpu_s(p.pid)
                if cpu is not None:
                    last[p.pid] = (names[0], cpu)
        time.sleep(0.2)
    by_node = {n: round(sum(c for m, c in last.values() if m == n), 1) for n in NODES}
    return {'total': round(sum(by_node.values()), 1), **by_node}


def flight(args, mode, duration, freeze, foreign=False):
    """Fly one run (recorder frozen, or a reader that never reads, or neither)."""
    out = tempfile.mkdtemp(prefix=f'bench_observers_{mode}_')
    run = os.path.join(out, 'run')
    extra = ['--time-mode', 'realtime'] if mode == 'realtime' else []
    reader_proc = None
    if foreign:
        reader_proc = subprocess.Popen([sys.executable, '-c', NEVER_READS],
                                       env=env(args.domain), stdout=subprocess.PIPE, text=True)
        assert reader_proc.stdout.readline().strip() == 'subscribed'
    start = time.monotonic()
    proc = subprocess.Popen(_argv(run, args.domain, *extra, '--duration', str(duration)),
                            env=env(args.domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        if freeze:
            _freeze(run, proc, args.at, args.freeze)
        cpu = _graph_cpu(run, proc)
        _, stderr = proc.communicate(timeout=10 * duration + 120)
    finally:
        if reader_proc is not None:
            reader_proc.kill()
            reader_proc.wait()
    result = {'recorder_frozen_s': args.freeze if freeze else 0,
              'reader_that_never_reads': foreign, 'exit_code': proc.returncode,
              'wall_s': round(time.monotonic() - start, 2), 'graph_cpu_s': cpu,
              **_sim_figures(run), **_bag_figures(run), 'lines': _lines(stderr)}
    shutil.rmtree(out, ignore_errors=True)
    return result


def full_disk(args, mode, duration):
    """Fly onto a small tmpfs; return when the disk filled and what the bag holds."""
    out = tempfile.mkdtemp(prefix=f'bench_observers_disk_{mode}_')
    mount, copied = os.path.join(out, 'disk'), os.path.join(out, 'copied')
    os.makedirs(mount)
    os.makedirs(copied)
    extra = ['--time-mode', 'realtime'] if mode == 'realtime' else []
    unshare = ['unshare', '--mount'] + ([] if os.geteuid() == 0 else ['--map-root-user'])
    argv = _argv(os.path.join(mount, 'run'), args.domain, *extra, '--duration', str(duration),
                 '--no-space-check')
    done = subprocess.run([*unshare, 'sh', '-c', DISK_SCRIPT, 'sh', args.disk, mount, copied,
                           *argv], env=env(args.domain), capture_output=True, text=True,
                          timeout=10 * duration + 120)
    run = os.path.join(copied, 'run')
    recorder = open(os.path.join(run, 'logs', 'mcap_recorder_node.log')).read()
    filled = [x for x in recorder.splitlines() if 'cannot be written' in x]
    bag = os.path.join(run, 'bag')
    with open(os.path.join(bag, os.path.basename(reader.mcap_file(bag))), 'rb') as stream:
        from mcap.reader import make_reader
        mcap_count = sum(1 for _ in make_reader(stream).iter_messages())
    from rosbags.rosbag2 import Reader
    with Reader(bag) as rosbag:
        rosbags_count = sum(1 for _ in rosbag.messages())
    result = {'disk': args.disk, 'exit_code': done.returncode, **_sim_figures(run),
              'disk_filled': filled[0].split(']: ', 1)[-1] if filled else None,
              'bag': _bag_figures(run), 'read_by': {'quad_smc_nn': reader.summary(bag)[
                  'message_count'], 'mcap': mcap_count, 'rosbags': rosbags_count},
              'lines': _lines(done.stderr)}
    shutil.rmtree(out, ignore_errors=True)
    return result


def main():
    """Run the flights and print the JSON document."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--realtime', type=float, default=30.0)
    parser.add_argument('--lockstep', type=float, default=60.0)
    parser.add_argument('--freeze', type=float, default=10.0)
    parser.add_argument('--at', type=float, default=8.0, help='freeze this long (wall s) '
                        'after the flight started (lockstep: a tenth of it)')
    parser.add_argument('--disk', default='6m')
    parser.add_argument('--no-disk', action='store_true')
    parser.add_argument('--domain', type=int, default=95)
    args = parser.parse_args()
    report = {'realtime': {'unfrozen': flight(args, 'realtime', args.realtime, False),
                           'frozen': flight(args, 'realtime', args.realtime, True),
                           'foreign': flight(args, 'realtime', args.realtime, False, True)}}
    at, args.at = args.at, args.at / 10.0
    report['lockstep'] = {'unfrozen': flight(args, 'lockstep', args.lockstep, False),
                          'frozen': flight(args, 'lockstep', args.lockstep, True)}
    args.at = at
    if not args.no_disk:
        report['full_disk'] = {'realtime': full_disk(args, 'realtime', 20.0),
                               'lockstep': full_disk(args, 'lockstep', 30.0)}
    print(json.dumps(report, indent=1, default=str))


if __name__ == '__main__':
    main()
