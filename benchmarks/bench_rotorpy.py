"""
Benchmark of RotorPy 3.0.0 against the offline core (the SPEC 11 anchor); prints JSON.

- ``rotorpy``: RotorPy's ``Environment`` (Crazyflie ``Multirotor``, ``SE3Control``,
  ``ThreeDCircularTraj`` radius 2 m) flying ``--seconds`` (default 60) at
  ``--rate`` Hz (default 1000): wall and CPU time of ``run()`` (import and set-up
  apart), the real-time factor and the position error against its reference (second half
  of the flight, and final).
  It runs in its own venv (``.venv-rotorpy``, heavy deps) as a subprocess;
  SPEC 11's anchor: 133 s wall at 1 kHz, 12 s at 100 Hz;
- ``core``: our offline core's flight ``quad_smc_nn.core.offline.fly(Scenario())`` of the
  same sim seconds (1 kHz physics, 250 Hz control, whatever ``--rate``), best of
  ``--repeat``, in this process, in the same run; ``speedup`` = RotorPy / core wall.

``--setup`` creates ``.venv-rotorpy`` (``python3 -m venv``, then ``pip install -r
benchmarks/requirements-rotorpy.txt``, pinned) and exits. Without that venv the JSON
has ``"rotorpy": null`` and a hint (exit 0).

Usage: ``.venv/bin/python benchmarks/bench_rotorpy.py [--setup] [--seconds 60]
[--rate 1000] [--repeat 3]``
"""

import argparse
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
ROTORPY_VENV = ROOT / '.venv-rotorpy'
REQUIREMENTS = ROOT / 'benchmarks' / 'requirements-rotorpy.txt'


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_rotorpy: {text}', file=sys.stderr, flush=True)


def setup(venv: Path) -> int:
    """Create the RotorPy venv and install the pinned requirements; return the exit code."""
    from common import make_venv  # (here: the RotorPy child has no use for common)
    return make_venv(venv, REQUIREMENTS, log)


def rotorpy_child(seconds: float, rate: float) -> None:
    """Fly RotorPy's circle (runs inside the RotorPy venv); print JSON."""
    import numpy as np
    start = time.perf_counter()
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from importlib.metadata import version
    imported = time.perf_counter() - start
    environment = Environment(vehicle=Multirotor(quad_params),
                              controller=SE3Control(quad_params),
                              trajectory=ThreeDCircularTraj(radius=np.array([2, 2, 0])),
                              sim_rate=int(rate))
    wall, cpu = time.perf_counter(), time.process_time()
    result = environment.run(t_final=seconds, use_mocap=False, terminate=False, plot=False,
                             animate_bool=False, animate_wind=False, verbose=False)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    out = {'version': version('rotorpy'), 'numpy': np.__version__,
           'import_s': round(imported, 3), 'wall_s': round(wall, 3), 'cpu_s': round(cpu, 3),
           'sim_s': seconds, 'rate_hz': rate, 'real_time_factor': round(seconds / wall, 3)}
    try:
        steps = len(result['time'])
        error = np.linalg.norm(result['state']['x'] - result['flat']['x'], axis=1)
        late = error[np.asarray(result['time']) >= seconds / 2]  # past the start transient
        out.update(steps=steps,
                   max_position_error_second_half_m=round(float(late.max()), 4),
                   final_position_error_m=round(float(error[-1]), 4),
                   exit=str(result.get('exit')))
    except (KeyError, TypeError, ValueError) as problem:
        out['result_note'] = f'could not read the result: {problem!r}'
    print(json.dumps(out), flush=True)


def run_rotorpy(venv: Path, seconds: float, rate: float, timeout: float):
    """Run the RotorPy flight in its venv; return (entry, hint)."""
    python = venv / 'bin' / 'python'
    if not python.exists():
        return None, (f'{venv} missing: run `.venv/bin/python benchmarks/bench_rotorpy.py '
                      '--setup` (needs network for pip) to create it')
    environment = dict(os.environ, MPLBACKEND='Agg', PYTHONUNBUFFERED='1')
    environment.pop('PYTHONPATH', None)
    start = time.perf_counter()
    try:
        done = subprocess.run([str(python), __file__, '--child-rotorpy', str(seconds),
                               str(rate)], env=environment, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, f'RotorPy did not finish within {timeout:g} s'
    process_wall = time.perf_counter() - start
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode != 0 or not lines:
        return None, f'RotorPy failed (exit {done.returncode}): {done.stderr[-1500:]}'
    entry = json.loads(lines[-1])
    entry['process_wall_s'] = round(process_wall, 3)
    return entry, None


def run_core(seconds: float, repeat: int) -> dict:
    """Fly the offline core's default scenario ``repeat`` times; return the best."""
    import numpy as np
    from quad_smc_nn.core.offline import fly
    from quad_smc_nn.core.scenario import Scenario
    scenario = Scenario().with_(sim={'duration': seconds})
    runs = []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        log_ = fly(scenario)
        runs.append((time.perf_counter() - wall, time.process_time() - cpu))
    best = min(runs)
    final = log_['final_state']
    return {'sim_s': seconds, 'physics_hz': scenario.sim.physics_rate,
            'control_hz': scenario.sim.control_rate, 'wall_s': round(best[0], 4),
            'cpu_s': round(best[1], 4), 'real_time_factor': round(seconds / best[0], 1),
            'all_wall_s': [round(r[0], 4) for r in runs], 'numpy': np.__version__,
            'final_position_m': [round(float(final[i]), 4) for i in (6, 8, 10)]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--setup', action='store_true',
                        help='create .venv-rotorpy from requirements-rotorpy.txt and exit')
    parser.add_argument('--seconds', type=float, default=60.0, help='sim seconds')
    parser.add_argument('--rate', type=float, default=1000.0, help="RotorPy's sim_rate, Hz")
    parser.add_argument('--repeat', type=int, default=3, help='core flights (best of)')
    parser.add_argument('--venv', type=Path, default=ROTORPY_VENV, help='the RotorPy venv')
    parser.add_argument('--child-rotorpy', nargs=2, type=float, metavar=('SECONDS', 'RATE'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_rotorpy:
        rotorpy_child(*args.child_rotorpy)
        return
    if args.setup:
        sys.exit(setup(args.venv))

    log(f'RotorPy: {args.seconds:g} s at {args.rate:g} Hz')
    rotorpy, hint = run_rotorpy(args.venv, args.seconds, args.rate,
                                timeout=max(600.0, 20.0 * args.seconds))
    if hint:
        log(hint)
    log(f'offline core: {args.seconds:g} s, best of {args.repeat}')
    core = run_core(args.seconds, args.repeat)
    out = {
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'processor': platform.machine(),
                    'load_avg': [round(x, 2) for x in os.getloadavg()]},
        'anchor': 'SPEC 11: RotorPy 3.0.0, 60 s circle at 1 kHz in 133 s wall (100 Hz: 12 s); '
                  'target: the offline core flies 60 s in under 1 s of one core',
        'rotorpy': rotorpy, 'core': core,
        'speedup': round(rotorpy['wall_s'] / core['wall_s'], 1) if rotorpy else None,
    }
    if hint:
        out['hint'] = hint
    print(json.dumps(out, indent=2))


if __name__ == '__main__':
    main()
