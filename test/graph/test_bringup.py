"""quad_bringup end to end: real children, real DDS, real bags; faults and signals."""

import os
import re
import signal
import subprocess
import sys
import time

from bringup_scripts.orchestrator import executable
from domains import next_domain
from graph_harness import stop_bringup
import pytest
from quad_smc_nn import procs
from quad_smc_nn.bag import reader
from quad_smc_nn.ros import wire
from quad_smc_nn.supervisor import LaunchError

BIN = os.path.dirname(sys.executable)


def env(domain=None):
    e = dict(os.environ)
    e.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', AMENT_PREFIX_PATH=sys.prefix,
             ROS_DOMAIN_ID=str(domain if domain is not None else next_domain()))
    return e


def bringup(*args, **kwargs):
    return subprocess.Popen([os.path.join(BIN, 'quad_bringup'), *args], env=kwargs.pop(
        'env', env()), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def flying(out):
    log = out / 'logs' / 'quad_sim_node.log'
    return log.exists() and 'flight starts' in log.read_text()


def children_of(out):
    """Return the pids whose command line names this run's parameter files or bag."""
    return [p.pid for p in procs.processes() if str(out) in ' '.join(p.argv)
            and 'quad_bringup' not in ' '.join(p.argv)]


def test_a_short_scenario_end_to_end(tmp_path):
    out = tmp_path / 'run'
    proc = bringup('run', '--controller', 'smc_nn', '--trajectory', 'spiral', '--duration', '3',
                   '--out', str(out), '--no-eval', '--quiet')
    stdout, stderr = proc.communicate(timeout=240)
    assert proc.returncode == 0, stderr
    info = reader.summary(str(out / 'bag'))
    assert info['finalized']
    for topic in ('/quad/odom', '/quad/rotor_command', '/quad/control_inputs',
                  '/quad/controller/telemetry'):
        assert info['topics'][topic]['count'] >= 750, topic
    assert (out / 'bag' / 'scenario.yaml').exists()
    assert 'bag finalized' in stdout
    assert not children_of(out)


def test_a_recorded_lockstep_flight_answers_every_state_at_once(tmp_path):
    # With the recorder on, the sim's command doorbell was now and then handed a command
    # before the sim's reader had it: the command then waited for the sim's 0.1 s resend
    # (6-10 per 10 s flight, each a stall of 0.1 s). Now none waits.
    out = tmp_path / 'run'
    proc = bringup('run', '--duration', '10', '--out', str(out), '--no-eval', '--quiet')
    _, stderr = proc.communicate(timeout=240)
    assert proc.returncode == 0, stderr
    final = (out / 'logs' / 'quad_sim_node.log').read_text().strip().splitlines()[-1]
    ignored = int(re.search(r'ignored (\d+)', final).group(1))
    assert ignored <= 2, final  # an answer to a resent state
    odom = reader.iter_raw(str(out / 'bag'), topics=['/quad/odom'])
    stamps = [wire.header_stamp_ns(m.data) for m in odom]
    assert len(stamps) - len(set(stamps)) <= 2, 'resent states'


def test_a_killed_controller_is_named_and_the_bag_survives(tmp_path):
    out = tmp_path / 'run'
    proc = bringup('run', '--duration', '60', '--out', str(out), '--no-eval', '--quiet')
    try:
        wait_for(lambda: flying(out), 120, 'the flight to start')
        controllers = [p for p in children_of(out)
                       if 'smc_nn_controller_node' in open(f'/proc/{p}/cmdline').read()]
        assert controllers
        os.kill(controllers[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        stop_bringup(proc)
    assert proc.returncode == 1
    assert 'smc_nn_controller_node' in stderr and 'SIGKILL' in stderr
    info = reader.summary(str(out / 'bag'))
    assert info['finalized'] and info['topics']['/quad/odom']['count'] > 0
    assert not children_of(out)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_the_orchestrator_leaves_no_child_and_a_valid_bag(tmp_path, sig):
    out = tmp_path / 'run'
    proc = bringup('run', '--duration', '60', '--out', str(out), '--no-eval', '--quiet')
    try:
        wait_for(lambda: flying(out), 120, 'the flight to start')
        started = time.monotonic()
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=30)
        stopped_in = time.monotonic() - started
    finally:
        stop_bringup(proc)
    assert proc.returncode == 128 + sig, stderr  # 130 for SIGINT, 143 for SIGTERM
    assert signal.Signals(sig).name in stderr
    assert stopped_in < 20.0
    assert not children_of(out)
    info = reader.summary(str(out / 'bag'))
    assert info['finalized'] and info['topics']['/quad/odom']['count'] > 0


@pytest.mark.parametrize('args, domain, needle', [
    (('run', '--controller', 'lqr'), '5', 'invalid choice'),
    (('run',), '250', 'outside 0-101'),
    (('run',), 'abc', 'not an integer'),
    (('run', '--set', 'controller.kind=lqr'), '5', 'controller.kind'),
    (('run', '--with', 'storm=3'), '5', 'unknown kind'),
    (('study', '--paper', '--set', 'controler.eps_z=3'), '5', "unknown section 'controler'"),
    (('run', '--scenario', 'NOT_A_MAPPING'), '5', "'controller' must be a mapping"),
    (('study', '--paper', '--scenario', 'NOT_A_MAPPING'), '5', "'controller' must be a mapping"),
    (('run', '--set', 'sim.duration=0'), '5', 'shorter than one control period'),
])
def test_bad_input_is_a_one_line_error(tmp_path, args, domain, needle):
    not_a_mapping = tmp_path / 'bad.yaml'
    not_a_mapping.write_text('controller: 5\n')
    args = [str(not_a_mapping) if a == 'NOT_A_MAPPING' else a for a in args]
    proc = bringup(*args, '--out', str(tmp_path / 'x'), env=env(domain))
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert needle in stderr and 'Traceback' not in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1 and stderr.startswith('quad_bringup'), stderr
    assert not (tmp_path / 'x').exists()


def test_a_missing_executable_is_a_launch_error():
    with pytest.raises(LaunchError, match="executable 'no_such_node' not found"):
        executable('no_such_node')
    assert executable('quad_sim_node').endswith('quad_sim_node')


def in_group(pgid):
    """Return the live pids of process group ``pgid``."""
    return [p.pid for p in procs.processes() if p.pgid == pgid]


def test_ctrl_c_in_a_study_stops_the_flight_and_the_evaluation_workers(tmp_path):
    out = tmp_path / 'study'
    # Its own process group, as a terminal's Ctrl-C reaches the orchestrator and its workers.
    proc = bringup('study', '--paper', '--duration', '4', '--trajectories', 'circle',
                   '--out', str(out), '--quiet', start_new_session=True)
    try:
        # The first bag is being (or was) evaluated by a worker while the second run flies.
        wait_for(lambda: flying(out / 'runs' / 'smc_nn-circle-d0'), 120, 'the second flight')
        assert in_group(proc.pid) and len(in_group(proc.pid)) > 1  # the workers exist
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr
    assert 'Traceback' not in stderr, stderr
    wait_for(lambda: not in_group(proc.pid), 10, 'the evaluation workers to exit')
    assert not children_of(out)
