"""
ismc_adaptive (beyond the paper): its laws, anti-windup, convergence, mixer, batch = alone.

The contract every controller passes (rotor speeds within limits, hover at hover
speed, batch equals alone, telemetry layout) runs over the whole registry in
test_controllers.py and test_mutation_controllers.py; here are the laws of
docs/model.md#beyond-the-paper-ismc_adaptive, written out independently.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quad_smc_nn.core.controllers import (ControllerParams, IntegralSlidingModeController,
                                          make_controller)
from quad_smc_nn.core.ismc import IsmcParams
from quad_smc_nn.core.model import Coefficients, mix, unmix, unmix_attitude_priority
from quad_smc_nn.core.offline import fly, fly_batch
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import Reference

VEHICLE = VehicleParams()
PERIOD = 1.0 / 250.0
G = 9.81
ISMC = ControllerParams(kind='ismc_adaptive')  # the common group; each test its own IsmcParams
HOVER = Reference((0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)


def level_state(z=1.0, vz=0.0, x=0.0, vx=0.0):
    s = [0.0] * 12
    s[6], s[7], s[10], s[11] = x, vx, z, vz
    return s


def sat(v):
    return max(-1.0, min(1.0, v))


def test_altitude_law_with_boundary_layer_term_by_term():
    p = IsmcParams(thrust_filter=0.0)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    e, e_dot, vz = 0.3, -0.05, 0.05
    ref = Reference((0.0, 0.0, 1.0 + e), (0.0, 0.0, 0.0), (0.0, 0.0, 0.4), 0.0, 0.0, 0.0)
    c.compute(level_state(z=1.0, vz=vz), ref)
    s = e_dot + p.lambda_z * e
    accel = (0.4 + VEHICLE.kftz / VEHICLE.mass * vz + p.lambda_z * e_dot
             + p.k_z * s + p.eps_z * sat(s / p.boundary_z))
    assert c.surfaces[0] == pytest.approx(s)
    assert c.demand[0] == pytest.approx(VEHICLE.mass * (accel + G), rel=1e-12)


def test_error_beyond_its_limit_enters_the_surface_at_the_limit():
    """The take-off governor: 3 m below the reference, the surface sees ismc.error_limit_z."""
    p = IsmcParams(thrust_filter=0.0, error_limit_z=0.5)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    ref = Reference((0.0, 0.0, 4.0), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    c.compute(level_state(z=1.0, vz=0.2), ref)
    s = -0.2 + p.lambda_z * 0.5
    accel = VEHICLE.kftz / VEHICLE.mass * 0.2 + p.k_z * s + p.eps_z * sat(
        s / p.boundary_z)  # d/dt of the limited error is 0 beyond the limit
    assert c.demand[0] == pytest.approx(VEHICLE.mass * (accel + G), rel=1e-12)
    assert c.estimate == (0.0, 0.0, 0.0)  # no integration while beyond the limit
    assert c.demand[0] < c.thrust_max  # unsaturated, unlike the paper's take-off


def test_disturbance_estimate_and_gain_laws_one_step():
    p = IsmcParams(thrust_filter=0.0, gamma_eps=2.0)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    ref = Reference((0.0, 0.0, 1.2), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    c.compute(level_state(z=1.0, vz=-0.1), ref)
    s = 0.1 + p.lambda_z * 0.2
    assert c.saturated == 0.0
    assert c.estimate[0] == pytest.approx(PERIOD * p.gamma_z * s)
    excess = max(abs(s) / p.boundary_z - 1.0, 0.0)
    assert excess > 0.0
    assert c.gains()[0] == pytest.approx(p.eps_z * (1.0 + PERIOD * 2.0 * excess))


def test_gain_leaks_back_to_eps0_inside_the_layer():
    p = IsmcParams(leakage_eps=1.0)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    c.eps = (3.0 * p.eps_z,) + c.eps[1:]
    for _ in range(250):
        c.compute(level_state(), HOVER)
    # one second of eps' = -(eps - eps0): the excess decays by about e^-1
    assert c.gains()[0] == pytest.approx(p.eps_z * (1.0 + 2.0 * math.exp(-1.0)), rel=1e-2)


@settings(max_examples=200, deadline=None)
@given(z=st.floats(0.0, 5.0), vz=st.floats(-20.0, 20.0), x=st.floats(-3.0, 3.0),
       vx=st.floats(-10.0, 10.0), zd=st.floats(0.0, 5.0), azd=st.floats(-30.0, 30.0))
def test_no_adaptation_while_saturated(z, vz, x, vx, zd, azd):
    """Anti-windup: a saturated sample leaves d and every eps as they were."""
    p = IsmcParams(gamma_eps=5.0, error_limit_z=10.0, error_limit_xy=10.0)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    c.estimate = (0.3, -0.2, 0.1)
    before = (c.estimate, c.eps)
    ref = Reference((0.0, 0.0, zd), (0.0,) * 3, (0.0, 0.0, azd), 0.0, 0.0, 0.0)
    speeds = c.compute(level_state(z, vz, x, vx), ref)
    clipped = unmix(*c.demand, Coefficients.of(VEHICLE))
    rotor_clipped = any(math.isclose(w, 0.0, abs_tol=1e-9)
                        or math.isclose(w, VEHICLE.rotor_speed_max, rel_tol=1e-12)
                        for w in clipped)
    if c.saturated:
        assert (c.estimate, c.eps) == before
        assert rotor_clipped or not (c.thrust_min <= c.demand[0] <= c.thrust_max)
    else:
        assert not rotor_clipped
    assert all(0.0 <= w <= VEHICLE.rotor_speed_max for w in speeds)


def test_saturated_take_off_demand_is_frozen_and_the_telemetry_says_so():
    p = IsmcParams(error_limit_z=100.0, thrust_filter=0.0)
    c = IntegralSlidingModeController(VEHICLE, ISMC, p, PERIOD)
    c.compute(level_state(z=0.0), HOVER._replace(position=(0.0, 0.0, 3.0)))
    assert c.saturated == 1.0
    names = dict(zip(('d_z', 'd_x', 'd_y', 'eps_x', 'eps_y', 'saturated'),
                     c.telemetry()['adaptive']))
    assert names['saturated'] == 1.0 and names['d_z'] == 0.0


@pytest.mark.parametrize('trajectory', ['circle', 'spiral', 'lemniscate'])
@pytest.mark.parametrize('disturbance', [{}, {'wind_x': 3.0, 'wind_y': -2.0},
                                         {'mass_mismatch': 0.3, 'payload_mass': 0.5}])
def test_converges_on_each_trajectory(trajectory, disturbance):
    """From the ground, the 3D error after 10 s stays below 1 cm: nominal, wind, mass."""
    scenario = Scenario().with_(sim={'duration': 16.0}, trajectory={'kind': trajectory},
                                controller={'kind': 'ismc_adaptive'}, disturbance=disturbance)
    log = fly(scenario, keys=('t', 'position', 'position_ref', 'adaptive'))
    late = log['t'] >= 10.0
    error = np.linalg.norm(log['position'] - log['position_ref'], axis=1)
    assert error[late].max() < 0.01
    if 'wind_x' in disturbance:  # the estimate carries the wind: -F/m = (-1.5, 1) m/s^2
        assert log['adaptive'][-1, 1] == pytest.approx(-1.5, abs=0.1)
        assert log['adaptive'][-1, 2] == pytest.approx(1.0, abs=0.1)


def test_batch_flight_equals_the_flights_alone():
    base = Scenario().with_(sim={'duration': 3.0}, controller={'kind': 'ismc_adaptive'})
    scenarios = [base.with_(trajectory={'kind': k}, disturbance=d) for k, d in (
        ('circle', {'wind_x': 2.0}), ('lemniscate', {'payload_mass': 0.5, 'payload_time': 1.0}),
        ('spiral', {'gust_std': 1.0, 'seed': 3, 'noise_position': 0.01}))]
    keys = ('t', 'state', 'gains', 'adaptive', 'demand')
    for alone, batched in zip((fly(s, keys=keys) for s in scenarios),
                              fly_batch(scenarios, keys=keys)):
        for key in keys:
            assert np.allclose(alone[key], batched[key], rtol=1e-9, atol=1e-9), key


C = Coefficients.of(VEHICLE)
TOP = VEHICLE.rotor_speed_max ** 2


@settings(max_examples=300, deadline=None)
@given(u1=st.floats(0.0, 60.0), u2=st.floats(-3.0, 3.0), u3=st.floats(-3.0, 3.0),
       u4=st.floats(-0.05, 0.05))
def test_attitude_priority_mixer(u1, u2, u3, u4):
    speeds, saturated = unmix_attitude_priority(u1, u2, u3, u4, C)
    assert all(0.0 <= w <= VEHICLE.rotor_speed_max * (1 + 1e-12) for w in speeds)
    applied = mix(*speeds, C)
    plain = unmix(u1, u2, u3, u4, C)
    if not saturated:  # nothing to give up: the paper's mixer, exactly
        assert speeds == pytest.approx(plain, rel=1e-9, abs=1e-6)
    r, p, y = u2 / (2 * C.kp), u3 / (2 * C.kp), u4 / (4 * C.kd)
    parts = (-r + y, -p - y, r + y, p - y)
    if max(parts) - min(parts) <= TOP:
        # the moments fit in the rotor range: they are kept, the collective gives way
        assert applied[1:4] == pytest.approx((u2, u3, u4), rel=1e-6, abs=1e-9)
    else:  # they do not: scaled down together, the roll/pitch/yaw ratios kept
        scale = TOP / (max(parts) - min(parts))
        assert applied[1:4] == pytest.approx((scale * u2, scale * u3, scale * u4), rel=1e-6,
                                             abs=1e-9)


def test_mixer_is_selected_per_batch():
    with pytest.raises(ValueError, match='^a batch needs one controller.mixer$'):
        make_controller([VEHICLE] * 2, [ISMC, ISMC.updated(mixer='attitude_priority')],
                        [IsmcParams()] * 2, PERIOD)
