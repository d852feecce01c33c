"""
One precedence everywhere: defaults < scenario file < flags given on the command line.

One scenario file is flown through ``quad_bringup run``, ``quad_bringup study`` and
``quad_study --offline`` (real graph, real bags), and the parameters each recorded
are compared: the file's values hold where no flag is given, and a flag given
explicitly wins over the file. Also the happy paths of --set, --with, --cases,
--sweep-gains and ``quad_study --robustness --replay``.
"""

import json
import os
import subprocess
import sys

from bringup_scripts import study
import graph_harness as gh
import pytest
from quad_smc_nn.analysis import robustness
import yaml

BIN = os.path.dirname(sys.executable)
SCENARIO = {'sim': {'duration': 2.0, 'control_rate': 200.0}, 'vehicle': {'mass': 2.2},
            'smc': {'eps_z': 1.5}, 'disturbance': {'wind_y': 0.3}}


def run(program, *args, timeout=300):
    proc = subprocess.run([os.path.join(BIN, program), *args], capture_output=True, text=True,
                          timeout=timeout, env=gh.node_env(gh.next_domain()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def load(path):
    with open(path) as stream:
        return yaml.safe_load(stream)


def without_name(parameters):
    return {k: v for k, v in parameters.items() if k not in ('name', 'conventions')}


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(SCENARIO))
    return str(path)


def test_one_scenario_file_flies_the_same_through_every_command(tmp_path, scenario_file):
    run('quad_bringup', 'run', '--scenario', scenario_file, '--controller', 'smc_nn',
        '--trajectory', 'circle', '--gains', '0', '--out', str(tmp_path / 'run'), '--no-eval',
        '--quiet')
    run('quad_bringup', 'study', '--paper', '--scenario', scenario_file, '--cases', 'smc_nn:0',
        '--trajectories', 'circle', '--out', str(tmp_path / 'study'), '--no-plots', '--quiet')
    run('quad_study', '--offline', '--scenario', scenario_file, '--cases', 'smc_nn:0',
        '--trajectories', 'circle', '--out', str(tmp_path / 'offline'), '--no-plots')
    flown = {
        'run': load(tmp_path / 'run' / 'bag' / 'scenario.yaml'),
        'study': load(tmp_path / 'study' / 'runs' / 'smc_nn-circle-d0' / 'bag' / 'scenario.yaml'),
        'offline': json.loads((tmp_path / 'offline' / 'study.json').read_text())['runs'][0][
            'scenario_parameters'],
    }
    assert without_name(flown['run']) == without_name(flown['study']) == without_name(
        flown['offline'])
    assert flown['run']['conventions'] == flown['study']['conventions'] == 2  # what the bag holds
    for section, values in SCENARIO.items():  # the file's values, not the defaults (60 s)
        for field, value in values.items():
            assert flown['run'][section][field] == value, (section, field)
    # The node parameter files carry them too.
    params = tmp_path / 'run' / 'params'
    sim = load(params / 'quad_sim_node.yaml')['quad_sim_node']['ros__parameters']
    controller = load(params / 'smc_nn_controller_node.yaml')['smc_nn_controller_node'][
        'ros__parameters']
    assert sim['sim']['duration'] == 2.0 and sim['vehicle']['mass'] == 2.2
    assert sim['disturbance']['wind_y'] == 0.3
    assert controller['smc']['eps_z'] == 1.5 and controller['sim']['control_rate'] == 200


def test_flags_given_override_the_file(tmp_path, scenario_file):
    flags = ('--duration', '1.5', '--set', 'smc.eps_z=2.5', '--with', 'wind=1.2')
    run('quad_bringup', 'run', '--scenario', scenario_file, *flags, '--out',
        str(tmp_path / 'run'), '--no-eval', '--quiet')
    run('quad_study', '--offline', '--scenario', scenario_file, *flags, '--cases', 'smc_nn:0',
        '--trajectories', 'spiral', '--out', str(tmp_path / 'offline'), '--no-plots')
    params = tmp_path / 'run' / 'params'
    sim = load(params / 'quad_sim_node.yaml')['quad_sim_node']['ros__parameters']
    controller = load(params / 'smc_nn_controller_node.yaml')['smc_nn_controller_node'][
        'ros__parameters']
    offline = json.loads((tmp_path / 'offline' / 'study.json').read_text())['runs'][0][
        'scenario_parameters']
    for flown in (sim, controller, offline):
        assert flown['sim']['duration'] == 1.5  # the flag, over the file's 2.0
        assert flown['vehicle']['mass'] == 2.2  # the file, where no flag is given
    for flown in (controller, offline):
        assert flown['smc']['eps_z'] == 2.5
    for flown in (sim, offline):
        assert flown['disturbance']['wind_x'] == 1.2 and flown['disturbance']['wind_y'] == 0.3


@pytest.mark.parametrize('document, argv, duration', [
    ({}, [], 40.0), ({'sim': {'duration': 20.0}}, [], 20.0),
    ({'sim': {'duration': 20.0}}, ['--duration', '15'], 15.0)])
def test_the_robustness_study_keeps_the_same_precedence(tmp_path, document, argv, duration):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(document))
    args = study.parse_args(['--robustness', '--scenario', str(path), *argv])
    built = study.scenario_from_args(args, builtin={'sim': {'duration': 40.0}})
    assert built.sim.duration == duration


def test_sweep_gains_flies_smc_and_smc_nn_at_each_gain(tmp_path):
    out = tmp_path / 'study'
    run('quad_bringup', 'study', '--paper', '--sweep-gains', '0.5', '--trajectories', 'spiral',
        '--duration', '1', '--out', str(out), '--no-plots', '--quiet')
    report = json.loads((out / 'report' / 'study.json').read_text())
    runs = {r['scenario']['name']: r for r in report['runs']}
    assert set(runs) == {'smc-spiral-d0.5', 'smc_nn-spiral-d0.5'}
    for name, r in runs.items():
        assert r['scenario']['gains'] == [0.5] * 4
        assert r['scenario']['controller'] == name.split('-')[0]
        assert r['bag']['samples'] == 250  # 1 s at 250 Hz


def test_robustness_replay_agrees_with_the_core(tmp_path):
    out = tmp_path / 'robustness'
    proc = run('quad_study', '--robustness', '--seeds', '1', '--trajectories', 'circle',
               '--duration', '11', '--replay', '2', '--out', str(out), '--no-plots')
    report = json.loads((out / 'robustness.json').read_text())
    flights = len(robustness.CONTROLLERS) * len(robustness.conditions())  # one trajectory, seed
    assert report['flights'] == len(report['runs']) == flights
    replay = (out / 'replay.md').read_text()
    rows = [line for line in replay.splitlines() if line.startswith('| SMC-NN, circle')]
    assert len(rows) == 1 and 'nominal=0' in rows[0]
    rows = [line for line in replay.splitlines() if line.startswith('| ISMC-A, circle')]
    assert len(rows) == 1 and 'nominal=0' in rows[0]
    worst = float(replay.split('Largest relative RMSE difference: ')[1].split('.\n')[0])
    assert worst < 1e-9, replay
    assert 'replay [2/2]' in proc.stdout
