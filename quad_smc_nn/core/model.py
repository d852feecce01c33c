"""
The paper's 12-state quadrotor (SPEC 4): dynamics, mixer, RK4, ground plane.

State ``x = (phi, phi', theta, theta', psi, psi', x, x', y, y', z, z')``, world
frame z up, ZYX Euler angles. Every function takes an ``ops`` namespace from
:mod:`quad_smc_nn.core.ops`, so a component is either a float (one world) or an
array with one element per world (the batched simulator); the formulas are the
same in both cases.
"""

import math
from typing import NamedTuple, Sequence, TYPE_CHECKING

import numpy as np
from quad_smc_nn.core.ops import SCALAR
from quad_smc_nn.core.state import PHI, PSI, THETA, X, Y, Z

if TYPE_CHECKING:  # params reads the registries above the model: no import at run time
    from quad_smc_nn.core.params import VehicleParams


class Coefficients(NamedTuple):
    """The normalised parameters a1..a8, b1..b3 and the drag terms (SPEC 4)."""

    a1: object
    a2: object
    a3: object
    a4: object
    a5: object
    a6: object
    a7: object
    a8: object
    b1: object
    b2: object
    b3: object
    kftx: object
    kfty: object
    kftz: object
    gravity: object
    kp: object
    kd: object
    rotor_speed_max: object

    @classmethod
    def of(cls, vehicle: 'VehicleParams') -> 'Coefficients':
        """Return the coefficients of one airframe, as floats."""
        v = vehicle
        return cls(
            a1=(v.iyy - v.izz) / v.ixx, a2=-v.kfax / v.ixx, a3=-v.rotor_inertia / v.ixx,
            a4=(v.izz - v.ixx) / v.iyy, a5=-v.kfay / v.iyy, a6=v.rotor_inertia / v.iyy,
            a7=(v.ixx - v.iyy) / v.izz, a8=-v.kfaz / v.izz,
            b1=v.arm_length / v.ixx, b2=v.arm_length / v.iyy, b3=1.0 / v.izz,
            kftx=v.kftx, kfty=v.kfty, kftz=v.kftz, gravity=v.gravity,
            kp=v.thrust_coefficient, kd=v.drag_coefficient,
            rotor_speed_max=v.rotor_speed_max)

    @classmethod
    def stack(cls, vehicles: Sequence['VehicleParams']) -> 'Coefficients':
        """Return the coefficients of many airframes, one array element per world."""
        each = [cls.of(v) for v in vehicles]
        return cls(*(np.array(column) for column in zip(*each)))


def mix(w1, w2, w3, w4, c: Coefficients):
    """Return (U1, U2, U3, U4, Omega_bar) of the applied rotor speeds (eq. 7)."""
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    kp = c.kp
    return (kp * (s1 + s2 + s3 + s4), kp * (s3 - s1), kp * (s4 - s2),
            c.kd * (s1 - s2 + s3 - s4), w1 - w2 + w3 - w4)


def unmix(u1, u2, u3, u4, c: Coefficients, ops=SCALAR):
    """
    Return the rotor speeds (rad/s) that realise U1..U4, each clipped to [0, w_max].

    Inverse of eq. 7; after the clip the applied U follow from :func:`mix`.
    """
    collective = u1 / (4.0 * c.kp)
    roll, pitch, yaw = u2 / (2.0 * c.kp), u3 / (2.0 * c.kp), u4 / (4.0 * c.kd)
    top = c.rotor_speed_max * c.rotor_speed_max
    clip, sqrt = ops.clip, ops.sqrt
    return (sqrt(clip(collective - roll + yaw, 0.0, top)),
            sqrt(clip(collective - pitch - yaw, 0.0, top)),
            sqrt(clip(collective + roll + yaw, 0.0, top)),
            sqrt(clip(collective + pitch - yaw, 0.0, top)))


def unmix_attitude_priority(u1, u2, u3, u4, c: Coefficients, ops=SCALAR):
    """
    Return (rotor speeds, saturated) realising the moments U2..U4 first, U1 second.

    The attitude-priority mixer of flight stacks (PX4's ``ControlAllocator``
    keeps the moments and lets the collective give way): the squared speeds are
    collective + moment parts; when a rotor would leave [0, w_max^2] the
    collective is moved just enough to fit; only when the moments' spread alone
    exceeds the rotor range are the moments scaled down (all by one factor).
    ``saturated`` is 1 where :func:`unmix` would have clipped a rotor, else 0.
    """
    collective = u1 / (4.0 * c.kp)
    roll, pitch, yaw = u2 / (2.0 * c.kp), u3 / (2.0 * c.kp), u4 / (4.0 * c.kd)
    top = c.rotor_speed_max * c.rotor_speed_max
    parts = (-roll + yaw, -pitch - yaw, roll + yaw, pitch - yaw)
    hi, lo = ops.maximum(ops.maximum(parts[0], parts[1]), ops.maximum(parts[2], parts[3])), \
        ops.minimum(ops.minimum(parts[0], parts[1]), ops.minimum(parts[2], parts[3]))
    saturated = ops.where((collective + lo < 0.0) | (collective + hi > top), 1.0, 0.0) if (
        ops is not SCALAR) else float(collective + lo < 0.0 or collective + hi > top)
    scale = ops.minimum(1.0, top / ops.maximum(hi - lo, 1e-12))
    parts = tuple(v * scale for v in parts)
    hi, lo = hi * scale, lo * scale
    fitted = ops.clip(collective, -lo, top - hi)
    clip, sqrt = ops.clip, ops.sqrt
    return tuple(sqrt(clip(fitted + v, 0.0, top)) for v in parts), saturated


class StepTerms(NamedTuple):
    """The products of eqs. 9-20 that hold over a step (input and mass held)."""

    a3_ob: object
    a6_ob: object
    b1_u2: object
    b2_u3: object
    b3_u4: object
    acc: object
    drag_x: object
    drag_y: object
    drag_z: object


def step_terms(u, c: Coefficients, inv_mass) -> StepTerms:
    """Return the held products of :func:`derivative`, computed once per RK4 step."""
    u1, u2, u3, u4, ob = u
    return StepTerms(c.a3 * ob, c.a6 * ob, c.b1 * u2, c.b2 * u3, c.b3 * u4, u1 * inv_mass,
                     -c.kftx * inv_mass, -c.kfty * inv_mass, -c.kftz * inv_mass)


def derivative(x, u, c: Coefficients, inv_mass, forcing, external, ops=SCALAR):
    """
    Return dx/dt of eqs. 9-20 as a 12-tuple.

    ``u`` is (U1, U2, U3, U4, Omega_bar) of the applied rotor speeds; ``forcing``
    the multipliers (A sin t, B cos t, C cos 2t, D sin 2t) of the paper's
    disturbances fs1..fs4 (eqs. 33-34, literal state indices), or None where
    they are all zero; ``external`` an external acceleration (ax, ay, az) in
    the world frame (for example wind), or None where there is none.
    """
    return held_derivative(x, step_terms(u, c, inv_mass), c, forcing, external, ops)


def held_derivative(x, terms: StepTerms, c: Coefficients, forcing, external, ops=SCALAR):
    """:func:`derivative` with its held products given (RK4 computes them once a step)."""
    phi, p, theta, q, psi, r, _, vx, _, vy, _, vz = x
    a3_ob, a6_ob, b1_u2, b2_u3, b3_u4, acc, drag_x, drag_y, drag_z = terms
    cos, sin = ops.cos, ops.sin
    cphi, sphi = cos(phi), sin(phi)
    ctheta, stheta = cos(theta), sin(theta)
    cpsi, spsi = cos(psi), sin(psi)
    tilt = cphi * stheta
    p_dot = c.a1 * q * r + c.a2 * p * p + a3_ob * q + b1_u2
    q_dot = c.a4 * p * r + c.a5 * q * q + a6_ob * p + b2_u3
    r_dot = c.a7 * p * q + c.a8 * r * r + b3_u4
    ax = drag_x * vx + acc * (tilt * cpsi + sphi * spsi)
    ay = drag_y * vy + acc * (tilt * spsi - sphi * cpsi)
    az = drag_z * vz + cphi * ctheta * acc - c.gravity
    if forcing is not None:
        fz, fphi, ftheta, fpsi = forcing
        p_dot, q_dot, r_dot = p_dot + fphi * phi, q_dot + ftheta * psi, r_dot + fpsi * theta
        az = az + fz * phi
    if external is not None:
        ax, ay, az = ax + external[0], ay + external[1], az + external[2]
    return (p, p_dot, q, q_dot, r, r_dot, vx, ax, vy, ay, vz, az)


def paper_forcing(gains, t):
    """Return the multipliers of fs1..fs4 at time t for gains (A, B, C, D) (eqs. 33-34)."""
    a, b, cc, d = gains
    s, c = math.sin(t), math.cos(t)
    return (a * s, b * c, cc * (c * c - s * s), d * (2.0 * s * c))


def _moved(x, a, k):
    # x + a k, unrolled: three times faster than a comprehension on floats (RK4's hot path).
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11 = k
    return (x0 + a * k0, x1 + a * k1, x2 + a * k2, x3 + a * k3, x4 + a * k4, x5 + a * k5,
            x6 + a * k6, x7 + a * k7, x8 + a * k8, x9 + a * k9, x10 + a * k10, x11 + a * k11)


def _moved_rows(x, a, k):
    # The batched state is one (12, worlds) array: x + a k in two numpy calls, not 24.
    return x + a * k


def rk4_step(x, t, h, u, c, inv_mass, gains, external, ops=SCALAR):
    """
    Advance the state by one fixed RK4 step of length h, input held (SPEC 4).

    ``gains`` (A, B, C, D) of the paper's disturbances, or None where all are
    zero; ``external`` an acceleration (ax, ay, az), or None (see
    :func:`derivative`). Floats: ``x`` is a sequence of 12, the result a list.
    Arrays: ``x`` holds one row per component (a (12, worlds) array or 12
    arrays), the result is a (12, worlds) array; the arithmetic, component by
    component, is the same.
    """
    if ops is SCALAR:
        moved, pack = _moved, tuple
    else:
        x, moved, pack = np.asarray(x), _moved_rows, np.array
    if gains is None:
        f0 = fh = f1 = None
    else:
        f0 = paper_forcing(gains, t)
        fh = paper_forcing(gains, t + 0.5 * h)
        f1 = paper_forcing(gains, t + h)
    half = 0.5 * h
    terms = step_terms(u, c, inv_mass)
    k1 = pack(held_derivative(x, terms, c, f0, external, ops))
    k2 = pack(held_derivative(moved(x, half, k1), terms, c, fh, external, ops))
    k3 = pack(held_derivative(moved(x, half, k2), terms, c, fh, external, ops))
    k4 = pack(held_derivative(moved(x, h, k3), terms, c, f1, external, ops))
    new = moved(x, h / 6.0, moved(moved(k1, 2.0, k2), 2.0, moved(k3, 0.5, k4)))
    return list(new) if ops is SCALAR else new


_HELD = [PHI, THETA, PSI, X, Y]


def ground_contact(new, old, ops=SCALAR):
    """
    Apply the ground plane z >= 0: an inelastic, no-slip, no-tip contact.

    Where the step ends below the ground the vehicle stays where it was in x, y
    and attitude, at z = 0 with every velocity zero; elsewhere it is untouched.
    """
    below = new[Z] < 0.0
    if not ops.any_of(below):
        return new
    if isinstance(new, np.ndarray):  # the batched state as one (12, worlds) array
        held = np.zeros_like(new)
        held[_HELD] = np.asarray(old)[_HELD]
        return np.where(below, held, new)
    held = [0.0] * len(new)
    for i in _HELD:
        held[i] = old[i]
    return [ops.where(below, h, n) for h, n in zip(held, new)]
