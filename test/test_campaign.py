"""Campaigns: chunk plans, equal results whatever the batching, a resumable result store."""

import json
import os
import signal
import subprocess
import sys
import time

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quad_smc_nn.analysis import campaign, flight_metrics as fm, robustness as rb
from quad_smc_nn.core import offline
from quad_smc_nn.core.offline import fly_batch, shared_sim

BIN = os.path.join(os.path.dirname(sys.executable), 'quad_study')
# A small campaign: every condition and controller, one seed, one trajectory, 11 s flights.
SMALL = ['--robustness', '--seeds', '1', '--duration', '11', '--trajectories', 'spiral',
         '--no-plots']


def sample(seeds=1, kinds=('nominal', 'constant wind', 'gusts', 'sensor noise', 'motor lag')):
    return [f for f in rb.matrix(seeds=seeds, duration=11.0, trajectories=('circle',))
            if f.condition.kind in kinds]


SCENARIOS = [f.scenario for f in rb.matrix(seeds=2, duration=11.0)]


@settings(max_examples=60, deadline=None)
@given(size=st.integers(1, 400), picked=st.sets(st.integers(0, len(SCENARIOS) - 1),
                                                min_size=1, max_size=300),
       workers=st.integers(1, 4))
def test_a_plan_holds_each_flight_once_in_batchable_chunks(size, picked, workers):
    indices = sorted(picked)
    chunks = campaign.plan(SCENARIOS, indices, size, workers)
    # Whole rounds of chunks for the workers, unless every chunk is one flight already.
    assert len(chunks) % workers == 0 or all(len(c) == 1 for c in chunks)
    assert len(chunks) >= len(campaign.plan(SCENARIOS, indices, size))
    flat = [i for c in chunks for i in c]
    assert sorted(flat) == indices
    assert all(0 < len(c) <= size for c in chunks)
    assert [len(c) for c in chunks] == sorted((len(c) for c in chunks), reverse=True)
    for c in chunks:
        first = SCENARIOS[c[0]]
        # One batch: the same sim parameters but the rotor lag (a per-world array of the core).
        assert all(shared_sim(SCENARIOS[i].sim) == shared_sim(first.sim) for i in c)
        assert len({SCENARIOS[i].controller.kind == 'pid' for i in c}) == 1
    groups = {}
    for i in indices:
        groups.setdefault(campaign.batch_key(SCENARIOS[i]), []).append(i)
    for members in groups.values():  # near-equal pieces: no small remainder
        lengths = [len(c) for c in chunks if c[0] in members]
        assert max(lengths) - min(lengths) <= 1


def test_chunks_keep_plant_features_together():
    scenarios = [f.scenario for f in rb.matrix(seeds=2, duration=11.0)]
    mixed = sum(len({campaign.feature_key(scenarios[i])[:5] for i in c}) for c in
                campaign.plan(scenarios, range(len(scenarios)), 48))
    chunks = campaign.plan(scenarios, range(len(scenarios)), 48)
    # Sorted by feature within each batch group, a chunk is a run of that order: it holds
    # a second feature set only where the run crosses a boundary between two of them.
    groups = {}
    for s in scenarios:
        groups.setdefault(campaign.batch_key(s), set()).add(campaign.feature_key(s)[:5])
    boundaries = sum(len(features) - 1 for features in groups.values())
    assert mixed <= len(chunks) + boundaries
    shuffled = sum(len({campaign.feature_key(scenarios[i])[:5] for i in c}) for c in
                   [list(range(len(scenarios)))[k::len(chunks)] for k in range(len(chunks))])
    assert mixed < shuffled / 2  # far fewer than chunks cut without regard to the plant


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


@pytest.mark.parametrize('kind', ['smc_nn', 'pid'])
def test_batch_metrics_equal_each_flights_own_metrics_bit_for_bit(kind):
    kinds = ('nominal', 'gusts', 'payload step', 'motor lag')
    scenarios = [f.scenario for f in sample(kinds=kinds)]
    scenarios = [s.with_(controller={'kind': kind}) for s in scenarios]
    (indices, log), = offline.fly_groups(scenarios, keys=fm.KEYS)
    assert indices == list(range(len(scenarios)))
    log['position'][700, 2, 3] = float('nan')  # world 3 diverged
    batch = fm.batch_metrics(log, scenarios)
    logs = offline._split(log, len(scenarios))
    own = [fm.flight_metrics(one, s) for one, s in zip(logs, scenarios)]
    assert batch == own and batch[3] == fm.DIVERGED
    assert len({r['rmse_3d'] for r in batch}) >= 10  # per world, not shared
    assert batch[0]['gain_change'] != {'eps': None, 'w': None} or kind == 'pid'
    one = fm.batch_metrics({k: np.ascontiguousarray(v[..., :1]) if k != 't' else v
                            for k, v in log.items()},
                           scenarios[:1])
    assert one == batch[:1]  # a batch of one world: the same bits


def test_the_lean_log_gives_the_metrics_of_the_full_one():
    scenarios = [f.scenario for f in sample(kinds=('nominal', 'payload step'))]
    full = [fm.flight_metrics(log, s) for log, s in zip(fly_batch(scenarios, keys=fm.KEYS),
                                                        scenarios)]
    assert fm.fly_metrics(scenarios) == full


def test_a_store_resumes_and_ignores_a_cut_line(tmp_path):
    scenarios = [f.scenario for f in sample(kinds=('nominal', 'constant wind'))]
    folder = str(tmp_path / 'store')
    calls = []

    def counting(chunk, batched):
        calls.append(len(chunk))
        return fm.fly_metrics(chunk, batched)

    first = campaign.run(scenarios, counting, jobs=1, chunk=8, progress=None,
                         store=campaign.Store(folder, scenarios, {'seeds': 1}))
    assert sum(calls) == len(scenarios)
    results = os.path.join(folder, campaign.RESULTS)
    lines = open(results).read().splitlines(keepends=True)
    with open(results, 'w') as f:  # as a kill leaves it: some lines, the last one cut
        f.writelines(lines[:5] + [lines[5][:20]])
    calls.clear()
    again = campaign.run(scenarios, counting, jobs=1, chunk=8, progress=None,
                         store=campaign.Store(folder, scenarios, {'seeds': 1}))
    assert again == first and sum(calls) == len(scenarios) - 5


def test_a_store_refuses_other_flights_and_changes_nothing(tmp_path):
    scenarios = [f.scenario for f in sample(kinds=('nominal',))]
    folder = str(tmp_path / 'store')
    campaign.run(scenarios, fm.fly_metrics, jobs=1, progress=None,
                 store=campaign.Store(folder, scenarios, {'seeds': 1}))
    before = {n: open(os.path.join(folder, n)).read() for n in os.listdir(folder)}
    other = [s.with_(sim={'duration': 12.0}) for s in scenarios]
    with pytest.raises(campaign.CampaignError, match='seeds 2 here, 1 there') as err:
        campaign.Store(folder, other, {'seeds': 2}).load()
    assert '\n' not in str(err.value)
    with pytest.raises(campaign.CampaignError, match='other scenarios'):
        campaign.Store(folder, other, {'seeds': 1}).load()
    assert {n: open(os.path.join(folder, n)).read() for n in os.listdir(folder)} == before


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


def test_a_store_in_use_is_refused(tmp_path):
    scenarios = [f.scenario for f in sample(kinds=('nominal',))]
    folder = str(tmp_path / 'store')
    first = campaign.Store(folder, scenarios, {'seeds': 1})
    first.load()
    try:
        with pytest.raises(campaign.CampaignError, match='in use by another run'):
            campaign.Store(folder, scenarios, {'seeds': 1}).load()
    finally:
        first.close()
    again = campaign.Store(folder, scenarios, {'seeds': 1})
    again.load()  # free again once the first is closed
    again.close()
