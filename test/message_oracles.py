"""
Message-object builders of the graph's per-sample messages: the oracles of the codec.

No production code builds these objects (the nodes send CDR bytes, quad_smc_nn.ros.wire);
the tests serialize them with rclpy and compare the bytes, and read them back.
"""

import math
from typing import Dict, Mapping, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from quad_smc_nn.core.attitude import euler_to_quaternion, rotation
from quad_smc_nn.core.controllers import telemetry_labels, TELEMETRY_SECTIONS
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros.messages import stamp
from quad_smc_nn.ros.topics import BODY_FRAME, ROTOR_NAMES, WORLD_FRAME
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint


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
