"""Campaigns: chunk plans, equal results whatever the batching, a resumable result store."""

import json
import os
import signal
import subprocess
import sys
import time

from campaign_sample import sample
import pytest
from quad_smc_nn.analysis import campaign, flight_metrics as fm

BIN = os.path.join(os.path.dirname(sys.executable), 'quad_study')
# A small campaign: every condition and controller, one seed, one trajectory, 11 s flights.
SMALL = ['--robustness', '--seeds', '1', '--duration', '11', '--trajectories', 'spiral',
         '--no-plots']


def test_results_are_equal_whatever_the_batch_and_one_by_one():
    flights = sample()
    scenarios = [f.scenario for f in flights]
    big = campaign.run(scenarios, fm.fly_metrics, jobs=1, chunk=len(scenarios), progress=None)
    small = campaign.run(scenarios, fm.fly_metrics, jobs=2, chunk=7, progress=None)
    assert big == small  # bit for bit: a world's batch does not change its numbers
    for i in range(0, len(flights), 5):  # a sample against flights in plain floats
        alone = fm._fly_one(scenarios[i])
        assert alone['success'] == big[i]['success'] and alone['osc_u1'] == big[i]['osc_u1']
        # Rounding differs (math.sin against numpy's); a failing flight amplifies it.
        rel = 1e-9 if alone['success'] else 1e-3
        assert alone['rmse_3d'] == pytest.approx(big[i]['rmse_3d'], rel=rel)
        assert alone['tv_u1'] == pytest.approx(big[i]['tv_u1'], rel=rel)


def _report(out):
    report = json.loads((out / 'robustness.json').read_text())
    return report['runs'], report['summary']


def test_a_killed_campaign_resumes_to_the_same_report(tmp_path):
    whole, cut = tmp_path / 'whole', tmp_path / 'cut'
    proc = subprocess.run([BIN, *SMALL, '--out', str(whole), '--jobs', '2', '--chunk', '64'],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    results = cut / 'campaign' / campaign.RESULTS
    child = subprocess.Popen([BIN, *SMALL, '--out', str(cut), '--jobs', '2', '--chunk', '8'],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not (results.exists() and len(results.read_text().splitlines()) >= 8):
            assert child.poll() is None, 'the campaign ended before it was killed'
            assert time.monotonic() < deadline
            time.sleep(0.05)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    kept = len(results.read_text().splitlines())
    flights = len(_report(whole)[0])
    assert 8 <= kept < flights
    proc = subprocess.run([BIN, *SMALL, '--out', str(cut), '--jobs', '2', '--chunk', '16'],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len(results.read_text().splitlines()) == flights  # only the missing ones flew
    assert _report(cut) == _report(whole)


def test_a_changed_argument_is_refused_with_one_line(tmp_path):
    out = tmp_path / 'rob'
    args = ['--robustness', '--seeds', '1', '--duration', '11', '--trajectories', 'spiral',
            '--no-plots', '--out', str(out)]
    assert subprocess.run([BIN, *args], capture_output=True, timeout=600).returncode == 0
    store = out / 'campaign'
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    proc = subprocess.run([BIN, *args[:2], '3', *args[3:]], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 2
    assert proc.stderr.count('\n') == 1 and 'seeds 3 here, 1 there' in proc.stderr
    assert {p.name: p.read_bytes() for p in store.iterdir()} == before
