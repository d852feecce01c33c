"""
The physics pinned to SPEC 4, one term at a time, against values derived by hand.

Every expected value below is written from SPEC 4's equations with the raw
Table 1 numbers (and SPEC 5's chosen Kd and w_max), never through the code's
``Coefficients`` or helpers: the code under test is only ever the left-hand
side. ``ASYMMETRIC`` is an airframe with Ix, Iy, Iz (and the frictions, drags,
mass and arm) all different, so that a swapped or mis-signed term shows.

Tolerance: relative 1e-12 wherever the code and the hand formula do the same
arithmetic up to the order of the operations; exact zeros where a term is
absent. Looser tolerances are stated where they are used.
"""

import math

import pytest

from quad_sim_node.model import (Coefficients, derivative, mix, paper_forcing, rk4_step,
                                 STATE_NAMES, unmix)
from quad_sim_node.plant import Quadrotor
from quad_smc_nn.params import DisturbanceParams, SimParams, VehicleParams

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


# --- Parameters -----------------------------------------------------------------------------

def test_default_airframe_is_table1():
    v = VehicleParams()
    for name, value in TABLE1.items():
        assert getattr(v, name) == value, name


def test_rotor_limit_is_sqrt2_times_hover():
    a = TABLE1
    hover = math.sqrt(a['mass'] * a['gravity'] / (4.0 * a['thrust_coefficient']))
    assert hover == pytest.approx(796.6, abs=0.05)  # SPEC 5
    assert math.isclose(VehicleParams().rotor_speed_max, math.sqrt(2.0) * hover, rel_tol=REL)


# --- Angular accelerations: each coefficient alone -----------------------------------------

@pytest.mark.parametrize('frame', FRAMES)
def test_a1_inertia_coupling_in_roll(frame):
    a = AIRFRAMES[frame]
    q, r = 0.8, -1.3
    x = state(q=q, r=r)
    # Only q and r non-zero: phi'' = a1 q r = (Iy - Iz)/Ix q r; theta'' = a5 q^2; psi'' = a8 r^2.
    want = expected(x, p=(a['iyy'] - a['izz']) / a['ixx'] * q * r,
                    q=-a['kfay'] / a['iyy'] * q * q, r=-a['kfaz'] / a['izz'] * r * r,
                    vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_a2_roll_friction(frame):
    a = AIRFRAMES[frame]
    p = -1.7
    x = state(p=p)
    # phi'' = a2 p^2 = -Kfax/Ix p^2 (negative whatever the sign of p).
    want = expected(x, p=-a['kfax'] / a['ixx'] * p * p, vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_a3_gyroscopic_term_in_roll(frame):
    a = AIRFRAMES[frame]
    q, ob = 0.6, 137.0
    x = state(q=q)
    # phi'' = a3 Ob q with a3 = -Jr/Ix (the sign matters); theta'' = a5 q^2.
    want = expected(x, p=-a['rotor_inertia'] / a['ixx'] * ob * q,
                    q=-a['kfay'] / a['iyy'] * q * q, vz=-a['gravity'])
    assert_close(code_derivative(frame, x, (0.0, 0.0, 0.0, 0.0, ob)), want)
    assert want[1] < 0.0  # Ob > 0 and q > 0 decelerate the roll


@pytest.mark.parametrize('frame', FRAMES)
def test_a4_inertia_coupling_in_pitch(frame):
    a = AIRFRAMES[frame]
    p, r = 0.9, 1.4
    x = state(p=p, r=r)
    # theta'' = a4 p r = (Iz - Ix)/Iy p r; phi'' = a2 p^2; psi'' = a8 r^2.
    want = expected(x, p=-a['kfax'] / a['ixx'] * p * p,
                    q=(a['izz'] - a['ixx']) / a['iyy'] * p * r,
                    r=-a['kfaz'] / a['izz'] * r * r, vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_a5_pitch_friction(frame):
    a = AIRFRAMES[frame]
    q = 2.1
    x = state(q=q)
    want = expected(x, q=-a['kfay'] / a['iyy'] * q * q, vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_a6_gyroscopic_term_in_pitch(frame):
    a = AIRFRAMES[frame]
    p, ob = -0.7, 137.0
    x = state(p=p)
    # theta'' = a6 Ob p with a6 = +Jr/Iy; phi'' = a2 p^2.
    want = expected(x, p=-a['kfax'] / a['ixx'] * p * p,
                    q=a['rotor_inertia'] / a['iyy'] * ob * p, vz=-a['gravity'])
    assert_close(code_derivative(frame, x, (0.0, 0.0, 0.0, 0.0, ob)), want)
    assert want[3] < 0.0


@pytest.mark.parametrize('frame', FRAMES)
def test_a7_inertia_coupling_in_yaw(frame):
    a = AIRFRAMES[frame]
    p, q = 1.1, -0.8
    x = state(p=p, q=q)
    # psi'' = a7 p q = (Ix - Iy)/Iz p q (zero for Table 1, where Ix = Iy).
    want = expected(x, p=-a['kfax'] / a['ixx'] * p * p, q=-a['kfay'] / a['iyy'] * q * q,
                    r=(a['ixx'] - a['iyy']) / a['izz'] * p * q, vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)
    if frame == 'asymmetric':
        assert want[5] != 0.0


@pytest.mark.parametrize('frame', FRAMES)
def test_a8_yaw_friction(frame):
    a = AIRFRAMES[frame]
    r = -2.4
    x = state(r=r)
    want = expected(x, r=-a['kfaz'] / a['izz'] * r * r, vz=-a['gravity'])
    assert_close(code_derivative(frame, x), want)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('channel', ('u2', 'u3', 'u4'))
def test_b_input_gains(frame, channel):
    a = AIRFRAMES[frame]
    value = {'u2': 0.21, 'u3': -0.17, 'u4': 0.013}[channel]
    u = {'u2': (0.0, value, 0.0, 0.0, 0.0), 'u3': (0.0, 0.0, value, 0.0, 0.0),
         'u4': (0.0, 0.0, 0.0, value, 0.0)}[channel]
    x = state()
    # b1 = d/Ix, b2 = d/Iy, b3 = 1/Iz (Kd is inside U4).
    accelerations = {'u2': {'p': a['arm_length'] / a['ixx'] * value},
                     'u3': {'q': a['arm_length'] / a['iyy'] * value},
                     'u4': {'r': value / a['izz']}}[channel]
    want = expected(x, vz=-a['gravity'], **accelerations)
    assert_close(code_derivative(frame, x, u), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_gyroscopic_omega_bar_is_the_only_change(frame):
    """The same state with and without Ob differs by exactly a3 Ob q and a6 Ob p."""
    a = AIRFRAMES[frame]
    p, q, r, ob = 0.4, -0.9, 0.3, -85.0
    x = state(phi=0.1, p=p, theta=-0.2, q=q, psi=0.5, r=r)
    with_ob = code_derivative(frame, x, (0.0, 0.0, 0.0, 0.0, ob))
    without = code_derivative(frame, x, (0.0, 0.0, 0.0, 0.0, 0.0))
    # A difference of two O(1e-1) values: relative 1e-9 of a term of O(1).
    assert math.isclose(with_ob[1] - without[1], -a['rotor_inertia'] / a['ixx'] * ob * q,
                        rel_tol=1e-9)
    assert math.isclose(with_ob[3] - without[3], a['rotor_inertia'] / a['iyy'] * ob * p,
                        rel_tol=1e-9)
    assert [d for i, d in enumerate(with_ob) if i not in (1, 3)] == [
        d for i, d in enumerate(without) if i not in (1, 3)]


# --- Translational dynamics ----------------------------------------------------------------

@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('axis', ('vx', 'vy', 'vz'))
def test_translational_drag_on_each_axis(frame, axis):
    a = AIRFRAMES[frame]
    v = {'vx': 1.9, 'vy': -2.3, 'vz': 1.6}[axis]
    x = state(**{axis: v})
    drag = {'vx': -a['kftx'] / a['mass'] * v, 'vy': -a['kfty'] / a['mass'] * v,
            'vz': -a['kftz'] / a['mass'] * v}[axis]
    accelerations = {'vz': -a['gravity']}
    accelerations[axis] = accelerations.get(axis, 0.0) + drag
    assert_close(code_derivative(frame, x), expected(x, **accelerations))


@pytest.mark.parametrize('frame', FRAMES)
def test_thrust_direction_uses_the_actual_angles(frame):
    a = AIRFRAMES[frame]
    m, u1 = a['mass'], 25.0
    phi, theta, psi = 0.3, -0.2, 1.1
    x = state(phi=phi, theta=theta, psi=psi)
    ux = math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    uy = math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    want = expected(x, vx=u1 / m * ux, vy=u1 / m * uy,
                    vz=math.cos(phi) * math.cos(theta) / m * u1 - a['gravity'])
    assert_close(code_derivative(frame, x, (u1, 0.0, 0.0, 0.0, 0.0)), want)


@pytest.mark.parametrize('frame', FRAMES)
def test_external_acceleration_is_added_in_the_world_frame(frame):
    a = AIRFRAMES[frame]
    x = state(phi=0.2, theta=0.1, psi=-0.4)
    ext = (0.31, -0.22, 0.13)
    want = expected(x, vx=ext[0], vy=ext[1], vz=-a['gravity'] + ext[2])
    assert_close(code_derivative(frame, x, external=ext), want)


# --- The paper's disturbances fs1..fs4 -----------------------------------------------------

@pytest.mark.parametrize('t', (T, 2.3))
def test_paper_forcing_multipliers(t):
    a, b, c, d = GAINS
    want = (a * math.sin(t), b * math.cos(t), c * math.cos(2.0 * t), d * math.sin(2.0 * t))
    assert len({abs(math.sin(t)), abs(math.cos(t)), abs(math.sin(2 * t)),
                abs(math.cos(2 * t))}) == 4
    got = paper_forcing(GAINS, t)
    for name, g, w in zip(('A sin t', 'B cos t', 'C cos 2t', 'D sin 2t'), got, want):
        # cos 2t is computed as cos^2 t - sin^2 t: same value, relative 1e-12 here.
        assert math.isclose(g, w, rel_tol=REL), f'{name}: got {g!r}, want {w!r}'


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('which', ('fs1', 'fs2', 'fs3', 'fs4'))
def test_each_paper_disturbance_in_the_derivative(frame, which):
    a = AIRFRAMES[frame]
    t = T
    # Only the gain of one disturbance, and only the state component it multiplies.
    gain = dict(zip(('fs1', 'fs2', 'fs3', 'fs4'), GAINS))[which]
    gains = tuple(gain if k == which else 0.0 for k in ('fs1', 'fs2', 'fs3', 'fs4'))
    if which in ('fs1', 'fs2'):
        x1 = 0.25
        x = state(phi=x1)
    elif which == 'fs3':
        x5 = 0.9
        x = state(psi=x5)
    else:
        x3 = -0.15
        x = state(theta=x3)
    got = code_derivative(frame, x, forcing=paper_forcing(gains, t))
    # Gravity and the thrust-free translational rows stay as they are (U1 = 0).
    if which == 'fs1':
        want = expected(x, vz=-a['gravity'] + gain * x1 * math.sin(t))
    elif which == 'fs2':
        want = expected(x, p=gain * x1 * math.cos(t), vz=-a['gravity'])
    elif which == 'fs3':
        want = expected(x, q=gain * x5 * math.cos(2.0 * t), vz=-a['gravity'])
    else:
        want = expected(x, r=gain * x3 * math.sin(2.0 * t), vz=-a['gravity'])
    assert_close(got, want)


def test_the_derivative_at_a_general_state_matches_spec4():
    """All terms at once: rates, attitude, velocities, four different rotors, fs1..fs4, wind."""
    a = ASYMMETRIC
    x = state(phi=0.21, p=-0.63, theta=-0.17, q=0.44, psi=1.05, r=-0.38, x=1.2, vx=0.7,
              y=-0.4, vy=-1.1, z=2.5, vz=0.35)
    u = spec_mix(a, *SPEEDS)
    ext = (0.05, -0.03, 0.02)
    fs = spec_fs(GAINS, x, T)
    want = spec_derivative(a, x, *u, fs=fs, external=ext)
    forcing = (GAINS[0] * math.sin(T), GAINS[1] * math.cos(T), GAINS[2] * math.cos(2 * T),
               GAINS[3] * math.sin(2 * T))
    got = code_derivative('asymmetric', x, u, forcing, ext)
    assert_close(got, want)


# --- Mixer and its inverse -----------------------------------------------------------------

@pytest.mark.parametrize('frame', FRAMES)
def test_mixer_is_eq7(frame):
    a = AIRFRAMES[frame]
    kp, kd = a['thrust_coefficient'], a['drag_coefficient']
    w1, w2, w3, w4 = SPEEDS
    got = mix(w1, w2, w3, w4, Coefficients.of(vehicle(frame)))
    want = (kp * (w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4), kp * (w3 * w3 - w1 * w1),
            kp * (w4 * w4 - w2 * w2), kd * (w1 * w1 - w2 * w2 + w3 * w3 - w4 * w4),
            w1 - w2 + w3 - w4)
    assert want[4] == -50.0
    for name, g, w in zip(('U1', 'U2', 'U3', 'U4', 'Omega_bar'), got, want):
        assert math.isclose(g, w, rel_tol=REL), f'{name}: got {g!r}, want {w!r}'


@pytest.mark.parametrize('frame', FRAMES)
def test_inverse_mixer_within_limits(frame):
    a = AIRFRAMES[frame]
    kp, kd = a['thrust_coefficient'], a['drag_coefficient']
    u1, u2, u3, u4 = 0.8 * a['mass'] * a['gravity'], 0.12, -0.08, 0.004
    want = (math.sqrt(u1 / (4 * kp) - u2 / (2 * kp) + u4 / (4 * kd)),
            math.sqrt(u1 / (4 * kp) - u3 / (2 * kp) - u4 / (4 * kd)),
            math.sqrt(u1 / (4 * kp) + u2 / (2 * kp) + u4 / (4 * kd)),
            math.sqrt(u1 / (4 * kp) + u3 / (2 * kp) - u4 / (4 * kd)))
    top = math.sqrt(a['thrust_to_weight'] * a['mass'] * a['gravity'] / (4 * kp))
    assert all(0.0 < w < top for w in want)
    got = unmix(u1, u2, u3, u4, Coefficients.of(vehicle(frame)))
    for i, (g, w) in enumerate(zip(got, want), 1):
        assert math.isclose(g, w, rel_tol=REL), f'w{i}: got {g!r}, want {w!r}'
    # And eq. 7 of those speeds gives the U back (a round trip through squares and roots).
    for i, (g, w) in enumerate(zip(spec_mix(a, *got)[:4], (u1, u2, u3, u4)), 1):
        assert math.isclose(g, w, rel_tol=1e-9), f'U{i}: got {g!r}, want {w!r}'


@pytest.mark.parametrize('frame', FRAMES)
def test_inverse_mixer_clips_each_rotor(frame):
    a = AIRFRAMES[frame]
    kp = a['thrust_coefficient']
    top2 = a['thrust_to_weight'] * a['mass'] * a['gravity'] / (4 * kp)  # w_max^2
    collective = 0.63 * top2
    # Rotor 1 asks for a negative square, rotor 3 for more than w_max^2, 2 and 4 are free.
    u1, u2, u3, u4 = 4 * kp * collective, 2 * kp * 0.8 * top2, 2 * kp * 0.1 * top2, 0.0
    assert collective - 0.8 * top2 < 0.0 < top2 < collective + 0.8 * top2
    got = unmix(u1, u2, u3, u4, Coefficients.of(vehicle(frame)))
    want = (0.0, math.sqrt(collective - 0.1 * top2), math.sqrt(top2),
            math.sqrt(collective + 0.1 * top2))
    for i, (g, w) in enumerate(zip(got, want), 1):
        assert math.isclose(g, w, rel_tol=REL), f'w{i}: got {g!r}, want {w!r}'
    # The applied U are those of the clipped speeds (eq. 7), not the demanded ones.
    w1, w2, w3, w4 = want
    applied = (kp * (w1 ** 2 + w2 ** 2 + w3 ** 2 + w4 ** 2), kp * (w3 ** 2 - w1 ** 2),
               kp * (w4 ** 2 - w2 ** 2))
    got_applied = mix(*got, Coefficients.of(vehicle(frame)))
    for i, (g, w) in enumerate(zip(got_applied, applied), 1):
        assert math.isclose(g, w, rel_tol=REL), f'U{i}: got {g!r}, want {w!r}'
    assert not math.isclose(got_applied[0], u1, rel_tol=1e-3)


# --- Integrator ----------------------------------------------------------------------------

@pytest.mark.parametrize('frame', FRAMES)
def test_rk4_step_of_the_spec_model(frame):
    a = AIRFRAMES[frame]
    x = state(phi=0.21, p=-0.63, theta=-0.17, q=0.44, psi=1.05, r=-0.38, x=1.2, vx=0.7,
              y=-0.4, vy=-1.1, z=2.5, vz=0.35)
    u = spec_mix(a, *SPEEDS)
    h, ext = 0.05, (0.05, -0.03, 0.02)
    want = spec_rk4(a, x, T, h, u, GAINS, ext)
    got = rk4_step(x, T, h, u, Coefficients.of(vehicle(frame)), 1.0 / a['mass'], GAINS, ext)
    assert_close(got, want)
    # The increment itself (x is subtracted: up to ~3 digits lost, so relative 1e-9).
    assert_close([(g - xi) / h for g, xi in zip(got, x)],
                 [(w - xi) / h for w, xi in zip(want, x)], rel=1e-9)


# --- The plant -----------------------------------------------------------------------------

def _plant(frame, **disturbance):
    gains = dict(zip(('gain_a', 'gain_b', 'gain_c', 'gain_d'), GAINS))
    return Quadrotor(vehicle(frame), SimParams(physics_rate=1000.0, ground=False),
                     DisturbanceParams(**{**gains, **disturbance}))


@pytest.mark.parametrize('frame', FRAMES)
def test_plant_disturbance_is_fs_of_its_state_and_time(frame):
    wind = {'wind_x': 0.3, 'wind_y': -0.2, 'wind_z': 0.1}
    plant = _plant(frame, **wind)
    plant.state = state(phi=0.25, p=0.1, theta=-0.15, q=-0.2, psi=0.9, r=0.05, z=3.0)
    plant.steps = 700  # t = 0.7 s at 1 kHz
    assert plant.time == pytest.approx(T, rel=REL)
    got = plant.disturbance()
    want = spec_fs(GAINS, plant.state, plant.time) + (0.3, -0.2, 0.1)
    for i, (g, w) in enumerate(zip(got, want)):
        assert math.isclose(g, w, rel_tol=REL), f'component {i}: got {g!r}, want {w!r}'
    # Again after flying a few steps: the values follow the new state and time.
    plant.command(SPEEDS)
    plant.step(13)
    x, t = plant.state, plant.time
    assert t == pytest.approx(0.713, rel=REL)
    want = spec_fs(GAINS, x, t) + (0.3, -0.2, 0.1)
    for i, (g, w) in enumerate(zip(plant.disturbance(), want)):
        assert math.isclose(g, w, rel_tol=REL), f'component {i}: got {g!r}, want {w!r}'


@pytest.mark.parametrize('frame', FRAMES)
def test_plant_step_is_rk4_of_the_spec_model(frame):
    a = AIRFRAMES[frame]
    wind = (0.3, -0.2, 0.1)
    plant = _plant(frame, wind_x=wind[0], wind_y=wind[1], wind_z=wind[2])
    x = state(phi=0.21, p=-0.63, theta=-0.17, q=0.44, psi=1.05, r=-0.38, x=1.2, vx=0.7,
              y=-0.4, vy=-1.1, z=2.5, vz=0.35)
    plant.state, plant.steps = list(x), 700
    plant.command(SPEEDS)
    u = spec_mix(a, *SPEEDS)
    for g, w in zip(plant.inputs, u):
        assert math.isclose(g, w, rel_tol=REL)
    plant.step(1)
    ext = tuple(f / a['mass'] for f in wind)
    assert_close(plant.state, spec_rk4(a, x, T, 0.001, u, GAINS, ext))
