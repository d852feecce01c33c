"""The Monte Carlo robustness study: its matrix, reproducibility and report."""

import json
import os
import subprocess
import sys

import pytest
from quad_smc_nn.analysis import robustness as rb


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
