"""
quad_tune as a user runs it: a study in SQLite, killed with kill -9 and resumed, bad input.

The tuned file is read by a command (--scenario) and by the real controller node over
DDS (--ros-args --params-file).
"""

import hashlib
import json
import os
import signal
import subprocess
import sys

import graph_harness as gh
import yaml

BIN = os.path.dirname(sys.executable)
SHORT = ['--trajectories', 'circle', '--train-seeds', '1', '--holdout-seeds', '1', '--jobs', '1']


def _run(*args, env=None, timeout=300):
    return subprocess.run([os.path.join(BIN, 'quad_tune'), *args], capture_output=True,
                          text=True, env=env or gh.node_env(gh.next_domain()), timeout=timeout)


def _trials(path, name='smc_nn'):
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=name, storage=f'sqlite:///{path}').trials


def test_a_tuning_run_writes_gains_that_the_commands_and_the_nodes_read(tmp_path):
    out = tmp_path / 'tune'
    proc = _run('--trials', '3', '--kinds', 'wind', '--duration', '11', '--tune', 'smc.k4',
                'smc.k5', '--objective', 'cells', '--out', str(out), *SHORT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count('] trial ') == 3 and '[hand-set]' in proc.stdout
    trials = _trials(out / 'study.db')  # scored cell by cell against the hand-set's
    assert all(len(t.user_attrs['cells']) == 3 for t in trials)
    assert trials[0].user_attrs['score']['cell_penalty'] == 0.0
    report = json.loads((out / 'tune.json').read_text())
    assert report['trials']['complete'] == 3 and len(report['holdout']) == 3  # 3 wind cells
    assert {'history.png', 'importances.png', 'holdout.png'} <= set(os.listdir(out / 'figures'))
    tuned = report['best']['values']
    text = (out / 'tuned.yaml').read_text()
    assert "# study 'smc_nn' in sqlite:///" in text and 'hold-out seeds 1' in text
    assert 'objective cells ' in text
    assert yaml.safe_load(text)['/**']['ros__parameters']['smc'] == tuned
    env = gh.node_env(gh.next_domain())
    study = subprocess.run([os.path.join(BIN, 'quad_study'), '--offline', '--scenario',
                            str(out / 'tuned.yaml'), '--cases', 'smc_nn:0', '--trajectories',
                            'circle', '--duration', '2', '--no-plots', '--out',
                            str(tmp_path / 'study')], capture_output=True, text=True, env=env,
                           timeout=120)
    assert study.returncode == 0, study.stderr[-2000:]
    run = json.loads((tmp_path / 'study' / 'study.json').read_text())['runs'][0]
    flown = run['scenario_parameters']['smc']
    assert (flown['k4'], flown['k5']) == (tuned['k4'], tuned['k5']) != (2.0, 2.0)
    domain = int(env['ROS_DOMAIN_ID'])
    observer = gh.Observer(domain, [])
    node = subprocess.Popen([os.path.join(BIN, 'smc_nn_controller_node'), '--ros-args',
                             '--params-file', str(out / 'tuned.yaml')], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        got = observer.get_parameters('smc_nn_controller_node',
                                      ['smc.k4', 'smc.k5', 'controller.kind'])
        assert got == [tuned['k4'], tuned['k5'], 'smc_nn']
    finally:
        node.terminate()
        err = node.communicate(timeout=20)[1]
        observer.close()
    assert 'Traceback' not in err, err


def test_a_run_killed_with_kill_9_resumes_and_flies_the_killed_trial_again(tmp_path):
    out = tmp_path / 'tune'
    db = out / 'study.db'
    args = ['--trials', '5', '--kinds', 'nominal', '--duration', '20', '--tune', 'smc.k4',
            '--heartbeat', '1', '--no-plots', '--out', str(out), *SHORT]
    env = gh.node_env(gh.next_domain())
    proc = subprocess.Popen([os.path.join(BIN, 'quad_tune'), *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        def running_after_two():
            if not db.exists():
                return False
            try:
                trials = _trials(db)
            except Exception:  # noqa: B902 - the study is being created
                return False
            done = [t for t in trials if t.state.name == 'COMPLETE']
            return len(done) >= 2 and trials[-1].state.name == 'RUNNING'
        gh.wait_for(running_after_two, 120, 'a third trial running', poll=0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = _trials(db)
    killed = before[-1]
    assert killed.state.name == 'RUNNING'
    complete_before = sum(t.state.name == 'COMPLETE' for t in before)
    resumed = _run(*args, env=env)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f'{complete_before} done before' in resumed.stdout
    after = _trials(db)
    assert after[killed.number].state.name == 'FAIL'
    again = [t for t in after if t.system_attrs.get('failed_trial') == killed.number]
    assert len(again) == 1 and again[0].params == killed.params
    assert again[0].state.name == 'COMPLETE'
    assert sum(t.state.name == 'COMPLETE' for t in after) == 5
    numbers = [t.number for t in after]
    assert numbers == list(range(len(after)))
    assert [t.params for t in after[:complete_before]] == [t.params for t in before[
        :complete_before]]


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_bad_input_is_one_line_exit_2_and_writes_nothing_to_the_study(tmp_path):
    from quad_smc_nn.analysis import tuning, tuning_study
    from quad_smc_nn.core.controllers import SmcParams
    from quad_smc_nn.core.scenario import Scenario
    out = tmp_path / 'tune'
    out.mkdir()
    space = tuning.Space.of(SmcParams, tune=['k4'])
    base = Scenario().with_(sim={'duration': 11.0})
    url = f'sqlite:///{out / "study.db"}'
    tuning_study.open_study(url, 'smc_nn', tuning_study.definition(
        'smc_nn', space, base, [0], ['circle'], ['nominal']), 0)
    kept = _digest(out / 'study.db')
    env = gh.node_env(gh.next_domain())
    for args, words in (
            (['--tune', 'smc.k5'], "study 'smc_nn' in sqlite:///"),
            (['--range', 'smc.k4=0:1e9'], 'smc.k4: the range 0:1e+09 is outside the '
             "parameter's range [0, 10000]"),
            (['--range', 'smc.k4=3'], 'expected FIELD=LOW:HIGH'),
            (['--tune', 'pid.position_kp'], 'the tuned group is smc, not pid'),
            (['--freeze', 'smc.k4=-2'], 'smc.k4: -2 is below the minimum'),
            (['--storage', f'sqlite:///{tmp_path}/none/x.db'], 'cannot open it'),
            (['--storage', 'mysql://me:secret@127.0.0.1:9/db'], 'mysql://me:***@'),
            (['--kinds', 'storm'], "'storm': a kind is one of nominal"),
            (['--trials', '0'], '--trials must be at least 1'),
            (['--duration', '5'], 'must exceed the 10 s transient'),
            (['--set', 'smc.k4=-1'], 'smc.k4: -1 is below the minimum')):
        proc = _run('--kinds', 'nominal', '--duration', '11', '--out', str(out), *SHORT,
                    *args, env=env)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (args, proc.stderr)
        assert words in lines[0], (args, proc.stderr)
        assert 'secret' not in proc.stderr
    assert _digest(out / 'study.db') == kept and len(_trials(out / 'study.db')) == 0
    assert not (tmp_path / 'none').exists() and sorted(os.listdir(out)) == ['study.db']


def test_trials_fly_in_parallel_on_ray_into_the_one_storage(tmp_path):
    out = tmp_path / 'tune'
    env = {**gh.node_env(gh.next_domain()), 'RAY_USAGE_STATS_ENABLED': '0'}
    env.pop('RAY_ADDRESS', None)
    proc = _run('--trials', '4', '--parallel', '2', '--engine', 'ray', '--jobs', '2',
                '--kinds', 'wind', '--duration', '11', '--tune', 'smc.k4', '--no-plots',
                '--out', str(out), *SHORT[:-2], env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    trials = [t for t in _trials(out / 'study.db') if t.state.name == 'COMPLETE']
    assert len(trials) >= 4
    overlapping = [(a.number, b.number) for a in trials for b in trials if a.number < b.number
                   and a.datetime_start < b.datetime_complete
                   and b.datetime_start < a.datetime_complete]
    assert overlapping, [(t.number, t.datetime_start, t.datetime_complete) for t in trials]
