"""Tests of quad_smc_nn.metrics on signals whose metrics are known by construction."""

import json
import math
import re

import numpy as np
import pytest

from quad_smc_nn import metrics

DT = 0.01


def uniform_time(duration, dt=DT, t0=0.0):
    """Return samples t0, t0 + dt, ... covering [t0, t0 + duration) exactly."""
    return t0 + dt * np.arange(int(round(duration / dt)))


def burst(t, start, stop, amplitude, frequency=5.0):
    """Return a sine of ``frequency`` Hz that is nonzero only for start <= t - t[0] < stop."""
    local = t - t[0]
    on = (local >= start - 1e-9) & (local < stop - 1e-9)
    return np.where(on, amplitude * np.sin(2.0 * math.pi * frequency * local), 0.0)


def make_log(n=1001, dt=DT, t0=0.0, with_gains=True):
    """Return a small, valid synthetic flight log."""
    t = t0 + dt * np.arange(n)
    ref = np.stack([np.cos(t), np.sin(t), 1.0 + 0.1 * t], axis=1)
    log = {
        't': t,
        'position': ref + 0.01,
        'position_ref': ref,
        'yaw': 0.2 * np.ones(n),
        'yaw_ref': 0.1 * np.ones(n),
        'thrust_torques': np.stack(
            [5.0 + 0.3 * np.sin(2 * math.pi * 5 * t), 0.01 * np.cos(t), np.zeros(n),
             -0.002 * np.ones(n)], axis=1),
        'rotor_speeds': np.tile([400.0, 838.0, 0.0, 500.0], (n, 1)),
    }
    if with_gains:
        log['gains'] = np.linspace(0.0, 1.0, n)[:, None] + np.arange(8.0)
    return log


# --- tracking_errors -----------------------------------------------------------------------


def tracking(t, error, yaw_error=None, transient=10.0):
    """Return tracking_errors for a position error over a zero reference."""
    zeros = np.zeros_like(error)
    yaw_error = np.zeros(t.size) if yaw_error is None else yaw_error
    return metrics.tracking_errors(t, error, zeros, yaw_error, np.zeros(t.size), transient)


@pytest.mark.parametrize('offset', [(0.1, 0.0, 0.0), (0.0, -0.2, 0.0), (0.3, -0.4, 1.2),
                                    (-1.0, -2.0, 2.0)])
def test_rmse_and_max_of_a_constant_offset_equal_the_offset(offset):
    t = uniform_time(20.0)
    error = np.tile(offset, (t.size, 1))
    stats = tracking(t, error)
    norm = math.sqrt(sum(o * o for o in offset))
    for part in ('all', 'after_transient'):
        for axis, value in zip('xyz', offset):
            assert stats[part][f'rmse_{axis}'] == pytest.approx(abs(value))
            assert stats[part][f'max_{axis}'] == pytest.approx(abs(value))
        assert stats[part]['rmse_3d'] == pytest.approx(norm)
        assert stats[part]['max_3d'] == pytest.approx(norm)


@pytest.mark.parametrize('amplitude', [0.01, 0.5, 3.0])
@pytest.mark.parametrize('axis', [0, 1, 2])
def test_rmse_of_a_sine_over_whole_periods_is_amplitude_over_root_two(amplitude, axis):
    t = uniform_time(8.0)  # 0.5 Hz: four whole periods, peaks on samples
    error = np.zeros((t.size, 3))
    error[:, axis] = amplitude * np.sin(math.pi * t)
    stats = tracking(t, error)['all']
    name = 'xyz'[axis]
    assert stats[f'rmse_{name}'] == pytest.approx(amplitude / math.sqrt(2.0))
    assert stats['rmse_3d'] == pytest.approx(amplitude / math.sqrt(2.0))
    assert stats[f'max_{name}'] == pytest.approx(amplitude)
    assert stats['max_3d'] == pytest.approx(amplitude)


def test_rmse_3d_is_the_root_mean_squared_euclidean_distance():
    t = uniform_time(2.0)
    error = np.zeros((t.size, 3))
    half = t.size // 2
    error[:half] = (3.0, 4.0, 0.0)  # distance 5
    error[half:] = (0.0, 0.0, 1.0)  # distance 1
    stats = tracking(t, error)['all']
    assert stats['rmse_3d'] == pytest.approx(math.sqrt((25.0 + 1.0) / 2.0))
    assert stats['max_3d'] == pytest.approx(5.0)
    assert stats['max_z'] == pytest.approx(1.0)


@pytest.mark.parametrize('spike', [-2.5, 0.7])
def test_max_error_finds_a_single_spike(spike):
    t = uniform_time(20.0)
    error = np.full((t.size, 3), 0.001)
    error[1500, 1] = spike
    stats = tracking(t, error)
    for part in ('all', 'after_transient'):
        assert stats[part]['max_y'] == pytest.approx(abs(spike))
        assert stats[part]['max_x'] == pytest.approx(0.001)


@pytest.mark.parametrize('yaw, yaw_ref, expected', [
    (2 * math.pi - 0.1, 0.0, 0.1),
    (0.0, 2 * math.pi - 0.1, 0.1),
    (-2 * math.pi + 0.1, 0.0, 0.1),
    (math.pi - 0.05, -math.pi + 0.05, 0.1),
    (10 * math.pi + 0.3, 0.0, 0.3),
    (0.25, -0.25, 0.5),
    (math.pi, 0.0, math.pi),
])
def test_yaw_error_is_wrapped(yaw, yaw_ref, expected):
    n = 50
    t = uniform_time(0.5)
    stats = metrics.tracking_errors(
        t, np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, yaw), np.full(n, yaw_ref))['all']
    assert stats['rmse_yaw'] == pytest.approx(expected)
    assert stats['max_yaw'] == pytest.approx(expected)


@pytest.mark.parametrize('angle, wrapped', [
    (0.0, 0.0), (math.pi, -math.pi), (-math.pi, -math.pi), (3 * math.pi / 2, -math.pi / 2),
    (-3 * math.pi / 2, math.pi / 2), (7.0, 7.0 - 2 * math.pi)])
def test_wrap_angle_lands_in_minus_pi_to_pi(angle, wrapped):
    assert metrics.wrap_angle(angle) == pytest.approx(wrapped)
    assert -math.pi <= metrics.wrap_angle(angle) < math.pi


@pytest.mark.parametrize('t0', [0.0, 5.0, 1234.5])
def test_transient_cut_excludes_a_big_early_error(t0):
    t = uniform_time(30.0, t0=t0)
    error = np.full((t.size, 3), 0.1)
    error[t - t0 < 10.0] = 100.0
    stats = tracking(t, error)
    assert stats['after_transient']['rmse_x'] == pytest.approx(0.1)
    assert stats['after_transient']['max_3d'] == pytest.approx(0.1 * math.sqrt(3.0))
    assert stats['all']['max_x'] == pytest.approx(100.0)
    assert stats['all']['rmse_x'] > 50.0


def test_transient_boundary_sample_is_included():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    error = np.zeros((4, 3))
    error[2, 0] = 1.0  # exactly at t0 + transient
    stats = tracking(t, error, transient=2.0)
    assert stats['after_transient']['max_x'] == 1.0
    assert stats['after_transient']['rmse_x'] == pytest.approx(math.sqrt(0.5))


@pytest.mark.parametrize('transient', [10.0, 100.0])
def test_nothing_after_the_transient_gives_none_not_nan(transient):
    t = uniform_time(5.0)
    stats = tracking(t, np.ones((t.size, 3)), transient=transient)
    assert set(stats['after_transient']) == set(stats['all'])
    assert all(value is None for value in stats['after_transient'].values())
    assert 'null' in json.dumps(stats, allow_nan=False)


# --- oscillation_time ----------------------------------------------------------------------


@pytest.mark.parametrize('t0', [0.0, 3.3, 1000.0])
@pytest.mark.parametrize('dt', [0.01, 0.002, 0.005])
@pytest.mark.parametrize('amplitude', [0.02, 1.0, 50.0])
def test_a_burst_above_threshold_from_3_to_8_s_oscillates_for_5_s(t0, dt, amplitude):
    t = uniform_time(10.0, dt=dt, t0=t0)
    signal = burst(t, 3.0, 8.0, amplitude)
    assert metrics.oscillation_time(t, signal, threshold=0.01) == 5.0


@pytest.mark.parametrize('amplitude', [0.0, 0.001, 0.0141])
def test_a_burst_below_threshold_gives_zero(amplitude):
    t = uniform_time(10.0)
    signal = burst(t, 3.0, 8.0, amplitude)  # RMS amplitude / sqrt(2) < 0.01
    assert metrics.oscillation_time(t, signal, threshold=0.01) == 0.0


@pytest.mark.parametrize('slope', [0.0, 1e-3, -0.7, 1.0, 50.0, -1e4])
@pytest.mark.parametrize('intercept', [0.0, 5.0, -1e3])
def test_a_linear_ramp_never_oscillates(slope, intercept):
    t = uniform_time(10.0, t0=2.0)
    ramp = intercept + slope * t
    assert metrics.oscillation_time(t, ramp, threshold=0.01) == 0.0
    # Even with no threshold and one crossing: the detrended ramp is exactly zero.
    assert metrics.oscillation_time(t, ramp, threshold=0.0, min_crossings=1) == 0.0


@pytest.mark.parametrize('phase', [0.0, 0.3, 1.0, math.pi / 2, 2.5, math.pi])
def test_a_1_hz_sine_has_too_few_crossings(phase):
    # Per 1 s window, one detrended period has 2 or 3 sign changes: at least 2 because the
    # residual is orthogonal to both 1 and t, at most 3 because a period minus a line
    # crosses zero at most three times.
    t = uniform_time(10.0)
    signal = np.sin(2.0 * math.pi * t + phase)
    assert metrics.oscillation_time(t, signal, threshold=0.01) == 0.0
    assert metrics.oscillation_time(t, signal, threshold=0.01, min_crossings=2) == 10.0


@pytest.mark.parametrize('constant, trend', [(0.0, 0.0), (9.81, 0.0), (0.0, 3.0), (-4.0, -0.5),
                                             (100.0, 20.0)])
def test_an_added_constant_and_linear_trend_change_nothing(constant, trend):
    t = uniform_time(10.0)
    signal = burst(t, 3.0, 8.0, 0.05)
    assert metrics.oscillation_time(t, signal + constant + trend * t, threshold=0.01) == 5.0


@pytest.mark.parametrize('seed', range(5))
@pytest.mark.parametrize('jitter', [0.1, 0.45])
def test_non_uniform_sampling_agrees_within_one_window(seed, jitter):
    rng = np.random.default_rng(seed)
    uniform = uniform_time(10.0)
    t = uniform + rng.uniform(-jitter, jitter, uniform.size) * DT
    t[0] = 0.0
    signal = burst(t, 3.0, 8.0, 0.05)
    seconds = metrics.oscillation_time(t, signal, threshold=0.01)
    assert abs(seconds - 5.0) <= 1.0


def test_random_sample_times_give_the_burst_duration():
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0.0, 10.0, 2000))
    t[0] = 0.0
    signal = burst(t, 3.0, 8.0, 0.05)
    assert abs(metrics.oscillation_time(t, signal, threshold=0.01) - 5.0) <= 1.0


@pytest.mark.parametrize('n_samples, expected', [(1000, 10.0), (1001, 10.0), (950, 9.0),
                                                 (351, 3.0)])
def test_only_complete_windows_count(n_samples, expected):
    # Each sample covers the interval up to the next: 0..9.99 covers ten whole windows.
    t = DT * np.arange(n_samples)
    signal = np.sin(2.0 * math.pi * 5.0 * t)
    assert metrics.oscillation_time(t, signal, threshold=0.01) == expected


def test_less_than_one_window_gives_zero():
    t = uniform_time(0.5)
    assert metrics.oscillation_time(t, np.sin(2 * math.pi * 20 * t), threshold=0.0) == 0.0


@pytest.mark.parametrize('window, expected', [(0.5, 5.0), (1.0, 6.0), (2.5, 5.0)])
def test_window_length_is_respected(window, expected):
    # With 1 s windows the burst half fills [2, 3) and [7, 8), and both oscillate.
    t = uniform_time(10.0)
    signal = burst(t, 2.5, 7.5, 0.05)
    assert metrics.oscillation_time(t, signal, 0.01, window=window) == expected


def test_exact_zeros_are_skipped_when_counting_crossings():
    # Per window: +a, then -a, then +a, with exact zeros around both switches. The pattern
    # is symmetric, so its least-squares line is zero and the residual is the pattern. With
    # zeros skipped it has 2 sign changes per window (4 if zeros counted as a sign).
    one_window = np.concatenate([np.ones(24), [0.0, 0.0], -np.ones(48), [0.0, 0.0],
                                 np.ones(24)])
    signal = np.tile(one_window, 6)
    t = DT * np.arange(signal.size)
    assert metrics.oscillation_time(t, signal, threshold=0.5, min_crossings=2) == 6.0
    assert metrics.oscillation_time(t, signal, threshold=0.5, min_crossings=3) == 0.0


@pytest.mark.parametrize('min_crossings, expected', [(1, 4.0), (8, 4.0), (9, 0.0)])
def test_crossing_count_of_a_known_square_wave(min_crossings, expected):
    # Nine alternating +-1 levels per window, symmetric about the window centre (so the
    # fitted line is flat and the mean does not flip a level): 8 sign changes per window.
    samples = np.arange(180)
    one_window = np.where((samples // 20) % 2 == 0, 1.0, -1.0)
    signal = np.tile(one_window, 4)
    t = 1.0 / 180 * np.arange(signal.size)
    assert metrics.oscillation_time(t, signal, 0.5, min_crossings=min_crossings) == expected


@pytest.mark.parametrize('seed', range(4))
def test_a_larger_threshold_never_gives_more_seconds(seed):
    rng = np.random.default_rng(seed)
    t = uniform_time(30.0)
    signal = rng.normal(0.0, 0.02, t.size) * rng.uniform(0.0, 2.0, t.size)
    signal += 0.03 * np.sin(2 * math.pi * 4 * t) * (np.sin(0.3 * t) > 0)
    thresholds = np.linspace(0.0, 0.06, 25)
    seconds = [metrics.oscillation_time(t, signal, th) for th in thresholds]
    assert all(b <= a for a, b in zip(seconds, seconds[1:]))
    assert seconds[0] > seconds[-1]


def test_oscillation_time_rejects_a_non_positive_window():
    t = uniform_time(3.0)
    with pytest.raises(ValueError, match='window'):
        metrics.oscillation_time(t, np.zeros(t.size), 0.1, window=0.0)


# --- oscillation_report --------------------------------------------------------------------


@pytest.mark.parametrize('mass, gravity', [(0.65, 9.81), (2.0, 9.81), (1.0, 1.62)])
def test_oscillation_report_thresholds_and_sensitivity(mass, gravity):
    t = uniform_time(10.0)
    theta = 0.025 * mass * gravity
    # RMS 0.75 theta: oscillates at 0.5 theta only. z error: RMS 1.5 * 5 mm, oscillates at
    # 0.5 and 1 theta but not at 2 theta.
    thrust = mass * gravity + burst(t, 2.0, 6.0, 0.75 * theta * math.sqrt(2.0))
    z_error = burst(t, 1.0, 9.0, 1.5 * 0.005 * math.sqrt(2.0))
    report = metrics.oscillation_report(t, thrust, z_error, mass, gravity=gravity)
    assert set(report) == {'u1', 'z_error'}
    assert report['u1']['threshold'] == pytest.approx(theta)
    assert report['z_error']['threshold'] == pytest.approx(0.005)
    assert report['u1']['sensitivity'] == {'0.5': 4.0, '1.0': 0.0, '2.0': 0.0}
    assert report['u1']['seconds'] == 0.0
    assert report['z_error']['sensitivity'] == {'0.5': 8.0, '1.0': 8.0, '2.0': 0.0}
    assert report['z_error']['seconds'] == 8.0


def test_oscillation_report_custom_factors():
    t = uniform_time(4.0)
    report = metrics.oscillation_report(t, np.zeros(t.size), np.zeros(t.size), 1.0,
                                        factors=(0.25, 3))
    assert list(report['u1']['sensitivity']) == ['0.25', '3.0']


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
