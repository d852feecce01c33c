"""
Interop: the streams mean what their message types say, read without this package.

A lemniscate flight is recorded through quad_bringup (the real graph over DDS), and
the bag is read with mcap-ros2-support alone (its own decoder of the schemas in the
bag, no rclpy and no code of this package): the odometry's twist holds the body
velocity and the body rates of REP 105, checked against finite differences of the
recorded poses; the applied wrench holds moments in N m, checked against
I dw/dt + w x I w of the same poses; every marker of /quad/markers is well formed.
The inertia and arm length are Table 1's, written here.
"""

import math
import os
import subprocess
import sys

import graph_harness as gh
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest

BIN = os.path.dirname(sys.executable)
INERTIA = np.array([0.0119, 0.0119, 0.0223])  # kg m^2, Table 1
ARM = 0.45  # m, Table 1
PERIOD = 0.004  # s, 250 Hz
TRANSIENT = 10.0  # s: the take-off saturates the rotors; judge the flight after it


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _rotation(q):
    """Return the body-to-world matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _multiply(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


@pytest.fixture(scope='module')
def lemniscate_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('interop') / 'run'
    proc = subprocess.run([os.path.join(BIN, 'quad_bringup'), 'run', '--trajectory', 'lemniscate',
                           '--controller', 'smc_nn', '--duration', '20', '--out', str(out),
                           '--no-eval', '--quiet'], env=gh.node_env(gh.next_domain()),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    streams = {}
    for m in read_ros2_messages(str(out / 'bag' / 'bag_0.mcap')):
        streams.setdefault(m.channel.topic, []).append(m.ros_msg)
    return streams


def _by_stamp(messages):
    out = {}
    for msg in messages:
        out.setdefault(round(_stamp(msg) / PERIOD), msg)
    return out


def test_odometry_twist_is_body_velocity_and_body_rates(lemniscate_bag):
    odom = _by_stamp(lemniscate_bag['/quad/odom'])
    assert all(m.header.frame_id == 'world' and m.child_frame_id == 'base_link'
               for m in odom.values())
    checked = 0
    for k in sorted(odom):
        if k * PERIOD <= TRANSIENT or k + 1 not in odom:
            continue
        a, b = odom[k], odom[k + 1]
        qa = np.array([a.pose.pose.orientation.x, a.pose.pose.orientation.y,
                       a.pose.pose.orientation.z, a.pose.pose.orientation.w])
        qb = np.array([b.pose.pose.orientation.x, b.pose.pose.orientation.y,
                       b.pose.pose.orientation.z, b.pose.pose.orientation.w])
        turn = _multiply(qa * np.array([-1, -1, -1, 1]), qb)  # qa^-1 qb, in the body frame
        rates_fd = 2.0 * np.sign(turn[3]) * turn[:3] / PERIOD
        pa = np.array([a.pose.pose.position.x, a.pose.pose.position.y, a.pose.pose.position.z])
        pb = np.array([b.pose.pose.position.x, b.pose.pose.position.y, b.pose.pose.position.z])
        velocity_fd = _rotation(qa).T @ (pb - pa) / PERIOD
        twist = [(m.twist.twist.linear, m.twist.twist.angular) for m in (a, b)]
        linear = np.mean([[v.x, v.y, v.z] for v, _ in twist], axis=0)
        angular = np.mean([[w.x, w.y, w.z] for _, w in twist], axis=0)
        assert np.all(np.abs(angular - rates_fd) <= 0.02 * np.abs(rates_fd) + 0.002), (
            k, angular, rates_fd)
        assert np.all(np.abs(linear - velocity_fd) <= 0.02 * np.abs(velocity_fd) + 0.002), (
            k, linear, velocity_fd)
        checked += 1
    assert checked >= 2000  # 10 s at 250 Hz


def test_applied_moments_are_newton_metres_about_the_body_axes(lemniscate_bag):
    odom = _by_stamp(lemniscate_bag['/quad/odom'])
    wrench = _by_stamp(lemniscate_bag['/quad/control_inputs'])
    assert all(m.header.frame_id == 'base_link' for m in wrench.values())
    rates = {k: np.array([m.twist.twist.angular.x, m.twist.twist.angular.y,
                          m.twist.twist.angular.z]) for k, m in odom.items()}
    expected, recorded = [], []
    for k in sorted(wrench):
        if k * PERIOD <= TRANSIENT or not all(j in rates for j in (k - 1, k, k + 1)):
            continue
        w = rates[k]
        dw = (rates[k + 1] - rates[k - 1]) / (2 * PERIOD)
        expected.append(INERTIA * dw + np.cross(w, INERTIA * w))
        t = wrench[k].wrench.torque
        recorded.append([t.x, t.y, t.z])
    expected, recorded = np.array(expected), np.array(recorded)
    assert len(recorded) >= 2000
    scale = np.abs(recorded).max(axis=0)
    assert scale[0] > 1e-4  # the lemniscate rolls: there is a moment to check
    # Roll and pitch: within 3 % of the channel's size. The paper's model is written in
    # Euler rates (SPEC 4), so rigid-body yaw dynamics hold only to a tenth of the roll scale.
    error = np.abs(expected - recorded).max(axis=0)
    assert error[0] <= 0.03 * scale[0] + 1e-6 and error[1] <= 0.03 * scale[1] + 1e-6, error
    assert error[2] <= 0.1 * scale[0], error


def test_every_marker_is_well_formed(lemniscate_bag):
    arrays = lemniscate_bag['/quad/markers']
    assert len(arrays) >= 20  # 20 Hz wall of a flight of several seconds
    ids = {}
    end = max(_stamp(m) for m in lemniscate_bag['/quad/odom'])
    for array in arrays:
        for marker in array.markers:
            assert marker.header.frame_id == 'world'
            assert 0.0 <= _stamp(marker) <= end + 1e-9
            p, q = marker.pose.position, marker.pose.orientation
            values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w] + [
                c for point in marker.points for c in (point.x, point.y, point.z)]
            assert all(math.isfinite(v) for v in values), marker
            assert abs(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) - 1.0) < 1e-9
            ids.setdefault(marker.ns, set()).add(marker.id)
    assert ids == {'vehicle': set(range(7)), 'reference': {0, 1}}
