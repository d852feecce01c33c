"""quad_smc_nn.analysis.metrics: tracking errors, on signals with known answers."""

import json
import math

from metric_signals import uniform_time
import numpy as np
import pytest
from quad_smc_nn.analysis import metrics
from quad_smc_nn.core import ops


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
    assert ops.wrap_angle(np.asarray(angle, dtype=float)) == pytest.approx(wrapped)
    assert ops.wrap_angle(angle) == pytest.approx(wrapped)  # a float too
    assert -math.pi <= ops.wrap_angle(angle) < math.pi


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
