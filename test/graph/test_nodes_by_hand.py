"""
Nodes run by hand: no parameters gives a realtime flight; a plain ROS node can command.

As a user runs them with ``ros2 run`` (the same executables; no ros2cli here): the
three nodes with no parameter at all fly the circle at the pace of the wall clock,
with this package's Fast DDS profile and without it (a Jazzy install has none); a
sim and a controller that disagree about the time mode are told in one line; and a
plain rclpy node that knows only the message definitions (JointState, rotor_1..4,
rad/s) commands the sim like a controller.
"""

import math
import subprocess
import threading
import time

import graph_harness as gh
import pytest

NODES = ('trajectory_node', 'smc_nn_controller_node', 'quad_sim_node')
HOVER = math.sqrt(2.0 * 9.81 / (4.0 * 7.73e-6))  # rad/s, Table 1: m g = 4 Kp w^2


def _start(node, env, params=()):
    return subprocess.Popen([str(gh.VENV / 'bin' / node), *params], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(processes):
    for p in processes:
        if p.poll() is None:
            p.terminate()
    for p in processes:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _odometry_reader(domain):
    """Return (node, executor thread, received list) of a plain rclpy /quad/odom reader."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('hand_observer', context=context)
    received = []
    node.create_subscription(Odometry, '/quad/odom', lambda m: received.append(
        (time.monotonic(), m)), 100)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin():
        while context.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: B902 - shutting down
                return
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    return context, node, thread, received


def _sim_seconds(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.mark.parametrize('profile', [True, False], ids=['our DDS profile', 'no DDS profile'])
def test_the_three_nodes_with_no_parameters_fly_in_realtime(profile):
    domain = gh.next_domain()
    env = gh.node_env(domain)
    if not profile:
        env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    context, node, thread, received = _odometry_reader(domain)
    processes = [_start(name, env) for name in NODES]
    try:
        gh.wait_for(lambda: received and _sim_seconds(received[-1][1]) > 6.0, 90,
                    'six seconds of flight')
        first = next((w, m) for w, m in received if _sim_seconds(m) > 2.0)
        last = received[-1]
        pace = (_sim_seconds(last[1]) - _sim_seconds(first[1])) / (last[0] - first[0])
        assert 0.8 < pace < 1.2, pace  # realtime: sim seconds per wall second
        t = _sim_seconds(last[1])
        z_ref = 3.0 - 2.0 * math.cos(math.pi * t / 20.0)  # the circle of Table 3
        assert abs(last[1].pose.pose.position.z - z_ref) < 0.15, (t, z_ref)
        assert all(p.poll() is None for p in processes)
    finally:
        _stop(processes)
        context.try_shutdown()
        thread.join(timeout=5)
    sim_log = processes[2].stdout.read()
    assert 'realtime' in sim_log and 'motors idle' not in sim_log, sim_log


def test_a_time_mode_mismatch_is_one_line_and_exit_2():
    domain = gh.next_domain()
    env = gh.node_env(domain)
    others = [_start(name, env) for name in NODES[:2]]  # the controller: realtime (default)
    sim = _start('quad_sim_node', env, ['--ros-args', '-p', 'graph.time_mode:=lockstep'])
    try:
        sim.wait(timeout=60)
    finally:
        _stop([sim, *others])
    output = sim.stdout.read()
    errors = [line for line in output.splitlines() if 'ERROR' in line]
    assert sim.returncode == 2, output
    assert len(errors) == 1 and 'time mode mismatch' in errors[0], output
    assert 'lockstep' in errors[0] and 'realtime' in errors[0] and 'smc_nn_controller_node' \
        in errors[0]


def test_a_plain_rclpy_node_commands_hover_and_the_sim_flies_it():
    from sensor_msgs.msg import JointState
    domain = gh.next_domain()
    context, node, thread, received = _odometry_reader(domain)
    command = node.create_publisher(JointState, '/quad/rotor_command', 10)
    sim = _start('quad_sim_node', gh.node_env(domain),
                 ['--ros-args', '-p', 'sim_node.wait_for_reference:=false'])
    stop = threading.Event()

    def publish():
        msg = JointState(name=['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4'],
                         velocity=[1.05 * HOVER] * 4)  # 10 % over the weight: it climbs
        while not stop.wait(0.004):
            msg.header.stamp = node.get_clock().now().to_msg()
            command.publish(msg)
    publisher = threading.Thread(target=publish, daemon=True)
    publisher.start()
    try:
        gh.wait_for(lambda: received and _sim_seconds(received[-1][1]) > 2.0, 60,
                    'two seconds of flight')
        heights = [m.pose.pose.position.z for _, m in received]
        assert heights[0] == 0.0 and heights[-1] > 0.2, heights[-1]
        assert sim.poll() is None
    finally:
        stop.set()
        publisher.join(timeout=5)
        _stop([sim])
        context.try_shutdown()
        thread.join(timeout=5)
