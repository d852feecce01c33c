"""
The graph's interface: topic names, QoS, and pure array <-> message conversions.

Conventions (also in docs/graph.md):

- Frames: ``world`` (z up) and ``base_link`` (the body); ZYX Euler angles
  (phi roll, theta pitch, psi yaw), so R = Rz(psi) Ry(theta) Rx(phi) maps body to world.
- nav_msgs/Odometry: pose in ``world`` (position and the ZYX quaternion of the
  angles); twist in ``base_link``: linear = R^T v_world, angular = (phi', theta',
  psi'), the model's Euler-angle rates (not the body rates p, q, r). Decoding
  returns psi wrapped to (-pi, pi].
- trajectory_msgs/MultiDOFJointTrajectory, one point: transforms[0] = position and
  the yaw quaternion; velocities[0].linear = velocity, .angular.z = yaw rate;
  accelerations[0].linear = acceleration, .angular.z = yaw acceleration;
  time_from_start = 0; header.stamp = the sim time of the sample.
- sensor_msgs/JointState: names rotor_1..rotor_4, velocity in rad/s.
- Applied inputs, geometry_msgs/WrenchStamped in ``base_link``: force.z = U1 (N);
  torque.x = U2 = Kp (w3^2 - w1^2) and torque.y = U3 = Kp (w4^2 - w2^2), the paper's
  rotor-force differences in N (the moments are d U2, d U3); torque.z = U4 in N m.
- Disturbance, WrenchStamped in ``world``: force = the total external force on the
  vehicle in N, wind plus m fs1 along z; torque = (Ix fs2, Iy fs3, Iz fs4) in N m,
  the paper's fs2..fs4 (angular accelerations of phi, theta, psi) times the
  plant's inertias.
- Controller telemetry, std_msgs/Float64MultiArray: one dimension whose label is
  the comma-separated field names; the first field is ``stamp`` (sim time, s).
"""

import math
import struct
from typing import Dict, Mapping, Sequence, Tuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped, Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from smc_nn_controller_node.controllers import (ATTITUDE_NAMES, DEMAND_NAMES, ERROR_NAMES,
                                                GAIN_NAMES, SURFACE_NAMES)
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from trajectory_node.trajectories import Reference

WORLD_FRAME, BODY_FRAME = 'world', 'base_link'

# Topics (docs/graph.md has the table with rates, QoS, publishers and subscribers).
CLOCK, ODOM, REFERENCE, COMMAND = '/clock', '/quad/odom', '/quad/reference', '/quad/rotor_command'
CONTROL_INPUTS, DISTURBANCE = '/quad/control_inputs', '/quad/disturbance'
TELEMETRY, PATH, DIAGNOSTICS = '/quad/controller/telemetry', '/quad/path', '/diagnostics'
ROTOR_NAMES = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
TELEMETRY_SECTIONS = (('gains', GAIN_NAMES), ('surfaces', SURFACE_NAMES),
                      ('errors', ERROR_NAMES), ('demand', DEMAND_NAMES),
                      ('attitude', ATTITUDE_NAMES))


def qos(topic: str):
    """
    Return the QoS profile of a topic.

    /clock: ROS's clock QoS (best effort, keep last 1); /quad/path: reliable, keep
    last 1, transient local (a late viewer gets the latest path); everything else:
    reliable, volatile, KEEP_ALL: lockstep runs the 250 Hz streams at kHz wall rates,
    and a keep-last writer drops what a slower reader (a recorder on a busy machine)
    has not acknowledged once its history is full; with KEEP_ALL it waits instead.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic == CLOCK:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST)
    if topic == PATH:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=100, history=HistoryPolicy.KEEP_ALL,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


# Time -------------------------------------------------------------------------------

def stamp(t: float) -> Time:
    """Return the builtin_interfaces/Time of sim time t (s), rounded to the nanosecond."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def nanoseconds(time_msg) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return time_msg.sec * 1_000_000_000 + time_msg.nanosec


def seconds(time_msg) -> float:
    """Return a builtin_interfaces/Time in seconds."""
    return nanoseconds(time_msg) * 1e-9


def sample_index(time_msg, control_rate: float) -> int:
    """Return the control sample k whose instant k / rate the stamp is (nearest)."""
    return int(round(nanoseconds(time_msg) * 1e-9 * control_rate))


# Attitude ---------------------------------------------------------------------------

def euler_to_quaternion(phi: float, theta: float, psi: float) -> Tuple[float, ...]:
    """Return (x, y, z, w) of the ZYX Euler angles."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> Tuple[float, float, float]:
    """Return the ZYX Euler angles (phi, theta, psi) of a unit quaternion."""
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def rotation(phi: float, theta: float, psi: float):
    """Return R = Rz(psi) Ry(theta) Rx(phi) (body to world) as three row tuples."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


# State <-> nav_msgs/Odometry ----------------------------------------------------------

def state_to_odometry(state: Sequence[float], t: float) -> Odometry:
    """Return the Odometry of the 12-state at sim time t (see the module conventions)."""
    phi, phi_dot, theta, theta_dot, psi, psi_dot, x, vx, y, vy, z, vz = (float(v) for v in state)
    msg = Odometry()
    msg.header.stamp = stamp(t)
    msg.header.frame_id, msg.child_frame_id = WORLD_FRAME, BODY_FRAME
    position, orientation = msg.pose.pose.position, msg.pose.pose.orientation
    position.x, position.y, position.z = x, y, z
    orientation.x, orientation.y, orientation.z, orientation.w = euler_to_quaternion(
        phi, theta, psi)
    r = rotation(phi, theta, psi)
    linear, angular = msg.twist.twist.linear, msg.twist.twist.angular
    linear.x, linear.y, linear.z = (r[0][i] * vx + r[1][i] * vy + r[2][i] * vz for i in range(3))
    angular.x, angular.y, angular.z = phi_dot, theta_dot, psi_dot
    return msg


def odometry_to_state(msg: Odometry) -> list:
    """Return the 12-state of an Odometry (inverse of :func:`state_to_odometry`)."""
    q = msg.pose.pose.orientation
    p, lin, ang = msg.pose.pose.position, msg.twist.twist.linear, msg.twist.twist.angular
    return _pose_twist_to_state(p.x, p.y, p.z, q.x, q.y, q.z, q.w, lin.x, lin.y, lin.z,
                                ang.x, ang.y, ang.z)


def _pose_twist_to_state(px, py, pz, qx, qy, qz, qw, lx, ly, lz, ax, ay, az) -> list:
    phi, theta, psi = quaternion_to_euler(qx, qy, qz, qw)
    r = rotation(phi, theta, psi)
    vx, vy, vz = (row[0] * lx + row[1] * ly + row[2] * lz for row in r)
    return [phi, ax, theta, ay, psi, az, px, vx, py, vy, pz, vz]


# Reference <-> trajectory_msgs/MultiDOFJointTrajectory ------------------------------------

def reference_to_trajectory(ref: Reference, t: float) -> MultiDOFJointTrajectory:
    """Return the one-point trajectory message of a Reference sampled at sim time t."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [BODY_FRAME]
    transform, velocity, acceleration = Transform(), Twist(), Twist()
    tr = transform.translation
    tr.x, tr.y, tr.z = (float(v) for v in ref.position)
    rot = transform.rotation
    rot.x, rot.y, rot.z, rot.w = euler_to_quaternion(0.0, 0.0, float(ref.yaw))
    velocity.linear.x, velocity.linear.y, velocity.linear.z = (float(v) for v in ref.velocity)
    velocity.angular.z = float(ref.yaw_rate)
    acc = acceleration.linear
    acc.x, acc.y, acc.z = (float(v) for v in ref.acceleration)
    acceleration.angular.z = float(ref.yaw_acceleration)
    msg.points = [MultiDOFJointTrajectoryPoint(
        transforms=[transform], velocities=[velocity], accelerations=[acceleration],
        time_from_start=Duration())]
    return msg


def trajectory_to_reference(msg: MultiDOFJointTrajectory) -> Reference:
    """
    Return the Reference of a one-point trajectory message (yaw wrapped to (-pi, pi]).

    Raise ValueError if it has not exactly one point with a transform, a velocity and an
    acceleration (the first of each is used).
    """
    if len(msg.points) != 1:
        raise ValueError(f'one trajectory point needed, got {len(msg.points)}')
    point = msg.points[0]
    if not (point.transforms and point.velocities and point.accelerations):
        raise ValueError('the point needs a transform, a velocity and an acceleration')
    tr, rot = point.transforms[0].translation, point.transforms[0].rotation
    v, a = point.velocities[0], point.accelerations[0]
    return Reference((tr.x, tr.y, tr.z), (v.linear.x, v.linear.y, v.linear.z),
                     (a.linear.x, a.linear.y, a.linear.z),
                     quaternion_to_euler(rot.x, rot.y, rot.z, rot.w)[2], v.angular.z,
                     a.angular.z)


def check_reference(ref: Reference) -> Reference:
    """Return a Reference if every value of it is finite, else raise ValueError."""
    values = (*ref.position, *ref.velocity, *ref.acceleration, ref.yaw, ref.yaw_rate,
              ref.yaw_acceleration)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'reference is not finite ({values})')
    return ref


# Rotor speeds <-> sensor_msgs/JointState -----------------------------------------------------

def rotor_speeds_to_joint_state(speeds: Sequence[float], time_msg: Time) -> JointState:
    """Return the JointState of four rotor speeds (rad/s), stamped with ``time_msg``."""
    msg = JointState()
    msg.header.stamp = time_msg
    msg.header.frame_id = BODY_FRAME
    msg.name = list(ROTOR_NAMES)
    msg.velocity = [float(w) for w in speeds]
    return msg


def joint_state_to_rotor_speeds(msg: JointState, speed_max: float) -> Tuple[float, ...]:
    """
    Return the four rotor speeds of a command; raise ValueError with the reason if invalid.

    Valid: names rotor_1..rotor_4 in order, four velocities, each finite and in
    [0, speed_max] rad/s.
    """
    if tuple(msg.name) != ROTOR_NAMES:
        raise ValueError(f'names must be {", ".join(ROTOR_NAMES)}, got {list(msg.name)}')
    speeds = tuple(float(w) for w in msg.velocity)
    if len(speeds) != 4:
        raise ValueError(f'4 velocities needed, got {len(speeds)}')
    return check_rotor_speeds(speeds, speed_max)


def check_rotor_speeds(speeds: Tuple[float, ...], speed_max: float) -> Tuple[float, ...]:
    """Return four rotor speeds if each is finite and in [0, speed_max], else raise ValueError."""
    for name, w in zip(ROTOR_NAMES, speeds):
        if not math.isfinite(w):
            raise ValueError(f'{name} speed is not finite ({w})')
        if w < 0.0 or w > speed_max:
            raise ValueError(f'{name} speed {w} rad/s is outside [0, {speed_max:.6g}]')
    return speeds


# Wrenches -----------------------------------------------------------------------------------

def inputs_to_wrench(inputs: Sequence[float], t: float) -> WrenchStamped:
    """Return the WrenchStamped of the applied (U1, U2, U3, U4[, Omega_bar]) at sim time t."""
    msg = WrenchStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = BODY_FRAME
    msg.wrench.force.z = float(inputs[0])
    torque = msg.wrench.torque
    torque.x, torque.y, torque.z = float(inputs[1]), float(inputs[2]), float(inputs[3])
    return msg


def wrench_to_inputs(msg: WrenchStamped) -> Tuple[float, float, float, float]:
    """Return (U1, U2, U3, U4) of an applied-input WrenchStamped."""
    w = msg.wrench
    return (w.force.z, w.torque.x, w.torque.y, w.torque.z)


def disturbance_to_wrench(disturbance: Sequence[float], mass: float,
                          inertia: Sequence[float], t: float) -> WrenchStamped:
    """
    Return the disturbance (fs1..fs4, Fx, Fy, Fz) as a world-frame WrenchStamped.

    ``mass`` and ``inertia`` (Ix, Iy, Iz) are the plant's, which turn the paper's
    accelerations into a force (m fs1 along z) and moments (I fs2..fs4).
    """
    fs1, fs2, fs3, fs4, fx, fy, fz = (float(v) for v in disturbance)
    msg = WrenchStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    f, tq = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = fx, fy, fz + mass * fs1
    tq.x, tq.y, tq.z = inertia[0] * fs2, inertia[1] * fs3, inertia[2] * fs4
    return msg


def wrench_to_disturbance(msg: WrenchStamped, mass: float, inertia: Sequence[float],
                          wind_z: float = 0.0) -> Tuple[float, ...]:
    """Return (fs1..fs4, Fx, Fy, Fz) of a disturbance wrench whose wind has ``wind_z``."""
    f, tq = msg.wrench.force, msg.wrench.torque
    return ((f.z - wind_z) / mass, tq.x / inertia[0], tq.y / inertia[1], tq.z / inertia[2],
            f.x, f.y, wind_z)


# Telemetry <-> std_msgs/Float64MultiArray ---------------------------------------------------

def telemetry_labels(telemetry: Mapping[str, Sequence[float]]) -> Tuple[str, ...]:
    """Return the field names of a telemetry dict, ``stamp`` first (empty sections skipped)."""
    names = ['stamp']
    for section, labels in TELEMETRY_SECTIONS:
        if len(telemetry.get(section, ())):
            names.extend(labels)
    return tuple(names)


def telemetry_to_array(telemetry: Mapping[str, Sequence[float]], t: float,
                       labels: Sequence[str] = ()) -> Float64MultiArray:
    """Return the labelled Float64MultiArray of a controller's ``telemetry()`` at sim time t."""
    data = [float(t)]
    for section, _ in TELEMETRY_SECTIONS:
        data.extend(float(v) for v in telemetry.get(section, ()))
    labels = labels or telemetry_labels(telemetry)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(labels), size=len(data),
                                          stride=len(data))]
    msg.data = data
    return msg


def array_to_telemetry(msg: Float64MultiArray) -> Dict[str, float]:
    """Return {field name: value} of a labelled telemetry array."""
    return dict(zip(msg.layout.dim[0].label.split(','), msg.data))


# Paths ----------------------------------------------------------------------------------------

def pose_stamped(state: Sequence[float], t: float) -> PoseStamped:
    """Return the world-frame PoseStamped of a 12-state at sim time t."""
    msg = PoseStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = float(state[6]), float(state[8]), float(state[10])
    q.x, q.y, q.z, q.w = euler_to_quaternion(float(state[0]), float(state[2]), float(state[4]))
    return msg


def path(poses: Sequence[PoseStamped], t: float) -> Path:
    """Return a nav_msgs/Path of the poses, stamped with sim time t."""
    msg = Path()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    msg.poses = list(poses)
    return msg


# Wire format (CDR) of the hot-path messages ------------------------------------------------
#
# The lockstep loop publishes and takes its per-sample messages as serialized bytes
# (rclpy ``publish(bytes)``, subscriptions with ``raw=True``): building and parsing
# rclpy's Python message objects costs more than the rest of a cycle's Python work.
# The bytes are exactly the messages above (XCDR1 little endian, as rmw_fastrtps_cpp
# writes them; padding zeroed), so subscribers see the same messages. Decoders take
# the layout our nodes publish directly and deserialize anything else the ordinary way.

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
    """Return (serialized :func:`state_to_odometry`, stamp in ns) of a 12-state at sim time t."""
    phi, phi_dot, theta, theta_dot, psi, psi_dot, x, vx, y, vy, z, vz = (float(v) for v in state)
    ns = int(round(t * 1e9))
    qx, qy, qz, qw = euler_to_quaternion(phi, theta, psi)
    r = rotation(phi, theta, psi)
    lx, ly, lz = (r[0][i] * vx + r[1][i] * vy + r[2][i] * vz for i in range(3))
    return _ODOM.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, _ODOM_PREFIX,
                      x, y, z, qx, qy, qz, qw, lx, ly, lz, phi_dot, theta_dot,
                      psi_dot), ns


def odometry_cdr_to_state(data: bytes) -> Tuple[int, list]:
    """Return (stamp in ns, :func:`odometry_to_state`) of a serialized Odometry."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    offset = _cdr_skip_string(data, _cdr_skip_string(data, 8))
    offset += -offset % 8
    return (sec * 1_000_000_000 + nanosec,
            _pose_twist_to_state(*_POSE_TWIST.unpack_from(data, 4 + offset)))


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
    return nanoseconds(msg.header.stamp), trajectory_to_reference(msg)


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
            return sec * 1_000_000_000 + nanosec, check_rotor_speeds(tuple(speeds), speed_max)
    from rclpy.serialization import deserialize_message
    msg = deserialize_message(data, message_type)
    return nanoseconds(msg.header.stamp), joint_state_to_rotor_speeds(msg, speed_max)


# WrenchStamped: stamp, frame, wrench (6 d).
def _wrench_struct(frame_id: str) -> Tuple[struct.Struct, bytes]:
    prefix = _cdr_fields(frame_id)
    return struct.Struct(f'<4siI{len(prefix)}s{_pad8(8 + len(prefix))}6d'), prefix


_BODY_WRENCH, _WORLD_WRENCH = _wrench_struct(BODY_FRAME), _wrench_struct(WORLD_FRAME)


def inputs_to_wrench_cdr(inputs: Sequence[float], t: float) -> bytes:
    """Return the serialized :func:`inputs_to_wrench`."""
    ns = int(round(t * 1e9))
    layout, prefix = _BODY_WRENCH
    return layout.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, prefix, 0.0, 0.0,
                       float(inputs[0]), float(inputs[1]), float(inputs[2]), float(inputs[3]))


def disturbance_to_wrench_cdr(disturbance: Sequence[float], mass: float,
                              inertia: Sequence[float], t: float) -> bytes:
    """Return the serialized :func:`disturbance_to_wrench`."""
    fs1, fs2, fs3, fs4, fx, fy, fz = (float(v) for v in disturbance)
    ns = int(round(t * 1e9))
    layout, prefix = _WORLD_WRENCH
    return layout.pack(_CDR_HEADER, ns // 1_000_000_000, ns % 1_000_000_000, prefix,
                       fx, fy, fz + mass * fs1, inertia[0] * fs2, inertia[1] * fs3,
                       inertia[2] * fs4)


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


def wrench_cdr_to_inputs(data: bytes) -> Tuple[int, Tuple[float, float, float, float]]:
    """Return (stamp in ns, :func:`wrench_to_inputs`) of a serialized WrenchStamped."""
    ns = header_stamp_ns(data)
    offset = _cdr_align(_cdr_skip_string(data, 8), 8)
    _, _, fz, tx, ty, tz = struct.unpack_from('<6d', data, 4 + offset)
    return ns, (fz, tx, ty, tz)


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
