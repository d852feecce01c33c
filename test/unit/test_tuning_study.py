"""
A tuning study in its storage (SQLite here): resumed, refused, stopped and judged.

The flights are a pure function of the gains here (the study's logic, not the
physics, is under test: test/graph/test_tune.py flies the real command).
"""

import json
import os

import pytest
from quad_smc_nn.analysis import tuning, tuning_study
from quad_smc_nn.core.controllers import SmcParams
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.protocols.stops import StopRequested

CELLS = (['circle'], ['nominal'])


def synthetic(scenarios):
    """One flight's metrics: succeeds when k4 > 2.5, RMSE smallest at k4 = 3."""
    out = []
    for s in scenarios:
        k4 = s.tuning.k4
        out.append({'success': k4 > 2.5, 'finite': True, 'rmse_3d': abs(k4 - 3.0) + 0.01,
                    'osc_u1': 0.0, 'tv_u1': 1.0})
    return out


def _setup(tmp_path, name='s', seed=0, span=tuning.SPAN):
    base = Scenario().with_(sim={'duration': 12.0})
    space = tuning.Space.of(SmcParams, tune=['k4'], span=span)
    defined = tuning_study.definition('smc_nn', space, base, [0], *CELLS)
    url = f'sqlite:///{tmp_path / "study.db"}'
    study = tuning_study.open_study(url, name, defined, seed)
    value = tuning_study.objective(space, base, 'smc_nn', [0], *CELLS, synthetic)
    return study, space, base, value, url, defined


def _finished(study):
    return tuning_study.finished(study)


def test_the_first_trial_is_the_hand_set_values_and_the_best_beats_it(tmp_path):
    study, space, base, value, *_ = _setup(tmp_path)
    tuning_study.run(study, space, base.tuning.as_dict(), 8, value)
    first = study.trials[0]
    assert first.user_attrs['hand_set'] and first.params == {'k4': 2.0}
    assert first.user_attrs['score']['success_rate'] == 0.0
    assert _finished(study) == 8 and study.best_value < first.value
    assert tuning_study.best(study, space)['k4'] > 2.5


def test_the_same_command_resumes_without_losing_or_repeating_a_trial(tmp_path):
    study, space, base, value, url, defined = _setup(tmp_path)
    tuning_study.run(study, space, base.tuning.as_dict(), 4, value)
    before = [t.params for t in study.trials]
    again = tuning_study.open_study(url, 's', defined, 0)
    tuning_study.run(again, space, base.tuning.as_dict(), 4, value)
    assert len(again.trials) == 4  # done: nothing flown
    tuning_study.run(again, space, base.tuning.as_dict(), 7, value)
    assert [t.params for t in again.trials[:4]] == before
    assert _finished(again) == 7 and len(again.trials) == 7
    assert sum(bool(t.user_attrs.get('hand_set')) for t in again.trials) == 1


def test_one_seed_gives_the_same_trials_and_the_same_best(tmp_path):
    runs = []
    for n in (1, 2):
        folder = tmp_path / str(n)
        folder.mkdir()
        study, space, base, value, *_ = _setup(folder)
        tuning_study.run(study, space, base.tuning.as_dict(), 6, value)
        runs.append(([t.params for t in study.trials], study.best_trial.number))
    assert runs[0] == runs[1]
    other, space, base, value, *_ = _setup(tmp_path, name='other', seed=1)
    tuning_study.run(other, space, base.tuning.as_dict(), 6, value)
    assert [t.params for t in other.trials][1:] != runs[0][0][1:]


def test_a_study_with_another_space_is_refused_and_left_as_it_was(tmp_path):
    study, space, base, value, url, _ = _setup(tmp_path)
    tuning_study.run(study, space, base.tuning.as_dict(), 2, value)
    wider = tuning.Space.of(SmcParams, tune=['k4'], span=8.0)
    other = tuning_study.definition('smc_nn', wider, base, [0], *CELLS)
    with pytest.raises(tuning_study.TuneError, match="study 's' in sqlite:///.* was made "
                       'with another space; give another --study-name'):
        tuning_study.open_study(url, 's', other, 0)
    longer = tuning_study.definition('smc_nn', space, base.with_(sim={'duration': 20.0}),
                                     [0], *CELLS)
    with pytest.raises(tuning_study.TuneError, match='another scenario'):
        tuning_study.open_study(url, 's', longer, 0)
    kept = tuning_study.open_study(url, 's', tuning_study.definition(
        'smc_nn', space, base, [0], *CELLS), 0)
    assert len(kept.trials) == 2


def test_a_storage_that_cannot_be_opened_is_one_line_and_writes_nothing(tmp_path):
    missing = tmp_path / 'no' / 'such' / 'folder' / 'study.db'
    for url, shown in ((f'sqlite:///{missing}', 'sqlite:///'),
                       ('postgresql://me:secret@127.0.0.1:9/db', 'postgresql://me:***@'),
                       ('not a url', 'not a url')):
        with pytest.raises(tuning_study.TuneError) as err:
            tuning_study.open_study(url, 's', {}, 0)
        assert shown in str(err.value) and 'cannot open it' in str(err.value)
        assert 'secret' not in str(err.value) and '\n' not in str(err.value)
    assert not os.path.exists(tmp_path / 'no')


def test_a_trial_stopped_while_it_flies_is_flown_again_with_the_same_values(tmp_path):
    study, space, base, _, url, defined = _setup(tmp_path)
    calls = []

    def stopped_at_third(scenarios):
        calls.append(scenarios[0].tuning.k4)
        if len(calls) == 3:
            raise StopRequested(15)
        return synthetic(scenarios)

    value = tuning_study.objective(space, base, 'smc_nn', [0], *CELLS, stopped_at_third)
    with pytest.raises(StopRequested):
        tuning_study.run(study, space, base.tuning.as_dict(), 5, value)
    assert _finished(study) == 2
    resumed = tuning_study.open_study(url, 's', defined, 0)
    value = tuning_study.objective(space, base, 'smc_nn', [0], *CELLS, synthetic)
    tuning_study.run(resumed, space, base.tuning.as_dict(), 5, value)
    states = [t.state.name for t in resumed.trials]
    assert states == ['COMPLETE', 'COMPLETE', 'FAIL', 'COMPLETE', 'COMPLETE', 'COMPLETE']
    assert resumed.trials[3].params == {'k4': calls[2]}
    assert resumed.trials[3].user_attrs['retry_of'] == 2


def test_values_that_break_a_rule_of_the_group_are_pruned_with_the_reason(tmp_path):
    base = Scenario().with_(sim={'duration': 12.0})
    space = tuning.Space.of(SmcParams, tune=['eps_min', 'eps_max'],
                            ranges={'eps_min': (1.0, 100.0), 'eps_max': (1.0, 100.0)})
    url = f'sqlite:///{tmp_path / "study.db"}'
    study = tuning_study.open_study(url, 's', tuning_study.definition(
        'smc_nn', space, base, [0], *CELLS), 0)
    value = tuning_study.objective(space, base, 'smc_nn', [0], *CELLS, synthetic)
    tuning_study.run(study, space, base.tuning.as_dict(), 12, value)
    pruned = [t for t in study.trials if t.state.name == 'PRUNED']
    assert pruned and all(t.params['eps_min'] > t.params['eps_max'] for t in pruned)
    assert all('exceeds eps_max' in t.user_attrs['invalid'] for t in pruned)
    complete = [t for t in study.trials if t.state.name == 'COMPLETE']
    assert complete and all(t.params['eps_min'] <= t.params['eps_max'] for t in complete)


def test_the_report_writes_the_tuned_file_the_table_and_the_json(tmp_path):
    study, space, base, value, url, _ = _setup(tmp_path)
    tuning_study.run(study, space, base.tuning.as_dict(), 5, value)
    values = tuning_study.best(study, space)
    rows = tuning_study.judge(base, 'smc_nn', 'smc', values, [1, 2], *CELLS, synthetic)
    assert [r['hand']['success_rate'] for r in rows] == [0.0]
    assert rows[0]['tuned']['success_rate'] == 1.0 and rows[0]['better_or_equal']
    lines = tuning_study.provenance(study, url, 'smc_nn', 'smc', [0], [1, 2], *CELLS, 12.0,
                                    rows)
    assert 'hold-out seeds 1, 2' in lines[2] and 'in 1 of 1 cells' in lines[-1]
    paths = tuning_study.write_report(str(tmp_path / 'out'), study, space, 'smc_nn', values,
                                      rows, lines, figures=False)
    with open(paths['json']) as stream:
        report = json.load(stream)
    assert report['best']['values'] == values and report['hand_set']['trial'] == 0
    assert report['trials']['complete'] == 5
    with open(paths['markdown']) as stream:
        assert f'| `smc.k4` | 2 | {values["k4"]:.6g} |' in stream.read()


def test_a_trial_found_running_is_waited_for_at_most_twice_the_heartbeat(tmp_path):
    study, space, base, value, *_ = _setup(tmp_path)
    said, now = [], [0.0]
    assert tuning_study.settle(study, 5, said.append) == [] and said == []

    def sleep(seconds):
        now[0] += seconds

    with pytest.warns(UserWarning, match='Heartbeat'):  # (optimize would start one)
        alive = study.ask()  # running, and (no heartbeat thread here) never stale
    assert tuning_study.settle(study, 5, said.append, lambda: now[0], sleep) == []
    assert said == [f'quad_tune: trial(s) {alive.number} running: waiting up to 10 s for a '
                    'heartbeat (a process killed flies them again)']
    assert 11.0 <= now[0] <= 11.25


def test_the_wait_ends_as_soon_as_the_running_trial_finishes(tmp_path):
    study, *_ = _setup(tmp_path)
    now = [0.0]
    with pytest.warns(UserWarning, match='Heartbeat'):
        alive = study.ask()

    def sleep(seconds):
        now[0] += seconds
        study.tell(alive, 1.0)  # its worker finished it meanwhile

    assert tuning_study.settle(study, 5, lambda line: None, lambda: now[0], sleep) == []
    assert now[0] == 0.25
