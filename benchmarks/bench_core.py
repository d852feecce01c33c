"""
Benchmark of the offline core; prints one JSON document.

- ``single_flight``: wall and CPU time of one 60 s SMC-NN circle flight
  (1 kHz physics, 250 Hz control, full log), best of ``--repeat``;
- ``naive_numpy``: the same flight with the model written the naive way (one
  numpy state vector, ``np.array`` per derivative, numpy RK4), the baseline
  SPEC 11 names, flown side by side in this run; ``speedup`` is its ratio;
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
from quad_smc_nn.core.controllers import make_controller
from quad_smc_nn.core.model import Coefficients, mix
from quad_smc_nn.core.offline import fly, fly_batch
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import make_trajectory


def naive_flight(scenario):
    """Fly ``scenario`` with a naive per-step numpy model (the benchmark's baseline)."""
    v, sim, d = scenario.vehicle, scenario.sim, scenario.disturbance
    c = Coefficients.of(v)
    gains = np.array([d.gain_a, d.gain_b, d.gain_c, d.gain_d])
    controller = make_controller(v, scenario.controller, scenario.tuning, sim.control_period)
    trajectory = make_trajectory(scenario.trajectory)

    def f(x, t, u1, u2, u3, u4, ob):
        phi, p, theta, q, psi, r = x[:6]
        vx, vy, vz = x[7], x[9], x[11]
        fs = gains * np.array([np.sin(t), np.cos(t), np.cos(2 * t), np.sin(2 * t)])
        ux = np.cos(phi) * np.sin(theta) * np.cos(psi) + np.sin(phi) * np.sin(psi)
        uy = np.cos(phi) * np.sin(theta) * np.sin(psi) - np.sin(phi) * np.cos(psi)
        return np.array([
            p, c.a1 * q * r + c.a2 * p ** 2 + c.a3 * ob * q + c.b1 * u2 + fs[1] * phi,
            q, c.a4 * p * r + c.a5 * q ** 2 + c.a6 * ob * p + c.b2 * u3 + fs[2] * psi,
            r, c.a7 * p * q + c.a8 * r ** 2 + c.b3 * u4 + fs[3] * theta,
            vx, -c.kftx / v.mass * vx + u1 / v.mass * ux,
            vy, -c.kfty / v.mass * vy + u1 / v.mass * uy,
            vz, -c.kftz / v.mass * vz + np.cos(phi) * np.cos(theta) / v.mass * u1 - v.gravity
            + fs[0] * phi])

    x, h = np.zeros(12), sim.physics_step
    top = v.rotor_speed_max
    for k in range(int(round(sim.duration * sim.control_rate))):
        t = k * sim.control_period
        speeds = np.clip(controller.compute(list(x), trajectory.sample(t)), 0.0, top)
        u = mix(*speeds, c)
        for i in range(sim.steps_per_control):
            ti = t + i * h
            k1 = f(x, ti, *u)
            k2 = f(x + 0.5 * h * k1, ti + 0.5 * h, *u)
            k3 = f(x + 0.5 * h * k2, ti + 0.5 * h, *u)
            k4 = f(x + h * k3, ti + h, *u)
            new = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if new[10] < 0.0:
                new = np.where(np.arange(12) % 2 == 1, 0.0, x)
                new[10] = 0.0
            x = new
    return x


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
    naive_wall, naive_cpu, naive_x = timed(lambda: naive_flight(flight))
    core_x = best[2]['final_state']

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
        'naive_numpy': {'wall_s': naive_wall, 'cpu_s': naive_cpu,
                        'speedup': naive_wall / best[0],
                        'final_position_difference_m': float(np.abs(
                            naive_x[[6, 8, 10]] - core_x[[6, 8, 10]]).max())},
        'batched': batched,
    }, indent=2))


if __name__ == '__main__':
    main()
