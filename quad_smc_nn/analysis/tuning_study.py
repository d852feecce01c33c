"""
A tuning study in Optuna's storage: opened or resumed, its trials flown, its best judged.

The study lives in any SQLAlchemy URL Optuna's RDBStorage opens (a SQLite file by
default). A trial heartbeats while it flies; one whose process died (kill -9) is
failed once its heartbeat is ``2 * heartbeat`` old and flown again with the same
values (Optuna's RetryFailedTrialCallback), and a trial a stop interrupted is queued
again the same way: rerunning the command resumes, no finished trial lost or flown
twice. A study keeps what defines it (the space, the cells, the training seeds and
the scenario) and refuses to go on with another.
"""

import datetime
import json
import logging
import os
import threading
import time
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence
import warnings

from quad_smc_nn.analysis import tuning
from quad_smc_nn.analysis.robustness import conditions
from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.plugins import first_line
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_write
from quad_smc_nn.protocols.stops import StopRequested

HEARTBEAT = 10  # s between a running trial's heartbeats; stale after twice that
RETRIES = 3  # a trial whose process died is flown again at most this often
Fly = Callable[[Sequence[Scenario]], List[Dict[str, Any]]]  # scenarios -> their metrics


class TuneError(RuntimeError):
    """A storage or study that cannot be used (one line; nothing written to the study)."""


def shown(url: str) -> str:
    """Return ``url`` with any password hidden (for lines and files)."""
    try:
        from sqlalchemy.engine import make_url
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not a URL: shown as given (the error says so)
        return url


def definition(kind: str, space: tuning.Space, base: Scenario, train: Sequence[int],
               trajectories: Sequence[str], kinds: Sequence[str],
               mode: str = 'mean') -> Dict[str, Any]:
    """Return what a study's trials depend on (JSON-plain): a study refuses another one."""
    weights: Any = [list(w) for w in tuning.WEIGHTS]
    if mode == 'cells':  # 'mean' keeps the form the first studies stored
        weights = {'weights': weights, 'cells_against_hand_set': tuning.MARGIN}
    scenario = base.as_dict()
    scenario.pop('name')
    scenario.pop(space.group.GROUP)  # the searched group: its values are the trials'
    scenario['controller'] = {**scenario['controller'], 'kind': kind}
    return json.loads(json.dumps({
        'controller': kind, 'space': space.definition(), 'trajectories': list(trajectories),
        'kinds': list(kinds), 'training_seeds': list(train), 'scenario': scenario,
        'objective': weights}, default=str))


def quiet_optuna():
    """Return optuna, its info lines and its warnings about experimental features off."""
    import optuna
    optuna.logging.set_verbosity(logging.WARNING)
    warnings.filterwarnings('ignore', category=optuna.exceptions.ExperimentalWarning)
    return optuna


def open_study(url: str, name: str, defined: Dict[str, Any], seed: int,
               heartbeat: int = HEARTBEAT):
    """Return the study ``name`` in ``url``, created or resumed; TuneError if it cannot be."""
    optuna = quiet_optuna()
    try:
        storage = optuna.storages.RDBStorage(
            url, heartbeat_interval=heartbeat, grace_period=2 * heartbeat,
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                max_retry=RETRIES))
        names = [s.study_name for s in storage.get_all_studies()]
    except Exception as err:  # a bad URL, a missing driver, a server that refuses
        raise TuneError(f'--storage {shown(url)}: cannot open it ({first_line(err)})') from None
    if name in names:
        study = optuna.load_study(study_name=name, storage=storage)
        stored = study.user_attrs.get('definition')
        if stored != defined:
            keys = sorted(k for k in defined if (stored or {}).get(k) != defined[k])
            raise TuneError(f'study {name!r} in {shown(url)} was made with another '
                            f'{", ".join(keys) or "definition"}; give another --study-name '
                            f'or the same arguments')
    else:
        study = optuna.create_study(study_name=name, storage=storage, direction='minimize')
        study.set_user_attr('definition', defined)
    study.sampler = optuna.samplers.TPESampler(seed=seed + len(study.trials))
    optuna.storages.fail_stale_trials(study)
    return study


def settle(study, heartbeat: int = HEARTBEAT, say: Callable[[str], None] = print,
           clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep) -> List[int]:
    """
    Wait until each trial found running is known alive or dead; return the dead ones.

    A trial running when a command opens the study is another worker's, or one whose
    process died (kill -9) moments ago: once its heartbeat is ``2 * heartbeat`` old it is
    failed and queued again with its values (first in line). At most that long.
    """
    optuna = quiet_optuna()
    from optuna.trial import TrialState
    running = {t.number for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}
    if not running:
        return []
    say(f'quad_tune: trial(s) {", ".join(map(str, sorted(running)))} running: waiting up to '
        f'{2 * heartbeat} s for a heartbeat (a process killed flies them again)')
    deadline = clock() + 2 * heartbeat + 1.0
    while True:
        optuna.storages.fail_stale_trials(study)
        states = {t.number: t.state for t in study.get_trials(deepcopy=False)}
        dead = sorted(n for n in running if states[n] == TrialState.FAIL)
        if all(states[n] != TrialState.RUNNING for n in running) or clock() >= deadline:
            return dead
        sleep(min(0.25, heartbeat / 4))


def finished(study) -> int:
    """Return how many trials of the study are done (complete, or pruned as invalid)."""
    from optuna.trial import TrialState
    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,
                                                        TrialState.PRUNED)))


def objective(space: tuning.Space, base: Scenario, kind: str, seeds: Sequence[int],
              trajectories: Sequence[str], kinds: Sequence[str], fly: Fly,
              mode: str = 'mean'):
    """
    Return Optuna's objective: the trial's values flown over the cells, scored.

    ``mode`` 'cells' scores each trial against the hand-set values cell by cell
    (``tuning.score``): their cells are the hand-set trial's (stored with it), else
    flown once from ``base`` (whose group holds the hand-set values) and kept in the
    study's ``hand_set_cells``.
    """
    import optuna
    lock = threading.Lock()

    def hand_cells(trial, own):
        with lock:
            stored = trial.study.user_attrs.get('hand_set_cells')
            if stored is None:
                if trial.user_attrs.get('hand_set'):
                    stored = own
                else:
                    runs = tuning.flights(base, kind, seeds, trajectories, kinds)
                    stored = tuning.cell_summary(runs, fly([f.scenario for f in runs]))
                trial.study.set_user_attr('hand_set_cells', stored)
            return stored

    def value(trial) -> float:
        values = space.suggest(trial)
        try:
            scenario = base.with_(**{space.group.GROUP: values})
        except ParameterError as err:  # a cross-field rule of the group (eps_min < eps_max)
            trial.set_user_attr('invalid', str(err))
            raise optuna.TrialPruned(str(err)) from None
        runs = tuning.flights(scenario, kind, seeds, trajectories, kinds)
        results = fly([f.scenario for f in runs])
        if mode == 'cells':
            cells = tuning.cell_summary(runs, results)
            trial.set_user_attr('cells', cells)
            score = tuning.score(results, cells, hand_cells(trial, cells))
        else:
            score = tuning.score(results)
        trial.set_user_attr('score', score._asdict())
        return score.value

    return value


def run(study, space: tuning.Space, base_values: Mapping[str, Any], trials: int, value,
        on_trial: Optional[Callable] = None, parallel: int = 1) -> None:
    """
    Fly trials until ``trials`` are done; the first of a new study is the hand-set values.

    ``parallel`` trials fly at once (threads, each waiting on its flights' workers; the
    last ones may take the study past ``trials``). A stop (StopRequested from the
    flights) queues each interrupted trial's values again, then propagates.
    """
    import optuna
    from optuna.trial import TrialState
    if not study.trials and space.holds(base_values):
        study.enqueue_trial({d.name: float(base_values[d.name]) for d in space.dims},
                            user_attrs={'hand_set': True})
    if finished(study) >= trials:
        return
    callbacks = [optuna.study.MaxTrialsCallback(trials, states=(TrialState.COMPLETE,
                                                                TrialState.PRUNED))]
    if on_trial:
        callbacks.append(lambda s, t: on_trial(s, t))
    stopped: List[Any] = []

    def flown(trial) -> float:
        try:
            return value(trial)
        except StopRequested:
            stopped.append(trial)
            raise

    try:
        # The queued trials (the hand-set, a retry) one by one: two threads could take the
        # same one from SQLite, and the second then cannot report it ("Cannot tell a
        # COMPLETE trial"); the sampler's trials then ``parallel`` at once.
        waiting = len(study.get_trials(deepcopy=False, states=(TrialState.WAITING,)))
        if waiting and parallel > 1:
            study.optimize(flown, n_trials=waiting, callbacks=callbacks, gc_after_trial=False)
        if finished(study) < trials:
            study.optimize(flown, callbacks=callbacks, gc_after_trial=False, n_jobs=parallel)
    except StopRequested:
        for trial in stopped:  # stopped while it flew: not lost
            study.enqueue_trial(trial.params, user_attrs={**trial.user_attrs,
                                                          'retry_of': trial.number})
        raise


def best(study, space: tuning.Space) -> Dict[str, Any]:
    """Return the best complete trial's group values (searched and held)."""
    return {**study.best_trial.params, **space.fixed}


def judge(base: Scenario, kind: str, group: str, values: Mapping[str, Any],
          holdout: Sequence[int], trajectories: Sequence[str], kinds: Sequence[str],
          fly: Fly) -> List[Dict[str, Any]]:
    """Fly the hand-set and the tuned values on the hold-out seeds; return the per-cell rows."""
    hand = tuning.flights(base, kind, holdout, trajectories, kinds)
    tuned = tuning.flights(base.with_(**{group: dict(values)}), kind, holdout, trajectories,
                           kinds)
    results = fly([f.scenario for f in hand] + [f.scenario for f in tuned])
    return tuning.compare(hand, results[:len(hand)], results[len(hand):])


def provenance(study, url: str, kind: str, group: str, train: Sequence[int],
               holdout: Sequence[int], trajectories: Sequence[str], kinds: Sequence[str],
               duration: float, rows: Sequence[Mapping], mode: str = 'mean') -> List[str]:
    """Return the lines that say where a tuned file comes from."""
    import optuna
    from importlib.metadata import version
    good = sum(r['better_or_equal'] for r in rows)
    best = study.best_trial
    when = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')
    return [f'quad_tune: the {group} group of {CONTROLLERS[kind].label} ({kind}), tuned with '
            f'Optuna {optuna.__version__}, quad_smc_nn {version("quad_smc_nn")}, {when}',
            f'study {study.study_name!r} in {shown(url)}: trial {best.number}, objective '
            f'{mode} {best.value:.6g}, of {finished(study)} trials',
            f'training seeds {_span(train)}; hold-out seeds {_span(holdout)} (never trained on)',
            f'cells: {", ".join(trajectories)} x {len(conditions(kinds))} conditions '
            f'({", ".join(kinds)}), {duration:g} s flights',
            f'on the hold-out seeds as good as hand-set in {good} of {len(rows)} cells '
            '(tune.md)']


def _span(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    return f'{seeds[0]}..{seeds[-1]}' if len(seeds) > 2 else ', '.join(map(str, seeds))


def write_report(out: str, study, space: tuning.Space, kind: str, values: Mapping[str, Any],
                 rows: Sequence[Mapping], lines: Sequence[str], figures: bool = True,
                 extra: Optional[Mapping[str, Any]] = None) -> Dict[str, str]:
    """Write tuned.yaml, tune.json, tune.md and the figures into ``out``; return their paths."""
    from optuna.trial import TrialState
    os.makedirs(out, exist_ok=True)
    paths = {'yaml': os.path.join(out, 'tuned.yaml'), 'json': os.path.join(out, 'tune.json'),
             'markdown': os.path.join(out, 'tune.md')}
    atomic_write(paths['yaml'], tuning.tuned_file(kind, values, lines))
    trials = study.get_trials(deepcopy=False)
    counts = {s.name.lower(): sum(t.state == s for t in trials) for s in TrialState}
    hand = [t for t in trials if t.user_attrs.get('hand_set') and t.state == TrialState.COMPLETE]
    figure_names = []
    if figures:
        from quad_smc_nn.analysis.plots import tuning_figures
        quiet_optuna()
        figure_names = [os.path.relpath(p, out) for p in tuning_figures(
            study, rows, os.path.join(out, 'figures'))]
    best_trial = study.best_trial
    summary = {'study': study.study_name, 'controller': kind, 'group': space.group.GROUP,
               'provenance': list(lines), 'trials': counts, 'space': space.definition(),
               'best': {'trial': best_trial.number, 'value': best_trial.value,
                        'values': dict(values), 'score': best_trial.user_attrs.get('score')},
               'hand_set': {'trial': hand[0].number, 'value': hand[0].value,
                            'score': hand[0].user_attrs.get('score')} if hand else None,
               'holdout': list(rows), **dict(extra or {})}
    atomic_write(paths['json'], json.dumps(summary, indent=1, default=str))
    table = '\n'.join(f'| `{space.group.GROUP}.{k}` | {space.group().as_dict()[k]:g} | '
                      f'{v:.6g} |' for k, v in values.items() if isinstance(v, float))
    atomic_write(paths['markdown'], '# Tuned gains, judged on the hold-out seeds\n\n'
                 + ''.join(f'- {line}\n' for line in lines) + '\n'
                 + '| parameter | default | tuned |\n|---|---|---|\n' + table + '\n\n'
                 + tuning.compare_markdown(rows) + '\n'
                 + ''.join(f'![{n}]({n})\n' for n in figure_names))
    return paths
