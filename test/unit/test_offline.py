"""The offline closed loop: convergence, batching, determinism, scenario input."""

import numpy as np
import pytest
from quad_smc_nn.analysis import metrics
from quad_smc_nn.core.offline import fly, fly_batch
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario

PAPER_TRAJECTORIES = ('circle', 'spiral', 'lemniscate')


def short(controller='smc_nn', trajectory='circle', duration=20.0, **disturbance):
    return Scenario().with_(sim={'duration': duration}, controller={'kind': controller},
                            trajectory={'kind': trajectory}, disturbance=disturbance)


@pytest.mark.parametrize('trajectory', PAPER_TRAJECTORIES)
@pytest.mark.parametrize('controller', ['smc', 'smc_nn', 'pid'])
def test_closed_loop_converges(controller, trajectory):
    log = fly(short(controller, trajectory))
    tracking = metrics.tracking_errors(log['t'], log['position'], log['position_ref'],
                                       log['yaw'], log['yaw_ref'])
    after = tracking['after_transient']
    assert after['rmse_3d'] < 0.05
    assert after['max_yaw'] < 0.05
    assert np.all(np.isfinite(log['state']))


@pytest.mark.parametrize('trajectory', PAPER_TRAJECTORIES)
def test_smc_nn_is_centimetre_accurate_without_disturbance(trajectory):
    log = fly(short('smc_nn', trajectory, duration=30.0))
    after = log['t'] >= 10.0
    error = np.linalg.norm(log['position'][after] - log['position_ref'][after], axis=1)
    assert error.max() < 0.05


def test_smc_chatters_and_smc_nn_does_not_under_the_papers_disturbance():
    gains = {'gain_a': 0.8, 'gain_b': 0.8, 'gain_c': 0.8, 'gain_d': 0.8}
    seconds = {}
    for kind in ('smc', 'smc_nn'):
        log = fly(short(kind, 'circle', duration=12.0, **gains))
        report = metrics.oscillation_report(log['t'], log['thrust_torques'][:, 0],
                                            log['position_ref'][:, 2] - log['position'][:, 2],
                                            mass=2.0)
        seconds[kind] = report['u1']['seconds']
    assert seconds['smc_nn'] < seconds['smc']


def test_log_is_sampled_at_the_control_rate():
    log = fly(short(duration=2.0))
    assert len(log['t']) == 500
    assert np.allclose(np.diff(log['t']), 1.0 / 250.0)
    assert log['gains'].shape == (500, 8)
    assert log['state'].shape == (500, 12)


def test_rates_are_settable():
    scenario = Scenario().with_(sim={'duration': 1.0, 'physics_rate': 2000.0,
                                     'control_rate': 500.0})
    log = fly(scenario)
    assert len(log['t']) == 500


def test_flights_are_deterministic_with_noise_and_gusts():
    scenario = short(duration=3.0, gust_std=0.5, noise_position=0.002, seed=7)
    a, b = fly(scenario), fly(scenario)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    c = fly(short(duration=3.0, gust_std=0.5, noise_position=0.002, seed=8))
    assert not np.array_equal(a['state'], c['state'])


def test_batched_equals_one_by_one():
    scenarios = []
    for i, trajectory in enumerate(PAPER_TRAJECTORIES):
        for controller in ('smc', 'smc_nn', 'pid'):
            scenarios.append(short(controller, trajectory, duration=4.0, gain_a=0.8 * (i % 2),
                                   gain_b=0.8, gust_std=0.3 * i, noise_angle=0.001,
                                   payload_mass=0.2, payload_time=2.0,
                                   mass_mismatch=0.1 * i, seed=len(scenarios)))
    batched = fly_batch(scenarios)
    for scenario, log in zip(scenarios, batched):
        alone = fly(scenario)
        assert log.keys() == alone.keys()
        for key in alone:
            assert log[key].shape == alone[key].shape, key
            assert np.allclose(log[key], alone[key], rtol=1e-8, atol=1e-8), key


def test_batch_must_share_its_rates():
    with pytest.raises(ValueError, match='sim'):
        fly_batch([short(duration=1.0), short(duration=2.0)])


def test_scenario_from_mapping_and_back():
    scenario = Scenario.from_mapping({'name': 'x', 'controller': {'kind': 'smc'},
                                      'disturbance': {'gain_a': 0.8}})
    assert scenario.controller.kind == 'smc' and scenario.disturbance.gain_a == 0.8
    assert Scenario.from_mapping(scenario.as_dict()) == scenario


@pytest.mark.parametrize('mapping, needle', [
    ({'controler': {}}, 'controler'),
    ({'controller': {'kind': 'lqr'}}, 'controller.kind'),
    ({'sim': {'control_rate': 300.0}}, 'divide'),
    ({'vehicle': {'mass': -1.0}}, 'vehicle.mass'),
    ({'disturbance': {'gain_a': 'big'}}, 'disturbance.gain_a'),
    ({'trajectory': {'speed': 2}}, 'speed'),
])
def test_bad_scenarios_are_one_line_errors(mapping, needle):
    with pytest.raises(ParameterError) as err:
        Scenario.from_mapping(mapping)
    assert needle in str(err.value) and '\n' not in str(err.value)


@pytest.mark.parametrize('duration', [0.004, 0.008, 1.0])  # 1, 2 and 250 control samples
def test_the_gain_ends_are_the_first_and_last_logged_gains(duration):
    scenarios = [short('smc_nn', duration=duration, gain_a=0.8 * i, seed=i) for i in range(3)]
    for log, scenario in zip(fly_batch(scenarios, keys=('gains', 'gain_ends')), scenarios):
        alone = fly(scenario, keys=('gains', 'gain_ends'))
        for one in (log, alone):
            assert one['gain_ends'].shape == (2, 8)
            assert np.array_equal(one['gain_ends'], one['gains'][[0, -1]])
        assert np.allclose(alone['gain_ends'], log['gain_ends'], rtol=1e-9)
    assert 'gain_ends' not in fly(short('pid', duration=duration), keys=('t', 'gain_ends'))


def test_a_batch_may_mix_rotor_lags_but_no_other_sim_parameter():
    lagged = short('smc', duration=2.0).with_(sim={'motor_time_constant': 0.05})
    prompt = short('smc', duration=2.0)
    logs = fly_batch([lagged, prompt, lagged])
    for log, scenario in zip(logs, (lagged, prompt, lagged)):
        assert np.allclose(log['state'], fly(scenario)['state'], rtol=1e-8, atol=1e-8)
    assert not np.allclose(logs[0]['rotor_speeds'], logs[1]['rotor_speeds'])
    with pytest.raises(ValueError, match='sim'):
        fly_batch([lagged, short('smc', duration=2.0).with_(sim={'control_rate': 500.0})])
