"""
Vehicle presets through the tools and the real nodes.

``vehicle.preset`` sets the defaults a node declares (values given still override
them), ``--vehicle`` flies one through the graph, ``quad_bringup vehicles`` lists them
with their sources.
"""

import os
import subprocess
import sys

import graph_harness as gh
import numpy as np
from quad_smc_nn import scenario_file
from quad_smc_nn.analysis.study import evaluate_run
from quad_smc_nn.bag.flight_log import flight_log
from quad_smc_nn.core.controllers import SmcParams
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.scenario import preset_sections
from quad_smc_nn.core.vehicles import PRESETS

BIN = os.path.dirname(sys.executable)


def test_the_preset_parameter_sets_the_nodes_defaults_under_the_values_given():
    env = gh.node_env(gh.next_domain())
    observer = gh.Observer(int(env['ROS_DOMAIN_ID']), [])
    preset = preset_sections('crazyflie')
    nodes = [subprocess.Popen([os.path.join(BIN, name), '--ros-args', '-p',
                               'vehicle.preset:=crazyflie', '-p', 'vehicle.mass:=0.04'],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
             for name in ('quad_sim_node', 'smc_nn_controller_node')]
    try:
        names = ['vehicle.preset', 'vehicle.mass', 'vehicle.ixx', 'vehicle.thrust_to_weight']
        want = ['crazyflie', 0.04, 1.43e-5, preset['vehicle']['thrust_to_weight']]
        assert observer.get_parameters('quad_sim_node', names + ['sim.motor_time_constant']) == (
            want + [0.072])
        smc = sorted(PRESETS['crazyflie'].sections['smc'])
        assert observer.get_parameters('smc_nn_controller_node', names) == want
        shipped = observer.get_parameters('smc_nn_controller_node', [f'smc.{k}' for k in smc])
        assert shipped == [preset['smc'][k] for k in smc]
        assert shipped != [getattr(SmcParams(), k) for k in smc]  # not Table 2's
    finally:
        for node in nodes:
            node.terminate()
        errors = [node.communicate(timeout=20)[1] for node in nodes]
        observer.close()
    assert not any('Traceback' in e for e in errors), errors


def test_a_preset_flies_through_the_graph_and_a_wrong_name_is_one_line(tmp_path):
    env = gh.node_env(gh.next_domain())
    listed = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'vehicles'],
                            capture_output=True, text=True, env=env, timeout=60)
    assert listed.returncode == 0 and 'crazyflie' in listed.stdout
    assert 'rotorpy/vehicles/crazyflie_params.py' in listed.stdout
    out = tmp_path / 'run'
    run = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--vehicle', 'crazyflie',
                          '--duration', '12', '--quiet', '--no-plots', '--out', str(out)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    import yaml
    flown = yaml.safe_load((out / 'bag' / 'scenario.yaml').read_text())
    assert flown['vehicle']['preset'] == 'crazyflie' and flown['vehicle']['mass'] == 0.03
    # Its motor lag: the bag records commands, fly() the lagging applied speeds as well;
    # every metric (the saturation time of the commands too) is the offline flight's.
    scenario = scenario_file.load(str(out / 'bag' / 'scenario.yaml'))
    assert scenario.sim.motor_time_constant > 0.0
    offline = fly(scenario)
    assert np.abs(offline['rotor_speeds'] - offline['rotor_command']).max() > 1.0
    log, _ = flight_log(str(out / 'bag'))
    ours, theirs = evaluate_run(scenario, log), evaluate_run(scenario, offline)
    assert theirs['saturation']['any'] > 0.0  # else equal saturation says nothing
    gh.assert_metrics_close(ours, theirs)
    for argv in (['quad_bringup', 'run'], ['quad_study', '--offline'], ['quad_tune']):
        bad = subprocess.run([os.path.join(BIN, argv[0]), *argv[1:], '--vehicle', 'x500',
                              '--out', str(tmp_path / 'bad')], capture_output=True, text=True,
                             env=env, timeout=120)
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1, (argv, bad.stderr)
        assert "vehicle.preset: 'x500' is not one of paper, crazyflie" in lines[0], lines
    assert not (tmp_path / 'bad').exists()
