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
