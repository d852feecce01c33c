"""
SPEC 4's model written by hand from the raw Table 1 numbers: the physics tests' oracle.

Nothing here goes through the code's ``Coefficients`` or helpers, so the code under
test is only ever the left-hand side of a comparison. ``ASYMMETRIC`` is an airframe
with Ix, Iy, Iz (and the frictions, drags, mass and arm) all different, so that a
swapped or mis-signed term shows.
"""

import math

from quad_smc_nn.core.model import Coefficients, derivative
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.state import STATE_NAMES

REL = 1e-12

# Table 1 of the paper, plus SPEC 5's chosen Kd and thrust/weight (w_max = sqrt(2) hover).
TABLE1 = {
    'mass': 2.0, 'arm_length': 0.45, 'thrust_coefficient': 7.73e-6,
    'drag_coefficient': 1.275e-7, 'ixx': 0.0119, 'iyy': 0.0119, 'izz': 0.0223,
    'kfax': 5.567e-4, 'kfay': 5.567e-4, 'kfaz': 6.354e-4,
    'kftx': 5.567e-4, 'kfty': 5.567e-4, 'kftz': 6.354e-4,
    'rotor_inertia': 8.5e-4, 'gravity': 9.81, 'thrust_to_weight': 2.0,
}
# Everything that Table 1 has equal made different, so that a swap cannot cancel.
ASYMMETRIC = dict(TABLE1, mass=1.7, arm_length=0.31, ixx=0.0119, iyy=0.0157, izz=0.0223,
                  kfax=5.567e-4, kfay=4.1e-4, kfaz=6.354e-4,
                  kftx=5.567e-4, kfty=7.9e-4, kftz=3.2e-4, rotor_inertia=9.1e-4)
AIRFRAMES = {'table1': TABLE1, 'asymmetric': ASYMMETRIC}
FRAMES = sorted(AIRFRAMES)

NO_FORCING = (0.0, 0.0, 0.0, 0.0)
NO_WIND = (0.0, 0.0, 0.0)
NAMES = ('phi', 'p', 'theta', 'q', 'psi', 'r', 'x', 'vx', 'y', 'vy', 'z', 'vz')
# Rotor speeds (rad/s), all four different and below w_max (1126.6 rad/s for Table 1).
SPEEDS = (700.0, 820.0, 760.0, 690.0)
# Paper disturbance gains (A, B, C, D), all different, at a time where sin t = 0.644,
# cos t = 0.765, sin 2t = 0.985 and cos 2t = 0.170 are all distinct.
GAINS = (0.8, -0.6, 1.3, 0.45)
T = 0.7


def state(**values):
    """Return the 12-state with the named components set (the others zero)."""
    unknown = set(values) - set(NAMES)
    assert not unknown, unknown
    return [float(values.get(name, 0.0)) for name in NAMES]


def vehicle(frame):
    """Return the VehicleParams of a named airframe (its raw numbers are in AIRFRAMES)."""
    return VehicleParams(**AIRFRAMES[frame])


def code_derivative(frame, x, u=(0.0, 0.0, 0.0, 0.0, 0.0), forcing=NO_FORCING,
                    external=NO_WIND):
    """Return the code's derivative of x for an airframe (the side under test)."""
    a = AIRFRAMES[frame]
    return derivative(x, u, Coefficients.of(vehicle(frame)), 1.0 / a['mass'], forcing,
                      external)


def expected(x, p=0.0, q=0.0, r=0.0, vx=0.0, vy=0.0, vz=0.0):
    """Return x' of SPEC 4: kinematic rows x1' = x2, ... and the six given accelerations."""
    return [x[1], p, x[3], q, x[5], r, x[7], vx, x[9], vy, x[11], vz]


def assert_close(actual, wanted, rel=REL):
    """Assert two state-sized sequences agree component by component."""
    assert len(actual) == len(wanted)
    for name, a, e in zip(STATE_NAMES, actual, wanted):
        assert math.isclose(a, e, rel_tol=rel, abs_tol=0.0), (
            f'd{name}/dt: got {a!r}, SPEC 4 by hand gives {e!r}')


def spec_derivative(a, x, u1, u2, u3, u4, ob, fs=(0.0, 0.0, 0.0, 0.0), external=NO_WIND):
    """
    SPEC 4 written out from the raw parameters ``a`` (a dict like TABLE1).

    ``fs`` are the disturbance values (fs1, fs2, fs3, fs4) themselves.
    """
    m, ix, iy, iz, jr = a['mass'], a['ixx'], a['iyy'], a['izz'], a['rotor_inertia']
    phi, p, theta, q, psi, r, _, vx, _, vy, _, vz = x
    ux = math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    uy = math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    p_dot = ((iy - iz) / ix * q * r - a['kfax'] / ix * p ** 2 - jr / ix * ob * q
             + a['arm_length'] / ix * u2 + fs[1])
    q_dot = ((iz - ix) / iy * p * r - a['kfay'] / iy * q ** 2 + jr / iy * ob * p
             + a['arm_length'] / iy * u3 + fs[2])
    r_dot = (ix - iy) / iz * p * q - a['kfaz'] / iz * r ** 2 + u4 / iz + fs[3]
    vx_dot = -a['kftx'] / m * vx + u1 / m * ux + external[0]
    vy_dot = -a['kfty'] / m * vy + u1 / m * uy + external[1]
    vz_dot = (-a['kftz'] / m * vz + math.cos(phi) * math.cos(theta) / m * u1 - a['gravity']
              + fs[0] + external[2])
    return expected(x, p_dot, q_dot, r_dot, vx_dot, vy_dot, vz_dot)


def spec_mix(a, w1, w2, w3, w4):
    """Eq. 7 from the raw parameters: (U1, U2, U3, U4, Omega_bar)."""
    kp, kd = a['thrust_coefficient'], a['drag_coefficient']
    return (kp * (w1 ** 2 + w2 ** 2 + w3 ** 2 + w4 ** 2), kp * (w3 ** 2 - w1 ** 2),
            kp * (w4 ** 2 - w2 ** 2), kd * (w1 ** 2 - w2 ** 2 + w3 ** 2 - w4 ** 2),
            w1 - w2 + w3 - w4)


def spec_fs(gains, x, t):
    """Eqs. 33-34 with the literal state indices: x1 = phi, x3 = theta, x5 = psi."""
    a, b, c, d = gains
    x1, x3, x5 = x[0], x[2], x[4]
    return (a * x1 * math.sin(t), b * x1 * math.cos(t), c * x5 * math.cos(2.0 * t),
            d * x3 * math.sin(2.0 * t))


def spec_rk4(a, x, t, h, u, gains, external=NO_WIND):
    """Classical RK4 of spec_derivative, input held, fs evaluated at t, t + h/2, t + h."""
    def f(y, tau):
        return spec_derivative(a, y, *u, fs=spec_fs(gains, y, tau), external=external)

    def moved(y, k, step):
        return [yi + step * ki for yi, ki in zip(y, k)]

    k1 = f(x, t)
    k2 = f(moved(x, k1, h / 2.0), t + h / 2.0)
    k3 = f(moved(x, k2, h / 2.0), t + h / 2.0)
    k4 = f(moved(x, k3, h), t + h)
    return [xi + h / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            for xi, c1, c2, c3, c4 in zip(x, k1, k2, k3, k4)]
