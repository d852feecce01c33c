"""The ``quad_study --offline`` console script, run as a user runs it."""

import json
import os
import subprocess
import sys

import pytest

BIN = os.path.join(os.path.dirname(sys.executable), 'quad_study')


def run(*args, timeout=300):
    return subprocess.run([BIN, *args], capture_output=True, text=True, timeout=timeout)


def test_offline_study_writes_the_table(tmp_path):
    out = tmp_path / 'study'
    proc = run('--offline', '--duration', '12', '--out', str(out), '--jobs', '2')
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / 'study.json').read_text())
    runs = {r['scenario']['name']: r for r in report['runs']}
    assert len(runs) == 12
    for trajectory in ('circle', 'spiral', 'lemniscate'):
        smc = runs[f'smc-{trajectory}-d0.8']['oscillation']['u1']['seconds']
        nn = runs[f'smc_nn-{trajectory}-d0.8']['oscillation']['u1']['seconds']
        assert nn < smc
    markdown = (out / 'study.md').read_text()
    assert '| circle | SMC | 0.8 |' in markdown and '52' in markdown
    assert '[12/12]' in proc.stdout
    figures = {p.name for p in (out / 'figures').iterdir()}
    assert {'table4.png', 'altitude-circle.png', 'thrust-lemniscate.png',
            'smc_nn-spiral-d0.8.png'} <= figures
    assert all((out / 'figures' / name).stat().st_size > 10000 for name in figures)


def test_scenario_file_overrides_every_run(tmp_path):
    scenario = tmp_path / 'heavy.yaml'
    scenario.write_text('vehicle:\n  mass: 2.5\n')
    out = tmp_path / 'study'
    proc = run('--offline', '--duration', '2', '--trajectories', 'spiral', '--out', str(out),
               '--scenario', str(scenario), '--no-plots')
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / 'study.json').read_text())
    assert len(report['runs']) == 4
    for r in report['runs']:  # every run flew the file's airframe for the flag's 2 s
        assert r['scenario_parameters']['vehicle']['mass'] == 2.5
        assert r['scenario_parameters']['sim']['duration'] == 2.0
    # A heavier vehicle on the same command is a different flight.
    default = run('--offline', '--duration', '2', '--trajectories', 'spiral', '--out',
                  str(tmp_path / 'default'), '--no-plots')
    assert default.returncode == 0, default.stderr
    plain = json.loads((tmp_path / 'default' / 'study.json').read_text())['runs']
    assert [r['tracking']['all']['rmse_3d'] for r in plain] != [
        r['tracking']['all']['rmse_3d'] for r in report['runs']]


def test_cases_choose_the_runs(tmp_path):
    out = tmp_path / 'study'
    proc = run('--offline', '--duration', '2', '--trajectories', 'circle', '--out', str(out),
               '--cases', 'smc_nn:0.8', 'pid:0', '--no-plots')
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / 'study.json').read_text())
    assert [r['scenario']['name'] for r in report['runs']] == ['smc_nn-circle-d0.8',
                                                               'pid-circle-d0']


@pytest.mark.parametrize('args, needle', [
    ((), '--offline'),
    (('--offline', '--duration', '-1'), '--duration'),
    (('--offline', '--trajectories', 'square'), 'square'),
    (('--offline', '--scenario', '/nonexistent.yaml'), 'nonexistent'),
    (('--offline', '--cases', 'lqr:0.8'), 'lqr'),
    (('--offline', '--cases', 'smc:much'), 'smc:much'),
    (('--offline', '--cases', 'smc:nan'), 'finite'),
    (('--robustness', '--duration', '5'), 'transient'),
    (('--offline', '--set', 'controler.eps_z=3'), 'controler'),
    (('--offline', '--with', 'storm=3'), 'unknown kind'),
])
def test_bad_arguments_are_refused(tmp_path, args, needle):
    proc = run(*args, '--out', str(tmp_path / 'x'))
    assert proc.returncode == 2
    assert needle in proc.stderr and proc.stderr.strip().count('\n') == 0, proc.stderr
    assert not (tmp_path / 'x').exists()


@pytest.mark.parametrize('text, needle', [('controller:\n  kind: lqr\n', 'controller.kind'),
                                          ('controller: 5\n', "'controller' must be a mapping")])
@pytest.mark.parametrize('mode', ['--offline', '--robustness'])
def test_bad_scenario_value_is_one_line(tmp_path, text, needle, mode):
    scenario = tmp_path / 'bad.yaml'
    scenario.write_text(text)
    proc = run(mode, '--scenario', str(scenario), '--out', str(tmp_path / 'x'))
    assert proc.returncode == 2
    assert proc.stderr.strip().count('\n') == 0 and needle in proc.stderr, proc.stderr
