"""
Realtime under overload: several graphs at once, or one beside busy processes; JSON.

Each graph is one ``quad_bringup run --time-mode realtime`` (SMC-NN on the circle, the
paper's A..D = 0.8, the recorder on) of ``--duration`` sim seconds, in a domain of its
own. Cases: 1, 2, 3 and 4 graphs at once (``--graphs``), and one graph beside 0, 1, 2
and 4 processes spinning a core each (``--hogs``). Per graph:

- ``states_answered``, ``states_skipped`` (superseded by a newer one before the
  controller took them), ``stale``: the controller's final line;
- ``latency_us`` p50 / p99 / max and ``commands`` received, ``command_timeouts``
  (motors idle for lack of commands) and ``commands_missing`` (states the sim
  published that no command answered): the sim's final line;
- ``max_3d_m`` and ``rms_3d_m`` after the 10 s take-off, from the bag (quad_eval);
- ``exit_code`` of quad_bringup (0: flown, bag complete on the sim's streams);
and per case the load average over the run. ``--source DIR`` runs the nodes and the
orchestrator of another checkout (its ``PYTHONPATH``), so that two versions are
measured side by side on the same machine.

Usage: ``.venv/bin/python benchmarks/bench_overload.py [--graphs 1 2 3 4] [--hogs 0 1 2 4]
[--duration 20] [--source DIR] [--domain 60]``
"""

import argparse
import json
import os
from pathlib import Path
import platform
import re
import subprocess
import sys
import tempfile
import time

from common import env

VENV = Path(sys.prefix)
CONTROLLER = re.compile(r'states answered (\d+), skipped (\d+) \(superseded by a newer one\), '
                        r'stale (\d+)')
SIM = re.compile(r'commands (\d+), rejected \d+, ignored \d+, command timeouts (\d+).*'
                 r'latency p50 (\d+) us, p99 (\d+) us, max (\d+) us over (\d+) states')


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_overload: {text}', file=sys.stderr, flush=True)


def start(out: str, domain: int, duration: float, source) -> subprocess.Popen:
    """Start one realtime flight through quad_bringup."""
    e = env(domain)
    if source:
        e['PYTHONPATH'] = os.pathsep.join(filter(None, [source, e.get('PYTHONPATH')]))
    return subprocess.Popen(
        [str(VENV / 'bin' / 'quad_bringup'), 'run', '--time-mode', 'realtime', '--trajectory',
         'circle', '--controller', 'smc_nn', '--gains', '0.8', '--duration', str(duration),
         '--out', out, '--no-plots', '--quiet'], env=e, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)


def _read(path: str) -> str:
    try:
        with open(path) as stream:
            return stream.read()
    except OSError:
        return ''


def judge(out: str, proc: subprocess.Popen, duration: float) -> dict:
    """Wait for a flight; return its figures."""
    _, stderr = proc.communicate()
    entry = {'exit_code': proc.returncode}
    if proc.returncode:
        entry['error'] = stderr.strip().splitlines()[-1] if stderr.strip() else ''
    found = CONTROLLER.findall(_read(os.path.join(out, 'logs', 'smc_nn_controller_node.log')))
    if found:
        answered, skipped, stale = (int(v) for v in found[-1])
        entry.update(states_answered=answered, states_skipped=skipped, stale=stale)
    found = SIM.findall(_read(os.path.join(out, 'logs', 'quad_sim_node.log')))
    if found:
        commands, timeouts, p50, p99, worst, states = (int(v) for v in found[-1])
        entry.update(commands=commands, command_timeouts=timeouts,
                     latency_us={'p50': p50, 'p99': p99, 'max': worst},
                     commands_missing=max(0, int(round(duration * 250)) + 1 - states))
    for folder, _, files in os.walk(os.path.join(out, 'eval')):
        if 'metrics.json' in files:
            with open(os.path.join(folder, 'metrics.json')) as stream:
                after = json.load(stream)['tracking']['after_transient'] or {}
            entry.update(max_3d_m=after.get('max_3d'), rms_3d_m=after.get('rmse_3d'))
    return entry


def case(graphs: int, hogs: int, args, folder: str, first_domain: int) -> dict:
    """Fly ``graphs`` flights at once beside ``hogs`` busy processes; return the case."""
    spinners = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                for _ in range(hogs)]
    folder = tempfile.mkdtemp(prefix=f'g{graphs}_h{hogs}_', dir=folder)
    try:
        runs = []
        for i in range(graphs):
            out = os.path.join(folder, f'graph{i}')
            runs.append((out, start(out, first_domain + i, args.duration, args.source)))
        load = []
        while any(p.poll() is None for _, p in runs):
            load.append(os.getloadavg()[0])
            time.sleep(1.0)
        return {'graphs': graphs, 'hogs': hogs,
                'load_avg_1min_max': round(max(load), 2) if load else None,
                'per_graph': [judge(out, p, args.duration) for out, p in runs]}
    finally:
        for s in spinners:
            s.kill()
            s.wait()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--graphs', type=int, nargs='+', default=[1, 2, 3, 4])
    parser.add_argument('--hogs', type=int, nargs='+', default=[0, 1, 2, 4])
    parser.add_argument('--duration', type=float, default=20.0, help='sim seconds per flight')
    parser.add_argument('--source', default=None,
                        help='a checkout whose code to run (PYTHONPATH) instead of this one')
    parser.add_argument('--domain', type=int, default=60, help='first ROS_DOMAIN_ID')
    args = parser.parse_args()
    cases = []
    with tempfile.TemporaryDirectory(prefix='bench_overload_') as folder:
        for n in args.graphs:
            log(f'{n} graph(s) at once')
            cases.append(case(n, 0, args, folder, args.domain))
        for h in args.hogs:
            log(f'one graph beside {h} busy process(es)')
            cases.append(case(1, h, args, folder, args.domain))
    print(json.dumps({
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'processor': platform.machine()},
        'source': args.source or str(Path(__file__).resolve().parents[1]),
        'duration_s': args.duration, 'cases': cases}, indent=1))


if __name__ == '__main__':
    main()
