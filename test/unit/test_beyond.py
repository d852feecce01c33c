"""The alternative metrics (not the paper's), the adaptation findings and the ISMC-A verdict."""

import math

import numpy as np
import pytest
from quad_smc_nn.analysis import beyond

T = np.arange(0, 2000) / 100.0  # 20 s at 100 Hz


def test_settling_time_is_the_last_exit_from_the_band():
    error = np.where(T < 3.0, 0.5, 0.0)
    error[700] = -0.02  # one excursion at 7 s
    assert beyond.settling_time(T, error, 0.01) == pytest.approx(7.01)
    assert beyond.settling_time(T, np.zeros_like(T), 0.01) == 0.0
    assert beyond.settling_time(T, np.ones_like(T), 0.01) == math.inf


def test_time_above_counts_each_sample_for_its_interval():
    assert beyond.time_above(T, np.where((T >= 2.0) & (T < 5.5), 1.0, 0.0), 0.5) == \
        pytest.approx(3.5)


def test_high_pass_removes_slow_signals_and_keeps_fast_ones():
    slow = 10.0 + 3.0 * np.sin(0.5 * T)
    fast = 0.5 * np.sign(np.sin(2 * math.pi * 25.0 * T + 0.1))
    hp = beyond.high_pass(T, slow + fast)
    inner = slice(50, -50)
    assert np.abs(hp[inner] - fast[inner]).max() < 0.06
    assert np.abs(beyond.high_pass(T, slow)[inner]).max() < 0.01


def test_tilt_is_the_angle_of_the_body_axis_from_vertical():
    state = np.zeros((3, 12))
    state[1, 0] = math.radians(30.0)
    state[2, 0], state[2, 2] = math.radians(30.0), math.radians(40.0)
    expected = math.degrees(math.acos(math.cos(math.radians(30)) * math.cos(math.radians(40))))
    assert beyond.tilt_degrees(state) == pytest.approx([0.0, 30.0, expected])


def test_adaptation_windup_shares_the_rise_made_while_clipped():
    t = np.arange(500) / 250.0
    gains = np.ones((500, 8))
    gains[:, 0] = 1.0 + np.minimum(t, 1.0)  # eps_z: 1 -> 2 during the first second
    speeds = np.full((500, 4), 500.0)
    speeds[:100, 2] = 800.0  # a rotor at w_max for the first 0.4 s
    a = beyond.adaptation_windup({'t': t, 'gains': gains, 'rotor_speeds': speeds}, 800.0)
    assert a['eps_z_final'] == 2.0 and a['eps_z_at_1s'] == pytest.approx(2.0)
    assert a['rise_share_saturated'] == pytest.approx(0.4, abs=0.01)
    assert a['w_change_max'] == 0.0 and not a['w_ever_decreases']


def _row(controller, kind, mag, success, rmse, osc):
    return {'controller': controller, 'kind': kind, 'magnitude': mag, 'unit': '',
            'success_rate': success, 'rmse_3d': {'median': rmse}, 'osc_u1': {'median': osc}}


def test_verdict_applies_the_three_criteria_against_the_best_other():
    rows = [_row('A', 'k', 1.0, 1.0, 0.010, 0.0), _row('B', 'k', 1.0, 1.0, 0.020, 0.0),
            _row('NEW', 'k', 1.0, 1.0, 0.0149, 1.0),
            _row('A', 'k', 2.0, 1.0, 0.010, 0.0), _row('NEW', 'k', 2.0, 0.9, 0.016, 2.0)]
    first, second = beyond.verdict(rows, 'NEW', ['k'])
    assert first['failed'] == [] and first['best_other'] == 'A'
    assert first['ratio'] == pytest.approx(1.49)
    assert second['failed'] == ['success', 'RMSE', 'T_osc U1']
    text = beyond.verdict_markdown([first, second], 'NEW', ['A', 'B', 'NEW'])
    assert 'in 1 of 2 conditions' in text and 'no: success, RMSE, T_osc U1' in text


def test_gust_force_oscillation_grows_with_the_gust():
    small = beyond.gust_force_oscillation(0.2, 0.5, [0, 1], 12.0, 2.0, 9.81)
    large = beyond.gust_force_oscillation(3.0, 0.5, [0, 1], 12.0, 2.0, 9.81)
    assert small == [0.0, 0.0] and min(large) >= 8.0
    assert beyond.gust_force_oscillation(3.0, 0.5, [1], 12.0, 2.0, 9.81) == large[1:]


def test_the_gusts_alone_are_the_gusts_of_a_flown_plant():
    from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
    from quad_smc_nn.core.plant import Quadrotor
    sim = SimParams(ground=False)
    flown, alone = (Quadrotor(VehicleParams(), sim, DisturbanceParams(gust_std=1.5, seed=4))
                    for _ in range(2))
    flown.command((600.0,) * 4)
    for count in (1, 4, 1500):
        flown.step(count)
        alone.step_gusts(count)
        assert alone.gust == flown.gust and alone.external_force() == flown.external_force()
    assert alone.state[10] == 0.0 != flown.state[10]  # no physics flown
