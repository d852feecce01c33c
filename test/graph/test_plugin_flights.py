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
    assert "'pid' is claimed by quad-fixture-clash and quad-smc-nn: quad-smc-nn's is used" in (
        listed.stdout)
    for flag, name, cause in (('--controller', 'fixture_bad_default', 'is below the minimum'),
                              ('--trajectory', 'fixture_not_finite', 'is not finite')):
        asked = _run('quad_bringup', 'run', flag, name, '--out', str(tmp_path / 'x'), env=env)
        lines = [x for x in asked.stderr.splitlines() if x.strip()]
        assert asked.returncode == 2 and len(lines) == 1, asked.stderr
        assert f"'{name}' (package quad-fixture-clash" in lines[0] and cause in lines[0]
        assert not (tmp_path / 'x').exists()
    trajectories = _run('quad_bringup', 'trajectories', env=env)
    assert trajectories.returncode == 0 and 'fixture_line' in trajectories.stdout
    assert trajectories.stdout.count('left out: ') == 5
    broken = _run('quad_study', '--offline', '--cases', 'fixture_broken:0', '--out',
                  str(tmp_path / 'y'), env=env)
    assert broken.returncode == 2 and 'cannot be loaded: ImportError' in broken.stderr
    others = _run('quad_study', '--offline', '--cases', 'smc_nn:0', 'fixture_pd:0',
                  '--trajectories', 'circle', '--duration', '2', '--out', str(tmp_path / 'z'),
                  '--no-plots', env=env)
    assert others.returncode == 0, others.stderr[-3000:]


def test_the_kit_flies_each_controller_through_the_graph_as_offline():
    """check_graph_flight: the built-ins and a plugin, along a plugin's trajectory too."""
    cases = [('smc_nn', 'circle'), ('smc', 'spiral'), ('pid', 'lemniscate'),
             ('ismc_adaptive', 'circle'), ('fixture_pd', 'fixture_line')]
    code = ('import json, sys; from quad_smc_nn.testing import check_graph_flight; '
            f'print(json.dumps([check_graph_flight(k, t, duration=2.0) for k, t in {cases!r}]))')
    kit = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=_env('good'), timeout=600)
    assert kit.returncode == 0, kit.stderr[-3000:]
    differences = json.loads(kit.stdout.strip().splitlines()[-1])
    assert len(differences) == len(cases) and max(differences) <= 1e-6


def test_a_plugin_that_raises_in_flight_fails_the_flight_in_one_line(tmp_path):
    env = _env('good', 'broken')
    said = ("controller 'fixture_raises' (package quad-fixture-clash) raised at t = 0.552 s: "
            'ZeroDivisionError: fixture: a bug in compute')
    offline = _run('quad_study', '--offline', '--cases', 'fixture_raises:0', '--trajectories',
                   'circle', '--duration', '3', '--no-plots', '--out', str(tmp_path / 'o'),
                   env=env)
    assert offline.returncode == 1 and offline.stderr.strip().splitlines()[-1] == (
        f'quad_study: {said}'), offline.stderr[-2000:]
    graph = _run('quad_bringup', 'run', '--controller', 'fixture_raises', '--duration', '3',
                 '--no-eval', '--quiet', '--out', str(tmp_path / 'g'), env=env)
    assert graph.returncode == 1 and 'smc_nn_controller_node' in graph.stderr
    log = (tmp_path / 'g' / 'logs' / 'smc_nn_controller_node.log').read_text()
    assert [x for x in log.splitlines() if x.startswith(('[FATAL]', '[WARN]', '[ERROR]'))] == [
        x for x in log.splitlines() if x.endswith(said)]  # that one line, no traceback
    assert 'Traceback' not in graph.stderr + log


def test_a_robustness_campaign_flies_only_the_controllers_asked_plugins_included(tmp_path):
    env = _env('good')
    out = tmp_path / 'rob'
    proc = _run('quad_study', '--robustness', '--controllers', 'fixture_pd', 'smc_nn',
                '--seeds', '1', '--trajectories', 'fixture_line', '--duration', '11',
                '--no-plots', '--out', str(out), env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = json.loads((out / 'robustness.json').read_text())['runs']
    flown = {r['controller'] for r in runs}
    assert flown == {'PD (fixture)', 'SMC-NN', 'SMC-NN (continuous)'}  # smc_nn: both laws
    assert {r['trajectory'] for r in runs} == {'fixture_line'} and len(runs) == 3 * 25
    assert [r['success'] for r in runs if r['kind'] == 'nominal'] == [True] * 3
    unknown = _run('quad_study', '--robustness', '--controllers', 'lqr', '--out',
                   str(tmp_path / 'x'), env=env)
    assert unknown.returncode == 2 and "'lqr': the controller is one of" in unknown.stderr
    assert not (tmp_path / 'x').exists()


def test_a_plugins_group_is_ros_parameters_described_validated_and_settable_at_runtime():
    """ros2 run ... --ros-args -p controller.kind:=fixture_pd: its group, as the built-ins'."""
    env = _env('good')
    domain = int(env['ROS_DOMAIN_ID'])
    observer = gh.Observer(domain, [])
    node = subprocess.Popen(
        [os.path.join(BIN, 'smc_nn_controller_node'), '--ros-args', '-p',
         'controller.kind:=fixture_pd', '-p', 'fixture_pd.position_kp:=6.0'], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(observer.node, 'smc_nn_controller_node')
        assert client.wait_for_services(timeout_sec=30)
        described = client.describe_parameters(['fixture_pd.position_kp'])
        gh.wait_for(described.done, 10, 'describe_parameters')
        descriptor = described.result().descriptors[0]
        assert '1/s^2' in descriptor.description and not descriptor.read_only
        assert descriptor.floating_point_range[0].to_value == 1e3
        got = client.get_parameters(['fixture_pd.position_kp'])
        gh.wait_for(got.done, 10, 'get_parameters')
        assert got.result().values[0].double_value == 6.0  # the value given at start
        for values, words in (({'fixture_pd.position_kp': 2000.0}, 'fixture_pd.position_kp'),
                              ({'pid.position_kp': 5.0}, 'undeclared')):
            refused = observer.set_parameters('smc_nn_controller_node', values)[0]
            assert not refused.successful and words in refused.reason, refused.reason
        taken = observer.set_parameters('smc_nn_controller_node', {'fixture_pd.position_kp': 7.0})
        assert taken[0].successful and node.poll() is None
    finally:
        node.terminate()
        err = node.communicate(timeout=20)[1]
        observer.close()
    assert 'Traceback' not in err, err


def test_a_plugins_group_is_tuned_as_the_built_ins_are(tmp_path):
    """quad_tune reads the plugin's search space from its own spec() ranges."""
    out = tmp_path / 'tune'
    proc = _run('quad_tune', '--controller', 'fixture_pd', '--trials', '2', '--kinds',
                'nominal', '--trajectories', 'fixture_line', '--duration', '11',
                '--train-seeds', '1', '--holdout-seeds', '1', '--jobs', '1', '--no-plots',
                '--out', str(out), env=_env('good'))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((out / 'tune.json').read_text())
    assert report['group'] == 'fixture_pd' and report['trials']['complete'] == 2
    dims = {name: (low, high) for name, low, high, _ in report['space']['dims']}
    assert dims == {'position_kp': (2.0, 32.0), 'position_kd': (1.25, 20.0),
                    'attitude_kp': (100.0, 1600.0), 'attitude_kd': (10.0, 160.0)}
    assert 'fixture_pd:' in (out / 'tuned.yaml').read_text()
    wide = _run('quad_tune', '--controller', 'fixture_pd', '--range', 'position_kp=1:2000',
                '--out', str(tmp_path / 'x'), env=_env('good'))
    assert wide.returncode == 2 and "outside the parameter's range [0, 1000]" in wide.stderr
