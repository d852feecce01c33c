"""
Shared helpers of the bag tests: known messages, a publisher process, the recorder.

Run as a script it is the publisher process:

    python test/bag_harness.py --count 300 --rate 250

It waits until every publisher matched a subscriber (the recorder), publishes
``count`` messages on each topic, waits until the reliable ones are acknowledged,
and prints the counts as JSON.
"""

import argparse
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from domains import next_domain

ROOT = Path(__file__).resolve().parents[1]
BIN = os.path.dirname(sys.executable)  # the venv's console scripts
VENV = ROOT / '.venv'

# topic -> (type name, reliable); /clock is best effort as ROS's clock QoS.
TOPICS = {
    '/quad/odom': ('nav_msgs/msg/Odometry', True),
    '/quad/rotor_command': ('sensor_msgs/msg/JointState', True),
    '/quad/controller/telemetry': ('std_msgs/msg/Float64MultiArray', True),
    '/quad/control_inputs': ('geometry_msgs/msg/WrenchStamped', True),
    '/quad/reference': ('trajectory_msgs/msg/MultiDOFJointTrajectory', True),
    '/clock': ('rosgraph_msgs/msg/Clock', False),
}


def ros_env(slot: int) -> dict:
    """Return the environment of one test's processes: loopback only, its own domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(next_domain())  # its own, within this run's range
    env['AMENT_PREFIX_PATH'] = str(VENV)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def stamp(i: int):
    """Return the header stamp of message i (a 250 Hz sim time from 100 s)."""
    from builtin_interfaces.msg import Time
    return Time(sec=100 + i // 250, nanosec=(i % 250) * 4_000_000)


def stamp_seconds(i: int) -> float:
    """Return stamp(i) in seconds."""
    return 100 + i // 250 + (i % 250) * 0.004


def make_message(topic: str, i: int):
    """Return message i of a topic (values that identify i)."""
    from geometry_msgs.msg import Transform, Twist, WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    if topic == '/quad/odom':
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp(i), 'world', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = i * 0.01, -float(i)
        msg.pose.pose.position.z, msg.pose.pose.orientation.w = 1.5, 1.0
        msg.pose.covariance[0] = float(i)
        msg.twist.twist.linear.x = i * 0.5
        return msg
    if topic == '/quad/rotor_command':
        return JointState(header=Header(stamp=stamp(i)),
                          name=['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4'],
                          velocity=[float(i + k) for k in range(4)],
                          # Not empty: rclpy's serialize_message pads an empty float64
                          # sequence at the end with 4 bytes that rosbags refuses.
                          effort=[0.0] * 4)
    if topic == '/quad/controller/telemetry':
        msg = Float64MultiArray(data=[stamp_seconds(i), float(i), -float(i)])
        msg.layout.dim.append(MultiArrayDimension(label='stamp,a,b', size=3, stride=3))
        return msg
    if topic == '/quad/control_inputs':
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = stamp(i), 'base_link'
        msg.wrench.force.z, msg.wrench.torque.x = 9.81 + i, i * 0.1
        return msg
    if topic == '/quad/reference':
        msg = MultiDOFJointTrajectory()
        msg.header.stamp, msg.joint_names = stamp(i), ['base_link']
        point = MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                             accelerations=[Twist()])
        point.transforms[0].translation.x = float(i)
        point.transforms[0].rotation.w = 1.0
        point.velocities[0].linear.y = 2.0 * i
        msg.points.append(point)
        return msg
    if topic == '/clock':
        return Clock(clock=stamp(i))
    raise KeyError(topic)


def expected_fields(topic: str, i: int) -> dict:
    """Return field path -> value that message i of a topic must decode to."""
    common = {'header.stamp.sec': 100 + i // 250, 'header.stamp.nanosec': (i % 250) * 4_000_000}
    return {
        '/quad/odom': {**common, 'header.frame_id': 'world', 'child_frame_id': 'base_link',
                       'pose.pose.position.x': i * 0.01, 'pose.pose.position.y': -float(i),
                       'pose.covariance[0]': float(i), 'twist.twist.linear.x': i * 0.5},
        '/quad/rotor_command': {**common, 'name[3]': 'rotor_4', 'velocity[2]': float(i + 2)},
        '/quad/controller/telemetry': {'layout.dim[0].label': 'stamp,a,b',
                                       'data[0]': stamp_seconds(i), 'data[2]': -float(i)},
        '/quad/control_inputs': {**common, 'wrench.force.z': 9.81 + i,
                                 'wrench.torque.x': i * 0.1},
        '/quad/reference': {**common, 'points[0].transforms[0].translation.x': float(i),
                            'points[0].velocities[0].linear.y': 2.0 * i},
        '/clock': {'clock.sec': 100 + i // 250, 'clock.nanosec': (i % 250) * 4_000_000},
    }[topic]


def field(msg, path: str):
    """Return a field of any decoded message (rclpy, mcap_ros2, rosbags) by its path."""
    value = msg
    for name, index in re.findall(r'([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?', path):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return value


def check_message(topic: str, msg, i: int) -> None:
    """Assert that a decoded message is message i of its topic."""
    for path, want in expected_fields(topic, i).items():
        got = field(msg, path)
        if isinstance(want, float):
            assert abs(float(got) - want) < 1e-9, (topic, i, path, got, want)
        else:
            assert got == want, (topic, i, path, got, want)


def index_of(topic: str, msg) -> int:
    """Return i of a decoded message i (from its stamp or data)."""
    if topic == '/quad/controller/telemetry':
        return int(round(float(field(msg, 'data[1]'))))
    base = msg.clock if topic == '/clock' else msg.header.stamp
    return (base.sec - 100) * 250 + base.nanosec // 4_000_000


def start_recorder(output, env, *params, **popen):
    """Start the recorder process on a bag directory (extra ``name:=value`` parameters)."""
    command = [os.path.join(BIN, 'mcap_recorder_node'), '--ros-args',
               '-p', f'output:={output}', '-p', 'discovery_period:=0.1']
    for param in params:
        command += ['-p', param]
    return subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **popen)


def run_publisher(env, count: int, rate: float, topics=None, timeout: float = 60.0) -> dict:
    """Run the publisher process to the end; return the counts it sent."""
    command = [sys.executable, str(Path(__file__).resolve()), '--count', str(count),
               '--rate', str(rate)]
    if topics:
        command += ['--topics', *topics]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def stop_recorder(proc, signum=signal.SIGINT, timeout: float = 30.0) -> str:
    """Signal the recorder, wait for it to exit and return its output."""
    proc.send_signal(signum)
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        output, _ = proc.communicate()
        raise AssertionError('recorder did not exit on signal:\n' + output) from None
    return output


def _publish(count: int, rate: float, topics) -> dict:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from quad_smc_nn.bag.reader import message_class
    rclpy.init()
    node = rclpy.create_node('bag_test_publisher')
    publishers = {}
    for topic in topics:
        type_name, reliable = TOPICS[topic]
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        publishers[topic] = node.create_publisher(message_class(type_name), topic, qos)
    deadline = time.monotonic() + 30.0
    while not all(p.get_subscription_count() for p in publishers.values()):
        if time.monotonic() > deadline:
            raise SystemExit('no subscriber matched every publisher within 30 s')
        rclpy.spin_once(node, timeout_sec=0.05)
    messages = {topic: [make_message(topic, i) for i in range(count)] for topic in topics}
    start = time.monotonic()
    for i in range(count):
        for topic, publisher in publishers.items():
            publisher.publish(messages[topic][i])
        # Pacing only (not synchronisation): keep the requested rate.
        delay = start + (i + 1) / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    for topic, publisher in publishers.items():
        if TOPICS[topic][1] and not publisher.wait_for_all_acked(Duration(seconds=20)):
            raise SystemExit(f'{topic}: not acknowledged within 20 s')
    node.destroy_node()
    rclpy.try_shutdown()
    return {topic: count for topic in topics}


def main() -> None:
    """Publish known messages (the publisher process of the tests)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=100)
    parser.add_argument('--rate', type=float, default=250.0)
    parser.add_argument('--topics', nargs='*', default=list(TOPICS))
    args = parser.parse_args()
    print(json.dumps(_publish(args.count, args.rate, args.topics)), flush=True)


if __name__ == '__main__':
    main()
