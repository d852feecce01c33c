"""
The hand-written CDR encoders give rclpy's messages, and the decoders invert them.

Bytes are compared through deserialization (and length): rclpy leaves its CDR
padding bytes uninitialised, ours are zero.
"""

import collections
import math
import struct

from geometry_msgs.msg import WrenchStamped
import message_oracles as oracles
import numpy as np
import pytest
from quad_smc_nn.core import controllers
from quad_smc_nn.core.controllers import controller_params, make_controller
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros import markers, messages, wire
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory

SEEDS = range(25)


def same_message(data, message):
    """Assert that ``data`` deserializes to ``message`` as rclpy sends it, and has its length."""
    sent = serialize_message(message)  # float32 fields rounded as on the wire
    assert deserialize_message(data, type(message)) == deserialize_message(sent, type(message))
    assert len(data) == len(sent)


def random_state(rng):
    state = rng.normal(0.0, 2.0, 12)
    state[[0, 2]] = rng.uniform(-1.2, 1.2, 2)
    state[4] = rng.uniform(-math.pi, math.pi)
    return list(state)


def random_time(rng):
    return float(rng.integers(0, 10 ** 6)) / 250.0


@pytest.mark.parametrize('seed', SEEDS)
def test_odometry_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    state, t = random_state(rng), random_time(rng)
    data, ns = wire.state_to_odometry_cdr(state, t)
    same_message(data, oracles.state_to_odometry(state, t))
    stamp, decoded = wire.odometry_cdr_to_state(data)
    assert stamp == ns == int(round(t * 1e9))
    assert np.allclose(decoded, state, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('seed', SEEDS)
def test_reference_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, 3.0, 12)
    ref = Reference(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]),
                    float(rng.uniform(-math.pi, math.pi)), float(v[10]), float(v[11]))
    t = random_time(rng)
    data = wire.reference_to_trajectory_cdr(ref, t)
    same_message(data, oracles.reference_to_trajectory(ref, t))
    stamp, back = wire.trajectory_cdr_to_reference(data, MultiDOFJointTrajectory)
    assert stamp == int(round(t * 1e9))
    flat = [*back.position, *back.velocity, *back.acceleration, back.yaw, back.yaw_rate,
            back.yaw_acceleration]
    expected = [*ref.position, *ref.velocity, *ref.acceleration, ref.yaw, ref.yaw_rate,
                ref.yaw_acceleration]
    assert np.allclose(flat, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('seed', SEEDS)
def test_command_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    speeds = tuple(float(w) for w in rng.uniform(0.0, 1000.0, 4))
    t = random_time(rng)
    ns = int(round(t * 1e9))
    data = wire.rotor_speeds_to_joint_state_cdr(speeds, ns)
    same_message(data, oracles.rotor_speeds_to_joint_state(speeds, messages.stamp(t)))
    assert wire.joint_state_cdr_to_rotor_speeds(data, 1000.0, JointState) == (ns, speeds)


@pytest.mark.parametrize('seed', SEEDS)
def test_wrench_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    t = random_time(rng)
    inputs = tuple(rng.normal(0.0, 10.0, 5))
    arm = float(rng.uniform(0.1, 1.0))
    same_message(wire.inputs_to_wrench_cdr(inputs, arm, t),
                 oracles.inputs_to_wrench(inputs, arm, t))
    disturbance = tuple(rng.normal(0.0, 1.0, 7))
    inertia = tuple(rng.uniform(0.01, 0.05, 3))
    mass = float(rng.uniform(1.0, 3.0))
    state = list(rng.uniform(-1.0, 1.0, 12))
    data = wire.disturbance_to_wrench_cdr(disturbance, mass, inertia, state, t)
    same_message(data, oracles.disturbance_to_wrench(disturbance, mass, inertia, state, t))
    assert isinstance(deserialize_message(data, WrenchStamped), WrenchStamped)


@pytest.mark.parametrize('kind', ['smc', 'smc_nn', 'pid'])
def test_telemetry_bytes_equal_rclpy_serialization(kind):
    controller = make_controller(VehicleParams(), *controller_params(kind), 0.004)
    rng = np.random.default_rng(1)
    state = random_state(rng)
    state[10] = abs(state[10]) + 1.0
    controller.compute(state, Reference((0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0))
    telemetry = controller.telemetry()
    labels = controllers.telemetry_labels(telemetry)
    encoder = wire.TelemetryEncoder(labels)
    message = oracles.telemetry_to_array(telemetry, 2.5, labels)
    assert isinstance(message, Float64MultiArray)
    same_message(encoder(telemetry, 2.5), message)


@pytest.mark.parametrize('t', [0.0, 0.004, 12.345, 3600.5])
def test_clock_bytes(t):
    data = wire.clock_cdr(t)
    same_message(data, Clock(clock=messages.stamp(t)))
    assert wire.clock_cdr_nanoseconds(data) == int(round(t * 1e9))


@pytest.mark.parametrize('speeds, needle', [
    ((float('nan'), 1.0, 1.0, 1.0), 'finite'),
    ((-1.0, 1.0, 1.0, 1.0), 'outside [0, 1000]'),
    ((2000.0, 1.0, 1.0, 1.0), 'outside [0, 1000]'),
])
def test_bad_commands_in_bytes_get_the_same_reasons(speeds, needle):
    data = wire.rotor_speeds_to_joint_state_cdr(speeds, 4_000_000)
    with pytest.raises(ValueError) as raw_error:
        wire.joint_state_cdr_to_rotor_speeds(data, 1000.0, JointState)
    with pytest.raises(ValueError) as msg_error:
        messages.joint_state_to_rotor_speeds(deserialize_message(data, JointState), 1000.0)
    assert str(raw_error.value) == str(msg_error.value)
    assert needle in str(raw_error.value)


def test_foreign_layouts_fall_back_to_full_deserialization():
    msg = JointState(name=['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4', 'rotor_5'],
                     velocity=[1.0] * 5)
    with pytest.raises(ValueError):
        wire.joint_state_cdr_to_rotor_speeds(serialize_message(msg), 1000.0, JointState)


# The evaluation's generic walkers: any frame id, joint names and sequence lengths, against
# rclpy's own serialization of the message.

def _random_text(rng, longest=12):
    return ''.join(rng.choice(list('abcxyz_/0123456789'), size=rng.integers(0, longest + 1)))


@pytest.mark.parametrize('seed', SEEDS)
def test_wrench_walker_reads_any_frame(seed):
    rng = np.random.default_rng(seed)
    msg = WrenchStamped()
    msg.header.stamp = messages.stamp(random_time(rng))
    msg.header.frame_id = _random_text(rng)
    values = rng.normal(size=6)
    (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z, msg.wrench.torque.x,
     msg.wrench.torque.y, msg.wrench.torque.z) = (float(v) for v in values)
    ns, wrench = wire.wrench_cdr(serialize_message(msg))
    assert ns == messages.nanoseconds(msg.header.stamp)
    assert wrench == messages.wrench_values(msg) == tuple(float(v) for v in values)


@pytest.mark.parametrize('seed', SEEDS)
def test_joint_state_walker_reads_any_names_and_lengths(seed):
    rng = np.random.default_rng(seed)
    msg = JointState()
    msg.header.stamp = messages.stamp(random_time(rng))
    msg.header.frame_id = _random_text(rng)
    msg.name = [_random_text(rng) for _ in range(rng.integers(0, 6))]
    msg.position = [float(v) for v in rng.normal(size=rng.integers(0, 4))]
    msg.velocity = [float(v) for v in rng.normal(size=rng.integers(0, 6)) * 500]
    msg.effort = [float(v) for v in rng.normal(size=rng.integers(0, 3))]
    ns, velocity = wire.joint_state_cdr_velocities(serialize_message(msg))
    assert ns == messages.nanoseconds(msg.header.stamp)
    assert list(velocity) == list(msg.velocity)


@pytest.mark.parametrize('seed', SEEDS)
def test_float64_array_walker_reads_any_layout(seed):
    rng = np.random.default_rng(seed)
    msg = Float64MultiArray()
    labels = [_random_text(rng, 40) for _ in range(rng.integers(0, 3))]
    msg.layout.dim = [MultiArrayDimension(label=label, size=int(rng.integers(0, 9)),
                                          stride=int(rng.integers(0, 9))) for label in labels]
    msg.layout.data_offset = int(rng.integers(0, 5))
    msg.data = [float(v) for v in rng.normal(size=rng.integers(0, 30))]
    label, values = wire.float64_array_cdr(serialize_message(msg))
    assert label == (labels[0] if labels else '')
    assert list(values) == list(msg.data)


def test_walkers_refuse_truncated_and_big_endian_data():
    data = wire.inputs_to_wrench_cdr((1.0, 2.0, 3.0, 4.0), 0.45, 1.5)
    with pytest.raises(struct.error):
        wire.wrench_cdr(data[:-8])
    with pytest.raises(ValueError):
        wire.wrench_cdr(b'\x00\x00' + data[2:])


@pytest.mark.parametrize('seed', SEEDS)
def test_vehicle_markers_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    state, t = random_state(rng), random_time(rng)
    speeds = list(rng.uniform(-50.0, 1200.0, 4))  # below 0 and above w_max: clipped levels
    speed_max, weight, arm = 1000.0, float(rng.uniform(5.0, 30.0)), float(rng.uniform(0.1, 0.5))
    thrust = float(rng.uniform(-5.0, 60.0))
    args = (state, speeds, speed_max, thrust, weight, arm, t)
    data = markers.vehicle_markers(*args)
    same_message(data, oracles.vehicle_markers(*args))
    if seed == 0:  # no rotor speed limit nor weight: every level and the arrow are 0
        args = (state, speeds, 0.0, thrust, 0.0, arm, t)
        same_message(markers.vehicle_markers(*args), oracles.vehicle_markers(*args))


@pytest.mark.parametrize('seed', SEEDS)
def test_reference_markers_bytes_equal_rclpy_serialization(seed):
    rng = np.random.default_rng(seed)
    position, yaw, t = list(rng.normal(0.0, 3.0, 3)), float(rng.normal(0.0, 3.0)), random_time(rng)
    same_message(markers.reference_markers(position, yaw, t),
                 oracles.reference_markers(position, yaw, t))


@pytest.mark.parametrize('length', [1, 2, 3, 300])
def test_path_bytes_equal_rclpy_serialization(length):
    rng = np.random.default_rng(length)
    encoder, poses = wire.PathEncoder(length), collections.deque(maxlen=length)
    assert len(encoder.encode(0.0)) == len(serialize_message(oracles.path([], 0.0)))
    for k in range(2 * length + 1):  # past the length: the oldest poses are dropped
        state, t = random_state(rng), k * 0.1
        encoder.append(state, t)
        poses.append(oracles.pose_stamped(state, t))
        if k in (0, 1, length - 1, length, 2 * length):
            same_message(encoder.encode(t + 0.004), oracles.path(poses, t + 0.004))
