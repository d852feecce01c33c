"""
Benchmark of the paper's study through the graph (SPEC 11); prints one JSON document.

- ``graphs``: per ``--graph-jobs`` value (graphs flying at once, default the CPU count
  as the study's own default), wall time of ``quad_bringup study --paper --cases ...
  --jobs N`` (lockstep, the three nodes and the recorder per run, evaluation and
  figures included) into a temporary folder: total, the number of runs, and each
  run's wall time as the orchestrator prints it (``[i/n] name: X s wall``), with its
  exit code; ``graph`` is the first of them;
- ``offline``: wall time of ``quad_study --offline`` with the same cases (the offline
  core's study, ``--jobs`` parallel flights) in the same run;
  ``ratio_graph_over_offline`` = graph / offline, and ``ratios_by_jobs`` for each.

``--cases`` defaults to SPEC 11's nine runs (SMC at A..D = 0.8, SMC-NN at 0 and 0.8 on
the three trajectories); ``--cases smc:0.8 smc_nn:0 smc_nn:0.8 smc:0`` is the README's
twelve. ``--duration`` shortens each flight for a quick check (default 60 s: the real
study); ``--trajectories``, ``--cases`` and ``--no-plots`` are passed to both. Every
process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID
``--domain`` (default 86).

Usage: ``.venv/bin/python benchmarks/bench_study.py [--duration 60]
[--cases smc:0.8 smc_nn:0 smc_nn:0.8] [--trajectories circle spiral lemniscate]
[--no-plots] [--jobs 2] [--graph-jobs 1 2] [--domain 86]``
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

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
RUN = re.compile(r'\[(\d+)/(\d+)\] (\S+): ([0-9.]+) s wall')
PLAN = re.compile(r'study: (\d+) runs')
SPEC_CASES = ('smc:0.8', 'smc_nn:0', 'smc_nn:0.8')


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_study: {text}', file=sys.stderr, flush=True)


def timed_run(command, domain: int, timeout: float):
    """Run a command; return (wall s, exit code, merged output)."""
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=ROOT, env=env(domain), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, timeout=timeout)
        code, output = done.returncode, done.stdout
    except subprocess.TimeoutExpired as error:
        code = 'timeout'
        output = error.stdout.decode() if isinstance(error.stdout, bytes) else (
            error.stdout or '')
    return time.perf_counter() - start, code, output


def problems(output: str) -> list:
    """Return the lines of an output that report a failure (at most 10)."""
    keys = ('fail', 'error', 'culprit', 'traceback')
    return [line for line in output.splitlines() if any(k in line.lower() for k in keys)][:10]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='sim seconds per flight (default 60: the real study)')
    parser.add_argument('--trajectories', nargs='+',
                        choices=('circle', 'spiral', 'lemniscate'),
                        help="trajectories to fly (default: the study's, all three)")
    parser.add_argument('--cases', nargs='+', default=list(SPEC_CASES),
                        metavar='CONTROLLER:GAIN', help='cases of the matrix (default: '
                        "SPEC 11's nine runs: %(default)s)")
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--jobs', type=int, default=2, help='quad_study --offline --jobs')
    parser.add_argument('--graph-jobs', type=int, nargs='+', default=[os.cpu_count() or 1],
                        help='quad_bringup study --jobs (graphs at once), one study each '
                        '(default: the CPU count, as the study itself)')
    parser.add_argument('--domain', type=int, default=86, help='ROS_DOMAIN_ID of the graph')
    parser.add_argument('--skip-offline', action='store_true')
    args = parser.parse_args()
    extra = ['--duration', f'{args.duration:g}', '--cases', *args.cases]
    if args.trajectories:
        extra += ['--trajectories', *args.trajectories]
    if args.no_plots:
        extra.append('--no-plots')
    runs = len(args.cases) * len(args.trajectories or 'abc')
    timeout = runs * (4.0 * args.duration + 60.0) + 120.0

    with tempfile.TemporaryDirectory(prefix='bench_study_') as folder:
        graphs = []
        for jobs in args.graph_jobs:
            log(f'graph study (lockstep), {args.duration:g} s flights, {jobs} graph(s) at '
                f'once, domain {args.domain}')
            graph_command = [str(VENV / 'bin' / 'quad_bringup'), 'study', '--paper', '--quiet',
                             '--out', os.path.join(folder, f'graph-{jobs}'), '--domain-id',
                             str(args.domain), '--jobs', str(jobs), *extra]
            wall, code, output = timed_run(graph_command, args.domain, timeout)
            per_run = [{'run': m.group(3), 'wall_s': float(m.group(4))}
                       for m in RUN.finditer(output)]
            plan = PLAN.search(output)
            graphs.append({'jobs': jobs, 'wall_s': round(wall, 3), 'exit_code': code,
                           'runs_planned': int(plan.group(1)) if plan else None,
                           'runs_finished': len(per_run),
                           'run_wall_s_sum': round(sum(r['wall_s'] for r in per_run), 3),
                           'per_run': per_run, 'problems': problems(output) if code != 0 else []})
        graph = graphs[0]
        offline = None
        if not args.skip_offline:
            log(f'offline study, --jobs {args.jobs}')
            wall, code, output = timed_run(
                [str(VENV / 'bin' / 'quad_study'), '--offline', '--out',
                 os.path.join(folder, 'offline'), '--jobs', str(args.jobs), *extra],
                args.domain, timeout)
            offline = {'wall_s': round(wall, 3), 'exit_code': code, 'jobs': args.jobs,
                       'problems': problems(output) if code != 0 else []}

    print(json.dumps({
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'processor': platform.machine(),
                    'load_avg': [round(x, 2) for x in os.getloadavg()]},
        'target': "SPEC 11: the paper's 9-run study through the graph in under 2 minutes",
        'duration_s': args.duration, 'trajectories': args.trajectories or 'all',
        'cases': args.cases, 'figures': not args.no_plots,
        'graph': graph, 'graphs': graphs, 'offline': offline,
        'ratio_graph_over_offline': (round(graph['wall_s'] / offline['wall_s'], 2)
                                     if offline and offline['wall_s'] > 0 else None),
        'ratios_by_jobs': {g['jobs']: round(g['wall_s'] / offline['wall_s'], 2) for g in graphs}
        if offline and offline['wall_s'] > 0 else None,
    }, indent=2))


if __name__ == '__main__':
    main()
