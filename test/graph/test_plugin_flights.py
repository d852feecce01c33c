"""
A controller from another package flies through the tools, and a broken one breaks none.

The fixtures of test/plugins/ (see test/unit/test_plugins.py) are put on PYTHONPATH, as
an installed package would be on the venv's path: every process of the graph finds them
through importlib.metadata, none is told about them otherwise.
"""

import json
import os
import subprocess
import sys

import graph_harness as gh

BIN = os.path.dirname(sys.executable)
FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'plugins')


def _env(*folders):
    env = gh.node_env(gh.next_domain())
    env['PYTHONPATH'] = os.pathsep.join(
        [os.path.join(FIXTURES, f) for f in folders] + [env.get('PYTHONPATH', '')]).strip(
        os.pathsep)
    return env


def _run(program, *args, env, timeout=300):
    return subprocess.run([os.path.join(BIN, program), *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def test_a_plugin_controller_flies_through_the_graph_as_offline(tmp_path):
    env = _env('good')
    listed = _run('quad_bringup', 'controllers', env=env)
    assert listed.returncode == 0 and 'fixture_pd' in listed.stdout, listed.stderr
    kit = subprocess.run([sys.executable, '-c', 'from quad_smc_nn.testing import '
                          "check_controller; print(check_controller('fixture_pd'))"],
                         capture_output=True, text=True, env=env, timeout=120)
    assert kit.returncode == 0 and 'batched' in kit.stdout, kit.stderr[-2000:]
    flags = ('--duration', '12', '--trajectories', 'circle', '--set', 'fixture_pd.position_kp=6')
    graph = _run('quad_bringup', 'study', '--paper', '--cases', 'fixture_pd:0', *flags,
                 '--out', str(tmp_path / 'graph'), '--no-plots', '--quiet', env=env)
    assert graph.returncode == 0, graph.stderr[-3000:]
    offline = _run('quad_study', '--offline', '--cases', 'fixture_pd:0', *flags, '--out',
                   str(tmp_path / 'offline'), '--no-plots', env=env)
    assert offline.returncode == 0, offline.stderr[-3000:]
    flown = [json.loads((tmp_path / 'graph' / 'report' / 'fixture_pd-circle-d0' /
                         'metrics.json').read_text()),
             json.loads((tmp_path / 'offline' / 'study.json').read_text())['runs'][0]]
    for run in flown:  # its own group, with the value given, flew
        assert run['scenario_parameters']['controller']['kind'] == 'fixture_pd'
        assert run['scenario_parameters']['fixture_pd']['position_kp'] == 6.0
    graph_rmse, offline_rmse = (r['tracking']['after_transient']['rmse_3d'] for r in flown)
    assert graph_rmse < 0.01  # it tracks the circle
    assert abs(graph_rmse - offline_rmse) <= 1e-9 * max(offline_rmse, 1e-9)  # lockstep = core
    params = tmp_path / 'graph' / 'runs' / 'fixture_pd-circle-d0' / 'params'
    assert 'fixture_pd:' in (params / 'smc_nn_controller_node.yaml').read_text()


def test_broken_plugins_beside_the_others_break_nothing_but_themselves(tmp_path):
    env = _env('good', 'broken')
    helped = _run('quad_bringup', '--help', env=env)
    assert helped.returncode == 0 and 'controllers' in helped.stdout
    listed = _run('quad_bringup', 'controllers', env=env)
    assert listed.returncode == 0, listed.stderr
    left_out = [line for line in listed.stdout.splitlines() if line.startswith('left out: ')]
    assert len(left_out) == 4 and any('quad-fixture-clash and quad-smc-nn' in x for x in left_out)
    assert 'fixture_pd' in listed.stdout and 'smc_nn' in listed.stdout
    asked = _run('quad_bringup', 'run', '--controller', 'pid', '--out', str(tmp_path / 'x'),
                 env=env)
    lines = [x for x in asked.stderr.splitlines() if x.strip()]
    assert asked.returncode == 2 and len(lines) == 1, asked.stderr
    assert "'pid' is claimed by quad-fixture-clash and quad-smc-nn" in lines[0]
    assert not (tmp_path / 'x').exists()
    broken = _run('quad_study', '--offline', '--cases', 'fixture_broken:0', '--out',
                  str(tmp_path / 'y'), env=env)
    assert broken.returncode == 2 and 'cannot be loaded: ImportError' in broken.stderr
    others = _run('quad_study', '--offline', '--cases', 'smc_nn:0', 'fixture_pd:0',
                  '--trajectories', 'circle', '--duration', '2', '--out', str(tmp_path / 'z'),
                  '--no-plots', env=env)
    assert others.returncode == 0, others.stderr[-3000:]
