"""quad_smc_nn.analysis.metrics: oscillation time (Table 4), on signals with known answers."""

import math

from metric_signals import burst, DT, uniform_time
import numpy as np
import pytest
from quad_smc_nn.analysis import metrics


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
