"""
Message-object builders of the graph's per-sample messages: the oracles of the codec.

No production code builds these objects (the nodes send CDR bytes, quad_smc_nn.ros.wire);
the tests serialize them with rclpy and compare the bytes, and read them back.
"""

import math
from typing import Dict, Mapping, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PoseStamped, Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry, Path
from quad_smc_nn.core.attitude import body_to_world, euler_to_quaternion, rotation
from quad_smc_nn.core.controllers import telemetry_labels, TELEMETRY_SECTIONS
from quad_smc_nn.core.state import PHI, PSI, THETA, X, Y, Z
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros import markers
from quad_smc_nn.ros.messages import stamp
from quad_smc_nn.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray


def euler_rate_matrix(phi: float, theta: float):
    """Return W with omega_body = W (phi', theta', psi') for ZYX angles, written out here."""
    return ((1.0, 0.0, -math.sin(theta)),
            (0.0, math.cos(phi), math.sin(phi) * math.cos(theta)),
            (0.0, -math.sin(phi), math.cos(phi) * math.cos(theta)))


def _times(matrix, vector):
    return tuple(sum(m * v for m, v in zip(row, vector)) for row in matrix)


def state_to_odometry(state: Sequence[float], t: float) -> Odometry:
    """Return the Odometry (REP 105: body velocity and body rates in base_link) of a state."""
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
    angular.x, angular.y, angular.z = _times(euler_rate_matrix(phi, theta),
                                             (phi_dot, theta_dot, psi_dot))
    return msg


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


def rotor_speeds_to_joint_state(speeds: Sequence[float], time_msg: Time) -> JointState:
    """Return the JointState of four rotor speeds (rad/s), stamped with ``time_msg``."""
    msg = JointState()
    msg.header.stamp = time_msg
    msg.header.frame_id = BODY_FRAME
    msg.name = list(ROTOR_NAMES)
    msg.velocity = [float(w) for w in speeds]
    return msg


def inputs_to_wrench(inputs: Sequence[float], arm: float, t: float) -> WrenchStamped:
    """Return the WrenchStamped (base_link, N, N m) of the applied U1..U4 at sim time t."""
    msg = WrenchStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = BODY_FRAME
    msg.wrench.force.z = float(inputs[0])
    torque = msg.wrench.torque
    torque.x, torque.y, torque.z = arm * inputs[1], arm * inputs[2], float(inputs[3])
    return msg


def disturbance_to_wrench(disturbance: Sequence[float], mass: float,
                          inertia: Sequence[float], state: Sequence[float],
                          t: float) -> WrenchStamped:
    """
    Return the disturbance (fs1..fs4, Fx, Fy, Fz) as a base_link WrenchStamped.

    Force: R^T (Fx, Fy, Fz + m fs1); torque: I W fs (fs2..fs4 are Euler accelerations).
    """
    fs1, fs2, fs3, fs4, fx, fy, fz = (float(v) for v in disturbance)
    phi, theta, psi = float(state[0]), float(state[2]), float(state[4])
    r = rotation(phi, theta, psi)
    world = (fx, fy, fz + mass * fs1)
    msg = WrenchStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = BODY_FRAME
    f, tq = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = (sum(r[j][i] * world[j] for j in range(3)) for i in range(3))
    alpha = _times(euler_rate_matrix(phi, theta), (fs2, fs3, fs4))
    tq.x, tq.y, tq.z = (i * a for i, a in zip(inertia, alpha))
    return msg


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


def pose_stamped(state: Sequence[float], t: float) -> PoseStamped:
    """Return the world-frame PoseStamped of a 12-state at sim time t."""
    msg = PoseStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = float(state[X]), float(state[Y]), float(state[Z])
    q.x, q.y, q.z, q.w = euler_to_quaternion(float(state[PHI]), float(state[THETA]),
                                             float(state[PSI]))
    return msg


def path(poses: Sequence[PoseStamped], t: float) -> Path:
    """Return a nav_msgs/Path of the poses, stamped with sim time t."""
    msg = Path()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = WORLD_FRAME
    msg.poses = list(poses)
    return msg


def _marker(ns: str, marker_id: int, kind: int, t: float, rgba) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    m.header.frame_id = WORLD_FRAME
    m.header.stamp = stamp(t)
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def _place(m: Marker, position, quaternion) -> Marker:
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = quaternion
    return m


def _point(xyz) -> Point:
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def vehicle_markers(state: Sequence[float], speeds: Sequence[float], speed_max: float,
                    thrust: float, weight: float, arm: float, t: float) -> MarkerArray:
    """Return the vehicle's MarkerArray object of a state, rotor speeds (rad/s), U1 (N)."""
    state = [float(v) for v in state]
    center = (state[X], state[Y], state[Z])
    attitude = euler_to_quaternion(state[PHI], state[THETA], state[PSI])
    body = _place(_marker(markers.VEHICLE, markers.BODY, Marker.CUBE, t, (0.2, 0.2, 0.25, 1.0)),
                  center, attitude)
    body.scale.x = body.scale.y = 0.6 * arm
    body.scale.z = 0.08
    rotors = [body_to_world(state, offset) for offset in markers.rotor_offsets(arm)]
    arms = _marker(markers.VEHICLE, markers.ARMS, Marker.LINE_LIST, t, (0.1, 0.1, 0.1, 1.0))
    arms.pose.orientation.w = 1.0
    arms.scale.x = 0.03
    arms.points = [_point(rotors[0]), _point(rotors[2]), _point(rotors[1]), _point(rotors[3])]
    array = [body, arms]
    for i, (position, w) in enumerate(zip(rotors, speeds)):
        level = min(max(float(w) / speed_max, 0.0), 1.0) if speed_max > 0 else 0.0
        disc = _place(_marker(markers.VEHICLE, markers.ROTORS + i, Marker.CYLINDER, t,
                              (level, 0.2, 1.0 - level, 0.8)), position, attitude)
        disc.scale.x = disc.scale.y = 0.4 * arm * (0.5 + level)
        disc.scale.z = 0.01
        array.append(disc)
    length = markers.THRUST_LENGTH * max(float(thrust), 0.0) / weight if weight > 0 else 0.0
    arrow = _marker(markers.VEHICLE, markers.THRUST, Marker.ARROW, t, (1.0, 0.6, 0.0, 1.0))
    arrow.pose.orientation.w = 1.0
    arrow.points = [_point(center), _point(body_to_world(state, (0.0, 0.0, length)))]
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.05, 0.08
    array.append(arrow)
    return MarkerArray(markers=array)


def reference_markers(position, yaw: float, t: float) -> MarkerArray:
    """Return the reference point and its heading."""
    point = _place(_marker(markers.REFERENCE, markers.POINT, Marker.SPHERE, t,
                           (0.1, 0.8, 0.1, 0.9)), position, (0.0, 0.0, 0.0, 1.0))
    point.scale.x = point.scale.y = point.scale.z = 0.1
    heading = _marker(markers.REFERENCE, markers.HEADING, Marker.ARROW, t, (0.1, 0.8, 0.1, 0.9))
    heading.pose.orientation.w = 1.0
    tip = (position[0] + 0.3 * math.cos(yaw), position[1] + 0.3 * math.sin(yaw), position[2])
    heading.points = [_point(position), _point(tip)]
    heading.scale.x, heading.scale.y, heading.scale.z = 0.015, 0.04, 0.06
    return MarkerArray(markers=[point, heading])
