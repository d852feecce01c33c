"""
The mixer, its inverse, the integrator and the plant pinned to SPEC 4 by hand.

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
from quad_smc_nn.core.model import Coefficients, mix, rk4_step, unmix
from quad_smc_nn.core.params import DisturbanceParams, SimParams
from quad_smc_nn.core.plant import Quadrotor
from spec_model import (AIRFRAMES, assert_close, FRAMES, GAINS, REL, spec_fs, spec_mix, spec_rk4,
                        SPEEDS, state, T, vehicle)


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
