"""
Benchmark of robustness campaigns; prints one JSON document.

- ``ceiling``: world-steps per second of the batched core alone (one thread, no log,
  ``--ceiling-worlds`` undisturbed worlds), times ``--jobs``: what the campaign could
  reach if nothing but the core ran;
- ``campaigns``: for each ``--flights`` count (rounded to whole seeds of the robustness
  matrix, 40 s flights) and each ``--engines`` entry, the wall time of the whole campaign
  as ``quad_study --robustness`` flies it (resumable store in a scratch folder, metrics
  per flight), flights per second and world-steps (physics steps x flights) per second,
  side by side in this run; also the CPU seconds the chunks took in the workers, which
  a shared machine's load changes far less than the wall time (``worker_cpu_s`` /
  ``--jobs`` is the wall time with ``--jobs`` free cores, less the driver's work). Ray
  runs on a local instance with ``--jobs`` CPUs (its start is timed apart) or on the
  cluster at ``--address``.

The machine's load average is recorded before and after each measurement.

Usage: ``.venv/bin/python benchmarks/bench_campaign.py [--flights 1200 12000]
[--engines local ray] [--jobs 2] [--address HOST:PORT]``
"""

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np
from quad_smc_nn.analysis import campaign, robustness
from quad_smc_nn.core.offline import fly_batch
from quad_smc_nn.core.scenario import Scenario


def load():
    """Return the 1, 5 and 15 minute load averages."""
    return [round(x, 2) for x in os.getloadavg()]


def ceiling(worlds: int, seconds: float, jobs: int) -> dict:
    """Return the batched core's own rate (no log, no metrics), one thread and ``jobs``."""
    base = Scenario().with_(sim={'duration': seconds})
    scenarios = [base.with_(disturbance={'gain_a': 0.8 * (i % 5) / 4.0}) for i in range(worlds)]
    before = load()
    start, cpu = time.perf_counter(), time.process_time()
    fly_batch(scenarios, keys=())
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    rate = worlds * seconds * base.sim.physics_rate / wall
    return {'worlds': worlds, 'sim_s': seconds, 'wall_s': wall, 'cpu_s': cpu,
            'world_steps_per_s_one_thread': rate, 'world_steps_per_s_x_jobs': rate * jobs,
            'world_steps_per_cpu_s': worlds * seconds * base.sim.physics_rate / cpu,
            'load_before': before, 'load_after': load()}


def campaign_run(flights, engine, jobs, address, chunk) -> dict:
    """Fly ``flights`` as quad_study does; return the timing."""
    scratch = tempfile.mkdtemp(prefix='bench_campaign-')
    sim = flights[0].scenario.sim
    steps = len(flights) * sim.duration * sim.physics_rate
    try:
        before = load()
        stats = {}
        start = time.perf_counter()
        robustness.run(flights, jobs=jobs, chunk=chunk, engine=engine, address=address,
                       store=os.path.join(scratch, 'campaign'), progress=True, stats=stats)
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {'engine': engine, 'flights': len(flights), 'wall_s': wall,
            'flights_per_s': len(flights) / wall, 'world_steps_per_s': steps / wall,
            'chunks': stats['chunks'], 'worker_cpu_s': stats['cpu_s'],
            'cpu_ms_per_flight': 1000.0 * stats['cpu_s'] / len(flights),
            'wall_s_if_jobs_cores_were_free': stats['cpu_s'] / jobs,
            'load_before': before, 'load_after': load()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--flights', type=int, nargs='+', default=[1200, 12000])
    parser.add_argument('--engines', nargs='+', choices=campaign.ENGINES,
                        default=list(campaign.ENGINES))
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--address', default=None, help='a Ray cluster (default: local)')
    parser.add_argument('--chunk', type=int, default=None)
    parser.add_argument('--duration', type=float, default=40.0)
    parser.add_argument('--ceiling-worlds', type=int, default=campaign.MAX_CHUNK)
    parser.add_argument('--ceiling-seconds', type=float, default=4.0)
    args = parser.parse_args()

    out = {'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                       'numpy': np.__version__, 'processor': platform.machine()},
           'jobs': args.jobs,
           'ceiling': ceiling(args.ceiling_worlds, args.ceiling_seconds, args.jobs),
           'campaigns': []}
    per_seed = len(robustness.matrix(seeds=1, duration=args.duration))
    if 'ray' in args.engines:
        start = time.perf_counter()
        campaign.connect_ray(args.address, args.jobs)
        out['ray_connect_s'] = time.perf_counter() - start
    for count in args.flights:
        seeds = max(1, round(count / per_seed))
        flights = robustness.matrix(seeds=seeds, duration=args.duration)
        for engine in args.engines:
            row = campaign_run(flights, engine, args.jobs, args.address, args.chunk)
            steps = len(flights) * args.duration * flights[0].scenario.sim.physics_rate
            row.update(seeds=seeds, requested=count,
                       of_ceiling=row['world_steps_per_s']
                       / out['ceiling']['world_steps_per_s_x_jobs'],
                       world_steps_per_worker_cpu_s=steps / max(row['worker_cpu_s'], 1e-9),
                       of_ceiling_per_cpu_s=steps / max(row['worker_cpu_s'], 1e-9)
                       / out['ceiling']['world_steps_per_cpu_s'])
            out['campaigns'].append(row)
            print(json.dumps(row), flush=True, file=sys.stderr)
    print(json.dumps(out, indent=2))


if __name__ == '__main__':
    main()
