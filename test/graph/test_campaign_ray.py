"""
The Ray engine against a real Ray: a local instance, and a two-node cluster on this machine.

The drivers are the console scripts in their own processes (as a user runs them); the
cluster is two ``ray start --block`` processes, each in its own session, ended by their
process groups.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from quad_smc_nn.analysis.ray_head import free_port

BIN = os.path.dirname(sys.executable)
RAY_ENV = {'RAY_USAGE_STATS_ENABLED': '0'}
TINY = ['--robustness', '--seeds', '1', '--duration', '11', '--trajectories', 'spiral',
        '--no-plots']


def env(home=None):
    """Return the environment of Ray's processes; ``home``: a HOME without Ray's token yet."""
    out = {**os.environ, **RAY_ENV}
    out.pop('RAY_ADDRESS', None)
    if home is not None:  # ~/.ray/auth_token: as on a machine where Ray never ran
        home.mkdir(exist_ok=True)
        out['HOME'] = str(home)
    return out


def run(tool, *args, timeout=280, home=None):
    return subprocess.run([os.path.join(BIN, tool), *args], capture_output=True, text=True,
                          timeout=timeout, env=env(home))


def runs(out):
    return json.loads((out / 'robustness.json').read_text())['runs']


def test_seeded_results_are_identical_on_ray_and_locally(tmp_path):
    local = run('quad_study', *TINY, '--out', str(tmp_path / 'local'), '--jobs', '2')
    assert local.returncode == 0, local.stderr
    home = tmp_path / 'home'
    ray = run('quad_study', *TINY, '--out', str(tmp_path / 'ray'), '--jobs', '2',
              '--engine', 'ray', '--chunk', '24', home=home)
    assert ray.returncode == 0, ray.stderr
    assert 'Ray node(s)' in ray.stdout
    assert (home / '.ray' / 'auth_token').exists()  # made for its head, as ray.init() would
    assert runs(tmp_path / 'ray') == runs(tmp_path / 'local')


def test_a_replay_flies_as_a_ray_task_and_comes_back(tmp_path):
    out = tmp_path / 'rob'
    proc = run('quad_study', '--robustness', '--seeds', '1', '--duration', '11',
               '--trajectories', 'circle', '--no-plots', '--out', str(out), '--engine', 'ray',
               '--replay', '1', '--jobs', '2')
    assert proc.returncode == 0, proc.stderr
    assert 'as Ray tasks' in proc.stdout
    assert (out / 'replay' / 'replay-1' / 'bag' / 'metadata.yaml').exists()
    relative = float(re.search(r'Largest relative RMSE difference: (\S+)\.', proc.stdout)[1])
    assert relative < 1e-6


def test_an_unreachable_cluster_is_one_line(tmp_path):
    proc = run('quad_study', *TINY, '--out', str(tmp_path / 'r'), '--engine', 'ray',
               '--address', f'127.0.0.1:{free_port()}', timeout=200)
    assert proc.returncode == 2
    assert proc.stderr.strip().count('\n') == 0 and 'Ray' in proc.stderr


def _stop(process):
    """End a `ray start --block` and everything it started (its own session)."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(process.pid, signal.SIGKILL)  # what a slow shutdown left behind
    except ProcessLookupError:
        pass
    process.wait()


ALIVE = ('import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False, '
         "logging_level='WARNING'); print(sum(n['Alive'] for n in ray.nodes()))")


@pytest.fixture
def cluster(tmp_path):
    """Yield the address of a Ray cluster of two one-CPU nodes on this machine."""
    port = free_port()
    address = f'127.0.0.1:{port}'
    common = ['--num-cpus', '1', '--node-ip-address', '127.0.0.1', '--block']
    ray = os.path.join(BIN, 'ray')
    home = tmp_path / 'home'  # the cluster's token, made as docs/campaigns.md says
    made = subprocess.run([ray, 'get-auth-token', '--generate'], capture_output=True, text=True,
                          env=env(home), timeout=120)
    assert made.returncode == 0, made.stderr
    nodes = []
    try:
        with open(tmp_path / 'head.log', 'w') as log:
            nodes.append(subprocess.Popen([ray, 'start', '--head', '--port', str(port),
                                           '--include-dashboard=false', *common],
                                          stdout=log, stderr=subprocess.STDOUT, env=env(home),
                                          start_new_session=True))
        deadline = time.monotonic() + 120
        joined = False
        while True:
            assert all(n.poll() is None for n in nodes), (tmp_path / 'head.log').read_text()
            assert time.monotonic() < deadline, 'the cluster did not come up'
            if not joined:  # join the worker once the head answers
                probe = subprocess.run([sys.executable, '-c', ALIVE, address],
                                       capture_output=True, text=True, env=env(home), timeout=60)
                if probe.returncode != 0:
                    continue
                with open(tmp_path / 'worker.log', 'w') as log:
                    nodes.append(subprocess.Popen([ray, 'start', '--address', address, *common],
                                                  stdout=log, stderr=subprocess.STDOUT,
                                                  env=env(home), start_new_session=True))
                joined = True
            probe = subprocess.run([sys.executable, '-c', ALIVE, address], capture_output=True,
                                   text=True, env=env(home), timeout=60)
            if probe.returncode == 0 and probe.stdout.strip().splitlines()[-1] == '2':
                break
        yield address
    finally:
        for node in reversed(nodes):
            _stop(node)


def test_a_two_node_cluster_runs_campaign_and_graph_tasks_on_both(cluster, tmp_path):
    out = tmp_path / 'rob'
    proc = run('quad_study', *TINY, '--out', str(out), '--engine', 'ray', '--address', cluster,
               '--chunk', '12', home=tmp_path / 'home')
    assert proc.returncode == 0, proc.stderr
    assert 'flew on 2 Ray node(s)' in proc.stdout
    local = run('quad_study', *TINY, '--out', str(tmp_path / 'local'), '--jobs', '1')
    assert local.returncode == 0, local.stderr
    assert runs(out) == runs(tmp_path / 'local')
    study = tmp_path / 'graph'
    proc = run('quad_bringup', 'study', '--paper', '--cases', 'smc:0.8', 'smc_nn:0.8',
               '--trajectories', 'circle', '--duration', '3', '--no-plots', '--quiet',
               '--out', str(study), '--engine', 'ray', '--address', cluster,
               home=tmp_path / 'home')
    assert proc.returncode == 0, proc.stderr + proc.stdout
    tasks = re.findall(r'Ray node (\w+) on \S+, domain (\d+)', proc.stdout)
    assert len(tasks) == 2
    assert len({node for node, _ in tasks}) == 2  # one flight on each node ...
    assert len({domain for _, domain in tasks}) == 2  # ... at once, in domains of their own
    first, last = (int(x) for x in os.environ.get('QUAD_TEST_DOMAINS', '1-101').split('-'))
    assert all(first <= int(domain) <= last for _, domain in tasks)
    for name in ('smc-circle-d0.8', 'smc_nn-circle-d0.8'):
        assert (study / 'runs' / name / 'bag' / 'metadata.yaml').exists()
    assert (study / 'report').is_dir()
