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
from quad_smc_nn.core.model import paper_forcing
from quad_smc_nn.core.params import VehicleParams
from spec_model import (AIRFRAMES, assert_close, ASYMMETRIC, code_derivative, expected, FRAMES,
                        GAINS, REL, spec_derivative, spec_fs, spec_mix, SPEEDS, state, T, TABLE1)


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
