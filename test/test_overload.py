"""
Realtime that survives a busy machine: the newest state wins, the vehicle flies on.

Real graphs over DDS, as a user runs them (``quad_bringup run --time-mode realtime``):
three graphs at once on three domains (about 1.5x this 2-core machine's CPU), and one
graph beside twice as many busy processes as there are cores. Every vehicle must
track the circle within 0.15 m after the 10 s take-off, the sim must never idle its
motors for lack of a command, and every bag must hold every sample of the sim's
own streams (quad_bringup's bag check; it exits 0 only then).
"""

import json
import os
import subprocess
import sys

import graph_harness as gh
import pytest

BIN = os.path.dirname(sys.executable)
BOUND = 0.15  # m, maximum 3D error after the transient
DURATION = 20.0  # s sim (and about as much wall: realtime)


def _flight(out, domain):
    return subprocess.Popen(
        [os.path.join(BIN, 'quad_bringup'), 'run', '--time-mode', 'realtime', '--trajectory',
         'circle', '--controller', 'smc_nn', '--gains', '0.8', '--duration', str(DURATION),
         '--out', str(out), '--no-plots', '--quiet'],
        env=gh.node_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _judge(out, proc):
    """Assert the flight succeeded and tracked; return (max 3D error, controller summary)."""
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr[-3000:]
    (metrics_file,) = [os.path.join(d, f) for d, _, files in os.walk(out / 'eval')
                       for f in files if f == 'metrics.json']
    with open(metrics_file) as stream:
        worst = json.load(stream)['tracking']['after_transient']['max_3d']
    sim_log = (out / 'logs' / 'quad_sim_node.log').read_text()
    assert 'motors idle' not in sim_log, sim_log[-2000:]
    controller_log = (out / 'logs' / 'smc_nn_controller_node.log').read_text()
    summary = [line for line in controller_log.splitlines() if 'states answered' in line]
    assert summary, controller_log[-2000:]
    assert worst < BOUND, (worst, summary[-1])
    return worst, summary[-1]


@pytest.mark.slow
def test_three_realtime_graphs_at_once_all_fly(tmp_path):
    runs = [(tmp_path / f'graph{i}', gh.next_domain()) for i in range(3)]
    procs = [_flight(out, domain) for out, domain in runs]
    try:
        results = [_judge(out, proc) for (out, _), proc in zip(runs, procs)]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert len(results) == 3


@pytest.mark.slow
def test_one_realtime_graph_beside_busy_processes_flies(tmp_path):
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(2 * (os.cpu_count() or 1))]
    try:
        out = tmp_path / 'graph'
        _judge(out, _flight(out, gh.next_domain()))
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
