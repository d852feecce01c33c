"""
Offline flight metrics: tracking, oscillation time (Table 4), chattering, effort, saturation.

Everything here works on a flight log, a mapping of numpy arrays sampled at the
control rate (SPEC section 8); see :data:`LOG_SHAPES` for its keys. The module
is pure numpy, so the evaluation command line, the tests and a notebook all
compute the very same numbers from an MCAP file.
"""

from collections.abc import Mapping
import math

import numpy as np
from quad_smc_nn.core import ops
from quad_smc_nn.core.controllers import GAIN_NAMES

CHANNEL_NAMES = ('u1', 'u2', 'u3', 'u4')

# Shape of each log entry; None stands for the number of samples K.
LOG_SHAPES = {
    't': (None,),
    'position': (None, 3),
    'position_ref': (None, 3),
    'yaw': (None,),
    'yaw_ref': (None,),
    'thrust_torques': (None, len(CHANNEL_NAMES)),
    'rotor_speeds': (None, 4),
}
# 'rotor_command': the clipped commands; the saturation time reads them when the log has
# them (with a motor lag the applied 'rotor_speeds' trail the command and rarely reach
# w_max), so a bag (which records the command) and fly() give the same figure.
OPTIONAL_LOG_SHAPES = {'gains': (None, len(GAIN_NAMES)), 'rotor_command': (None, 4)}

# Seconds of oscillation in the paper's Table 4 (disturbances A = B = C = D = 0.8).
PAPER_TABLE4 = {
    'circle': {'smc': 52.0, 'smc_nn': 10.0},
    'spiral': {'smc': 51.0, 'smc_nn': 9.0},
    'lemniscate': {'smc': 54.0, 'smc_nn': 25.0},
}

U1_THRESHOLD_PER_WEIGHT = 0.025  # theta for U1 = 0.025 m g (SPEC section 8)
Z_ERROR_THRESHOLD = 0.005  # m
SENSITIVITY_FACTORS = (0.5, 1.0, 2.0)

# Detrended residuals this small relative to the window's level are rounding noise, not signal.
_RESIDUAL_RTOL = 1e-10
# Relative tolerance for calling a time base uniform and a window a whole number of samples.
_UNIFORM_RTOL = 1e-6


def _error_stats(position_error, yaw_error):
    """Return RMSE and max absolute error per axis, in 3D and in yaw, as plain floats."""
    stats = {}
    for axis, name in enumerate('xyz'):
        stats[f'rmse_{name}'] = float(np.sqrt(np.mean(position_error[:, axis] ** 2)))
    distance_sq = np.sum(position_error ** 2, axis=1)
    stats['rmse_3d'] = float(np.sqrt(np.mean(distance_sq)))
    for axis, name in enumerate('xyz'):
        stats[f'max_{name}'] = float(np.max(np.abs(position_error[:, axis])))
    stats['max_3d'] = float(np.sqrt(np.max(distance_sq)))
    stats['rmse_yaw'] = float(np.sqrt(np.mean(yaw_error ** 2)))
    stats['max_yaw'] = float(np.max(np.abs(yaw_error)))
    return stats


def tracking_errors(t, position, position_ref, yaw, yaw_ref, transient=10.0):
    """
    Return tracking RMSE and max error over the whole run and after the transient.

    The error is actual minus desired; the yaw error is wrapped to [-pi, pi)
    first, so 2 pi - 0.1 rad against 0 is an error of 0.1 rad. 'after_transient'
    uses the samples with ``t >= t[0] + transient``; when there are none its
    values are all None (JSON null), never NaN.

    Returns ``{'all': stats, 'after_transient': stats}`` where each ``stats``
    has rmse_x, rmse_y, rmse_z, rmse_3d, max_x, max_y, max_z, max_3d (m) and
    rmse_yaw, max_yaw (rad); the 3D values use the Euclidean distance.
    """
    t = np.asarray(t, dtype=float)
    position_error = np.asarray(position, dtype=float) - np.asarray(position_ref, dtype=float)
    yaw_error = ops.wrap_angle(np.asarray(yaw, dtype=float) - np.asarray(yaw_ref, dtype=float))
    result = {'all': _error_stats(position_error, yaw_error)}
    late = t - t[0] >= transient
    if np.any(late):
        result['after_transient'] = _error_stats(position_error[late], yaw_error[late])
    else:
        result['after_transient'] = dict.fromkeys(result['all'])
    return result


def _window_index(t, window):
    """
    Return (index of each sample's window, number of complete windows).

    Each sample stands for the interval up to the next one (the last for the
    median interval), so samples 0, 0.01, ..., 9.99 cover ten whole 1 s windows.
    Samples outside the complete windows get the index ``n_windows``.
    """
    dt = np.diff(t)
    dt_median = float(np.median(dt))
    span = t[-1] - t[0] + dt_median
    n_windows = int(math.floor(span / window + _UNIFORM_RTOL))
    per_window = window / dt_median
    uniform = (np.all(np.abs(dt - dt_median) <= _UNIFORM_RTOL * dt_median)
               and abs(per_window - round(per_window)) <= _UNIFORM_RTOL * per_window)
    if uniform:
        # Integer arithmetic: a sample on a window edge cannot land in the wrong window.
        index = np.arange(t.size) // int(round(per_window))
    else:
        edges = t[0] + window * np.arange(n_windows + 1)
        index = np.searchsorted(edges, t + _UNIFORM_RTOL * dt_median, side='right') - 1
    return np.minimum(index, n_windows), n_windows


def oscillation_time(t, signal, threshold, window=1.0, min_crossings=4):
    """
    Return the seconds of oscillation of ``signal``, as in the paper's Table 4.

    [t[0], t[-1]] is cut into consecutive windows of ``window`` seconds (only
    complete windows count; each sample covers the interval up to the next, the
    last one the median interval). In each window the least-squares line is
    removed; the window oscillates when the RMS of the residual exceeds
    ``threshold`` and the residual changes sign at least ``min_crossings`` times
    (exact zeros are skipped: +, 0, - is one crossing). The result is the number
    of oscillating windows times ``window``. ``t`` must be strictly increasing
    with at least 2 samples; sampling need not be uniform.
    """
    if not window > 0.0:
        raise ValueError(f'window must be positive, got {window!r}')
    t = np.asarray(t, dtype=float)
    y = np.asarray(signal, dtype=float)
    index, n_windows = _window_index(t, window)
    inside = index < n_windows
    index, x, y = index[inside], t[inside] - t[0], y[inside]
    if n_windows == 0:
        return 0.0

    def per_window_sum(values):
        return np.bincount(index, weights=values, minlength=n_windows)

    count = np.bincount(index, minlength=n_windows).astype(float)
    occupied = count > 0
    safe_count = np.where(occupied, count, 1.0)
    x_mean = per_window_sum(x) / safe_count
    y_mean = per_window_sum(y) / safe_count
    xc = x - x_mean[index]
    yc = y - y_mean[index]
    sxx = per_window_sum(xc * xc)
    slope = np.divide(per_window_sum(xc * yc), sxx, out=np.zeros(n_windows), where=sxx > 0.0)
    residual = yc - slope[index] * xc
    level = np.abs(y_mean) + np.sqrt(per_window_sum(yc * yc) / safe_count)
    residual[np.abs(residual) <= _RESIDUAL_RTOL * level[index]] = 0.0
    rms = np.sqrt(per_window_sum(residual * residual) / safe_count)

    nonzero = residual != 0.0
    sign, sign_window = np.sign(residual[nonzero]), index[nonzero]
    crossing = (sign[1:] != sign[:-1]) & (sign_window[1:] == sign_window[:-1])
    crossings = np.bincount(sign_window[1:][crossing], minlength=n_windows)

    oscillating = occupied & (rms > threshold) & (crossings >= min_crossings)
    return float(np.count_nonzero(oscillating) * window)


def oscillation_report(t, thrust, z_error, mass, gravity=9.81, factors=SENSITIVITY_FACTORS):
    """
    Return the oscillation time of U1 (primary) and of the z error (secondary).

    The thresholds are 0.025 m g N for U1 and 0.005 m for the z error. Each entry
    holds 'threshold', 'seconds' at that threshold and 'sensitivity', the seconds
    at ``factor * threshold`` keyed by ``str(factor)`` (e.g. '0.5', '1.0', '2.0').
    """
    signals = {
        'u1': (thrust, U1_THRESHOLD_PER_WEIGHT * mass * gravity),
        'z_error': (z_error, Z_ERROR_THRESHOLD),
    }
    report = {}
    for name, (signal, threshold) in signals.items():
        report[name] = {
            'threshold': float(threshold),
            'seconds': oscillation_time(t, signal, threshold),
            'sensitivity': {
                str(float(factor)): oscillation_time(t, signal, factor * threshold)
                for factor in factors},
        }
    return report


def chattering(t, thrust_torques):
    """
    Return, per channel 'u1'..'u4', the total variation of U per second.

    Total variation is ``sum |U[k+1] - U[k]|``; it is divided by the duration
    ``t[-1] - t[0]``. A square wave toggling between -a and +a n times per
    second gives 2 a n.
    """
    t = np.asarray(t, dtype=float)
    variation = np.sum(np.abs(np.diff(np.asarray(thrust_torques, dtype=float), axis=0)), axis=0)
    duration = t[-1] - t[0]
    return {name: float(value / duration) for name, value in zip(CHANNEL_NAMES, variation)}


def control_effort(t, thrust_torques):
    """
    Return, per channel 'u1'..'u4', the 'rms' of U and 'integral_abs', the integral of |U| dt.

    The integral uses the trapezoid rule over the sample times.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(thrust_torques, dtype=float)
    rms = np.sqrt(np.mean(u ** 2, axis=0))
    integral_abs = np.trapezoid(np.abs(u), t, axis=0)
    return {name: {'rms': float(r), 'integral_abs': float(i)}
            for name, r, i in zip(CHANNEL_NAMES, rms, integral_abs)}


def commanded_speeds(log) -> np.ndarray:
    """Return the log's rotor commands: 'rotor_command', else 'rotor_speeds' (no lag)."""
    return np.asarray(log['rotor_command'] if 'rotor_command' in log else log['rotor_speeds'],
                      dtype=float)


def saturation_time(t, rotor_speeds, rotor_speed_max, rel_tol=1e-6):
    """
    Return the seconds during which rotors are saturated, high or at zero.

    A rotor is saturated when its speed is ``>= rotor_speed_max * (1 - rel_tol)``
    or ``<= rotor_speed_max * rel_tol``. Each sample counts for the interval up
    to the next one; the last sample counts for the median interval. Returns
    ``{'any': seconds with at least one rotor saturated, 'per_rotor': [s, ...]}``.
    """
    t = np.asarray(t, dtype=float)
    speeds = np.asarray(rotor_speeds, dtype=float)
    dt = np.diff(t)
    dt = np.append(dt, np.median(dt))
    saturated = ((speeds >= rotor_speed_max * (1.0 - rel_tol))
                 | (speeds <= rotor_speed_max * rel_tol))
    return {
        'any': float(np.sum(dt[np.any(saturated, axis=1)])),
        'per_rotor': [float(s) for s in dt @ saturated],
    }


def gain_summary(gains):
    """
    Return, per adaptive gain in GAIN_NAMES, its 'initial', 'final', 'min' and 'max' value.

    ``gains`` is a (K, 8) array whose columns follow GAIN_NAMES.
    """
    gains = np.asarray(gains, dtype=float)
    return {
        name: {
            'initial': float(column[0]),
            'final': float(column[-1]),
            'min': float(np.min(column)),
            'max': float(np.max(column)),
        }
        for name, column in zip(GAIN_NAMES, gains.T)
    }


def _checked_array(log, key, shape, n_samples=None):
    """
    Return ``log[key]`` as a float array after checking its shape, length and values.

    ``shape`` uses None for the sample axis, whose length must be ``n_samples``
    (any length when ``n_samples`` is None).
    """
    try:
        value = np.asarray(log[key], dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f'log[{key!r}] is not a numeric array: {error}') from None
    if value.ndim != len(shape) or value.shape[1:] != shape[1:]:
        dims = ['K' if n is None else str(n) for n in shape]
        wanted = '(' + ', '.join(dims) + (',)' if len(dims) == 1 else ')')
        raise ValueError(f'log[{key!r}] must have shape {wanted}, got {value.shape}')
    if n_samples is not None and value.shape[0] != n_samples:
        raise ValueError(
            f"log[{key!r}] has {value.shape[0]} samples but log['t'] has {n_samples}")
    if not np.all(np.isfinite(value)):
        raise ValueError(f'log[{key!r}] contains non-finite values (NaN or inf)')
    return value


def validate_log(log):
    """
    Return the log's arrays as float numpy arrays, or raise ValueError naming the bad key.

    Checks: each key of LOG_SHAPES is present (and 'gains' if given), shapes and
    sample counts agree, ``t`` has at least 2 strictly increasing samples, and
    every value is finite. Keys not listed are ignored.
    """
    if not isinstance(log, Mapping):
        raise ValueError(f'log must be a mapping of arrays, got {type(log).__name__}')
    for key in LOG_SHAPES:
        if key not in log:
            raise ValueError(f'log is missing the key {key!r}')
    t = _checked_array(log, 't', LOG_SHAPES['t'])
    if t.size < 2:
        raise ValueError(f"log['t'] needs at least 2 samples, got {t.size}")
    if not np.all(np.diff(t) > 0.0):
        raise ValueError("log['t'] must be strictly increasing")
    shapes = dict(LOG_SHAPES)
    shapes.update({key: shape for key, shape in OPTIONAL_LOG_SHAPES.items() if key in log})
    return {key: _checked_array(log, key, shape, t.size) for key, shape in shapes.items()}


def _positive(name, value):
    """Return ``value`` as a float, or raise ValueError unless it is finite and positive."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be finite and positive, got {value!r}')
    return value


def evaluate(log, mass, gravity=9.81, rotor_speed_max=None, transient=10.0):
    """
    Return every metric of one flight as a JSON-serialisable nested dict.

    ``log`` maps the keys of LOG_SHAPES (and optionally 'gains') to arrays;
    ``mass`` (kg) and ``gravity`` (m/s^2) set the U1 oscillation threshold. The
    result has 'duration' (s), 'samples', 'tracking', 'oscillation' (U1 and the
    z error ``position_ref[:, 2] - position[:, 2]``), 'chattering',
    'control_effort', 'saturation' (of the rotor commands; None unless
    ``rotor_speed_max`` is given)
    and 'gains' (None when the log has none), holding only plain floats, ints,
    None, lists and dicts. Raises ValueError naming the key of a bad log.
    """
    arrays = validate_log(log)
    mass = _positive('mass', mass)
    gravity = _positive('gravity', gravity)
    t = arrays['t']
    thrust_torques = arrays['thrust_torques']
    saturation = None
    if rotor_speed_max is not None:
        saturation = saturation_time(
            t, commanded_speeds(arrays), _positive('rotor_speed_max', rotor_speed_max))
    z_error = arrays['position_ref'][:, 2] - arrays['position'][:, 2]
    return {
        'duration': float(t[-1] - t[0]),
        'samples': int(t.size),
        'tracking': tracking_errors(
            t, arrays['position'], arrays['position_ref'], arrays['yaw'], arrays['yaw_ref'],
            transient=transient),
        'oscillation': oscillation_report(
            t, thrust_torques[:, 0], z_error, mass, gravity=gravity),
        'chattering': chattering(t, thrust_torques),
        'control_effort': control_effort(t, thrust_torques),
        'saturation': saturation,
        'gains': gain_summary(arrays['gains']) if 'gains' in arrays else None,
    }
