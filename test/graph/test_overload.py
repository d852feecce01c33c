"""
Realtime that survives a busy machine: the newest state wins, the vehicle flies on.

Real graphs over DDS, as a user runs them (``quad_bringup run --time-mode realtime``):
one graph alone first, which also measures how many cores a realtime graph needs on
this machine (its whole run's CPU time over its wall time); then as many graphs at once,
on domains of their own, as together need up to 1.2x the cores (at most three), and one
graph beside twice as many busy processes as there are cores. Every vehicle must track
the circle within 0.15 m after the 10 s take-off, the sim must never idle its motors for
lack of a command, and every bag must hold every sample of the sim's own streams
(quad_bringup's bag check; it exits 0 only then).

The number of graphs follows the measured need because graphs at once are peers, each
getting a share of what its control loop needs: on a day this machine ran 4x slower
one graph needed 1.09 cores; two at once (1.1x the 2 cores) held at 8.7 mm, three
(1.6x) all fell or stopped. At its normal speed three held and four, about twice the
machine, fell (``benchmarks/bench_overload.py``, docs/performance.md). Busy processes
are not peers: a graph that wakes for each state runs ahead of processes that never
sleep, so the second test holds on the slow day too.
"""

import json
import os
import resource
import subprocess
import sys
import time

import graph_harness as gh
import pytest

BIN = os.path.dirname(sys.executable)
BOUND = 0.15  # m, maximum 3D error after the transient
DURATION = 20.0  # s sim (and about as much wall: realtime)
LOAD = 1.2  # graphs at once may need together up to this many times the cores
MOST = 3  # graphs at once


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


def _children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


@pytest.fixture(scope='module')
def need(tmp_path_factory):
    """Fly one realtime graph alone (it must pass); return the cores its run needed."""
    out = tmp_path_factory.mktemp('alone') / 'graph'
    cpu, started = _children_cpu(), time.monotonic()
    proc = _flight(out, gh.next_domain())
    try:
        _judge(out, proc)  # it waits for quad_bringup, which waited for its nodes
    finally:
        gh.stop_bringup(proc)
    # Reaped children pass on the CPU time of the children they reaped: the nodes'.
    return (_children_cpu() - cpu) / (time.monotonic() - started)


@pytest.mark.slow
def test_one_realtime_graph_alone_flies(need):
    assert need > 0.05, need  # it ran its nodes: their CPU time reached this process


@pytest.mark.slow
def test_realtime_graphs_at_once_up_to_a_1_2x_load_all_fly(tmp_path, need):
    cores = os.cpu_count() or 1
    count = min(MOST, int(LOAD * cores / need))
    if count < 2:
        pytest.skip(f'one realtime graph needs {need:.2f} cores here: two need more than '
                    f'{LOAD:g}x the {cores} cores')
    runs = [(tmp_path / f'graph{i}', gh.next_domain()) for i in range(count)]
    procs = [_flight(out, domain) for out, domain in runs]
    try:
        results = [_judge(out, proc) for (out, _), proc in zip(runs, procs)]
    finally:
        for proc in procs:
            gh.stop_bringup(proc)
    assert len(results) == count


@pytest.mark.slow
def test_one_realtime_graph_beside_busy_processes_flies(tmp_path):
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(2 * (os.cpu_count() or 1))]
    out, proc = tmp_path / 'graph', None
    try:
        proc = _flight(out, gh.next_domain())
        sim_log = out / 'logs' / 'quad_sim_node.log'
        gh.wait_for(lambda: proc.poll() is not None or sim_log.exists()
                    and 'flight finished' in sim_log.read_text(), 300, 'the flight to end')
    finally:
        for hog in hogs:  # the flight is what they load: its evaluation (nice 19) runs after
            hog.kill()
            hog.wait()
    try:
        _judge(out, proc)
    finally:
        gh.stop_bringup(proc)
