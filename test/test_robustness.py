"""The Monte Carlo robustness study: its matrix, reproducibility and report."""

import json
import math
import os
import subprocess
import sys

import pytest
from quad_smc_nn.analysis import robustness as rb


def test_default_matrix_has_at_least_a_thousand_flights():
    flights = rb.matrix()
    assert len(flights) >= 1000
    names = [f.scenario.name for f in flights]
    assert len(set(names)) == len(names)
    assert {f.controller for f in flights} == set(rb.CONTROLLERS)
    assert {f.trajectory for f in flights} == set(rb.TRAJECTORIES)
    magnitudes = {f.condition.kind: [] for f in flights}
    for f in flights:
        magnitudes[f.condition.kind].append(f.condition.magnitude)
    assert max(abs(m) for m in magnitudes['mass mismatch']) == pytest.approx(0.3)
    assert max(magnitudes['paper A..D']) == 5.0


@pytest.mark.parametrize('kind, magnitude, section, check', [
    ('paper A..D', 2.0, 'disturbance', lambda d: d.gain_a == d.gain_d == 2.0),
    ('constant wind', 3.0, 'disturbance', lambda d: math.hypot(d.wind_x, d.wind_y) == (
        pytest.approx(3.0))),
    ('gusts', 1.0, 'disturbance', lambda d: d.gust_std == 1.0),
    ('payload step', 0.5, 'disturbance', lambda d: d.payload_mass == 0.5),
    ('mass mismatch', -0.3, 'disturbance', lambda d: d.mass_mismatch == -0.3),
    ('inertia mismatch', 0.3, 'disturbance', lambda d: d.inertia_mismatch == 0.3),
    ('motor lag', 0.05, 'sim', lambda s: s.motor_time_constant == 0.05),
    ('sensor noise', 2.0, 'disturbance', lambda d: d.noise_position == pytest.approx(0.02)),
])
def test_each_condition_sets_its_disturbance(kind, magnitude, section, check):
    scenario = rb.apply_condition(rb.Scenario(), rb.Condition(kind, magnitude, ''), 3, 20.0)
    assert check(getattr(scenario, section))
    assert scenario.disturbance.seed == 3 and scenario.sim.duration == 20.0


def test_wind_direction_is_seeded():
    def wind(seed):
        d = rb.apply_condition(rb.Scenario(), rb.Condition('constant wind', 1.0, 'N'), seed,
                               10.0).disturbance
        return (d.wind_x, d.wind_y)
    assert wind(1) == wind(1) and wind(1) != wind(2)


def small(seeds=1):
    return [f for f in rb.matrix(seeds=seeds, duration=11.0, trajectories=('spiral',))
            if f.condition.kind in ('nominal', 'constant wind')]


def test_runs_are_reproducible_batched_or_not_and_summarised():
    flights = small()
    batched = rb.run(flights, jobs=1, chunk=64, progress=False)
    alone = rb.run(flights, jobs=2, chunk=1, progress=False)
    for a, b in zip(batched, alone):
        assert a['success'] == b['success']
        assert a['rmse_3d'] == pytest.approx(b['rmse_3d'], rel=1e-6)
        assert a['osc_u1'] == b['osc_u1']
    rows = rb.summarize(flights, batched)
    assert sum(r['flights'] for r in rows) == len(flights)
    nominal = {r['controller']: r for r in rows if r['kind'] == 'nominal'}
    assert all(r['success_rate'] == 1.0 for r in nominal.values())
    assert nominal['SMC']['osc_u1']['median'] > nominal['SMC-NN']['osc_u1']['median']
    text = rb.conclusion(rows, len(flights), 1, 12.0)
    assert f'{len(flights)} flights' in text and 'constant wind at 4 N' in text


def test_cli_writes_the_report(tmp_path):
    out = tmp_path / 'rob'
    bin_dir = os.path.dirname(sys.executable)
    proc = subprocess.run([os.path.join(bin_dir, 'quad_study'), '--robustness', '--seeds', '1',
                           '--duration', '11', '--trajectories', 'spiral', '--out', str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / 'robustness.json').read_text())
    assert report['flights'] == len(report['runs']) == len(rb.conditions()) * len(rb.CONTROLLERS)
    assert (out / 'figures' / 'rmse_vs_magnitude.png').stat().st_size > 10000
    assert 'success' in (out / 'robustness.md').read_text()
