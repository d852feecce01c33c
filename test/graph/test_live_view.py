"""
The live view (live_view_node, quad_bringup run --live) with Foxglove's own client.

test/live_client/client.mjs is @foxglove/ws-protocol's FoxgloveClient, decoding each
message with @foxglove/rosmsg2-serialization from the schema the live view advertises:
a wrong definition fails the decoding. It prints one JSON line per event.
"""

import json
import os
import socket
import subprocess
import sys
import tempfile
import time

import graph_harness as gh
import numpy as np
from quad_smc_nn.bag.flight_log import flight_log

BIN = os.path.dirname(sys.executable)
CLIENT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                      'live_client', 'client.mjs')
GRAPH_TOPICS = {'/clock': 'rosgraph_msgs/msg/Clock', '/quad/odom': 'nav_msgs/msg/Odometry',
                '/quad/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                '/quad/rotor_command': 'sensor_msgs/msg/JointState',
                '/quad/controller/telemetry': 'std_msgs/msg/Float64MultiArray'}


def _start(tmp_path, *flags, duration=12.0):
    env = gh.node_env(gh.next_domain())
    out = tmp_path / 'run'
    proc = subprocess.Popen([os.path.join(BIN, 'quad_bringup'), 'run', '--duration',
                             str(duration), '--live', '0', '--quiet', '--no-eval', '--out',
                             str(out), *flags], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    url = None
    for line in proc.stdout:  # the URL comes before the flight
        if 'live view at ' in line:
            url = line.split('live view at ')[1].split()[0]
            break
    assert url is not None, proc.stderr.read()
    return proc, url, out


def _client(url, *args, seconds=4.0):
    """Start a client printing into a file of its own (a pipe left unread would stall it)."""
    log = tempfile.TemporaryFile(mode='w+')
    client = subprocess.Popen(['node', CLIENT, url, '--seconds', str(seconds), *args],
                              stdout=log, stderr=subprocess.STDOUT, text=True)
    client.log = log
    return client


def _events(client):
    client.wait(timeout=120)
    client.log.seek(0)
    out = client.log.read()
    assert client.returncode == 0, out[-2000:]
    return [json.loads(line) for line in out.splitlines()]


def test_a_viewer_sees_every_topic_decoded_at_sim_time_as_the_bag_has_it(tmp_path):
    proc, url, out = _start(tmp_path)
    events = _events(_client(url, '--topics', '/quad/odom,/clock'))
    rest, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    advertised = {e['topic']: e for e in events if e['event'] == 'advertise'}
    for topic, schema in GRAPH_TOPICS.items():
        assert advertised[topic]['schemaName'] == schema, topic
        assert (advertised[topic]['encoding'], advertised[topic]['schemaEncoding']) == (
            'cdr', 'ros2msg')
    odom = [e for e in events if e['event'] == 'message' and e['topic'] == '/quad/odom']
    assert len(odom) > 20
    for e in odom:  # the log time is the state's own stamp (sim time)
        stamp = e['message']['header']['stamp']
        assert int(e['logTime']) == stamp['sec'] * 10**9 + stamp['nanosec']
    stamps = np.array([int(e['logTime']) for e in odom])
    assert np.diff(stamps).min() >= 20_000_000  # live_view.max_rate 50 Hz of sim time
    log, _ = flight_log(str(out / 'bag'))
    t_ns = np.round(log['t'] * 1e9).astype(np.int64)
    for e in odom[::10]:  # what the viewer saw is what the bag holds
        k = int(np.searchsorted(t_ns, int(e['logTime'])))
        p = e['message']['pose']['pose']['position']
        assert t_ns[k] == int(e['logTime'])
        assert np.allclose([p['x'], p['y'], p['z']], log['position'][k], atol=1e-12)
    times = [int(e['timestamp']) for e in events if e['event'] == 'time']
    assert times == sorted(times) and times[-1] - times[0] > 10**9  # the app follows sim time
    said = (out / 'logs' / 'live_view_node.log').read_text()
    assert 'subscriptions, read 2 of them (/clock, /quad/odom);' in said  # what was watched


def test_viewers_that_stall_or_crowd_never_slow_the_flight(tmp_path):
    baseline = time.monotonic()
    plain = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--duration', '20',
                            '--quiet', '--no-eval', '--out', str(tmp_path / 'plain')],
                           env=gh.node_env(gh.next_domain()), capture_output=True, text=True,
                           timeout=300)
    alone = time.monotonic() - baseline
    assert plain.returncode == 0, plain.stderr
    start = time.monotonic()
    proc, url, out = _start(tmp_path, duration=20.0)
    stalled = [_client(url, '--stall', seconds=60.0) for _ in range(2)]
    readers = [_client(url, '--topics', '/quad/odom', seconds=8.0) for _ in range(3)]
    rest, err = proc.communicate(timeout=300)
    watched = time.monotonic() - start
    for client in stalled:
        client.kill()
        client.wait()
    assert proc.returncode == 0, err
    decoded = [sum(e['event'] == 'message' for e in _events(r)) for r in readers]
    assert min(decoded) >= 100, decoded  # 8 s at up to 50 Hz of sim time, each
    log, info = flight_log(str(out / 'bag'))
    assert len(log['t']) == 5000 and not info['gaps']  # every sample recorded
    # Five viewers, two never reading: the lockstep flight is not held (generous for a
    # shared 2-core machine: the clients' own CPU is in the watched figure).
    assert watched < 2.0 * alone + 10.0, (watched, alone)


def test_parameters_from_the_app_go_through_the_nodes_own_validation(tmp_path):
    proc, url, out = _start(tmp_path, duration=15.0)
    # The URL comes before the other nodes start: the client waits until the live view has
    # discovered them (on a loaded machine that took over the server's 2 s reply timeout).
    events = _events(_client(url, '--topics', '/none',
                             '--wait-for', '/smc_nn_controller_node.smc.k1',
                             '--wait-for', '/trajectory_node.trajectory.kind', '--set',
                             '/smc_nn_controller_node.smc.k1=-5.0', '--set',
                             '/smc_nn_controller_node.smc.k2=7.5', '--set',
                             '/smc_nn_controller_node.smc.k3=8', '--get', seconds=60.0))
    rest, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err  # a refused value: the flight flew on
    status = [e['message'] for e in events if e['event'] == 'status']
    assert any(s.startswith('/smc_nn_controller_node.smc.k1: refused: ') and 'out of range'
               in s for s in status), status
    assert [e['id'] for e in events if e['event'] == 'parameterValues'] == ['set'] * 3 + ['get']
    values = {p['name']: p.get('value') for e in events if e['event'] == 'parameterValues'
              for p in e['parameters']}
    assert values['/smc_nn_controller_node.smc.k2'] == 7.5  # taken
    assert values['/smc_nn_controller_node.smc.k3'] == 8.0  # the app's 8, a double here
    assert values['/smc_nn_controller_node.smc.k1'] == 10.0  # refused: unchanged
    assert values['/trajectory_node.trajectory.kind'] == 'circle'  # every node's


def test_a_port_in_use_is_one_line_exit_2_and_nothing_flown(tmp_path):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--live', str(port),
                               '--out', str(tmp_path / 'x')], env=gh.node_env(gh.next_domain()),
                              capture_output=True, text=True, timeout=60)
        node = subprocess.run([os.path.join(BIN, 'live_view_node'), '--ros-args', '-p',
                               f'live_view.port:={port}'], env=gh.node_env(gh.next_domain()),
                              capture_output=True, text=True, timeout=60)
    lines = [x for x in done.stderr.splitlines() if x.strip()]
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert f"'{port}': cannot listen there: Address already in use" in lines[0]
    assert not (tmp_path / 'x').exists()
    said = [x for x in node.stderr.splitlines() if x.strip()]
    assert node.returncode == 2 and len(said) == 1 and 'cannot serve on 127.0.0.1' in said[0]
    bad = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--live', 'example.org:1'],
                         env=gh.node_env(gh.next_domain()), capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and 'the host is an IP address' in bad.stderr


def test_a_study_serves_each_graph_in_turn(tmp_path):
    study = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--cases',
                            'smc_nn:0', 'pid:0', '--trajectories', 'circle', '--duration', '2',
                            '--jobs', '2', '--live', '0', '--no-plots', '--quiet', '--out',
                            str(tmp_path / 's')], env=gh.node_env(gh.next_domain()),
                           capture_output=True, text=True, timeout=300)
    assert study.returncode == 0, study.stderr
    assert study.stdout.count('live view at ws://127.0.0.1:') == 2  # one graph after the other
    ray = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'study', '--paper', '--live', '0',
                          '--engine', 'ray'], env=gh.node_env(gh.next_domain()),
                         capture_output=True, text=True, timeout=60)
    assert ray.returncode == 2 and 'not with --engine ray' in ray.stderr
