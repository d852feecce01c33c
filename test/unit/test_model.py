"""The plant: equilibrium, free fall, ground, mixer, integrator order, disturbances."""

import math

import numpy as np
import pytest
from quad_smc_nn.core.model import Coefficients, derivative, mix, rk4_step, unmix
from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor

VEHICLE = VehicleParams()
COEFF = Coefficients.of(VEHICLE)
NO_FORCING = (0.0, 0.0, 0.0, 0.0)
NO_WIND = (0.0, 0.0, 0.0)


def plant(z=0.0, **disturbance):
    sim = SimParams(initial_z=z)
    return Quadrotor(VEHICLE, sim, DisturbanceParams(**disturbance))


def test_hover_speed_carries_the_weight():
    w = VEHICLE.hover_speed
    assert w == pytest.approx(796.6, abs=0.05)  # SPEC 5
    assert 4 * VEHICLE.thrust_coefficient * w * w == pytest.approx(VEHICLE.mass * 9.81)


def test_hover_is_an_equilibrium():
    w = VEHICLE.hover_speed
    x = [0.0] * 12
    x[6], x[8], x[10], x[4] = 1.0, -2.0, 5.0, 0.7
    dx = derivative(x, mix(w, w, w, w, COEFF), COEFF, 1.0 / VEHICLE.mass, NO_FORCING, NO_WIND)
    assert np.abs(dx).max() < 1e-12


def test_hover_stays_put_over_time():
    p = plant(z=2.0)
    w = VEHICLE.hover_speed
    p.command((w, w, w, w))
    p.step(5000)
    assert abs(p.state[10] - 2.0) < 1e-9
    assert max(abs(v) for v in p.state[:10]) < 1e-9


def test_free_fall_follows_the_closed_form_with_linear_drag():
    p = plant(z=50.0)
    p.step(2000)  # 2 s with the rotors stopped
    k = VEHICLE.kftz / VEHICLE.mass
    t, g = 2.0, VEHICLE.gravity
    v = -g / k * (1.0 - math.exp(-k * t))
    z = 50.0 - g / k * t + g / k ** 2 * (1.0 - math.exp(-k * t))
    assert p.state[11] == pytest.approx(v, rel=1e-9)
    assert p.state[10] == pytest.approx(z, rel=1e-9)


def test_ground_stops_a_fall_and_holds_the_vehicle():
    p = plant(z=1.0)
    p.step(3000)
    assert p.state[10] == 0.0
    assert all(v == 0.0 for v in p.state[1::2])


@pytest.mark.parametrize('fraction, lifts', [(0.99, False), (1.01, True)])
def test_resting_vehicle_lifts_off_only_above_its_weight(fraction, lifts):
    p = plant()
    w = VEHICLE.hover_speed * math.sqrt(fraction)
    p.command((w,) * 4)
    p.step(500)
    assert (p.state[10] > 0.0) is lifts
    assert p.state[10] >= 0.0


def test_without_ground_the_vehicle_falls_through_zero():
    p = Quadrotor(VEHICLE, SimParams(ground=False), DisturbanceParams())
    p.step(100)
    assert p.state[10] < 0.0


@pytest.mark.parametrize('seed', range(20))
def test_mixer_round_trip(seed):
    rng = np.random.default_rng(seed)
    speeds = rng.uniform(200.0, 0.99 * VEHICLE.rotor_speed_max, 4)
    u = mix(*speeds, COEFF)
    back = unmix(*u[:4], COEFF)
    assert np.allclose(back, speeds, rtol=1e-9)


def test_mixer_signs_follow_eq_7():
    w = 500.0
    u1, u2, u3, u4, ob = mix(w, w, w + 10.0, w, COEFF)
    assert u2 > 0 and u3 == 0 and u4 > 0 and ob == pytest.approx(10.0)
    u1, u2, u3, u4, ob = mix(w, w, w, w + 10.0, COEFF)
    assert u2 == 0 and u3 > 0 and u4 < 0 and ob == pytest.approx(-10.0)


def test_mixer_saturates_each_rotor_and_the_plant_applies_the_clipped_speeds():
    top = VEHICLE.rotor_speed_max
    speeds = unmix(1e4, 0.0, 0.0, 0.0, COEFF)
    assert speeds == pytest.approx((top,) * 4)
    assert unmix(-5.0, 0.0, 0.0, 0.0, COEFF) == (0.0,) * 4
    p = plant()
    p.command((2 * top, -3.0, top, 0.5 * top))
    assert p.rotor_speeds == (top, 0.0, top, 0.5 * top)
    assert p.inputs[0] == pytest.approx(VEHICLE.thrust_coefficient * top * top * 2.25)


def _turning_flight(h, seconds=1.0):
    x = [0.2, 0.5, -0.1, 0.3, 0.4, -0.2, 0.0, 1.0, 0.0, -0.5, 3.0, 0.2]
    w = VEHICLE.hover_speed
    u = mix(w * 1.01, w * 0.99, w * 1.02, w * 0.98, COEFF)
    t = 0.0
    for _ in range(int(round(seconds / h))):
        x = rk4_step(x, t, h, u, COEFF, 1.0 / VEHICLE.mass, (0.8,) * 4, NO_WIND)
        t += h
    return np.array(x)


def test_rk4_converges_at_fourth_order():
    reference = _turning_flight(1e-4)
    coarse = np.abs(_turning_flight(4e-3) - reference).max()
    fine = np.abs(_turning_flight(2e-3) - reference).max()
    assert 12.0 < coarse / fine < 20.0  # 2^4 = 16


def test_pitch_tilts_the_thrust_along_x():
    theta = 0.2
    x = [0.0] * 12
    x[2] = theta
    u = (VEHICLE.mass * 9.81, 0.0, 0.0, 0.0, 0.0)
    dx = derivative(x, u, COEFF, 1.0 / VEHICLE.mass, NO_FORCING, NO_WIND)
    assert dx[7] == pytest.approx(9.81 * math.sin(theta))
    assert dx[9] == pytest.approx(0.0, abs=1e-15)
    assert dx[11] == pytest.approx(9.81 * math.cos(theta) - 9.81)


def test_torques_drive_their_own_axes():
    x = [0.0] * 12
    dx = derivative(x, (0.0, 1.0, 2.0, 3.0, 0.0), COEFF, 0.5, NO_FORCING, NO_WIND)
    assert dx[1] == pytest.approx(VEHICLE.arm_length / VEHICLE.ixx)
    assert dx[3] == pytest.approx(2 * VEHICLE.arm_length / VEHICLE.iyy)
    assert dx[5] == pytest.approx(3 / VEHICLE.izz)


def test_paper_disturbance_uses_the_literal_state_indices():
    x = [0.0] * 12
    x[0], x[2], x[4] = 0.1, 0.2, 0.3
    forcing = (1.0, 2.0, 3.0, 4.0)
    base = derivative(x, (0.0,) * 5, COEFF, 0.5, NO_FORCING, NO_WIND)
    dx = derivative(x, (0.0,) * 5, COEFF, 0.5, forcing, NO_WIND)
    diff = np.subtract(dx, base)
    assert diff[11] == pytest.approx(1.0 * 0.1)  # fs1 = A x1 sin t
    assert diff[1] == pytest.approx(2.0 * 0.1)   # fs2 = B x1 cos t
    assert diff[3] == pytest.approx(3.0 * 0.3)   # fs3 = C x5 cos 2t
    assert diff[5] == pytest.approx(4.0 * 0.2)   # fs4 = D x3 sin 2t


def test_motor_lag_is_first_order():
    tau = 0.05
    p = Quadrotor(VEHICLE, SimParams(motor_time_constant=tau), DisturbanceParams())
    p.command((400.0,) * 4)
    p.step(50)  # one time constant
    assert p.rotor_speeds[0] == pytest.approx(400.0 * (1.0 - math.exp(-1.0)), rel=1e-9)


def test_constant_wind_accelerates_the_hovering_vehicle():
    p = plant(z=5.0, wind_x=2.0)
    w = VEHICLE.hover_speed
    p.command((w,) * 4)
    p.step(100)
    assert p.state[7] == pytest.approx(2.0 / VEHICLE.mass * 0.1, rel=1e-3)


def test_gusts_are_seeded_and_have_the_requested_spread():
    def gusts(seed):
        p = plant(z=100.0, gust_std=1.5, gust_time_constant=0.05, seed=seed)
        samples = []
        for _ in range(20000):
            p.step()
            samples.append(p.external_force()[0])
        return np.array(samples)

    a, b, c = gusts(1), gusts(1), gusts(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.std() == pytest.approx(1.5, rel=0.15)


def test_payload_step_makes_the_hover_thrust_too_weak():
    extra = 0.5
    p = plant(z=5.0, payload_mass=extra, payload_time=0.5)
    w = VEHICLE.hover_speed
    p.command((w,) * 4)
    p.step(500)
    assert abs(p.state[11]) < 1e-9
    p.step(100)
    sag = VEHICLE.gravity * extra / (VEHICLE.mass + extra)
    assert p.state[11] == pytest.approx(-sag * 0.1, rel=1e-2)


def test_mass_mismatch_scales_the_plant_not_the_nominal_model():
    p = plant(mass_mismatch=0.3, inertia_mismatch=-0.2)
    assert p.mass_at(0.0) == pytest.approx(2.6)
    assert p.coefficients.b1 == pytest.approx(VEHICLE.arm_length / (0.8 * VEHICLE.ixx))


def test_sensor_noise_has_the_requested_spread_and_leaves_the_state_alone():
    p = plant(z=1.0, noise_position=0.01, noise_angle=0.002, seed=3)
    samples = np.array([p.measure() for _ in range(4000)])
    assert samples[:, 10].std() == pytest.approx(0.01, rel=0.1)
    assert samples[:, 0].std() == pytest.approx(0.002, rel=0.1)
    assert samples[:, 1].std() == 0.0
    assert p.state[10] == 1.0


def test_batched_plant_equals_single_plants():
    disturbances = [DisturbanceParams(gain_a=0.8 * i, gust_std=0.3, seed=i, wind_y=0.1 * i)
                    for i in range(3)]
    batch = Quadrotor([VEHICLE] * 3, SimParams(initial_z=1.0), disturbances)
    singles = [Quadrotor(VEHICLE, SimParams(initial_z=1.0), d) for d in disturbances]
    speeds = [(800.0, 790.0, 805.0, 795.0), (780.0, 800.0, 790.0, 810.0), (0.0, 0.0, 0.0, 0.0)]
    batch.command(tuple(np.array(c) for c in zip(*speeds)))
    for s, c in zip(singles, speeds):
        s.command(c)
    batch.step(300)
    for i, s in enumerate(singles):
        s.step(300)
        assert np.allclose([v[i] for v in batch.state], s.state, rtol=1e-12, atol=1e-12)
