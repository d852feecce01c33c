"""
Regenerate the golden offline-study figures in test/golden/offline_study.json.

Usage, from the repository root::

    .venv/bin/python test/golden/regenerate.py

Run it ONLY when a change of these figures is intended: a deliberate change of
the model, a controller, a trajectory, the metrics or a default parameter. It
rewrites the JSON and prints every figure that changed (old -> new); commit
the new file together with the change and say in the commit message why the
figures moved. When test/unit/test_golden.py fails and no such change was meant,
do not regenerate: the failure is a regression to find.

The figures are those of the paper's study (quad_smc_nn.analysis.study.paper_matrix,
flown by quad_smc_nn.core.offline.fly and evaluated by
quad_smc_nn.analysis.study.evaluate_run) for SMC and SMC-NN with A..D = 0.8 and SMC-NN
with A..D = 0 on the circle, the spiral and the lemniscate, over DURATION
seconds (shorter than the paper's 60 s, to keep the test fast): the 3D RMSE
and the maximum 3D error after the 10 s transient, and the U1 oscillation time.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
GOLDEN = os.path.join(HERE, 'offline_study.json')
COMMAND = '.venv/bin/python test/golden/regenerate.py'
DURATION = 20.0  # s of sim time per flight (the paper flies 60 s)
TRANSIENT = 10.0  # s: the figures are taken after it
CASES = (('smc', 0.8), ('smc_nn', 0.8), ('smc_nn', 0.0))
FIGURES = ('rmse_3d_after_transient_m', 'max_3d_after_transient_m', 'u1_oscillation_s')


def compute():
    """Fly the golden scenarios and return the document that offline_study.json holds."""
    # Imported here so that the script run from a checkout measures that checkout
    # (main() puts its root first on sys.path before calling this).
    from quad_smc_nn.core.offline import fly
    from quad_smc_nn.core.scenario import Scenario
    from quad_smc_nn.analysis.study import evaluate_run, paper_matrix

    base = Scenario().with_(sim={'duration': DURATION})
    scenarios = paper_matrix(base=base, cases=CASES)
    assert all(s.sim.duration == DURATION for s in scenarios)
    runs = {}
    for scenario in scenarios:
        result = evaluate_run(scenario, fly(scenario), transient=TRANSIENT)
        after = result['tracking']['after_transient']
        runs[scenario.name] = {
            'controller': scenario.controller.kind,
            'trajectory': scenario.trajectory.kind,
            'gain': scenario.disturbance.gain_a,
            'rmse_3d_after_transient_m': after['rmse_3d'],
            'max_3d_after_transient_m': after['max_3d'],
            'u1_oscillation_s': result['oscillation']['u1']['seconds'],
        }
    sim = scenarios[0].sim
    return {
        'description': 'Golden offline-study figures; compared by test/unit/test_golden.py. '
                       'Regenerate only for an intended change of the figures, and say '
                       'why in the commit.',
        'regenerate': COMMAND,
        'duration_s': DURATION,
        'transient_s': TRANSIENT,
        'physics_rate_hz': sim.physics_rate,
        'control_rate_hz': sim.control_rate,
        'runs': runs,
    }


def load(path=GOLDEN):
    """Return the stored golden document, or None when there is none yet."""
    if not os.path.exists(path):
        return None
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def changes(old, new):
    """Return human-readable lines for every difference between two documents."""
    if old is None:
        return [f'new file with {len(new["runs"])} runs']
    lines = []
    for key in sorted(set(old) | set(new)):
        if key != 'runs' and old.get(key) != new.get(key):
            lines.append(f'{key}: {old.get(key)!r} -> {new.get(key)!r}')
    old_runs, new_runs = old.get('runs', {}), new['runs']
    for name in sorted(set(old_runs) - set(new_runs)):
        lines.append(f'{name}: removed')
    for name in sorted(set(new_runs) - set(old_runs)):
        lines.append(f'{name}: added')
    for name in sorted(set(old_runs) & set(new_runs)):
        before, after = old_runs[name], new_runs[name]
        for key in sorted(set(before) | set(after)):
            a, b = before.get(key), after.get(key)
            if a == b:
                continue
            if isinstance(a, float) and isinstance(b, float) and a != 0.0:
                lines.append(f'{name} {key}: {a!r} -> {b!r} (relative {(b - a) / a:+.3e})')
            else:
                lines.append(f'{name} {key}: {a!r} -> {b!r}')
    return lines


def main():
    """Recompute the figures, rewrite the JSON and print what changed."""
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    old = load()
    new = compute()
    with open(GOLDEN, 'w', encoding='utf-8') as stream:
        json.dump(new, stream, indent=2, sort_keys=True)
        stream.write('\n')
    lines = changes(old, new)
    print(f'wrote {os.path.relpath(GOLDEN, ROOT)}')
    print('\n'.join(lines) if lines else 'no figure changed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
