"""Signals and logs whose SPEC 8 metrics are known by construction (shared by the tests)."""

import math

import numpy as np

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
