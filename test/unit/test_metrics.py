"""quad_smc_nn.analysis.metrics: chattering, effort, saturation, gains, evaluate."""

import json
import math
import re

from metric_signals import DT, make_log, uniform_time
import numpy as np
import pytest
from quad_smc_nn.analysis import metrics


# --- chattering and control_effort ---------------------------------------------------------


@pytest.mark.parametrize('amplitude', [0.1, 1.0, 7.5])
@pytest.mark.parametrize('toggles_per_second', [1, 4, 25])
@pytest.mark.parametrize('duration', [2, 10])
def test_chattering_of_a_square_wave_is_two_a_n(amplitude, toggles_per_second, duration):
    samples_per_level = 40
    n = toggles_per_second * duration * samples_per_level + 1
    t = 3.0 + np.arange(n) / (toggles_per_second * samples_per_level)
    square = amplitude * (-1.0) ** (np.arange(n) // samples_per_level)
    u = np.stack([square, np.zeros(n), 0.5 * square, np.full(n, 4.0)], axis=1)
    result = metrics.chattering(t, u)
    assert set(result) == {'u1', 'u2', 'u3', 'u4'}
    assert result['u1'] == pytest.approx(2.0 * amplitude * toggles_per_second)
    assert result['u3'] == pytest.approx(amplitude * toggles_per_second)
    assert result['u2'] == 0.0
    assert result['u4'] == 0.0


def test_chattering_of_a_monotone_ramp_is_its_slope():
    t = uniform_time(5.0)
    u = np.outer(t, [1.0, -2.0, 0.5, 0.0])
    result = metrics.chattering(t, u)
    assert [result[c] for c in metrics.CHANNEL_NAMES] == pytest.approx([1.0, 2.0, 0.5, 0.0])


@pytest.mark.parametrize('values', [(5.0, 0.0, 0.0, 0.0), (6.4, -0.3, 0.2, -0.01)])
@pytest.mark.parametrize('duration', [1.0, 12.0])
def test_control_effort_of_constants(values, duration):
    t = 7.0 + uniform_time(duration + DT)
    u = np.tile(values, (t.size, 1))
    result = metrics.control_effort(t, u)
    for name, value in zip(metrics.CHANNEL_NAMES, values):
        assert result[name]['rms'] == pytest.approx(abs(value))
        assert result[name]['integral_abs'] == pytest.approx(abs(value) * (t[-1] - t[0]))


@pytest.mark.parametrize('amplitude', [0.5, 2.0])
def test_control_effort_of_a_sine(amplitude):
    t = np.linspace(0.0, 4.0, 40001)  # two whole periods of a 0.5 Hz sine
    u = np.zeros((t.size, 4))
    u[:, 1] = amplitude * np.sin(math.pi * t)
    result = metrics.control_effort(t, u)
    assert result['u2']['rms'] == pytest.approx(amplitude / math.sqrt(2.0), rel=1e-4)
    # integral of |a sin(pi t)| over 4 s = 4 half periods * 2 a / pi
    assert result['u2']['integral_abs'] == pytest.approx(8.0 * amplitude / math.pi, rel=1e-6)
    assert result['u1'] == {'rms': 0.0, 'integral_abs': 0.0}


# --- saturation_time -----------------------------------------------------------------------


OMEGA_MAX = 838.0


@pytest.mark.parametrize('t0', [0.0, 42.0])
def test_saturation_time_of_known_spans(t0):
    t = uniform_time(10.0, t0=t0)
    local = t - t0
    speeds = np.full((t.size, 4), 500.0)
    speeds[(local >= 2.0 - 1e-9) & (local < 5.0 - 1e-9), 0] = OMEGA_MAX  # 3 s high
    speeds[(local >= 4.0 - 1e-9) & (local < 6.0 - 1e-9), 1] = 0.0  # 2 s at zero
    speeds[(local >= 8.0 - 1e-9) & (local < 9.0 - 1e-9), 2] = OMEGA_MAX * (1 - 1e-7)
    speeds[(local >= 1.0 - 1e-9) & (local < 2.0 - 1e-9), 3] = OMEGA_MAX * (1 - 1e-3)  # not
    result = metrics.saturation_time(t, speeds, OMEGA_MAX)
    assert result['per_rotor'] == pytest.approx([3.0, 2.0, 1.0, 0.0])
    assert result['any'] == pytest.approx(5.0)  # [2, 6) and [8, 9)
    assert isinstance(result['per_rotor'], list)


def test_saturation_last_sample_counts_the_median_interval():
    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6])
    speeds = np.full((5, 4), 100.0)
    speeds[-1, 2] = OMEGA_MAX
    speeds[2, 0] = 0.0  # counts for the interval [0.2, 0.5)
    result = metrics.saturation_time(t, speeds, OMEGA_MAX)
    assert result['per_rotor'] == pytest.approx([0.3, 0.0, 0.1, 0.0])
    assert result['any'] == pytest.approx(0.4)


@pytest.mark.parametrize('rel_tol, expected', [(1e-6, 0.0), (1e-2, 1.0)])
def test_saturation_tolerance(rel_tol, expected):
    t = uniform_time(1.0)
    speeds = np.full((t.size, 4), OMEGA_MAX * (1 - 5e-3))
    result = metrics.saturation_time(t, speeds, OMEGA_MAX, rel_tol=rel_tol)
    assert result['any'] == pytest.approx(expected)


# --- gain_summary --------------------------------------------------------------------------


def test_gain_summary_on_ramps():
    k = np.linspace(0.0, 1.0, 101)
    slopes = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -1.0, 0.25, 10.0])
    gains = np.arange(8.0) + np.outer(k, slopes)
    summary = metrics.gain_summary(gains)
    assert tuple(summary) == metrics.GAIN_NAMES
    for j, name in enumerate(metrics.GAIN_NAMES):
        start, end = float(j), j + slopes[j]
        assert summary[name]['initial'] == pytest.approx(start)
        assert summary[name]['final'] == pytest.approx(end)
        assert summary[name]['min'] == pytest.approx(min(start, end))
        assert summary[name]['max'] == pytest.approx(max(start, end))


def test_gain_summary_range_covers_an_interior_peak():
    gains = np.zeros((5, 8))
    gains[:, 4] = [1.0, 3.0, -2.0, 0.5, 1.5]
    assert metrics.gain_summary(gains)['w_z'] == {
        'initial': 1.0, 'final': 1.5, 'min': -2.0, 'max': 3.0}


def test_gain_names_order():
    assert metrics.GAIN_NAMES == ('eps_z', 'eps_phi', 'eps_theta', 'eps_psi', 'w_z', 'w_phi',
                                  'w_theta', 'w_psi')


# --- evaluate ------------------------------------------------------------------------------


def assert_plain(value, where='result'):
    """Assert that ``value`` holds only dicts with str keys, lists, float, int and None."""
    if isinstance(value, dict):
        for key, item in value.items():
            assert isinstance(key, str), where
            assert_plain(item, f'{where}[{key!r}]')
    elif isinstance(value, list):
        for i, item in enumerate(value):
            assert_plain(item, f'{where}[{i}]')
    else:
        assert value is None or type(value) in (float, int), f'{where}: {type(value)}'


@pytest.mark.parametrize('t0', [0.0, 17.25])
def test_evaluate_round_trips_through_json(t0):
    log = make_log(t0=t0)
    result = metrics.evaluate(log, mass=0.65, rotor_speed_max=838.0, transient=5.0)
    assert_plain(result)
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    assert set(result) == {'duration', 'samples', 'tracking', 'oscillation', 'chattering',
                           'control_effort', 'saturation', 'gains'}
    assert result['duration'] == pytest.approx(10.0)
    assert result['samples'] == 1001
    assert result['tracking']['after_transient']['rmse_z'] == pytest.approx(0.01)
    assert result['tracking']['all']['rmse_yaw'] == pytest.approx(0.1)
    # U1 oscillates all the time with RMS 0.21 N > 0.025 * 0.65 * 9.81 = 0.16 N.
    assert result['oscillation']['u1']['seconds'] == 10.0
    assert result['oscillation']['z_error']['seconds'] == 0.0
    assert result['saturation']['per_rotor'] == pytest.approx([0.0, 10.01, 10.01, 0.0])
    assert result['gains']['w_psi']['final'] == pytest.approx(8.0)
    assert result['chattering']['u3'] == 0.0
    assert result['control_effort']['u4']['rms'] == pytest.approx(0.002)


def test_evaluate_matches_the_individual_metrics():
    log = make_log()
    result = metrics.evaluate(log, mass=1.0)
    assert result['tracking'] == metrics.tracking_errors(
        log['t'], log['position'], log['position_ref'], log['yaw'], log['yaw_ref'])
    assert result['oscillation'] == metrics.oscillation_report(
        log['t'], log['thrust_torques'][:, 0],
        log['position_ref'][:, 2] - log['position'][:, 2], 1.0)
    assert result['chattering'] == metrics.chattering(log['t'], log['thrust_torques'])


def test_evaluate_optional_parts_are_none():
    result = metrics.evaluate(make_log(with_gains=False), mass=0.65)
    assert result['saturation'] is None
    assert result['gains'] is None
    assert 'null' in json.dumps(result, allow_nan=False)


def test_evaluate_accepts_lists_and_ignores_extra_keys():
    log = {key: value.tolist() for key, value in make_log(n=300).items()}
    log['comment'] = 'not an array'
    result = metrics.evaluate(log, mass=0.65)
    assert result['samples'] == 300


def test_evaluate_with_a_short_log_has_null_after_transient():
    result = metrics.evaluate(make_log(n=2), mass=0.65)
    assert result['duration'] == pytest.approx(DT)
    assert result['oscillation']['u1']['seconds'] == 0.0
    assert result['tracking']['after_transient']['rmse_3d'] is None
    json.dumps(result, allow_nan=False)


# --- validation ----------------------------------------------------------------------------


ALL_KEYS = tuple(metrics.LOG_SHAPES) + ('gains',)


def assert_rejected(log, key, **kwargs):
    """Assert that evaluate raises a one-line ValueError naming ``key``."""
    kwargs.setdefault('mass', 0.65)
    with pytest.raises(ValueError, match=re.escape(repr(key))) as info:
        metrics.evaluate(log, **kwargs)
    assert '\n' not in str(info.value)


@pytest.mark.parametrize('key', tuple(metrics.LOG_SHAPES))
def test_a_missing_key_is_rejected(key):
    log = make_log(n=20)
    del log[key]
    assert_rejected(log, key)


@pytest.mark.parametrize('key', ALL_KEYS)
@pytest.mark.parametrize('change', ['extra_column', 'missing_column', 'extra_axis',
                                    'scalar'])
def test_a_wrong_shape_is_rejected(key, change):
    log = make_log(n=20)
    value = log[key]
    if change == 'extra_column':
        value = np.concatenate([value.reshape(20, -1), np.zeros((20, 1))], axis=1)
    elif change == 'missing_column':
        value = value.reshape(20, -1)[:, :-1]
    elif change == 'extra_axis':
        value = value[..., None]
    else:
        value = np.float64(1.0)
    log[key] = value
    assert_rejected(log, key)


@pytest.mark.parametrize('key', ALL_KEYS[1:])
@pytest.mark.parametrize('length', [19, 21])
def test_a_mismatched_length_is_rejected(key, length):
    log = make_log(n=20)
    log[key] = make_log(n=length)[key]
    assert_rejected(log, key)


@pytest.mark.parametrize('n', [0, 1])
def test_fewer_than_two_samples_are_rejected(n):
    assert_rejected(make_log(n=n), 't')


@pytest.mark.parametrize('index, value', [(5, 0.04), (5, 0.03), (19, 0.0), (0, 1.0)])
def test_non_increasing_time_is_rejected(index, value):
    log = make_log(n=20)
    log['t'][index] = value
    assert_rejected(log, 't')


@pytest.mark.parametrize('key', ALL_KEYS)
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_rejected(key, bad):
    log = make_log(n=20)
    log[key] = log[key].copy()
    log[key].flat[7] = bad
    assert_rejected(log, key)


@pytest.mark.parametrize('key', ALL_KEYS)
def test_non_numeric_values_are_rejected(key):
    log = make_log(n=20)
    log[key] = np.full(log[key].shape, 'x', dtype=object)
    assert_rejected(log, key)


@pytest.mark.parametrize('name, kwargs', [
    ('mass', {'mass': 0.0}), ('mass', {'mass': -1.0}), ('mass', {'mass': math.nan}),
    ('gravity', {'gravity': 0.0}), ('rotor_speed_max', {'rotor_speed_max': -5.0}),
    ('rotor_speed_max', {'rotor_speed_max': 'fast'})])
def test_bad_physical_constants_are_rejected(name, kwargs):
    kwargs.setdefault('mass', 0.65)
    with pytest.raises(ValueError, match=name):
        metrics.evaluate(make_log(n=20), **kwargs)


def test_a_log_that_is_not_a_mapping_is_rejected():
    with pytest.raises(ValueError, match='mapping'):
        metrics.evaluate([1, 2, 3], mass=0.65)


# --- paper reference -----------------------------------------------------------------------


def test_paper_table4():
    assert metrics.PAPER_TABLE4 == {
        'circle': {'smc': 52.0, 'smc_nn': 10.0},
        'spiral': {'smc': 51.0, 'smc_nn': 9.0},
        'lemniscate': {'smc': 54.0, 'smc_nn': 25.0},
    }
    for row in metrics.PAPER_TABLE4.values():
        assert row['smc_nn'] < row['smc'] <= 60.0


def test_saturation_reads_the_commands_when_the_log_has_them():
    # A motor lag: the applied speeds trail the command and never reach w_max, the
    # command does; what a bag records (the command) and fly() give the same figure.
    log = make_log()
    command = log['rotor_speeds'].copy()
    log['rotor_speeds'] = np.full_like(command, 500.0)
    without = metrics.evaluate(log, mass=0.65, rotor_speed_max=838.0)
    log['rotor_command'] = command
    result = metrics.evaluate(log, mass=0.65, rotor_speed_max=838.0)
    assert without['saturation']['any'] == 0.0
    assert result['saturation']['per_rotor'] == pytest.approx([0.0, 10.01, 10.01, 0.0])
    log['rotor_command'] = command[:-1]
    with pytest.raises(ValueError, match='rotor_command'):
        metrics.evaluate(log, mass=0.65, rotor_speed_max=838.0)
