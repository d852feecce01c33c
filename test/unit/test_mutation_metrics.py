"""
Metrics at their edges: input precision, window bookkeeping, thresholds, messages.

Written for the mutation run (docs/mutation.md) but ordinary fast tests. Every
expected value is built into the signal (SPEC 8's definitions: 1 s windows,
linear detrend, RMS above theta and at least 4 sign changes, exact zeros
skipped), never taken from the code's output.
"""

import math
import warnings

import numpy as np
import pytest
from quad_smc_nn.analysis import metrics

RNG = np.random.default_rng(17)


# --- Double precision whatever the input type ----------------------------------------------

def single_precision_log(n=700):
    """Return (t, U, rotor speeds, position, position_ref) held as float32 arrays."""
    # A first step from 0.001 s to 0.5 s: its float32 difference is rounded (later ones
    # are exact), so integrals and durations computed in float32 would be off.
    t = np.concatenate([[0.001], 0.5 + 0.0137 * np.arange(n - 1)]).astype(np.float32)
    u = RNG.normal(3.3, 1.7, (n, 4)).astype(np.float32)
    speeds = RNG.uniform(0.0, 800.0, (n, 4)).astype(np.float32)
    speeds[::7, 1] = 800.0
    position = RNG.normal(0.0, 1.3, (n, 3)).astype(np.float32)
    reference = RNG.normal(0.0, 1.1, (n, 3)).astype(np.float32)
    return t, u, speeds, position, reference


def doubles(*arrays):
    """Return float64 copies (the same numbers, exactly)."""
    return [a.astype(np.float64) for a in arrays]


def assert_same(got, want):
    """Assert nested results agree to 1e-13 (float32 arithmetic would differ by ~1e-7)."""
    if isinstance(want, dict):
        assert got.keys() == want.keys()
        for key in want:
            assert_same(got[key], want[key])
    elif isinstance(want, list):
        assert len(got) == len(want)
        for g, w in zip(got, want):
            assert_same(g, w)
    else:
        assert got == pytest.approx(want, rel=1e-13, abs=1e-13)


def test_chattering_effort_and_saturation_of_float32_logs_are_computed_in_double():
    t, u, speeds, _, _ = single_precision_log()
    t64, u64, speeds64 = doubles(t, u, speeds)
    assert_same(metrics.chattering(t, u), metrics.chattering(t64, u64))
    assert_same(metrics.control_effort(t, u), metrics.control_effort(t64, u64))
    assert_same(metrics.saturation_time(t, speeds, 800.0),
                metrics.saturation_time(t64, speeds64, 800.0))


def test_tracking_of_a_float32_log_is_computed_in_double():
    t, _, _, position, reference = single_precision_log()
    yaw, yaw_ref = position[:, 0] * 2.0, reference[:, 1] * 2.0
    got = metrics.tracking_errors(t, position, reference, yaw, yaw_ref, transient=4.0)
    want = metrics.tracking_errors(*doubles(t, position, reference, yaw, yaw_ref),
                                   transient=4.0)
    assert_same(got, want)


def test_a_float32_time_base_cuts_the_transient_on_the_double_values():
    # float32(10.2) - float32(0.2) is 9.9999998 in double but rounds to 10.0 in float32.
    t = np.array([0.2, 5.0, 10.2, 12.0], dtype=np.float32)
    position = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    after = metrics.tracking_errors(t, position, np.zeros((4, 3)), np.zeros(4), np.zeros(4),
                                    transient=10.0)['after_transient']
    assert after['max_x'] == 0.0  # only the sample at 12.0 s is after the transient


# --- Window bookkeeping --------------------------------------------------------------------

def burst_windows(t, windows, amplitude=1.0, frequency=5.0):
    """Return a 5 Hz sine that is on only in the given 1 s windows (counted from t[0])."""
    local = t - t[0]
    on = np.isin(np.floor(local + 1e-9).astype(int), windows)
    return np.where(on, amplitude * np.sin(2.0 * math.pi * frequency * local), 0.0)


def test_an_incomplete_last_window_never_counts_whatever_the_start_time():
    t = 42.0 + 0.01 * np.arange(250)  # 2.5 s: two complete windows and half of a third
    signal = burst_windows(t, [1, 2])
    assert metrics.oscillation_time(t, signal, 0.1) == 1.0


def test_a_single_window_can_oscillate():
    t = 0.01 * np.arange(100)
    assert metrics.oscillation_time(t, np.sin(2.0 * math.pi * 5.0 * t), 0.1) == 1.0


def test_non_uniform_sampling_with_a_whole_number_median_step_uses_the_times():
    # 10 s at 100 Hz, then 5 s at 40 Hz: the median step is 0.01 s, but the last 200
    # samples are not 100 per window. 14 complete windows (the last sample covers the
    # median step only, up to 14.985 s).
    t = np.concatenate([0.01 * np.arange(1000), 10.0 + 0.025 * np.arange(200)])
    assert metrics.oscillation_time(t, burst_windows(t, [12]), 0.1) == 1.0
    assert metrics.oscillation_time(t, burst_windows(t, [12, 13]), 0.1) == 2.0
    assert metrics.oscillation_time(t, burst_windows(t, [14]), 0.1) == 0.0


def test_a_gap_in_the_log_leaves_an_empty_window_that_does_not_oscillate():
    t = np.concatenate([0.01 * np.arange(100), 2.0 + 0.01 * np.arange(100), [4.5]])
    signal = np.sin(2.0 * math.pi * 5.0 * t)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # and no division by an empty window
        assert metrics.oscillation_time(t, signal, 0.1) == 2.0  # [0, 1) and [2, 3), not [1, 2)


def test_sparse_samples_are_detrended_too():
    # 10 samples per window: a steep ramp plus a +-0.2 alternation. Detrended it is the
    # alternation (9 sign changes, RMS 0.2); the ramp alone would cross zero once.
    t = 0.1 * np.arange(30)
    signal = 50.0 * t + 0.2 * (-1.0) ** np.arange(30)
    assert metrics.oscillation_time(t, signal, 0.1) == 3.0


# --- Thresholds and crossings --------------------------------------------------------------

def blocks(pattern, per_block=16, amplitude=0.5):
    """Return one 1 s window (128 samples at dt = 1/128) of +-amplitude blocks."""
    return amplitude * np.repeat(np.asarray(pattern, dtype=float), per_block)


def test_four_sign_changes_are_enough_by_default():
    # + - - + + - - +: mean zero, symmetric (flat fit), exactly 4 sign changes, RMS 0.5.
    t = np.arange(256) / 128.0
    signal = np.tile(blocks([1, -1, -1, 1, 1, -1, -1, 1]), 2)
    assert metrics.oscillation_time(t, signal, 0.4) == 2.0
    assert metrics.oscillation_time(t, signal, 0.4, min_crossings=5) == 0.0


def test_the_rms_must_exceed_the_threshold():
    t = np.arange(128) / 128.0
    signal = blocks([1, -1, -1, 1, 1, -1, -1, 1])  # residual exactly +-0.5, RMS exactly 0.5
    assert metrics.oscillation_time(t, signal, 0.5) == 0.0
    assert metrics.oscillation_time(t, signal, np.nextafter(0.5, 0.0)) == 1.0


@pytest.mark.parametrize('epsilon', [0.25, 3.0])
def test_isolated_spikes_on_a_flat_signal_are_two_sign_changes(epsilon):
    # -e at 10 and 89, +e at 30 and 69 (symmetric, mean zero): the exact zeros between
    # them are skipped, so the signs are -, +, +, -: 2 changes, not an oscillation.
    signal = np.zeros(100)
    signal[[10, 89]], signal[[30, 69]] = -epsilon, epsilon
    t = 0.01 * np.arange(100)
    assert metrics.oscillation_time(t, signal, 0.1 * epsilon) == 0.0
    assert metrics.oscillation_time(t, signal, 0.1 * epsilon, min_crossings=2) == 1.0


@pytest.mark.parametrize('scale', [1.0, 1e3, 1e6])
def test_a_steep_zero_mean_line_never_oscillates_even_at_threshold_zero(scale):
    t = 0.01 * np.arange(300)
    line = scale * (t - 1.495) * 7.3  # rounding leaves residuals of ~1e-16 of the level
    assert metrics.oscillation_time(t, line, 0.0) == 0.0


@pytest.mark.parametrize('amplitude, threshold, seconds', [
    (1e-6, 1e-7, 1.0), (1e-6, 1e-6, 0.0), (1e-8, 1e-9, 0.0)])
def test_residuals_below_1e_10_of_the_level_are_rounding_noise(amplitude, threshold, seconds):
    # A 5 Hz sine on a +-1000 line: the level is |mean| + spread = 0 + 2000 * 0.2887 = 577,
    # so 1e-6 is signal (it counts when its RMS exceeds the threshold) and 1e-8 (below
    # 1e-10 * 577) is rounding noise at any threshold.
    t = 0.01 * np.arange(100)
    signal = 2000.0 * (t - 0.495) + amplitude * np.sin(2.0 * math.pi * 5.0 * t)
    assert metrics.oscillation_time(t, signal, threshold) == seconds


# --- Saturation at the bounds --------------------------------------------------------------

def test_a_rotor_exactly_at_a_bound_is_saturated():
    t = np.arange(4) * 0.5
    speeds = np.array([[800.0, 0.0, 400.0, 400.0]] * 4)
    result = metrics.saturation_time(t, speeds, 800.0, rel_tol=0.0)
    assert result == {'any': 2.0, 'per_rotor': [2.0, 2.0, 0.0, 0.0]}


# --- Messages and evaluate's wiring --------------------------------------------------------

def small_log(n=400, dt=0.01):
    """Return a valid log: a 5 Hz z reference tracked perfectly, U1 near 20 N."""
    t = dt * np.arange(n)
    ref = np.stack([np.zeros(n), np.zeros(n), 1.0 + 0.1 * np.sin(2 * math.pi * 5 * t)], axis=1)
    return {'t': t, 'position': ref.copy(), 'position_ref': ref, 'yaw': np.zeros(n),
            'yaw_ref': np.zeros(n), 'thrust_torques': np.tile([20.0, 0.0, 0.0, 0.0], (n, 1)),
            'rotor_speeds': np.full((n, 4), 500.0)}


def test_evaluate_takes_the_z_error_as_reference_minus_position():
    result = metrics.evaluate(small_log(), mass=2.0)
    assert result['oscillation']['z_error']['seconds'] == 0.0  # perfect tracking


def test_evaluate_passes_its_transient_and_gravity_on():
    log = small_log()
    log['position'][:150, 0] = 1.0
    result = metrics.evaluate(log, mass=2.0, gravity=3.7, transient=1.5)
    assert result['tracking']['after_transient']['max_x'] == 0.0
    assert result['tracking']['all']['max_x'] == 1.0
    assert result['oscillation']['u1']['threshold'] == pytest.approx(0.025 * 2.0 * 3.7)


@pytest.mark.parametrize('kwargs, name', [({'mass': -1.0}, 'mass'),
                                          ({'mass': 1.0, 'gravity': 0.0}, 'gravity'),
                                          ({'mass': 1.0, 'rotor_speed_max': 0.0},
                                           'rotor_speed_max')])
def test_a_bad_constant_is_named_first_in_its_message(kwargs, name):
    with pytest.raises(ValueError, match=f'^{name} must be finite and positive, got '):
        metrics.evaluate(small_log(), **kwargs)


@pytest.mark.parametrize('key, value, shape', [
    ('t', np.zeros((400, 2)), '(K,), got (400, 2)'),
    ('position', np.zeros(400), '(K, 3), got (400,)'),
    ('thrust_torques', np.zeros((400, 3)), '(K, 4), got (400, 3)'),
])
def test_a_wrong_shape_message_spells_out_the_wanted_shape(key, value, shape):
    log = small_log()
    log[key] = value
    with pytest.raises(ValueError) as err:
        metrics.validate_log(log)
    assert str(err.value) == f'log[{key!r}] must have shape {shape}'


def test_log_level_messages_name_the_problem():
    with pytest.raises(ValueError, match='^log must be a mapping of arrays, got list$'):
        metrics.validate_log([1, 2])
    log = small_log()
    log['t'] = log['t'][::-1].copy()
    with pytest.raises(ValueError, match=r"^log\['t'\] must be strictly increasing$"):
        metrics.validate_log(log)
