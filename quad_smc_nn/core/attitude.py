"""
Attitude: ZYX Euler angles (phi roll, theta pitch, psi yaw), quaternions, rotations.

R = Rz(psi) Ry(theta) Rx(phi) maps the body frame (``base_link``) to the world
frame (``world``, z up), as REP 103 and the model (SPEC 4) define them.
"""

import math
from typing import Tuple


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


def body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float):
    """
    Return the body angular velocity (p, q, r) of ZYX Euler rates (phi', theta', psi').

    omega_body = W(phi, theta) (phi', theta', psi'), the kinematic matrix of the ZYX
    angles: p = phi' - sin(theta) psi', q = cos(phi) theta' + sin(phi) cos(theta) psi',
    r = -sin(phi) theta' + cos(phi) cos(theta) psi'.
    """
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)


def euler_rates(phi: float, theta: float, p: float, q: float, r: float):
    """Return the ZYX Euler rates of a body angular velocity: the inverse of :func:`body_rates`."""
    cf, sf = math.cos(phi), math.sin(phi)
    yaw_part = (sf * q + cf * r) / math.cos(theta)  # psi'
    return (p + math.sin(theta) * yaw_part, cf * q - sf * r, yaw_part)


def state_to_pose_twist(state):
    """
    Return the Odometry of a 12-state as numbers, REP 105: pose in world, twist in body.

    ((x, y, z), quaternion (x, y, z, w), body velocity R^T v, body rates (p, q, r)).
    """
    phi, phi_dot, theta, theta_dot, psi, psi_dot, x, vx, y, vy, z, vz = state
    r = rotation(phi, theta, psi)
    linear = tuple(r[0][i] * vx + r[1][i] * vy + r[2][i] * vz for i in range(3))
    return ((x, y, z), euler_to_quaternion(phi, theta, psi), linear,
            body_rates(phi, theta, phi_dot, theta_dot, psi_dot))


def pose_twist_to_state(px, py, pz, qx, qy, qz, qw, lx, ly, lz, ax, ay, az,
                        angular_is_body: bool = True) -> list:
    """
    Return the 12-state of a pose in world and a twist in body (inverse of the above).

    ``angular_is_body`` False reads the angular twist as Euler rates (the graph's
    conventions of version 1, before REP 105's body rates).
    """
    phi, theta, psi = quaternion_to_euler(qx, qy, qz, qw)
    r = rotation(phi, theta, psi)
    vx, vy, vz = (row[0] * lx + row[1] * ly + row[2] * lz for row in r)
    phi_dot, theta_dot, psi_dot = (euler_rates(phi, theta, ax, ay, az) if angular_is_body
                                   else (ax, ay, az))
    return [phi, phi_dot, theta, theta_dot, psi, psi_dot, px, vx, py, vy, pz, vz]


def body_to_world(state, offset):
    """Return the world position of a point given in the body frame of a state."""
    phi, _, theta, _, psi, _, x, _, y, _, z, _ = state
    r = rotation(phi, theta, psi)
    return tuple(p + sum(r[i][j] * offset[j] for j in range(3)) for i, p in enumerate((x, y, z)))


def applied_wrench(inputs, arm: float):
    """
    Return (force, torque) in base_link of the applied (U1, U2, U3, U4): N and N m.

    U1 is the collective thrust along body z; U2 and U3 are the paper's rotor-force
    differences (N), whose moments about body x and y are d U2 and d U3; U4 is the yaw
    moment (N m) already.
    """
    u1, u2, u3, u4 = inputs[:4]
    return (0.0, 0.0, u1), (arm * u2, arm * u3, u4)


def disturbance_wrench(disturbance, mass: float, inertia, state):
    """
    Return (force, torque) in base_link of the disturbance (fs1..fs4, Fx, Fy, Fz).

    Force: the external force (wind, world frame) plus m fs1 along world z, rotated into
    the body. Torque: the body moment that gives the body the angular acceleration the
    paper's Euler-channel accelerations (fs2, fs3, fs4) give it, I W(phi, theta) fs.
    """
    fs1, fs2, fs3, fs4, fx, fy, fz = disturbance
    phi, _, theta, _, psi = state[:5]
    r = rotation(phi, theta, psi)
    world = (fx, fy, fz + mass * fs1)
    force = tuple(r[0][i] * world[0] + r[1][i] * world[1] + r[2][i] * world[2] for i in range(3))
    alpha = body_rates(phi, theta, fs2, fs3, fs4)  # W is linear: W fs
    return force, tuple(i * a for i, a in zip(inertia, alpha))
