"""
One commander: a second publisher cannot take the vehicle, and a crash fails the run.

Real graphs over DDS through quad_bringup. A rogue rclpy node (message classes only)
answers every state with four zero rotor speeds, stamped like the controller's
commands; a second controller joins the same domain; in both cases the sim follows
its controller, refuses and reports the other source, and the vehicle flies on. A
flight that falls (a 30 kg payload at 3 s) makes quad_bringup exit 1 naming the fall.
"""

import os
import re
import subprocess
import sys
import threading

import graph_harness as gh
import pytest

BIN = os.path.dirname(sys.executable)
REFUSED = re.compile(r'refused (\d+) from (\S+) \(GID')


class Rogue:
    """A plain rclpy node: zero speeds for every state it sees from ``start`` s on."""

    def __init__(self, domain: int, start: float):
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('rogue', context=self.context)
        self.sent = 0
        publisher = self.node.create_publisher(JointState, '/quad/rotor_command', 10)
        command = JointState(name=['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4'],
                             velocity=[0.0] * 4)

        def answer(state):
            if state.header.stamp.sec + state.header.stamp.nanosec * 1e-9 >= start:
                command.header.stamp = state.header.stamp  # stamped like the controller's
                publisher.publish(command)
                self.sent += 1
        self.node.create_subscription(Odometry, '/quad/odom', answer, 10)
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
        self.thread.start()

    def _spin(self, executor):
        while self.context.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: B902 - shutting down
                return

    def close(self):
        self.context.try_shutdown()
        self.thread.join(timeout=5)


def _run(out, domain, *extra, mode='lockstep', duration=14.0):
    return subprocess.Popen(
        [os.path.join(BIN, 'quad_bringup'), 'run', '--time-mode', mode, '--controller',
         'smc_nn', '--trajectory', 'circle', '--duration', str(duration), '--out', str(out),
         '--no-plots', '--quiet', *extra],
        env=gh.node_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _max_error_after_transient(out):
    import json
    (path,) = [os.path.join(d, 'metrics.json') for d, _, f in os.walk(out / 'eval')
               if 'metrics.json' in f]
    with open(path) as stream:
        return json.load(stream)['tracking']['after_transient']['max_3d']


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_rogue_publisher_cannot_take_the_vehicle(tmp_path, mode):
    domain, out = gh.next_domain(), tmp_path / 'run'
    rogue = Rogue(domain, start=4.0)
    proc = _run(out, domain, mode=mode)
    try:
        _, stderr = proc.communicate(timeout=300)
    finally:
        gh.stop_bringup(proc)
        rogue.close()
    assert proc.returncode == 0, stderr[-3000:]
    sim_log = (out / 'logs' / 'quad_sim_node.log').read_text()
    assert 'not following rogue' in sim_log, sim_log[-2000:]
    (refused,) = REFUSED.findall(sim_log.splitlines()[-1]) or REFUSED.findall(sim_log)
    assert refused[1] == 'rogue' and int(refused[0]) > 100, refused
    assert rogue.sent > 100
    assert 'motors idle' not in sim_log
    # It flew on: SMC-NN tracks to millimetres in lockstep; realtime on a busy machine as
    # test_overload.py bounds it.
    assert _max_error_after_transient(out) < (0.05 if mode == 'lockstep' else 0.15)


def test_a_second_controller_is_reported_and_not_followed(tmp_path):
    domain, out = gh.next_domain(), tmp_path / 'run'
    proc = _run(out, domain, duration=16.0)
    second = None
    try:
        gh.wait_for(lambda: (out / 'logs' / 'quad_sim_node.log').exists() and 'flight starts'
                    in (out / 'logs' / 'quad_sim_node.log').read_text(), 120, 'the flight')
        second = subprocess.Popen(
            [os.path.join(BIN, 'smc_nn_controller_node'), '--ros-args', '-p',
             'graph.time_mode:=lockstep', '-p', 'controller.kind:=pid', '-p',
             'use_sim_time:=true'], env=gh.node_env(domain), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        _, stderr = proc.communicate(timeout=300)
    finally:
        gh.stop_bringup(proc)
        if second is not None:
            second.terminate()
            second.wait(timeout=20)
    assert proc.returncode == 0, stderr[-3000:]
    sim_log = (out / 'logs' / 'quad_sim_node.log').read_text()
    assert 'not following smc_nn_controller_node' in sim_log, sim_log[-2000:]
    assert _max_error_after_transient(out) < 0.05


def test_a_crash_fails_the_run_naming_the_fall(tmp_path):
    out = tmp_path / 'run'
    proc = _run(out, gh.next_domain(), '--with', 'payload=30', '--set',
                'disturbance.payload_time=3', duration=8.0)
    try:
        _, stderr = proc.communicate(timeout=300)
    finally:
        gh.stop_bringup(proc)
    assert proc.returncode == 1, stderr
    lines = [line for line in stderr.splitlines() if 'flight failed' in line]
    assert len(lines) == 1 and 'the vehicle fell' in lines[0], stderr
    assert (out / 'bag' / 'metadata.yaml').exists()  # the bag is there to look at
