"""The campaign without processes: its plan, its chunks, its metrics, its store."""

import os

from campaign_sample import sample
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quad_smc_nn.analysis import campaign, flight_metrics as fm, robustness as rb
from quad_smc_nn.core import offline
from quad_smc_nn.core.offline import fly_batch, shared_sim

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
    scenarios = [f.scenario for kind in ('nominal', 'payload step')
                 for f in sample(kinds=(kind,))[:3]]
    full = [fm.flight_metrics(log, s) for log, s in zip(fly_batch(scenarios, keys=fm.KEYS),
                                                        scenarios)]
    assert fm.fly_metrics(scenarios) == full


def test_a_store_resumes_and_ignores_a_cut_line(tmp_path):
    # (Ten flights in chunks of four: the store neither knows nor cares how many.)
    scenarios = [f.scenario for kind in ('nominal', 'constant wind')
                 for f in sample(kinds=(kind,))[:5]]
    folder = str(tmp_path / 'store')
    calls = []

    def counting(chunk, batched):
        calls.append(len(chunk))
        return fm.fly_metrics(chunk, batched)

    # (Flown world by world, min_batch above their number: a batch of four is slower here.)
    first = campaign.run(scenarios, counting, jobs=1, chunk=4, progress=None, min_batch=99,
                         store=campaign.Store(folder, scenarios, {'seeds': 1}))
    assert sum(calls) == len(scenarios)
    results = os.path.join(folder, campaign.RESULTS)
    lines = open(results).read().splitlines(keepends=True)
    with open(results, 'w') as f:  # as a kill leaves it: some lines, the last one cut
        f.writelines(lines[:5] + [lines[5][:20]])
    calls.clear()
    again = campaign.run(scenarios, counting, jobs=1, chunk=4, progress=None, min_batch=99,
                         store=campaign.Store(folder, scenarios, {'seeds': 1}))
    assert again == first and sum(calls) == len(scenarios) - 5


def test_a_store_refuses_other_flights_and_changes_nothing(tmp_path):
    scenarios = [f.scenario for f in sample(kinds=('nominal',))][:2]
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
