"""Controller contract, the SMC-NN adaptation law and the command filter."""

import math

import numpy as np
import pytest
from quad_smc_nn.core.controllers import (CommandFilter, controller_params, ControllerParams,
                                          CONTROLLERS, GAIN_NAMES, make_controller, PidParams,
                                          SlidingModeController, SmcParams, TUNING_GROUPS)
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.trajectories import Circle, Reference

VEHICLE = VehicleParams()
PERIOD = 1.0 / 250.0


def random_state(rng):
    x = rng.normal(0.0, 1.0, 12)
    x[[0, 2]] *= 0.3
    x[4] = rng.uniform(-math.pi, math.pi)
    x[10] = abs(x[10]) + 1.0
    return list(x)


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_contract_speeds_are_finite_and_within_limits(kind):
    rng = np.random.default_rng(0)
    controller = make_controller(VEHICLE, *controller_params(kind), PERIOD)
    top = VEHICLE.rotor_speed_max
    for _ in range(200):
        ref = Circle().sample(rng.uniform(0, 60))
        speeds = controller.compute(random_state(rng), ref)
        assert len(speeds) == 4
        assert all(math.isfinite(w) and 0.0 <= w <= top for w in speeds)
        tele = controller.telemetry()
        assert set(tele) == {'gains', 'surfaces', 'errors', 'demand', 'attitude', 'adaptive'}
        assert all(math.isfinite(v) for group in tele.values() for v in group)


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_contract_hover_at_the_reference_needs_hover_speed(kind):
    controller = make_controller(VEHICLE, *controller_params(kind), PERIOD)
    x = [0.0] * 12
    x[10] = 1.0
    ref = Reference((0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    speeds = controller.compute(x, ref)
    assert speeds == pytest.approx((VEHICLE.hover_speed,) * 4, rel=1e-9)


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_contract_another_controllers_tuning_is_refused(kind):
    own = CONTROLLERS[kind].group
    for wrong in (g for g in TUNING_GROUPS if g is not own):
        with pytest.raises(ValueError, match=f'takes its {own.__name__}, got {wrong.__name__}'):
            make_controller(VEHICLE, ControllerParams(kind=kind), wrong(), PERIOD)
        with pytest.raises(ValueError, match=f'takes its {own.__name__}, got {wrong.__name__}'):
            make_controller([VEHICLE] * 2, [ControllerParams(kind=kind)] * 2, [own(), wrong()],
                            PERIOD)


def _one_sample(params, x, ref):
    controller = SlidingModeController(VEHICLE, *params, PERIOD)
    before = controller.gains()
    controller.compute(x, ref)
    return controller, np.array(before), np.array(controller.gains())


def _switching_term(g, eps, w, e, e_dot):
    # The part of U that the paper's backpropagation differentiates: G eps tanh(e' + w e).
    return g * eps * math.tanh(e_dot + w * e)


@pytest.mark.parametrize('seed', range(10))
def test_adaptation_is_gradient_descent_checked_numerically(seed):
    """Eqs. 29-32: d(eps, w) = -eta dE/d(eps, w), E = e^2/2, dy/dU = 1, by central differences."""
    rng = np.random.default_rng(seed)
    params = controller_params('smc_nn', eps_max=1e3, w_max=1e4)
    x = random_state(rng)
    x[0] = x[2] = 0.0  # level, so the filtered angle references stay at zero
    x[1] = x[3] = 0.0
    ref = Reference(tuple(rng.normal(0, 1, 3)), tuple(rng.normal(0, 1, 3)), (0.0,) * 3,
                    rng.normal(0, 0.5), rng.normal(0, 0.5), 0.0)
    controller, before, after = _one_sample(params, x, ref)
    e, s = controller.errors, controller.surfaces
    gains_g = (VEHICLE.mass, VEHICLE.ixx / VEHICLE.arm_length,
               VEHICLE.iyy / VEHICLE.arm_length, VEHICLE.izz)
    h = 1e-6
    for j in range(4):
        eps, w = before[j], before[4 + j]
        e_dot = s[j] - w * e[j]
        d_eps = (_switching_term(gains_g[j], eps + h, w, e[j], e_dot)
                 - _switching_term(gains_g[j], eps - h, w, e[j], e_dot)) / (2 * h)
        d_w = (_switching_term(gains_g[j], eps, w + h, e[j], e_dot)
               - _switching_term(gains_g[j], eps, w - h, e[j], e_dot)) / (2 * h)
        # dE/dtheta = -e dy/dU dU/dtheta with dy/dU = 1, so descent adds eta e dU/dtheta.
        eta = params[1].eta[j]
        assert after[j] - eps == pytest.approx(eta * e[j] * d_eps, rel=1e-5, abs=1e-12)
        assert after[4 + j] - w == pytest.approx(eta * e[j] * d_w, rel=1e-5, abs=1e-12)


def test_adaptation_stays_within_its_bounds():
    params = controller_params('smc_nn', eta_z=10.0, eta_phi=10.0, eta_theta=10.0,
                               eta_psi=10.0, eps_min=0.5, eps_max=3.0, w_min=1.0, w_max=60.0)
    controller = SlidingModeController(VEHICLE, *params, PERIOD)
    rng = np.random.default_rng(1)
    for _ in range(300):
        controller.compute(random_state(rng), Circle().sample(rng.uniform(0, 60)))
        gains = controller.gains()
        assert all(0.5 <= g <= 3.0 for g in gains[:4])
        assert all(1.0 <= g <= 60.0 for g in gains[4:])
    assert len(gains) == len(GAIN_NAMES)


def test_plain_smc_keeps_its_gains():
    params, tuning = controller_params('smc')
    controller = SlidingModeController(VEHICLE, params, tuning, PERIOD)
    rng = np.random.default_rng(2)
    for _ in range(50):
        controller.compute(random_state(rng), Circle().sample(1.0))
    assert controller.gains() == tuning.initial_eps + tuning.initial_w


def test_continuous_law_is_the_per_sample_law_times_the_period():
    rng = np.random.default_rng(3)
    x = random_state(rng)
    ref = Circle().sample(2.0)
    _, before, per_sample = _one_sample(controller_params('smc_nn'), x, ref)
    _, _, continuous = _one_sample(controller_params('smc_nn', adaptation='continuous'),
                                   x, ref)
    assert np.allclose(continuous - before, (per_sample - before) * PERIOD, rtol=1e-6,
                       atol=1e-12)


def test_sign_versus_tanh():
    """SMC switches with sign(s), SMC-NN with tanh(s): the same state, other demands."""
    x = [0.0] * 12
    x[10] = 1.0
    ref = Reference((0.0, 0.0, 1.001), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    smc = SlidingModeController(VEHICLE, *controller_params('smc'), PERIOD)
    nn = SlidingModeController(VEHICLE, *controller_params('smc_nn'), PERIOD)
    smc.compute(x, ref)
    nn.compute(x, ref)
    s = smc.surfaces[0]
    assert s == pytest.approx(40.0 * 0.001)
    weight = VEHICLE.mass * 9.81
    assert smc.demand[0] == pytest.approx(weight + VEHICLE.mass * (1.0 + 5.0 * s))
    assert nn.demand[0] == pytest.approx(weight + VEHICLE.mass * (math.tanh(s) + 5.0 * s))


def test_command_filter_step_response_is_critically_damped():
    wn = 20.0
    f = CommandFilter(wn, 1.0, PERIOD, 0.0)
    for k in range(1, 60):
        f.advance(1.0)
        t = k * PERIOD
        assert f.value == pytest.approx(1.0 - (1.0 + wn * t) * math.exp(-wn * t), abs=1e-12)
        assert f.rate == pytest.approx(wn * wn * t * math.exp(-wn * t), abs=1e-9)


def test_desired_angles_invert_the_thrust_direction():
    controller = SlidingModeController(VEHICLE, ControllerParams(), SmcParams(), PERIOD)
    phi, theta, psi = 0.2, -0.3, 0.9
    ux = math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    uy = math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    assert controller.desired_angles(ux, uy, psi) == pytest.approx((phi, theta))


def test_desired_angles_respect_the_tilt_limit():
    controller = SlidingModeController(VEHICLE, *controller_params(tilt_limit=20.0), PERIOD)
    phi, theta = controller.desired_angles(5.0, -5.0, 0.3)
    assert abs(phi) <= math.radians(20.0) + 1e-12 and abs(theta) <= math.radians(20.0) + 1e-12


def test_batch_may_not_mix_pid_and_smc():
    with pytest.raises(ValueError, match='PID'):
        make_controller([VEHICLE] * 2, [ControllerParams(kind='pid'), ControllerParams()],
                        [PidParams(), SmcParams()], PERIOD)
