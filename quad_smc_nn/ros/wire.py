"""
Wire format (CDR) of the per-sample messages.

The lockstep loop publishes and takes its per-sample messages as serialized bytes
(rclpy ``publish(bytes)``, subscriptions with ``raw=True``): building and parsing
rclpy's Python message objects costs more than the rest of a cycle's Python work.
The bytes are exactly the standard messages (XCDR1 little endian, as
rmw_fastrtps_cpp writes them; padding zeroed), so subscribers see the same
messages. Decoders take the layout our nodes publish directly and deserialize
anything else the ordinary way (:mod:`.messages`). The generic little-endian
walkers at the end decode any frame ids or joint names (the evaluation reads a
bag's 75,000 samples with them, 20x faster than rclpy).
"""

import collections
import struct
from typing import Mapping, Optional, Sequence, Tuple

from quad_smc_nn.core import attitude
from quad_smc_nn.core.attitude import euler_to_quaternion, quaternion_to_euler
from quad_smc_nn.core.controllers import TELEMETRY_SECTIONS
from quad_smc_nn.core.state import PHI, PSI, THETA, X, Y, Z
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros import messages
from quad_smc_nn.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME

_CDR_HEADER = b'\x00\x01\x00\x00'  # CDR, little endian, no options


def _cdr_fields(*fields) -> bytes:
    """
    Return the payload after a header's stamp (offset 8): strings and uint32 counts.

    Each str is a CDR string (length with the NUL, bytes, NUL), each int a uint32,
    aligned to 4 with zero padding.
    """
    out = b''
    for field in fields:
        out += b'\x00' * (-(8 + len(out)) % 4)
        if isinstance(field, str):
            data = field.encode() + b'\x00'
            out += struct.pack('<I', len(data)) + data
        else:
            out += struct.pack('<I', field)
    return out


def _pad8(size: int) -> str:
    """Return the struct pad that aligns payload offset ``size`` to 8."""
    return f'{-size % 8}x'


def _cdr_skip_string(data: bytes, offset: int) -> int:
    """Return the payload offset after the CDR string at ``offset`` (data has the header)."""
    offset += -offset % 4
    (length,) = struct.unpack_from('<I', data, 4 + offset)
    return offset + 4 + length


# Odometry: stamp, 'world', 'base_link', pose (7 d), covariance (36 d), twist (6 d), covariance.
_ODOM_PREFIX = _cdr_fields(WORLD_FRAME, BODY_FRAME)
_ODOM = struct.Struct(f'<4siI{len(_ODOM_PREFIX)}s{_pad8(8 + len(_ODOM_PREFIX))}7d288x6d288x')
_POSE_TWIST = struct.Struct('<7d288x6d')


def state_to_odometry_cdr(state: Sequence[float], t: float) -> Tuple[bytes, int]:
    """
    Return (serialized Odometry, stamp in ns) of a 12-state at sim time t.

    REP 105: pose of base_link in world; twist in base_link, linear = the body velocity,
    angular = the body rates (p, q, r) (:func:`quad_smc_nn.core.attitude.state_to_pose_twist`).
    """
    ns = int(round(t * 1e9))
    position, quaternion, linear, angular = attitude.state_to_pose_twist(
        [float(v) for v in state])
    return _ODOM.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, _ODOM_PREFIX,
                      *position, *quaternion, *linear, *angular), ns


def odometry_cdr_to_state(data: bytes, angular_is_body: bool = True) -> Tuple[int, list]:
    """Return (stamp in ns, the 12-state) of a serialized Odometry (any frame ids)."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    offset = _cdr_skip_string(data, _cdr_skip_string(data, 8))
    offset += -offset % 8
    return (sec * 1_000_000_000 + nanosec,
            attitude.pose_twist_to_state(*_POSE_TWIST.unpack_from(data, 4 + offset),
                                         angular_is_body=angular_is_body))


# Clock: stamp only.
_CLOCK = struct.Struct('<4siI')


def clock_cdr(t: float) -> bytes:
    """Return the serialized rosgraph_msgs/Clock of sim time t (s)."""
    ns = int(round(t * 1e9))
    return _CLOCK.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000)


def clock_cdr_nanoseconds(data: bytes) -> int:
    """Return the time (ns) of a serialized rosgraph_msgs/Clock."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


# MultiDOFJointTrajectory, one point: stamp, 'world', joint_names ['base_link'], points [1]:
# transforms [1] (7 d), velocities [1] (6 d), accelerations [1] (6 d), time_from_start 0.
_REF_PREFIX = _cdr_fields(WORLD_FRAME, 1, BODY_FRAME, 1, 1)
_REF_BODY = f'{_pad8(8 + len(_REF_PREFIX))}7dI{_pad8(4)}6dI{_pad8(4)}6diI'
_REF = struct.Struct(f'<4siI{len(_REF_PREFIX)}s{_REF_BODY}')
_REF_POINT = struct.Struct(f'<{_REF_BODY}')
_REF_POINT_OFFSET = 4 + 8 + len(_REF_PREFIX)


def reference_to_trajectory_cdr(ref: Reference, t: float) -> bytes:
    """Return the serialized :func:`reference_to_trajectory` of a Reference at sim time t."""
    ns = int(round(t * 1e9))
    rot = euler_to_quaternion(0.0, 0.0, float(ref.yaw))
    return _REF.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, _REF_PREFIX,
                     *(float(v) for v in ref.position), *rot, 1,
                     *(float(v) for v in ref.velocity), 0.0, 0.0, float(ref.yaw_rate), 1,
                     *(float(v) for v in ref.acceleration), 0.0, 0.0,
                     float(ref.yaw_acceleration), 0, 0)


def trajectory_cdr_to_reference(data: bytes, message_type) -> Tuple[int, Reference]:
    """
    Return (stamp in ns, :func:`trajectory_to_reference`) of a serialized trajectory.

    ``message_type`` (MultiDOFJointTrajectory) deserializes another layout than ours.
    """
    if (len(data) >= _REF.size and data[12:_REF_POINT_OFFSET] == _REF_PREFIX
            and data[:4] == _CDR_HEADER):
        v = _REF_POINT.unpack_from(data, _REF_POINT_OFFSET)
        if v[7] == 1 and v[14] == 1:
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            return (sec * 1_000_000_000 + nanosec,
                    Reference(v[0:3], v[8:11], v[15:18],
                              quaternion_to_euler(v[3], v[4], v[5], v[6])[2], v[13], v[20]))
    from rclpy.serialization import deserialize_message
    msg = deserialize_message(data, message_type)
    return messages.nanoseconds(msg.header.stamp), messages.trajectory_to_reference(msg)


# JointState: stamp, 'base_link', names rotor_1..4, position [], velocity [4 d], effort [].
_JOINTS_PREFIX = _cdr_fields(BODY_FRAME, 4, *ROTOR_NAMES, 0, 4)
_JOINTS = struct.Struct(f'<4siI{len(_JOINTS_PREFIX)}s{_pad8(8 + len(_JOINTS_PREFIX))}4dI4x')
_JOINTS_SPEEDS = struct.Struct('<4dI')
_JOINTS_SPEEDS_OFFSET = 4 + 8 + len(_JOINTS_PREFIX) + (-(8 + len(_JOINTS_PREFIX)) % 8)


def rotor_speeds_to_joint_state_cdr(speeds: Sequence[float], ns: int) -> bytes:
    """Return the serialized :func:`rotor_speeds_to_joint_state`, stamped ``ns`` nanoseconds."""
    w1, w2, w3, w4 = (float(w) for w in speeds)
    return _JOINTS.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, _JOINTS_PREFIX,
                        w1, w2, w3, w4, 0)


def joint_state_cdr_to_rotor_speeds(data: bytes, speed_max: float,
                                    message_type) -> Tuple[int, Tuple[float, ...]]:
    """
    Return (stamp in ns, rotor speeds) of a serialized command; raise ValueError if invalid.

    The checks are :func:`joint_state_to_rotor_speeds`'; ``message_type`` (JointState)
    deserializes another layout than ours.
    """
    if (len(data) >= _JOINTS_SPEEDS_OFFSET + _JOINTS_SPEEDS.size and data[:4] == _CDR_HEADER
            and data[12:12 + len(_JOINTS_PREFIX)] == _JOINTS_PREFIX):
        *speeds, efforts = _JOINTS_SPEEDS.unpack_from(data, _JOINTS_SPEEDS_OFFSET)
        if efforts == 0:
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            return (sec * 1_000_000_000 + nanosec,
                    messages.check_rotor_speeds(tuple(speeds), speed_max))
    from rclpy.serialization import deserialize_message
    msg = deserialize_message(data, message_type)
    return (messages.nanoseconds(msg.header.stamp),
            messages.joint_state_to_rotor_speeds(msg, speed_max))


# WrenchStamped: stamp, frame, wrench (6 d).
def _wrench_struct(frame_id: str) -> Tuple[struct.Struct, bytes]:
    prefix = _cdr_fields(frame_id)
    return struct.Struct(f'<4siI{len(prefix)}s{_pad8(8 + len(prefix))}6d'), prefix


_BODY_WRENCH = _wrench_struct(BODY_FRAME)


def _body_wrench_cdr(force, torque, t: float) -> bytes:
    ns = int(round(t * 1e9))
    layout, prefix = _BODY_WRENCH
    return layout.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, prefix,
                       *(float(v) for v in force), *(float(v) for v in torque))


def inputs_to_wrench_cdr(inputs: Sequence[float], arm: float, t: float) -> bytes:
    """Return the serialized WrenchStamped (base_link, N and N m) of the applied U1..U4."""
    return _body_wrench_cdr(*attitude.applied_wrench(inputs, arm), t)


def disturbance_to_wrench_cdr(disturbance: Sequence[float], mass: float,
                              inertia: Sequence[float], state: Sequence[float],
                              t: float) -> bytes:
    """Return the serialized WrenchStamped (base_link, N and N m) of the disturbance."""
    return _body_wrench_cdr(*attitude.disturbance_wrench(disturbance, mass, inertia, state), t)


class CdrLayout:
    """
    A fixed-layout message, built field by field: constant bytes between packed values.

    Offsets count from the payload's start (after the 4-byte encapsulation header), so
    the CDR alignment (to each primitive's size, zero padding) is known when building.
    ``var`` marks a run of values packed at encoding (aligned once, contiguous inside);
    ``pack(*groups)`` fills them in order.
    """

    def __init__(self, offset: Optional[int] = None):
        """Begin a message (its encapsulation header first), or a part at payload ``offset``."""
        head = _CDR_HEADER if offset is None else b''
        self.offset, self._chunks, self._structs = offset or 0, [head], []

    def const(self, fmt: str, *values, align: int):
        """Append constant primitives: ``fmt`` in struct codes, at the alignment ``align``."""
        self._put(struct.pack('<' + fmt, *values), align)

    def string(self, text: str):
        """Append a constant CDR string: its length with the NUL, its bytes, the NUL."""
        data = text.encode() + b'\x00'
        self._put(struct.pack('<I', len(data)) + data, 4)

    def var(self, fmt: str, align: int):
        """Append a run of values packed at encoding, aligned to ``align``."""
        self._put(b'', align)
        layout = struct.Struct('<' + fmt)
        self._structs.append(layout)
        self._chunks.append(b'')
        self.offset += layout.size

    def pack(self, *groups) -> bytes:
        """Return the message with each ``var`` run filled from its group of values."""
        chunks = self._chunks
        out = [chunks[0]]
        for i, (layout, values) in enumerate(zip(self._structs, groups), 1):
            out.append(layout.pack(*values))
            out.append(chunks[i])
        return b''.join(out)

    def _put(self, data: bytes, align: int):
        pad = -self.offset % align
        self._chunks[-1] += b'\x00' * pad + data
        self.offset += pad + len(data)


def stamp_values(t: float) -> Tuple[int, int]:
    """Return (sec, nanosec) of sim time t (s), rounded to the nanosecond."""
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


class PathEncoder:
    """
    nav_msgs/Path of the last ``length`` poses: ``append(state, t)``, then ``encode(t)``.

    Each PoseStamped (stamp, 'world', pose) is serialized once, when appended: all of
    them share one layout (each is a multiple of 8 bytes long, so every one starts at
    the same alignment) and the Path is its header, the count and the poses' bytes.
    """

    def __init__(self, length: int):
        head = CdrLayout()
        head.var('iI', 4)
        head.string(WORLD_FRAME)
        head.var('I', 4)
        pose = CdrLayout(head.offset)
        pose.var('iI', 4)
        pose.string(WORLD_FRAME)
        pose.var('7d', 8)
        assert (pose.offset - head.offset) % 8 == 0, 'poses of different layouts'
        self._head, self._pose = head, pose
        self.poses = collections.deque(maxlen=length)

    def append(self, state: Sequence[float], t: float):
        """Add the world-frame pose of a 12-state at sim time t."""
        x, y, z = float(state[X]), float(state[Y]), float(state[Z])
        q = euler_to_quaternion(float(state[PHI]), float(state[THETA]), float(state[PSI]))
        self.poses.append(self._pose.pack(stamp_values(t), (x, y, z, *q)))

    def encode(self, t: float) -> bytes:
        """Return the serialized Path of the kept poses, stamped with sim time t."""
        return self._head.pack(stamp_values(t), (len(self.poses),)) + b''.join(self.poses)


# Generic little-endian CDR walkers of the recorded types (any frame ids or joint names):
# the evaluation decodes a bag's 75,000 samples with these instead of rclpy (20x faster).
# Each returns what the message-object functions above return and raises ValueError
# (or struct.error) on a truncated message; big-endian data is left to rclpy.

def _cdr_align(offset: int, size: int) -> int:
    return offset + (-offset % size)


def header_stamp_ns(data: bytes) -> int:
    """Return the stamp (ns) of a serialized message that starts with a header or a Time."""
    if data[:2] != _CDR_HEADER[:2]:
        raise ValueError('not little-endian CDR')
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def _cdr_doubles(data: bytes, offset: int) -> Tuple[int, Tuple[float, ...]]:
    """Return (offset after, values) of the sequence<double> at payload ``offset``."""
    offset = _cdr_align(offset, 4)
    (count,) = struct.unpack_from('<I', data, 4 + offset)
    offset = _cdr_align(offset + 4, 8) if count else offset + 4
    values = struct.unpack_from(f'<{count}d', data, 4 + offset)
    return offset + 8 * count, values


def wrench_cdr(data: bytes) -> Tuple[int, Tuple[float, ...]]:
    """Return (stamp in ns, (fx, fy, fz, tx, ty, tz)) of a serialized WrenchStamped."""
    ns = header_stamp_ns(data)
    offset = _cdr_align(_cdr_skip_string(data, 8), 8)
    return ns, struct.unpack_from('<6d', data, 4 + offset)


def joint_state_cdr_velocities(data: bytes) -> Tuple[int, Tuple[float, ...]]:
    """Return (stamp in ns, the velocity field, unchecked) of a serialized JointState."""
    ns = header_stamp_ns(data)
    offset = _cdr_align(_cdr_skip_string(data, 8), 4)
    (names,) = struct.unpack_from('<I', data, 4 + offset)
    offset += 4
    for _ in range(names):
        offset = _cdr_skip_string(data, offset)
    offset, _ = _cdr_doubles(data, offset)  # position
    _, velocity = _cdr_doubles(data, offset)
    return ns, velocity


def float64_array_cdr(data: bytes) -> Tuple[str, Tuple[float, ...]]:
    """Return (label of the first dimension, or '', data) of a serialized Float64MultiArray."""
    if data[:2] != _CDR_HEADER[:2]:
        raise ValueError('not little-endian CDR')
    (dims,) = struct.unpack_from('<I', data, 4)
    offset, label = 4, ''
    for i in range(dims):
        offset = _cdr_align(offset, 4)
        (length,) = struct.unpack_from('<I', data, 4 + offset)
        if i == 0:
            label = data[8 + offset:8 + offset + length - 1].decode()
        offset += 4 + length
        offset = _cdr_align(offset, 4) + 8  # size, stride
    offset = _cdr_align(offset, 4) + 4  # data_offset
    _, values = _cdr_doubles(data, offset)
    return label, values


class TelemetryEncoder:
    """
    Serialize :func:`telemetry_to_array` for fixed labels: ``encoder(telemetry, t)``.

    The layout (one dimension, its label, size and stride) is built once.
    """

    def __init__(self, labels: Sequence[str]):
        n = len(labels)
        head = _cdr_fields(1, ','.join(labels), n, n, 0, n)  # 4-alignment as from offset 0
        self._head = _CDR_HEADER + head + b'\x00' * (-len(head) % 8)
        self._data = struct.Struct(f'<{n}d')

    def __call__(self, telemetry: Mapping[str, Sequence[float]], t: float) -> bytes:
        """Return the serialized array of a controller's ``telemetry()`` at sim time t."""
        data = [float(t)]
        for section, _ in TELEMETRY_SECTIONS:
            data.extend(float(v) for v in telemetry.get(section, ()))
        return self._head + self._data.pack(*data)


# Types whose serialized form starts with a stamp: a std_msgs/Header or a builtin Time.
STAMPED_FIRST = {'rosgraph_msgs/msg/Clock', 'nav_msgs/msg/Odometry', 'nav_msgs/msg/Path',
                 'geometry_msgs/msg/WrenchStamped', 'sensor_msgs/msg/JointState',
                 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                 'diagnostic_msgs/msg/DiagnosticArray'}


def message_stamp_ns(type_name: str, data: bytes) -> Optional[int]:
    """
    Return the sim time (ns) a serialized message stands for, or None if it has none.

    Its header stamp (or /clock's time); the telemetry's first value when its layout's
    first label begins with 'stamp'. None for other types, and for bytes that are not
    such a message.
    """
    try:
        if type_name in STAMPED_FIRST:
            return header_stamp_ns(data)
        if type_name == 'std_msgs/msg/Float64MultiArray':
            label, values = float64_array_cdr(data)
            if label.startswith('stamp') and values:
                return int(round(values[0] * 1e9))
    except (ValueError, struct.error, UnicodeDecodeError, IndexError):
        pass
    return None
