"""
Controllers beyond one fresh sample: batches, the second sample, floors, layout, errors.

Written for the mutation run (docs/mutation.md) but ordinary fast tests. A batch
of controllers must give, world by world, what each controller gives alone (the
core's one-formula-for-both design, docs/model.md); the second sample checks that
the filtered desired angles (c, c', c'') of SPEC 6 feed the attitude laws, with the
filter state taken from the closed-form step response of c'' = wn^2 (d - c) -
2 zeta wn c' (critically damped by default).
"""

import math

import numpy as np
import pytest
from quad_smc_nn.core.controllers import (ADAPTIVE_NAMES, ATTITUDE_NAMES, controller_params,
                                          ControllerParams, DEMAND_NAMES, ERROR_NAMES,
                                          GAIN_NAMES, make_controller, PidParams, SmcParams,
                                          SURFACE_NAMES, telemetry_labels)
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.trajectories import Reference

PERIOD = 1.0 / 250.0
VEHICLE = VehicleParams()
OTHER = VehicleParams(mass=1.7, arm_length=0.31, iyy=0.0157, izz=0.03, kfay=4.1e-4,
                      kftx=9e-4, thrust_coefficient=8.5e-6, rotor_inertia=9.1e-4)
HEAVY = VehicleParams(mass=2.6, ixx=0.015, thrust_to_weight=2.5)
WN = 20.0  # SPEC 5: desired-angle filter omega_n = 20 rad/s, zeta = 1


def reference(rng):
    """Return a random reference near hover at 1-3 m."""
    return Reference(tuple(rng.normal(0.0, 0.5, 3) + (0.0, 0.0, 2.0)),
                     tuple(rng.normal(0.0, 0.5, 3)), tuple(rng.normal(0.0, 0.5, 3)),
                     rng.uniform(-3.0, 3.0), rng.normal(0.0, 0.3), rng.normal(0.0, 0.3))


def state(rng):
    """Return a random tilted, turning, moving state 1-3 m up."""
    x = rng.normal(0.0, 0.4, 12)
    x[[0, 2]] *= 0.5
    x[4] = rng.uniform(-3.0, 3.0)
    x[10] = rng.uniform(1.0, 3.0)
    return [float(v) for v in x]


def columns(rows):
    """Turn per-world sequences into one array per component (the batch layout)."""
    return [np.array(c) for c in zip(*rows)]


def batched_reference(refs):
    """Stack per-world references into one Reference of arrays."""
    return Reference(tuple(columns([r.position for r in refs])),
                     tuple(columns([r.velocity for r in refs])),
                     tuple(columns([r.acceleration for r in refs])),
                     *columns([(r.yaw, r.yaw_rate, r.yaw_acceleration) for r in refs]))


# Per batch: the vehicles and, per world, (the common group, the controller's own group).
BATCHES = {
    'smc and smc_nn mixed': (
        [VEHICLE, OTHER, HEAVY],
        [controller_params('smc'), controller_params('smc_nn', k1=7.0, eps_phi=3.0),
         controller_params('smc_nn', adaptation='continuous', thrust_floor=0.3,
                           tilt_limit=20.0, eta_z=2.0)]),
    'smc only': ([VEHICLE, OTHER], [controller_params('smc'),
                                    controller_params('smc', w_phi=14.0, k6=3.0)]),
    'smc_nn only': ([OTHER, HEAVY], [controller_params('smc_nn', eta_phi=0.5),
                                     controller_params('smc_nn', alpha_x=2.0)]),
    'pid only': ([VEHICLE, OTHER, HEAVY], [
        controller_params('pid'), controller_params('pid', position_kp=6.0),
        controller_params('pid', attitude_kd=30.0, integral_limit=0.01)]),
    # ismc_adaptive: saturated and unsaturated worlds, frozen and free adaptation, both mixers
    # (one per batch), errors beyond and within their limits.
    'ismc_adaptive only': ([VEHICLE, OTHER, HEAVY], [
        controller_params('ismc_adaptive'),
        controller_params('ismc_adaptive', k_xy=7.0, gamma_eps=5.0, error_limit_xy=0.2,
                          thrust_filter=0.0),
        controller_params('ismc_adaptive', boundary_attitude=0.01, gamma_z=80.0,
                          error_limit_z=0.1, tilt_limit=10.0)]),
    'ismc_adaptive, attitude-priority mixer': ([VEHICLE, HEAVY], [
        controller_params('ismc_adaptive', mixer='attitude_priority'),
        controller_params('ismc_adaptive', mixer='attitude_priority', k_attitude=400.0,
                          leakage_estimate=0.5)]),
}


@pytest.mark.parametrize('name', sorted(BATCHES))
def test_a_batch_equals_its_worlds_computed_alone(name):
    vehicles, worlds = BATCHES[name]
    params, tuning = ([w[i] for w in worlds] for i in (0, 1))
    batch = make_controller(vehicles, params, tuning, PERIOD)
    singles = [make_controller(v, p, t, PERIOD) for v, (p, t) in zip(vehicles, worlds)]
    rng = np.random.default_rng(len(name))
    for sample in range(6):
        xs = [state(rng) for _ in vehicles]
        refs = [reference(rng) for _ in vehicles]
        speeds = batch.compute(columns(xs), batched_reference(refs))
        tele = batch.telemetry()
        for i, (single, x, ref) in enumerate(zip(singles, xs, refs)):
            alone = single.compute(x, ref)
            assert np.allclose([w[i] for w in speeds], alone, rtol=1e-9, atol=1e-9), (sample, i)
            for section, values in single.telemetry().items():
                got = [v[i] for v in tele[section]]
                assert np.allclose(got, values, rtol=1e-9, atol=1e-9), (sample, i, section)
            assert batch.omega_bar[i] == pytest.approx(single.omega_bar, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize('kind', ['smc', 'smc_nn', 'pid', 'ismc_adaptive'])
def test_fresh_telemetry_matches_its_labelled_layout(kind):
    sizes = {'surfaces': len(SURFACE_NAMES), 'errors': len(ERROR_NAMES),
             'demand': len(DEMAND_NAMES), 'attitude': len(ATTITUDE_NAMES),
             'gains': 0 if kind == 'pid' else len(GAIN_NAMES),
             'adaptive': len(ADAPTIVE_NAMES) if kind == 'ismc_adaptive' else 0}
    params, tuning = controller_params(kind)
    for vehicles, params_, tuning_, shape in ((VEHICLE, params, tuning, ()),
                                              ([VEHICLE, OTHER], [params] * 2, [tuning] * 2,
                                               (2,))):
        tele = make_controller(vehicles, params_, tuning_, PERIOD).telemetry()
        assert {k: len(v) for k, v in tele.items()} == sizes
        for section, values in tele.items():
            if section not in ('gains', 'adaptive'):
                assert all(np.shape(v) == shape and np.all(v == 0.0) for v in values), section
    labels = ('stamp',) + (() if kind == 'pid' else GAIN_NAMES) + SURFACE_NAMES + ERROR_NAMES
    labels += DEMAND_NAMES + ATTITUDE_NAMES + (ADAPTIVE_NAMES if kind == 'ismc_adaptive' else ())
    assert telemetry_labels(make_controller(VEHICLE, params, tuning, PERIOD).telemetry()) == (
        labels)


def test_telemetry_labels_skip_empty_sections():
    assert telemetry_labels({}) == ('stamp',)
    assert telemetry_labels({'gains': (), 'demand': (1.0,) * 4}) == ('stamp',) + DEMAND_NAMES


# --- The second sample: the filter state feeds the attitude laws ---------------------------

def coefficients(v):
    """SPEC 4's a1..a8, b1, b2 from the raw parameters."""
    ix, iy, iz, jr = v.ixx, v.iyy, v.izz, v.rotor_inertia
    return {'a1': (iy - iz) / ix, 'a2': -v.kfax / ix, 'a3': -jr / ix,
            'a4': (iz - ix) / iy, 'a5': -v.kfay / iy, 'a6': jr / iy,
            'b1': v.arm_length / ix, 'b2': v.arm_length / iy}


def step_response(d, t):
    """Return (c, c') at t of the critically damped filter from rest for a step to d."""
    return d * (1.0 - (1.0 + WN * t) * math.exp(-WN * t)), d * WN * WN * t * math.exp(-WN * t)


FIRST = [0.05, 0.1, -0.04, 0.2, 0.3, -0.1, 0.2, 0.3, -0.1, -0.2, 1.5, 0.1]
SECOND = [0.06, 0.15, -0.05, 0.25, 0.31, -0.12, 0.21, 0.32, -0.11, -0.21, 1.51, 0.12]
REF = Reference((0.9, -0.6, 1.7), (0.1, 0.05, 0.0), (0.0, 0.0, 0.0), 0.4, 0.0, 0.0)


@pytest.mark.parametrize('kind', ['smc', 'smc_nn', 'pid'])
def test_the_second_sample_uses_the_filtered_angles(kind):
    params, tuning = controller_params(kind)
    controller = make_controller(OTHER, params, tuning, PERIOD)
    first = controller.compute(FIRST, REF)
    phi_d1, theta_d1 = controller.telemetry()['attitude'][:2]
    assert 0.01 < abs(phi_d1) and 0.01 < abs(theta_d1)
    slopes = controller.gains()[4:]
    controller.compute(SECOND, REF)
    tele = controller.telemetry()
    phi_d2, theta_d2, phi_c, theta_c = tele['attitude']
    roll, pitch = step_response(phi_d1, PERIOD), step_response(theta_d1, PERIOD)
    assert phi_c == pytest.approx(roll[0], rel=1e-12)
    assert theta_c == pytest.approx(pitch[0], rel=1e-12)
    phi, p, theta, q, _, r = SECOND[:6]
    assert tele['errors'][1] == pytest.approx(roll[0] - phi, rel=1e-12)
    assert tele['errors'][2] == pytest.approx(pitch[0] - theta, rel=1e-12)
    acc_roll = WN ** 2 * (phi_d2 - roll[0]) - 2.0 * WN * roll[1]
    acc_pitch = WN ** 2 * (theta_d2 - pitch[0]) - 2.0 * WN * pitch[1]
    c = coefficients(OTHER)
    ob = first[0] - first[1] + first[2] - first[3]
    assert controller.omega_bar != 0.0
    cancel2 = -c['a1'] * q * r - c['a2'] * p * p - c['a3'] * ob * q
    cancel3 = -c['a4'] * p * r - c['a5'] * q * q - c['a6'] * ob * p
    if kind == 'pid':
        kp, kd = tuning.attitude_kp, tuning.attitude_kd
        u2 = acc_roll + kp * (roll[0] - phi) + kd * (roll[1] - p) + cancel2
        u3 = acc_pitch + kp * (pitch[0] - theta) + kd * (pitch[1] - q) + cancel3
    else:
        # The surfaces use the slopes before this sample's adaptation step.
        w2, w3 = slopes[1], slopes[2]
        s2 = (roll[1] - p) + w2 * (roll[0] - phi)
        s3 = (pitch[1] - q) + w3 * (pitch[0] - theta)
        assert tele['surfaces'][1] == pytest.approx(s2, rel=1e-12)
        assert tele['surfaces'][2] == pytest.approx(s3, rel=1e-12)
        if kind == 'smc_nn':
            return  # U2, U3 with the adapted eps: pinned for one sample in test_controller_laws
        u2 = (tuning.eps_phi * np.sign(s2) + tuning.k1 * s2 + cancel2 + acc_roll
              + w2 * (roll[1] - p))
        u3 = (tuning.eps_theta * np.sign(s3) + tuning.k2 * s3 + cancel3 + acc_pitch
              + w3 * (pitch[1] - q))
    assert tele['demand'][1] == pytest.approx(u2 / c['b1'], rel=1e-9)
    assert tele['demand'][2] == pytest.approx(u3 / c['b2'], rel=1e-9)


# --- Floors, zero thrust, Omega_bar --------------------------------------------------------

@pytest.mark.parametrize('vehicle', [VEHICLE, HEAVY], ids=['table1', 'heavy'])
def test_the_thrust_floor_sets_the_tilt_of_a_descent(vehicle):
    """Ours (docs/model.md): U1 floored at thrust_floor m g divides Ux (SMC-NN, tanh)."""
    params, tuning = controller_params('smc_nn', thrust_floor=0.2)
    controller = make_controller(vehicle, params, tuning, PERIOD)
    x = [0.0] * 12
    x[10] = 6.0  # 4 m above the reference: U1 < 0, floored
    ex = 0.05
    controller.compute(x, Reference((ex, 0.0, 2.0), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0))
    assert controller.telemetry()['demand'][0] < 0.0
    floor = 0.2 * vehicle.mass * vehicle.gravity
    sx = tuning.alpha_x * ex  # s_x = e_x' + alpha_x e_x, e_x' = 0
    ux = vehicle.mass / floor * (tuning.eps_position * math.tanh(sx) + tuning.k4 * sx)
    phi_d, theta_d = controller.telemetry()['attitude'][:2]
    assert phi_d == 0.0
    assert theta_d == pytest.approx(math.asin(ux), rel=1e-12)
    assert theta_d < math.radians(params.tilt_limit)


def test_far_above_the_reference_every_rotor_stops():
    controller = make_controller(VEHICLE, *controller_params('pid'), PERIOD)
    x = [0.0] * 12
    x[10] = 12.0
    speeds = controller.compute(x, Reference((0.0, 0.0, 2.0), (0.0,) * 3, (0.0,) * 3, 0.0,
                                             0.0, 0.0))
    assert controller.telemetry()['demand'][0] < 0.0
    assert speeds == (0.0, 0.0, 0.0, 0.0)
    assert controller.omega_bar == 0.0


@pytest.mark.parametrize('kind', ['smc', 'smc_nn', 'pid'])
def test_omega_bar_is_that_of_the_commanded_speeds(kind):
    controller = make_controller(OTHER, *controller_params(kind), PERIOD)
    # On the reference but tilted and rolling: every rotor differs and none saturates.
    x = [0.05, 0.1, -0.04, 0.2, REF.yaw, 0.0, 0.9, 0.1, -0.6, 0.05, 1.7, 0.0]
    speeds = controller.compute(x, REF)
    assert len(set(speeds)) == 4 and all(0.0 < w < OTHER.rotor_speed_max for w in speeds)
    w1, w2, w3, w4 = speeds
    assert controller.omega_bar == pytest.approx(w1 - w2 + w3 - w4, rel=1e-12)


# --- Refusals ------------------------------------------------------------------------------

def test_bad_batches_are_refused_with_a_reason():
    for params, tuning in (([ControllerParams()] * 3, [SmcParams()] * 3),
                           ([ControllerParams()] * 3, [SmcParams()] * 2),
                           ([ControllerParams()] * 2, [SmcParams()] * 3)):
        with pytest.raises(ValueError,
                           match='^one controller parameter set per vehicle is needed$'):
            make_controller([VEHICLE] * 2, params, tuning, PERIOD)
    with pytest.raises(ValueError, match='^the batched command filter needs one filter_omega '
                                         'and filter_zeta$'):
        make_controller([VEHICLE] * 2, [ControllerParams(), ControllerParams(filter_zeta=0.7)],
                        [SmcParams()] * 2, PERIOD)
    with pytest.raises(ValueError, match=r'^a batch cannot mix controller classes \(PID, SMC, '
                                         r'ISMC-A\): fly them as separate batches$'):
        make_controller([VEHICLE] * 2, [ControllerParams(kind='pid'), ControllerParams()],
                        [PidParams(), SmcParams()], PERIOD)
    with pytest.raises(ValueError, match='^SlidingModeController takes its SmcParams, got '
                                         'PidParams$'):
        make_controller([VEHICLE] * 2, [ControllerParams()] * 2, [SmcParams(), PidParams()],
                        PERIOD)
