"""
Monte Carlo flights reduced to the few numbers the robustness study summarises.

:func:`fly_metrics` is a campaign's work function: it flies one chunk as batches of
the array core (or one by one in floats) and returns per flight its success, 3D
errors after the transient, oscillation times and adaptation; :func:`batch_metrics`
computes them for a whole batch at once, equal to :func:`flight_metrics` of each
flight's own log.
"""

import math
from typing import Any, Dict, List, Sequence

import numpy as np
from quad_smc_nn.analysis import metrics
from quad_smc_nn.core.offline import FlightDiverged, fly, fly_groups
from quad_smc_nn.core.scenario import Scenario

SUCCESS_BOUND = 0.5  # m: a flight succeeds when its 3D error stays below this after the transient
TRANSIENT = 10.0  # s
KEYS = ('t', 'position', 'position_ref', 'yaw', 'yaw_ref', 'thrust_torques', 'rotor_speeds',
        'gains')


# The metrics of a flight whose state stopped being finite.
DIVERGED = {'success': False, 'finite': False, 'rmse_3d': math.inf, 'max_3d': math.inf,
            'osc_u1': math.nan, 'osc_z': math.nan, 'tv_u1': math.nan,
            'gain_change': {'eps': None, 'w': None}}


def flight_metrics(log, scenario: Scenario) -> Dict[str, Any]:
    """Return the few numbers per flight the study summarises."""
    finite = all(np.all(np.isfinite(log[k])) for k in ('position', 'thrust_torques'))
    if not finite:
        return dict(DIVERGED)
    tracking = metrics.tracking_errors(log['t'], log['position'], log['position_ref'],
                                       log['yaw'], log['yaw_ref'], transient=TRANSIENT)
    after = tracking['after_transient']
    osc = metrics.oscillation_report(log['t'], log['thrust_torques'][:, 0],
                                     log['position_ref'][:, 2] - log['position'][:, 2],
                                     mass=scenario.vehicle.mass,
                                     gravity=scenario.vehicle.gravity, factors=())
    tv = metrics.chattering(log['t'], log['thrust_torques'])['u1']
    change = {'eps': None, 'w': None}
    g = log.get('gain_ends', log.get('gains'))
    if g is not None:
        relative = np.abs(g[-1] - g[0]) / np.maximum(np.abs(g[0]), 1e-12)
        change = {'eps': float(relative[:4].max()), 'w': float(relative[4:].max())}
    return {'success': bool(after['max_3d'] < SUCCESS_BOUND), 'finite': True,
            'rmse_3d': after['rmse_3d'], 'max_3d': after['max_3d'],
            'osc_u1': osc['u1']['seconds'], 'osc_z': osc['z_error']['seconds'], 'tv_u1': tv,
            'gain_change': change}


def batch_metrics(log, scenarios: Sequence[Scenario]) -> List[Dict[str, Any]]:
    """
    Return :func:`flight_metrics` of every world of a batched log (worlds last), at once.

    Equal to :func:`flight_metrics` of each world's own log, bit for bit
    (``test_campaign.py``): the elementwise work runs over the whole batch in the
    log's time-major layout, and every reduction over time runs per world over a
    contiguous row in the order flight_metrics's numpy calls use (pairwise for the
    means, sequential for the total variation), so a world's numbers do not depend
    on its batch.
    """
    t, position, reference = log['t'], log['position'], log['position_ref']
    thrust = log['thrust_torques']
    finite = np.isfinite(position).all(axis=(0, 1)) & np.isfinite(thrust).all(axis=(0, 1))
    late = t - t[0] >= TRANSIENT
    if not np.any(late):
        raise ValueError(f'robustness metrics need flights longer than the {TRANSIENT:g} s '
                         'transient')
    error = position[late] - reference[late]
    distance_sq = np.ascontiguousarray(
        (error[:, 0] ** 2 + error[:, 1] ** 2 + error[:, 2] ** 2).T)
    rmse = np.sqrt(np.mean(distance_sq, axis=1))
    peak = np.sqrt(np.max(distance_sq, axis=1))
    u1 = np.ascontiguousarray(thrust[:, 0].T)
    z_error = np.ascontiguousarray((reference[:, 2] - position[:, 2]).T)
    variation = np.cumsum(np.abs(np.diff(thrust[:, 0], axis=0)), axis=0)[-1] / (t[-1] - t[0])
    gains = log.get('gain_ends', log.get('gains'))
    if gains is not None:
        relative = np.abs(gains[-1] - gains[0]) / np.maximum(np.abs(gains[0]), 1e-12)
        eps, w = relative[:4].max(axis=0), relative[4:].max(axis=0)
    out = []
    for i, scenario in enumerate(scenarios):
        if not finite[i]:
            out.append(dict(DIVERGED))
            continue
        vehicle = scenario.vehicle
        threshold = metrics.U1_THRESHOLD_PER_WEIGHT * vehicle.mass * vehicle.gravity
        change = ({'eps': None, 'w': None} if gains is None
                  else {'eps': float(eps[i]), 'w': float(w[i])})
        out.append({'success': bool(float(peak[i]) < SUCCESS_BOUND), 'finite': True,
                    'rmse_3d': float(rmse[i]), 'max_3d': float(peak[i]),
                    'osc_u1': metrics.oscillation_time(t, u1[i], threshold),
                    'osc_z': metrics.oscillation_time(t, z_error[i], metrics.Z_ERROR_THRESHOLD),
                    'tv_u1': float(variation[i]), 'gain_change': change})
    return out


BATCH_MIN = 8  # below this many worlds, one-by-one floats beat numpy's per-call overhead


def _fly_one(scenario: Scenario) -> Dict[str, Any]:
    try:
        return flight_metrics(fly(scenario, keys=METRIC_KEYS), scenario)
    except FlightDiverged:
        return DIVERGED


# What flight_metrics reads (KEYS less the rotor speeds, the gains at the first and the
# last sample only); a test checks the results agree.
METRIC_KEYS = tuple('gain_ends' if k == 'gains' else k for k in KEYS if k != 'rotor_speeds')


def fly_metrics(scenarios: Sequence[Scenario], batched: bool = True) -> List[Dict[str, Any]]:
    """Fly one chunk as one batch of the array core (or one by one); return its metrics."""
    if not batched:
        return [_fly_one(s) for s in scenarios]
    results: List[Dict[str, Any]] = [{}] * len(scenarios)
    for indices, log in fly_groups(scenarios, keys=METRIC_KEYS):
        for i, result in zip(indices, batch_metrics(log, [scenarios[i] for i in indices])):
            results[i] = result
    return results
