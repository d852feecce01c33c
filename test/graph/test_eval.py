"""Offline evaluation of recorded bags: the bag's metrics equal the in-memory flight's."""

import json
import os
from pathlib import Path
import subprocess
import sys

import bag_harness as bh
from domains import next_domain
import graph_harness as gh
import numpy as np
import pytest
from quad_smc_nn import scenario_file
from quad_smc_nn.analysis.study import evaluate_run
from quad_smc_nn.bag import reader
from quad_smc_nn.bag.flight_log import flight_log, SCENARIO_FILE
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.ros import messages, topics

ROOT = Path(__file__).resolve().parents[2]
DURATION = 14.0
GAINS = {f'gain_{k}': 0.8 for k in 'abcd'}
# Topics the controller and the trajectory node publish: the recorder must have them
# before the flight starts (the sim itself waits for the recorder's /quad/odom).
EARLY_TOPICS = (topics.REFERENCE, topics.COMMAND, topics.TELEMETRY)


def _domain() -> int:
    """Return a domain of this run's range for one process."""
    return next_domain()


def _scenario(name: str, controller: str) -> Scenario:
    return Scenario(name=name).with_(sim={'duration': DURATION},
                                     controller={'kind': controller}, disturbance=GAINS)


def _recorder_ready(observer) -> bool:
    """Whether the recorder subscribed to each topic the flight's first sample needs."""
    for topic in EARLY_TOPICS:
        infos = observer.node.get_subscriptions_info_by_topic(topic)
        if not any(info.node_name == 'mcap_recorder_node' for info in infos):
            return False
    return True


def record_flight(bag_dir: Path, scenario: Scenario) -> Path:
    """Fly the lockstep graph with the recorder running; write scenario.yaml beside the bag."""
    domain = _domain()
    env = gh.node_env(domain)
    recorder = bh.start_recorder(str(bag_dir), env)
    observer = gh.Observer(domain, [topics.CLOCK])
    params = {'graph.time_mode': 'lockstep', 'sim.duration': DURATION,
              'sim_node.wait_for_subscribers': 2, 'sim_node.on_finish': 'exit',
              **{f'disturbance.{k}': v for k, v in GAINS.items()}}
    per_node = {'smc_nn_controller_node': {'controller.kind': scenario.controller.kind},
                'trajectory_node': {'trajectory.kind': scenario.trajectory.kind}}
    ready = []

    def recorder_subscribed():
        # Not raising here: Graph would leave the nodes it already started running.
        try:
            ready.append(gh.wait_for(lambda: _recorder_ready(observer), 30, 'the recorder'))
        except AssertionError:
            pass
    try:
        with gh.Graph(domain, params, per_node=per_node, before_sim=recorder_subscribed) as graph:
            sim = graph.processes['quad_sim_node']
            assert sim.wait(timeout=120) == 0, graph.output('quad_sim_node')
    finally:
        observer.close()
        output = bh.stop_recorder(recorder)  # after the graph: SIGINT finalizes the bag
    assert ready, 'the recorder did not subscribe to ' + ', '.join(EARLY_TOPICS)
    # 3: the bag lacks messages; here only a viewer stream's may be missing (a path whose
    # writer keeps its newest only), never the flight's.
    assert recorder.returncode in (0, 3), output
    gaps = reader.record(str(bag_dir))['gaps']
    assert all(g['topic'] in (topics.PATH, topics.MARKERS) for g in gaps), gaps
    scenario_file.write(scenario, str(bag_dir / SCENARIO_FILE), topics.CONVENTIONS)
    return bag_dir


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('eval')
    return {kind: record_flight(root / f'{kind}-circle', _scenario(f'{kind}-circle', kind))
            for kind in ('smc_nn', 'smc')}


def _quad_eval(*args, timeout=120.0):
    return subprocess.run([os.path.join(os.path.dirname(sys.executable), 'quad_eval'),
                           *map(str, args)], env=gh.node_env(_domain()), capture_output=True,
                          text=True, timeout=timeout)


def test_bag_metrics_equal_the_offline_flight(bags):
    scenario = _scenario('smc_nn-circle', 'smc_nn')
    log, info = flight_log(str(bags['smc_nn']))
    assert info['scenario_source'].endswith(SCENARIO_FILE)
    offline = fly(scenario)
    # Samples 0..N-1; the final state (never stepped, no applied input) is left out, and
    # not counted as dropped: nothing is missing.
    assert info['samples'] == len(offline['t']) == int(DURATION * 250)
    assert info['dropped'] == {'total': 0, 'lacking': {
        topics.REFERENCE: 0, topics.CONTROL_INPUTS: 0, topics.COMMAND: 0, topics.TELEMETRY: 0}}
    assert info['gaps'] == []
    assert np.allclose(log['t'], offline['t'], rtol=0, atol=1e-9)
    assert np.abs(log['position'] - offline['position']).max() < 1e-9
    ours, theirs = evaluate_run(scenario, log), evaluate_run(scenario, offline)
    gh.assert_metrics_close(ours, theirs)
    for axis in ('x', 'y', 'z', '3d'):
        for part in ('all', 'after_transient'):
            for stat in ('rmse', 'max'):
                key = f'{stat}_{axis}'
                assert abs(ours['tracking'][part][key] - theirs['tracking'][part][key]) < 1e-9
    assert ours['oscillation'] == theirs['oscillation']
    assert {k: v['final'] for k, v in ours['gains'].items()} == {
        k: v['final'] for k, v in theirs['gains'].items()}


def test_quad_eval_writes_metrics_and_figures(bags, tmp_path):
    done = _quad_eval(bags['smc_nn'], '--out', tmp_path)
    assert done.returncode == 0, done.stderr
    out = tmp_path / 'smc_nn-circle'
    for name in ('metrics.json', 'metrics.md', 'flight.png'):
        assert (out / name).stat().st_size > 0, name
    result = json.loads((out / 'metrics.json').read_text())
    assert result['scenario']['controller'] == 'smc_nn'
    assert result['bag']['samples'] == int(DURATION * 250)
    assert result['gains']['eps_z']['final'] > 0.0
    assert '| circle | SMC-NN | 0.8 |' in (out / 'metrics.md').read_text()
    assert (out / 'flight.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'smc_nn-circle: 3500 samples' in done.stderr


def test_two_bags_give_a_comparison_table(bags, tmp_path):
    done = _quad_eval(bags['smc_nn'], bags['smc'], '--out', tmp_path, '--no-plots')
    assert done.returncode == 0, done.stderr
    study = json.loads((tmp_path / 'study.json').read_text())
    assert [r['scenario']['controller'] for r in study['runs']] == ['smc_nn', 'smc']
    rows = [line for line in (tmp_path / 'study.md').read_text().splitlines()
            if line.startswith('| circle |')]
    assert len(rows) == 2 and 'SMC-NN' in rows[0] and '| SMC |' in rows[1], rows
    assert not list(tmp_path.rglob('*.png'))
    smc = study['runs'][1]
    assert smc['gains']['eps_z']['initial'] == smc['gains']['eps_z']['final']  # frozen


def _no_odom_bag(path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from quad_smc_nn.bag.writer import BagWriter
    with BagWriter(str(path)) as writer:
        writer.add_topic(topics.CLOCK, 'rosgraph_msgs/msg/Clock')
        for k in range(10):
            writer.write(topics.CLOCK, serialize_message(Clock(clock=messages.stamp(k * 0.004))),
                         log_time_ns=k + 1)
    return path


@pytest.mark.parametrize('case, expected', [
    ('missing', 'no such file'),
    ('not_a_bag', 'not an MCAP file'),
    ('no_odom', 'no /quad/odom messages'),
])
def test_bad_bags_exit_2_with_one_line(tmp_path, case, expected):
    if case == 'missing':
        bag = tmp_path / 'nothing-here'
    elif case == 'not_a_bag':
        bag = tmp_path / 'notes.mcap'
        bag.write_text('this is not a bag\n')
    else:
        bag = _no_odom_bag(tmp_path / 'clock_only')
    done = _quad_eval(bag, '--out', tmp_path / 'out', '--no-plots')
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if 'error:' in line]
    assert len(errors) == 1 and expected in errors[0] and str(bag) in errors[0], done.stderr
    assert 'Traceback' not in done.stderr
