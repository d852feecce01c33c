"""
Soak of the graph in realtime (issue 7: load); prints one JSON document.

One ``quad_bringup run --time-mode realtime`` flight of ``--minutes`` (default 10) at
``--rate`` Hz control and physics (default 1 kHz), SMC-NN on the circle with the
paper's A..D = 0.8, the recorder on, into a temporary folder. While it flies, the
resident memory (VmRSS) of each node process is sampled every ``--every`` seconds
from /proc. Reported:

- ``memory_mib``: per node the RSS after the first minute (the warm-up: imports, DDS
  pools, the first chunk) and at the end, its maximum, and the least-squares slope
  over the samples after the first minute (MiB per minute: flat is about 0);
- ``messages``: per sampled topic the count in the bag against the control samples
  from t = 0 to the end (``duration x rate + 1``; each is published once per sample),
  and how many fewer the bag holds (``missing``); the sim's own counters (commands
  received: the controller's answers to its states over DDS; rejected, command
  timeouts, overruns) from its final log line;
- the orchestrator's exit code (0: every child stopped cleanly and the bag is
  finalized and complete for the sim's streams).

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID
``--domain`` (default 97). A 10-minute bag at 1 kHz is about 1.7 GB; it is deleted
unless ``--keep DIR`` names where to write it.

Usage: ``.venv/bin/python benchmarks/soak_realtime.py [--minutes 10] [--rate 1000]
[--every 5] [--domain 97] [--keep DIR]``
"""

import argparse
import json
import os
from pathlib import Path
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time

from common import env
from quad_smc_nn import procs
from quad_smc_nn.bag import reader, schema

NODES = ('quad_sim_node', 'smc_nn_controller_node', 'trajectory_node', 'mcap_recorder_node')
VENV = Path(sys.prefix)
# Topics with one message per control sample (t = 0 to the end: one more than the samples).
SAMPLED = ('/quad/odom', '/quad/control_inputs', '/quad/disturbance', '/quad/rotor_command',
           '/quad/controller/telemetry', '/quad/reference')
FINISHED = re.compile(r'commands (\d+), rejected (\d+), ignored (\d+), command timeouts '
                      r'(\d+), lockstep waits (\d+), overruns (\d+)')


def log(text: str):
    """Print progress to stderr."""
    print(f'soak_realtime: {text}', file=sys.stderr, flush=True)


def node_pids(out: str) -> dict:
    """Return {node: pid} of the run's node processes (their command line names ``out``)."""
    found = {}
    for process in procs.processes():
        text = ' '.join(process.argv)
        if out in text and 'quad_bringup' not in text:
            for node in NODES:
                if process.runs(node):
                    found[node] = process.pid
    return found


def rss_mib(pid: int):
    """Return the VmRSS of a process in MiB, or None when it is gone."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def slope_per_minute(samples):
    """Return the least-squares slope (MiB/min) of [(t s, MiB)], or None with < 3 samples."""
    if len(samples) < 3:
        return None
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    den = sum((t - mt) ** 2 for t, _ in samples)
    return 60.0 * sum((t - mt) * (v - mv) for t, v in samples) / den if den else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0, help='control = physics rate')
    parser.add_argument('--every', type=float, default=5.0, help='memory sample period (s)')
    parser.add_argument('--domain', type=int, default=97)
    parser.add_argument('--keep', default=None, help='write the run here and keep it')
    args = parser.parse_args()
    duration = 60.0 * args.minutes
    folder = args.keep or tempfile.mkdtemp(prefix='soak_realtime_')
    out = os.path.join(folder, 'run')
    command = [str(VENV / 'bin' / 'quad_bringup'), 'run', '--time-mode', 'realtime',
               '--duration', f'{duration:g}', '--physics-rate', f'{args.rate:g}',
               '--control-rate', f'{args.rate:g}', '--gains', '0.8', '--no-eval', '--quiet',
               '--out', out]
    log(f'{duration:g} s realtime at {args.rate:g} Hz into {out}')
    samples = {node: [] for node in NODES}
    start = time.monotonic()
    proc = subprocess.Popen(command, env=env(args.domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        next_sample, next_note = start, start + 60.0
        while proc.poll() is None:
            now = time.monotonic()
            if now >= next_sample:
                next_sample += args.every
                for node, pid in node_pids(out).items():
                    value = rss_mib(pid)
                    if value is not None:
                        samples[node].append((now - start, value))
            if now >= next_note:
                next_note += 60.0
                log(f'{(now - start) / 60:.0f} min: RSS ' + ', '.join(
                    f'{n} {s[-1][1]:.1f}' for n, s in samples.items() if s) + ' MiB')
            time.sleep(0.5)
        output = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    wall = time.monotonic() - start
    memory = {}
    for node, series in samples.items():
        # After the warm-up minute (wall time from the orchestrator's start).
        steady = [(t, v) for t, v in series if t >= 60.0 + (series[0][0] if series else 0)]
        memory[node] = {
            'after_first_minute': round(steady[0][1], 1) if steady else None,
            'end': round(series[-1][1], 1) if series else None,
            'max': round(max(v for _, v in series), 1) if series else None,
            'slope_mib_per_min': (round(slope_per_minute(steady), 3)
                                  if slope_per_minute(steady) is not None else None),
            'samples': len(series)}
    result = {'benchmark': 'soak_realtime', 'machine': {
        'cpus': os.cpu_count(), 'python': platform.python_version(),
        'platform': platform.platform()},
        'duration_s': duration, 'rate_hz': args.rate, 'wall_s': round(wall, 1),
        'exit_code': proc.returncode, 'memory_mib': memory}
    samples_expected = int(round(duration * args.rate))
    try:
        info = reader.summary(os.path.join(out, 'bag'))
        counts = {t: v['count'] for t, v in info['topics'].items()}
        result['bag'] = {'finalized': info.get('finalized'),
                         'bytes': sum(f.stat().st_size for f in Path(out, 'bag').iterdir())}
        result['messages'] = {topic: {'recorded': counts.get(topic, 0),
                                      'samples': samples_expected + 1,
                                      'missing': max(0, samples_expected + 1
                                                     - counts.get(topic, 0))}
                              for topic in SAMPLED}
    except (schema.BagError, OSError) as error:
        result['bag'] = {'error': str(error).splitlines()[0]}
    sim_log = Path(out, 'logs', 'quad_sim_node.log')
    found = FINISHED.search(sim_log.read_text()) if sim_log.exists() else None
    if found:
        result['sim_counters'] = dict(zip(('commands_received', 'rejected', 'ignored',
                                           'command_timeouts', 'lockstep_waits', 'overruns'),
                                          (int(v) for v in found.groups())))
    if proc.returncode != 0:
        result['output_tail'] = output.splitlines()[-10:]
    print(json.dumps(result, indent=2))
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)
    return 0 if proc.returncode == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
