"""
The plant's physics compiled with numba from the model's own source, beside the core; JSON.

Issue 30's first measurement: how far the plant alone goes compiled, and whether the
bits stay. ``core/model.py``'s ``step_terms`` and ``held_derivative`` take an ``ops``
namespace; numba types a module given as a default argument as a constant, so the very
functions compile once their ``ops`` default is a module holding ``math``'s functions
(no second copy of a formula). ``paper_forcing`` and ``_moved`` compile as they are.
Only the loop over the RK4 stages and steps is written here (``model.rk4_step``'s scalar
branch, which picks its helpers at run time, does not compile as it is).

Measured side by side in one process, per control period (4 physics steps of 1 ms, the
default vehicle, a constant command, no ground contact, no disturbance):

- ``python_us``: ``Quadrotor.step(4)``, the core today (best of ``--repeat``);
- ``compiled_us``: the compiled loop over the same 4 steps, called from Python with the
  state as a tuple (what a compiled ``Quadrotor`` would do per period);
- ``equal``: the state after ``--periods`` periods (default 15,000: a 60 s flight) the
  same to the bit; ``max_abs_difference`` otherwise;
- ``compile_s``: the first call, compiling (``cache`` off: the cold figure), and
  ``import_numba_s``: ``import numba`` in this process.

It runs in its own venv (``.venv-numba``: numpy and numba, pinned in
``benchmarks/requirements-numba.txt``; the package from the source tree) as a
subprocess; ``--setup`` creates it. Without it the JSON has ``"compiled": null`` and a
hint (exit 0).

Usage: ``.venv/bin/python benchmarks/bench_compiled_plant.py [--setup] [--periods 15000]
[--repeat 3]``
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
VENV = ROOT / '.venv-numba'
REQUIREMENTS = ROOT / 'benchmarks' / 'requirements-numba.txt'


def log(text: str):
    """Print progress to stderr."""
    print(f'bench_compiled_plant: {text}', file=sys.stderr, flush=True)


def setup() -> int:
    """Create the numba venv and install the pinned requirements; return the exit code."""
    from common import make_venv  # (here: the child in the numba venv needs none of it)
    return make_venv(VENV, REQUIREMENTS, log)


def child(periods: int, repeat: int) -> None:
    """Measure (runs inside the numba venv); print JSON."""
    import math
    import types
    start = time.perf_counter()
    import numba
    import_s = time.perf_counter() - start
    from quad_smc_nn.core import model
    from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
    from quad_smc_nn.core.plant import Quadrotor

    scalar = types.ModuleType('scalar_math')  # the ops the model's scalar formulas use
    for name in ('sin', 'cos', 'sqrt', 'tanh', 'exp', 'asin'):
        setattr(scalar, name, getattr(math, name))

    def with_module_ops(fn):
        defaults = tuple(scalar if d is model.SCALAR else d for d in fn.__defaults__ or ())
        return types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, defaults)

    step_terms = numba.njit(with_module_ops(model.step_terms))
    held = numba.njit(with_module_ops(model.held_derivative))
    moved = numba.njit(model._moved)

    @numba.njit
    def steps(x, h, count, u, c, inv_mass):
        for _ in range(count):
            half = 0.5 * h
            terms = step_terms(u, c, inv_mass)
            k1 = held(x, terms, c, None, None)
            k2 = held(moved(x, half, k1), terms, c, None, None)
            k3 = held(moved(x, half, k2), terms, c, None, None)
            k4 = held(moved(x, h, k3), terms, c, None, None)
            x = moved(x, h / 6.0, moved(moved(k1, 2.0, k2), 2.0, moved(k3, 0.5, k4)))
        return x

    def plant():
        p = Quadrotor(VehicleParams(), SimParams(ground=False), DisturbanceParams())
        p.command((420.0, 421.0, 419.0, 420.5))
        return p

    reference = plant()
    x0, u, c, inv_mass, h = (tuple(reference.state), reference.inputs,
                             reference.coefficients, 1.0 / reference._mass, reference.dt)
    first = time.perf_counter()
    steps(x0, h, 4, u, c, inv_mass)
    compile_s = time.perf_counter() - first
    python_us, compiled_us = [], []
    for _ in range(repeat):
        flown = plant()
        begin = time.perf_counter()
        for _ in range(periods):
            flown.step(4)
        python_us.append((time.perf_counter() - begin) / periods * 1e6)
        x = x0
        begin = time.perf_counter()
        for _ in range(periods):
            x = steps(x, h, 4, u, c, inv_mass)
        compiled_us.append((time.perf_counter() - begin) / periods * 1e6)
    difference = max(abs(a - b) for a, b in zip(x, flown.state))
    print(json.dumps({
        'numba': numba.__version__, 'periods': periods, 'import_numba_s': round(import_s, 3),
        'compile_s': round(compile_s, 3), 'python_us': round(min(python_us), 2),
        'compiled_us': round(min(compiled_us), 2),
        'speedup': round(min(python_us) / min(compiled_us), 2),
        'equal': list(x) == list(flown.state), 'max_abs_difference': difference}))


def main() -> int:
    """Parse the arguments; run the measurement in the numba venv."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--setup', action='store_true', help='create .venv-numba and exit')
    parser.add_argument('--periods', type=int, default=15000, help='control periods flown')
    parser.add_argument('--repeat', type=int, default=3, help='best of this many')
    parser.add_argument('--child', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.setup:
        return setup()
    if args.child:
        child(args.periods, args.repeat)
        return 0
    out = {'machine': {'cpus': os.cpu_count(), 'load': os.getloadavg(),
                       'python': platform.python_version()}}
    python = VENV / 'bin' / 'python'
    if not python.exists():
        out.update(compiled=None, hint=f'run {Path(__file__).name} --setup first')
    else:
        log(f'{args.periods} control periods, best of {args.repeat}, in {VENV.name}')
        proc = subprocess.run([str(python), __file__, '--child', '--periods',
                               str(args.periods), '--repeat', str(args.repeat)],
                              capture_output=True, text=True, cwd=ROOT,
                              env={**os.environ, 'PYTHONPATH': str(ROOT)})
        if proc.returncode:
            log(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else 'failed')
            return proc.returncode
        out['compiled'] = json.loads(proc.stdout.strip().splitlines()[-1])
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
