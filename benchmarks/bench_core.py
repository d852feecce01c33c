"""
Benchmark of the offline core; prints one JSON document.

- ``single_flight``: wall and CPU time of one 60 s SMC-NN circle flight
  (1 kHz physics, 250 Hz control, full log), best of ``--repeat``;
- ``batched``: world-steps per second (physics steps x worlds / wall s) of the
  batched core without logging, for each ``--worlds`` count.

Usage: ``.venv/bin/python benchmarks/bench_core.py [--repeat 3] [--worlds 1 64 1024 4096]``
"""

import argparse
import json
import os
import platform
import time

import numpy as np

from quad_smc_nn.offline import fly, fly_batch, Scenario


def timed(fn):
    """Return (wall s, cpu s, result) of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--worlds', type=int, nargs='+', default=[1, 64, 1024, 4096])
    parser.add_argument('--batch-seconds', type=float, default=2.0,
                        help='sim seconds flown per batched measurement')
    args = parser.parse_args()

    flight = Scenario().with_(disturbance={'gain_a': 0.8, 'gain_b': 0.8, 'gain_c': 0.8,
                                           'gain_d': 0.8})
    runs = [timed(lambda: fly(flight)) for _ in range(args.repeat)]
    best = min(runs, key=lambda r: r[0])
    sim_seconds = flight.sim.duration

    batched = []
    for worlds in args.worlds:
        base = flight.with_(sim={'duration': args.batch_seconds})
        scenarios = [base.with_(disturbance={'gain_a': 0.8 * (i % 5) / 4.0})
                     for i in range(worlds)]
        wall, cpu, logs = min((timed(lambda: fly_batch(scenarios, keys=()))
                               for _ in range(args.repeat)), key=lambda r: r[0])
        steps = int(round(args.batch_seconds * base.sim.physics_rate))
        assert all(np.all(np.isfinite(log['final_state'])) for log in logs)
        batched.append({'worlds': worlds, 'wall_s': wall, 'cpu_s': cpu,
                        'world_steps_per_s': steps * worlds / wall})

    print(json.dumps({
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'numpy': np.__version__, 'processor': platform.machine()},
        'single_flight': {'sim_s': sim_seconds, 'physics_hz': flight.sim.physics_rate,
                          'control_hz': flight.sim.control_rate, 'wall_s': best[0],
                          'cpu_s': best[1], 'real_time_factor': sim_seconds / best[0],
                          'all_wall_s': [r[0] for r in runs]},
        'batched': batched,
    }, indent=2))


if __name__ == '__main__':
    main()
