"""
Per-cycle CPU budget of the graph in lockstep (issue 18); prints one JSON document.

Runs ``quad_bringup study --paper`` (lockstep, recorder on, evaluation in a worker as
in every study) for ``--trajectories`` (default two, so that the first bag is
evaluated while the second flies) and reads the CPU time (utime + stime, /proc) of
every thread of every process of the run (the recorder, the trajectory node, the
controller, the sim, the orchestrator and the evaluation workers) each time the sim
reports its sim time on /diagnostics (once a wall second; looked for every
``--period`` s).

- ``per_cycle_us``: per process, the CPU time per control cycle while the graph flies
  (sim time ``--skip`` s to the end of each flight), split into the Python thread that
  runs the executor (``python``) and the middleware's own threads (``dds``: Fast DDS
  receive, event and transport threads); the evaluation workers' total CPU over the
  cycles of the flights they evaluated;
- with ``--profile`` (a second study of the same runs), ``python_shares``: where each
  node's Python thread spends it, from ``py-spy`` samples (``--rate`` Hz, nonblocking)
  classified by the innermost frame that names a part: MCAP writing (the recorder's
  writer and the mcap library), take and deserialize (the CDR decoders, the take
  loops), serialize and publish (building messages, the CDR encoders, rclpy's
  publish: the middleware's synchronous write to every reader), the core's math
  (``quad_smc_nn.core``), the executor (rclpy's C++ EventsExecutor: waiting on the
  wait set, taking, dispatching; a sample whose innermost Python frame is the spin
  loop), node logic (the node, the rest of ``quad_smc_nn`` and rclpy), other. py-spy
  counts a thread while it is runnable (on a CPU or waiting for one), not only while it
  runs: on a busy machine the executor's share includes the wait for a CPU after each
  wake-up.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID
``--domain`` (default 87).

Usage: ``.venv/bin/python benchmarks/bench_cycle.py [--duration 30] [--profile]
[--trajectories circle spiral] [--rate 200] [--domain 87]``
"""

import argparse
import collections
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from common import env
from quad_smc_nn.procs import processes, stat_fields, thread_files

VENV = Path(sys.prefix)
TICK = os.sysconf('SC_CLK_TCK')
NODES = ('mcap_recorder_node', 'trajectory_node', 'smc_nn_controller_node', 'quad_sim_node')
# py-spy frame -> part, by the first pattern (in this order) the frame matches; a sample
# counts for the part of its innermost frame that matches one.
PARTS = (
    ('mcap writing', re.compile(r'bag/writer\.py|mcap/')),
    ('take and deserialize', re.compile(r'cdr_to_\w* \(|ros/take\.py|deserialize_message|'
                                        r'rclpy/subscription\.py|take_all \(')),
    ('serialize and publish', re.compile(r'rclpy/publisher\.py|serialize_message|'
                                         r'ros/wire\.py|ros/markers\.py|_msgs/msg/')),
    ('core math', re.compile(r'quad_smc_nn/core/')),
    ('executor (C++: wait, take, dispatch)', re.compile(
        r'ros/runtime\.py|rclpy/executors\.py|rclpy/experimental|rclpy/context\.py|'
        r'rclpy/utilities\.py')),
    ('node logic', re.compile(r'quad_sim_node/|smc_nn_controller_node/|trajectory_node/|'
                              r'mcap_recorder_node/|quad_smc_nn/|rclpy/')),
)


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_cycle: {text}', file=sys.stderr, flush=True)


def _children() -> dict:
    """Return {pid: ppid} of every process."""
    return {p.pid: p.ppid for p in processes()}


def _descendants(root: int) -> list:
    parents = _children()
    tree, frontier = [], [root]
    while frontier:
        pid = frontier.pop()
        tree.append(pid)
        frontier += [p for p, parent in parents.items() if parent == pid]
    return tree


def _role(pid: int, root: int):
    """Return the process's part of the run, or None for a helper (the resource tracker)."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            argv = f.read().split(b'\0')
    except OSError:
        return None
    text = b' '.join(argv).decode(errors='replace')
    if pid == root:
        return 'orchestrator'
    for node in NODES:
        if f'/{node}' in text:
            return node
    if 'multiprocessing.spawn' in text:  # a pool's worker (quad_smc_nn/workers.py)
        return 'evaluation worker'
    return None


def _threads(pid: int) -> dict:
    """Return {tid: (name, cpu seconds)} of a process's threads."""
    found = {}
    for tid, raw in thread_files(pid, 'stat').items():
        text = raw.decode(errors='replace')
        name = text[text.index('(') + 1:text.rindex(')')]
        fields = stat_fields(text)
        found[tid] = (name, (int(fields[11]) + int(fields[12])) / TICK)
    return found


class _DiagnosticsTimeReader:
    """quad_smc_nn.ros.clock_reader.DiagnosticsTimeReader, for checkouts that lack it."""

    def __init__(self, context, name: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from quad_smc_nn.ros import topics
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False)
        self._sub = self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                                  lambda m: None, topics.qos(topics.DIAGNOSTICS))
        self._type, self._ns = DiagnosticArray, 0

    def now(self) -> int:
        while True:
            taken = self._sub.handle.take_message(self._type, False)
            if taken is None:
                return self._ns
            msg = taken[0]
            if any(s.name.startswith('quad_sim_node') for s in msg.status):
                self._ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Sampler(threading.Thread):
    """Sample every thread's CPU time of a run, with the sim time, every ``period`` s."""

    def __init__(self, root: int, domain: int, period: float):
        super().__init__(daemon=True)
        import rclpy
        try:
            from quad_smc_nn.ros.clock_reader import DiagnosticsTimeReader
        except ImportError:  # an older checkout measured with this benchmark (before/after)
            DiagnosticsTimeReader = _DiagnosticsTimeReader  # noqa: N806
        self.root, self.period = root, period
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        # Sim time from the sim's /diagnostics (1 Hz), not /clock: one more /clock reader
        # would cost the sim a send per cycle, and this measures the graph as it runs.
        self.clock = DiagnosticsTimeReader(self.context, 'bench_cycle_observer')
        self.samples = []  # (sim s, {pid: (role, {tid: (name, cpu)})})
        self.stop = threading.Event()

    def run(self):
        roles, last = {}, None
        while not self.stop.is_set():
            sim = self.clock.now() * 1e-9
            if sim != last:  # a new /diagnostics: the CPU times at this sim time
                last, snapshot = sim, {}
                for pid in _descendants(self.root):
                    if pid not in roles:
                        roles[pid] = _role(pid, self.root)
                    if roles[pid] is not None:
                        snapshot[pid] = (roles[pid], _threads(pid))
                self.samples.append((sim, snapshot))
            self.stop.wait(self.period)

    def close(self):
        import rclpy
        self.stop.set()
        self.join()
        self.clock.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def budget(samples, skip: float, duration: float, rate: float) -> dict:
    """Return CPU per control cycle (us) per role, in the flights' steady windows."""
    cpu = collections.defaultdict(lambda: collections.defaultdict(float))
    flights = []  # (start index, end index) of each flight's window
    start = None
    for i, (sim, _) in enumerate(samples):
        if start is not None and (sim >= duration - 0.05 or sim < samples[i - 1][0]):
            if i - 1 > start:  # the window ends at the report before the final one
                flights.append((start, i - 1))
            start = None
        if start is None and skip <= sim < duration - 0.05:
            start = i
    if start is not None and len(samples) - 1 > start:
        flights.append((start, len(samples) - 1))
    cycles = 0.0
    for first, last in flights:
        cycles += (samples[last][0] - samples[first][0]) * rate
        before, after = samples[first][1], samples[last][1]
        for pid, (role, threads) in after.items():
            if role == 'evaluation worker' or pid not in before:
                continue
            main = threads.get(pid, ('', 0.0))[0]
            for tid, (name, seconds) in threads.items():
                old = before[pid][1].get(tid, (name, 0.0))[1]
                # Python's threads keep the process's name; the middleware names its own.
                kind = 'python' if name == main else 'dds'
                cpu[role][kind] += seconds - old
    # The evaluation workers: all they spent, over every cycle they evaluated.
    worker = {}
    for _, snapshot in samples:
        for pid, (role, threads) in snapshot.items():
            if role == 'evaluation worker':
                worker[pid] = sum(s for _, s in threads.values())
    out = {role: {k: round(v / cycles * 1e6, 1) for k, v in kinds.items()}
           for role, kinds in cpu.items()}
    for parts in out.values():
        parts['total'] = round(sum(parts.values()), 1)
    total_cycles = len(flights) * duration * rate
    out['evaluation worker'] = {'total': round(sum(worker.values()) / total_cycles * 1e6, 1)}
    return {'cycles_measured': round(cycles), 'flights': len(flights), 'per_cycle_us': out}


def _stop(spies):
    """Stop py-spy recorders (SIGINT: each writes what it sampled)."""
    for spy in spies:
        spy.send_signal(signal.SIGINT)
    for spy in spies:
        try:
            spy.wait(timeout=30)
        except subprocess.TimeoutExpired:
            spy.kill()


def study(args, folder: str, domain: int, profile: bool):
    """Run one study; return (samples, py-spy outputs {node: path}, exit code)."""
    command = [str(VENV / 'bin' / 'quad_bringup'), 'study', '--paper', '--quiet',
               '--out', folder, '--domain-id', str(domain), '--duration', f'{args.duration:g}',
               '--cases', 'smc_nn:0.8', '--trajectories', *args.trajectories, '--no-plots']
    if '--jobs' in subprocess.run(command[:3] + ['--help'], env=env(domain), text=True,
                                  capture_output=True).stdout:
        command += ['--jobs', '1']  # one graph at a time: the cycles of one flight
    proc = subprocess.Popen(command, env=env(domain), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    sampler = Sampler(proc.pid, domain, args.period)
    sampler.start()
    spies, outputs, seen = [], {}, set()
    while proc.poll() is None and profile:
        sim = sampler.clock.now() * 1e-9
        if spies and (sim >= args.duration - 0.2 or sim < args.skip):
            _stop(spies)  # this flight's window is over
            spies = []
        elif not spies and args.skip <= sim < args.duration - 0.5:
            for pid in _descendants(proc.pid):
                role = _role(pid, proc.pid)
                if role in NODES and pid not in seen:
                    seen.add(pid)
                    path = os.path.join(folder, f'{role}-{pid}.txt')
                    outputs.setdefault(role, []).append(path)
                    spies.append(subprocess.Popen(
                        [str(VENV / 'bin' / 'py-spy'), 'record', '--pid', str(pid), '--format',
                         'raw', '--rate', str(args.rate), '--output', path,
                         *(['--native'] if args.native else ['--nonblocking'])],
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        time.sleep(0.02)
    _, err = proc.communicate()
    sampler.close()
    _stop(spies)
    if proc.returncode != 0:
        log(f'the study failed ({proc.returncode}): {err[-2000:]}')
    return sampler.samples, outputs, proc.returncode


def classify(paths) -> dict:
    """Return the share of each part in py-spy raw outputs (collapsed stacks)."""
    counts = collections.Counter()
    for path in paths:
        if not os.path.exists(path):
            continue
        with open(path) as f:
            for line in f:
                stack, _, number = line.rstrip().rpartition(' ')
                if not number.isdigit():
                    continue
                frames = stack.split(';')
                part = 'other'
                for frame in reversed(frames):
                    hit = next((name for name, pattern in PARTS if pattern.search(frame)), None)
                    if hit:
                        part = hit
                        break
                counts[part] += int(number)
    total = sum(counts.values()) or 1
    return {'samples': sum(counts.values()),
            **{part: round(n / total, 3) for part, n in counts.most_common()}}


def main():
    """Run the benchmark and print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--trajectories', nargs='+', default=['circle', 'spiral'],
                        choices=('circle', 'spiral', 'lemniscate'))
    parser.add_argument('--skip', type=float, default=1.0,
                        help='sim seconds of each flight left out (start-up)')
    parser.add_argument('--period', type=float, default=0.005)
    parser.add_argument('--profile', action='store_true')
    parser.add_argument('--rate', type=int, default=200)
    parser.add_argument('--native', action='store_true', help='py-spy --native')
    parser.add_argument('--domain', type=int, default=87)
    parser.add_argument('--keep', help='keep the studies and py-spy outputs in this folder')
    args = parser.parse_args()
    rate = 250.0
    result = {'machine': {'cpus': os.cpu_count(),
                          'load_avg': [round(x, 2) for x in os.getloadavg()]},
              'flights': {'duration_s': args.duration, 'trajectories': args.trajectories,
                          'control_rate_hz': rate, 'time_mode': 'lockstep'}}
    with tempfile.TemporaryDirectory(prefix='bench_cycle_') as scratch:
        folder = args.keep or scratch
        log(f'study of {len(args.trajectories)} flights, CPU sampled every {args.period:g} s')
        start = time.perf_counter()
        samples, _, code = study(args, os.path.join(folder, 'plain'), args.domain, False)
        result['wall_s'] = round(time.perf_counter() - start, 2)
        result['exit_code'] = code
        result.update(budget(samples, args.skip, args.duration, rate))
        if args.profile:
            log(f'the same study under py-spy ({args.rate} Hz per node)')
            _, outputs, code = study(args, os.path.join(folder, 'profiled'), args.domain, True)
            result['python_shares'] = {node: classify(paths) for node, paths in outputs.items()}
            result['profiled_exit_code'] = code
    result['machine']['load_avg_after'] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(result, indent=1))


if __name__ == '__main__':
    main()
