"""Round trips of the message converters (quad_smc_nn.ros), without a graph."""

import math

import message_oracles as oracles
import pytest
from quad_smc_nn.core import attitude, controllers
from quad_smc_nn.core.ops import wrap_angle
from quad_smc_nn.core.params import TrajectoryParams
from quad_smc_nn.core.trajectories import make_trajectory, Reference, TRAJECTORIES
from quad_smc_nn.ros import messages, topics

TOL = 1e-12
ATTITUDES = [(0.0, 0.0, 0.0), (0.3, -0.5, 1.2), (-0.6, 0.6, math.pi - 1e-9),
             (0.2, 0.1, -math.pi + 1e-9), (1.0, -1.2, 3.0), (-0.4, 0.3, math.pi)]


def _close_state(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        diff = wrap_angle(x - y) if i == 4 else x - y
        assert abs(diff) < TOL, (i, x, y)


@pytest.mark.parametrize('phi, theta, psi', ATTITUDES)
def test_state_odometry_round_trip(phi, theta, psi):
    state = [phi, 0.7, theta, -0.2, psi, 0.4, 1.5, -2.0, -3.0, 0.25, 4.0, -1.0]
    msg = oracles.state_to_odometry(state, 12.004)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 4_000_000)
    assert msg.header.frame_id == 'world' and msg.child_frame_id == 'base_link'
    _close_state(messages.odometry_to_state(msg), state)


def test_odometry_twist_is_body_frame():
    state = [0.0] * 12
    state[4], state[7] = math.pi / 2, 1.0  # yawed 90 deg, flying along world x
    linear = oracles.state_to_odometry(state, 0.0).twist.twist.linear
    assert abs(linear.x) < TOL and abs(linear.y + 1.0) < TOL  # body -y is world +x


def test_quaternion_is_zyx():
    x, y, z, w = attitude.euler_to_quaternion(0.0, 0.0, math.pi / 2)
    assert abs(z - math.sqrt(0.5)) < TOL and abs(w - math.sqrt(0.5)) < TOL
    r = attitude.rotation(0.3, -0.5, 1.2)
    # the third column is the thrust direction of the model (SPEC 4)
    ux = math.cos(0.3) * math.sin(-0.5) * math.cos(1.2) + math.sin(0.3) * math.sin(1.2)
    assert abs(r[0][2] - ux) < TOL


@pytest.mark.parametrize('kind', sorted(TRAJECTORIES))
@pytest.mark.parametrize('t', [0.0, 3.3, 17.9])
def test_reference_round_trip(kind, t):
    ref = make_trajectory(TrajectoryParams(kind=kind)).sample(t)
    back = messages.trajectory_to_reference(oracles.reference_to_trajectory(ref, t))
    for a, b in zip(ref[:3], back[:3]):
        assert max(abs(x - y) for x, y in zip(a, b)) < TOL
    assert abs(wrap_angle(ref.yaw - back.yaw)) < TOL
    assert back.yaw_rate == ref.yaw_rate and back.yaw_acceleration == ref.yaw_acceleration


@pytest.mark.parametrize('yaw', [math.pi - 1e-12, -math.pi + 1e-12, math.pi, 3 * math.pi / 2])
def test_reference_yaw_near_pi(yaw):
    ref = Reference((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw, 0.5, -0.1)
    msg = oracles.reference_to_trajectory(ref, 1.0)
    assert msg.points[0].time_from_start.sec == 0 and len(msg.points) == 1
    assert abs(wrap_angle(messages.trajectory_to_reference(msg).yaw - yaw)) < TOL


def test_rotor_command_round_trip_and_validation():
    msg = oracles.rotor_speeds_to_joint_state((700.0, 710.5, 720.0, 0.0), messages.stamp(2.5))
    assert list(msg.name) == ['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4']
    assert messages.joint_state_to_rotor_speeds(msg, 1200.0) == (700.0, 710.5, 720.0, 0.0)
    zero = messages.stamp(0)
    bad = [(oracles.rotor_speeds_to_joint_state((math.nan, 1.0, 1.0, 1.0), zero), 'finite'),
           (oracles.rotor_speeds_to_joint_state((-1.0, 1.0, 1.0, 1.0), zero), 'outside'),
           (oracles.rotor_speeds_to_joint_state((1e4, 1.0, 1.0, 1.0), zero), 'outside')]
    short = oracles.rotor_speeds_to_joint_state((1.0, 1.0, 1.0), messages.stamp(0))
    short.name = list(topics.ROTOR_NAMES)
    bad.append((short, '4 velocities'))
    named = oracles.rotor_speeds_to_joint_state((1.0, 1.0, 1.0, 1.0), messages.stamp(0))
    named.name = ['a', 'b', 'c', 'd']
    bad.append((named, 'names'))
    for msg, reason in bad:
        with pytest.raises(ValueError, match=reason):
            messages.joint_state_to_rotor_speeds(msg, 1200.0)


def test_applied_wrench_is_in_newtons_and_newton_metres():
    inputs = (19.62, 0.3, -0.2, 0.01, 5.0)
    force, torque = attitude.applied_wrench(inputs, 0.45)
    assert force == (0.0, 0.0, 19.62)
    assert torque == (0.45 * 0.3, 0.45 * -0.2, 0.01)  # d U2, d U3 (N m); U4 already N m
    values = messages.wrench_values(oracles.inputs_to_wrench(inputs, 0.45, 1.0))
    assert values == force + torque


def test_disturbance_wrench_level_and_yawed():
    disturbance = (0.1, -0.2, 0.3, -0.4, 1.0, 2.0, 3.0)
    inertia = (0.0119, 0.0121, 0.0223)
    level = [0.0] * 12
    force, torque = attitude.disturbance_wrench(disturbance, 2.0, inertia, level)
    assert max(abs(a - b) for a, b in zip(force, (1.0, 2.0, 3.0 + 2.0 * 0.1))) < TOL
    # Level: W is the identity, so the moments are I fs2..fs4.
    assert max(abs(a - b) for a, b in zip(torque, (0.0119 * -0.2, 0.0121 * 0.3,
                                                   0.0223 * -0.4))) < TOL
    yawed = list(level)
    yawed[4] = math.pi / 2  # body x is world y: the world force (1, 2, .) is (2, -1, .)
    force, _ = attitude.disturbance_wrench(disturbance, 2.0, inertia, yawed)
    assert max(abs(a - b) for a, b in zip(force, (2.0, -1.0, 3.2))) < TOL


@pytest.mark.parametrize('seed', range(200))
def test_body_rates_and_euler_rates_are_inverses(seed):
    """Over random attitudes up to 80 deg of tilt (the 35 deg command limit and well past)."""
    rng = __import__('numpy').random.default_rng(seed)
    phi, theta = rng.uniform(-1.4, 1.4, 2)
    rates = tuple(rng.normal(0.0, 2.0, 3))
    body = attitude.body_rates(phi, theta, *rates)
    oracle = oracles._times(oracles.euler_rate_matrix(phi, theta), rates)
    assert max(abs(a - b) for a, b in zip(body, oracle)) < 1e-12
    back = attitude.euler_rates(phi, theta, *body)
    assert max(abs(a - b) for a, b in zip(back, rates)) < 1e-12 * max(1.0, abs(
        1.0 / math.cos(theta)))


def test_telemetry_layout():
    telemetry = {'gains': tuple(range(8)), 'surfaces': (0.1,) * 6, 'errors': (0.2,) * 6,
                 'demand': (1.0, 2.0, 3.0, 4.0), 'attitude': (0.0,) * 4}
    msg = oracles.telemetry_to_array(telemetry, 3.5)
    labels = msg.layout.dim[0].label.split(',')
    assert labels[0] == 'stamp' and labels[1] == 'eps_z' and len(labels) == len(msg.data) == 29
    values = oracles.array_to_telemetry(msg)
    assert values['stamp'] == 3.5 and values['u4'] == 4.0 and values['w_psi'] == 7.0
    no_gains = dict(telemetry, gains=())
    assert 'eps_z' not in controllers.telemetry_labels(no_gains)


def test_stamps_and_sample_indices():
    assert topics.sample_index(messages.nanoseconds(messages.stamp(7 * 0.004)), 250.0) == 7
    # Every sample instant k / rate maps to k, and a /clock between two instants to the earlier.
    for rate in (250.0, 1000.0, 333.0):
        for k in (0, 1, 7, 12_345, 3_600_000):
            ns = int(round(k / rate * 1e9))
            assert topics.sample_index(ns, rate) == k
            assert topics.sample_index(ns + int(0.6e9 / rate), rate) == k
            if k:
                assert topics.sample_index(ns - 1000, rate) == k - 1
    assert messages.nanoseconds(messages.stamp(1.5)) == 1_500_000_000
