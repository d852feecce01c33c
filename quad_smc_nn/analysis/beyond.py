"""
Beyond the paper: what Table 4 can mean, alternative metrics, take-off and adaptation findings.

The paper's Table 4 figures for SMC-NN (10/9/25 s) do not come out of the SPEC
U1 metric on this model (it gives 0 s); the functions here compute the metrics
that could stand in for it, each labelled as not the paper's
(docs/evaluation.md#alternative-metrics-not-the-papers), the take-off figures
(demanded U1, clipped time, actual tilt against the limit) and how SMC-NN's
adaptation moves while a rotor is saturated. Pure numpy, on the logs of
:func:`quad_smc_nn.core.offline.fly` or of a bag (the same keys).
"""

import math
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np
from quad_smc_nn.analysis.metrics import (commanded_speeds, oscillation_time,
                                          U1_THRESHOLD_PER_WEIGHT)

BAND = 0.01  # m: the band of the settling and error-time metrics
HIGH_PASS_WINDOW = 0.2  # s: U1 minus its centred moving average over this (about 5 Hz up)
THRESHOLD_FACTORS = (1.0, 0.1, 0.01, 0.001)


def _dt(t):
    dt = np.diff(t)
    return np.append(dt, np.median(dt)) if dt.size else np.ones(1)


def settling_time(t, error, band=BAND) -> float:
    """Return the first time after which |error| stays within ``band`` (inf if it never does)."""
    t, outside = np.asarray(t, float), np.abs(np.asarray(error, float)) > band
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    return math.inf if last + 1 >= t.size else float(t[last + 1] - t[0])


def _finite(value):
    return value if math.isfinite(value) else None


def time_above(t, value, band=BAND) -> float:
    """Return the seconds during which ``value`` exceeds ``band``."""
    t = np.asarray(t, float)
    return float(np.sum(_dt(t)[np.asarray(value, float) > band]))


def high_pass(t, signal, window=HIGH_PASS_WINDOW):
    """Return ``signal`` minus its centred moving average over ``window`` seconds."""
    y = np.asarray(signal, float)
    n = max(1, int(round(window / float(np.median(np.diff(t))))))
    n += 1 - n % 2  # odd, centred
    padded = np.pad(y, n // 2, mode='edge')
    return y - np.convolve(padded, np.ones(n) / n, mode='valid')


def tilt_degrees(state) -> np.ndarray:
    """Return the actual tilt of the body z axis from vertical, arccos(cos phi cos theta), deg."""
    state = np.asarray(state, float)
    return np.degrees(np.arccos(np.clip(np.cos(state[:, 0]) * np.cos(state[:, 2]), -1, 1)))


def alternative_metrics(log: Mapping[str, np.ndarray], mass: float, gravity: float,
                        tilt_limit: float) -> Dict[str, Any]:
    """
    Return the metrics that are not the paper's, beside its T_osc (see the module doc).

    'z_settling' (s into +-1 cm), 'time_3d_above' (s with the 3D error above 1 cm),
    'u1_hf_osc' (T_osc of the high-passed U1 at theta = 0.025 m g), 'u1_hf_rms' (N),
    'u1_peak_to_peak' and 'u1_detrended_rms' (N, after the 10 s transient),
    'u1_osc_factors' (the SPEC T_osc at theta times 1, 0.1, 0.01, 0.001), and with
    'state' the actual 'max_tilt' (deg) against 'tilt_limit' and 'time_over_tilt' (s);
    with 'demand' the peak demanded U1.
    """
    t = np.asarray(log['t'], float)
    u1 = np.asarray(log['thrust_torques'], float)[:, 0]
    error = np.asarray(log['position'], float) - np.asarray(log['position_ref'], float)
    theta = U1_THRESHOLD_PER_WEIGHT * mass * gravity
    hf = high_pass(t, u1)
    late = t - t[0] >= 10.0
    out: Dict[str, Any] = {
        'band': BAND,
        'z_settling': _finite(settling_time(t, error[:, 2])),
        'time_3d_above': time_above(t, np.linalg.norm(error, axis=1)),
        'u1_hf_osc': oscillation_time(t, hf, theta),
        'u1_hf_rms': float(np.sqrt(np.mean(hf[late] ** 2))) if late.any() else None,
        'u1_osc_factors': {str(f): oscillation_time(t, u1, f * theta) for f in THRESHOLD_FACTORS},
    }
    if late.sum() > 2:
        tl, ul = t[late], u1[late]
        out['u1_peak_to_peak'] = float(ul.max() - ul.min())
        out['u1_detrended_rms'] = float(np.sqrt(np.mean((ul - np.polyval(
            np.polyfit(tl, ul, 1), tl)) ** 2)))
    if 'state' in log:
        tilt = tilt_degrees(log['state'])
        out.update(max_tilt=float(tilt.max()), tilt_limit=float(tilt_limit),
                   time_over_tilt=time_above(t, tilt, tilt_limit))
    if 'demand' in log:
        out['u1_demand_peak'] = float(np.max(np.asarray(log['demand'], float)[:, 0]))
    return out


def saturated_samples(log: Mapping[str, np.ndarray], rotor_speed_max: float) -> np.ndarray:
    """Return a boolean per sample: some rotor command at 0 or w_max (as saturation_time)."""
    w = commanded_speeds(log)
    return np.any((w >= rotor_speed_max * (1 - 1e-6)) | (w <= rotor_speed_max * 1e-6), axis=1)


def adaptation_windup(log: Mapping[str, np.ndarray], rotor_speed_max: float) -> Optional[Dict]:
    """
    Return how SMC-NN's adaptive gains moved (None without gains).

    eps_z at 1 s and at the end, the share of its rise made while a rotor was
    saturated, the largest change of any w and whether a w ever decreased.
    """
    if 'gains' not in log:
        return None
    t, g = np.asarray(log['t'], float), np.asarray(log['gains'], float)
    sat = saturated_samples(log, rotor_speed_max)
    step = np.diff(g[:, 0], prepend=g[0, 0])
    rise = step[step > 0].sum()
    first = int(np.searchsorted(t, t[0] + 1.0))
    return {'eps_z_initial': float(g[0, 0]), 'eps_z_at_1s': float(g[min(first, len(t) - 1), 0]),
            'eps_z_final': float(g[-1, 0]),
            'rise_share_saturated': float(step[(step > 0) & sat].sum() / rise) if rise else None,
            'w_change_max': float(np.abs(g[-1, 4:] - g[0, 4:]).max()),
            'w_ever_decreases': bool((np.diff(g[:, 4:], axis=0) < -1e-15).any()),
            'eps_attitude_change_max': float(np.abs(g[-1, 1:4] - g[0, 1:4]).max())}


def clipped_intervals(t, mask):
    """Return [(start, end)] of the runs where ``mask`` is true (for shading a figure)."""
    t, mask = np.asarray(t, float), np.asarray(mask, bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return [(float(t[a]), float(t[b - 1] + dt)) for a, b in zip(edges[::2], edges[1::2])]


# --- the beyond-the-paper controller against the others, per robustness condition -----------

RMSE_FACTOR, OSC_LIMIT = 1.5, 1.0


def verdict(rows: Sequence[Dict], new: str, kinds: Sequence[str]) -> Sequence[Dict]:
    """
    Return, per condition, whether ``new`` meets issue 16's point 4.

    100 % success, median RMSE within 1.5x of the best other controller's, median
    T_osc U1 at most 1 s; each row names the best other and the failed criteria.
    """
    by: Dict[Any, Dict[str, Dict]] = {}
    for r in rows:
        by.setdefault((r['kind'], r['magnitude']), {})[r['controller']] = r
    out = []
    for (kind, magnitude), cell in sorted(by.items(), key=lambda kv: (
            list(kinds).index(kv[0][0]), kv[0][1])):
        if new not in cell:
            continue
        others = {c: r['rmse_3d']['median'] for c, r in cell.items()
                  if c != new and r['rmse_3d']['median'] is not None}
        best = min(others, key=others.get) if others else None
        mine = cell[new]
        rmse = mine['rmse_3d']['median']
        ratio = rmse / others[best] if best and rmse is not None and others[best] > 0 else None
        osc = mine['osc_u1']['median']
        failed = [name for name, ok in (
            ('success', mine['success_rate'] == 1.0),
            ('RMSE', ratio is not None and ratio <= RMSE_FACTOR),
            ('T_osc U1', osc is not None and osc <= OSC_LIMIT)) if not ok]
        out.append({'kind': kind, 'magnitude': magnitude, 'unit': mine['unit'],
                    'cells': dict(cell), 'best_other': best,
                    'ratio': ratio, 'osc': osc, 'success_rate': mine['success_rate'],
                    'failed': failed})
    return out


def verdict_markdown(verdicts: Sequence[Dict], new: str, controllers: Sequence[str]) -> str:
    """Return the per-condition table of every controller and the verdict for ``new``."""
    head = ('| condition | ' + ' | '.join(f'{c}: success, RMSE median [m], T_osc U1 [s]'
                                          for c in controllers)
            + f' | {new} RMSE / best other | {new} meets point 4 |')
    lines = [head, '|' + '---|' * (len(controllers) + 3)]

    def cell(r):
        if r is None:
            return '-'
        rm, osc = r['rmse_3d']['median'], r['osc_u1']['median']
        return (f'{100 * r["success_rate"]:.0f} %, {"-" if rm is None else f"{rm:.3g}"}, '
                f'{"-" if osc is None else f"{osc:g}"}')

    for v in verdicts:
        ratio = '-' if v['ratio'] is None else f'{v["ratio"]:.2f} ({v["best_other"]})'
        lines.append(f'| {v["kind"]} {v["magnitude"]:g} {v["unit"]} | '
                     + ' | '.join(cell(v['cells'].get(c)) for c in controllers)
                     + f' | {ratio} | '
                     + ('yes' if not v['failed'] else 'no: ' + ', '.join(v['failed'])) + ' |')
    met = sum(not v['failed'] for v in verdicts)
    lines += ['', f'{new} meets point 4 (100 % success, median RMSE within {RMSE_FACTOR:g}x of '
              f'the best other, median T_osc U1 at most {OSC_LIMIT:g} s) in {met} of '
              f'{len(verdicts)} conditions.']
    return '\n'.join(lines)


def gust_force_oscillation(std: float, time_constant: float, seeds: Sequence[int],
                           duration: float, mass: float, gravity: float) -> List[float]:
    """
    Return per seed T_osc (theta = 0.025 m g) of the vertical gust force over a flight.

    A controller that holds the altitude against the gust must make U1 carry this
    force, so this is the T_osc U1 that perfect rejection shows (the plant's own
    gust generator, same seed as the flight; the seeds are one batch, the physics
    is not flown).
    """
    from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
    from quad_smc_nn.core.plant import Quadrotor
    sim = SimParams(duration=duration, ground=False)
    worlds = len(seeds)
    plant = Quadrotor([VehicleParams(mass=mass, gravity=gravity)] * worlds, sim, [
        DisturbanceParams(gust_std=std, gust_time_constant=time_constant, seed=seed)
        for seed in seeds])
    samples = int(round(duration * sim.control_rate))
    t = np.arange(samples) * sim.control_period
    force = np.empty((samples, worlds))
    for k in range(samples):
        force[k] = plant.external_force()[2]
        plant.step_gusts(sim.steps_per_control)
    threshold = U1_THRESHOLD_PER_WEIGHT * mass * gravity
    return [oscillation_time(t, force[:, i], threshold) for i in range(worlds)]


RATE_CASES = ((250.0, 'per_sample'), (250.0, 'continuous'), (1000.0, 'per_sample'),
              (1000.0, 'continuous'))


def control_rate_check(base) -> Sequence[Dict[str, Any]]:
    """
    Fly SMC-NN on the circle with A..D = 0.8 at 250 Hz and 1 kHz control, both laws.

    Return per case the final eps_z and w_z and the 3D RMSE after 10 s: the
    per-sample law's result depends on the control rate, the tracking hardly does.
    """
    from quad_smc_nn.analysis.metrics import tracking_errors
    from quad_smc_nn.core.offline import fly
    out = []
    for rate, law in RATE_CASES:
        scenario = base.with_(
            name=f'smc_nn-circle-d0.8-{rate:g}Hz-{law}', sim={'control_rate': rate},
            controller={'kind': 'smc_nn'}, smc={'adaptation': law}, trajectory={'kind': 'circle'},
            disturbance={f'gain_{k}': 0.8 for k in 'abcd'})
        log = fly(scenario, keys=('t', 'position', 'position_ref', 'yaw', 'yaw_ref', 'gains'))
        rmse = tracking_errors(log['t'], log['position'], log['position_ref'], log['yaw'],
                               log['yaw_ref'])['after_transient']['rmse_3d']
        out.append({'rate': rate, 'adaptation': law, 'eps_z': float(log['gains'][-1, 0]),
                    'w_z': float(log['gains'][-1, 4]), 'rmse': rmse})
    return out
