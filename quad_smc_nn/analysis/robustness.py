"""
Beyond the paper: a robustness study of when SMC-NN's online adaptation matters.

A seeded Monte Carlo over disturbance kinds and magnitudes (constant wind,
gusts, a payload step, mass and inertia mismatch up to 30 %, motor lag, sensor
noise and the paper's gains A..D up to 5), flown by the batched core for SMC,
SMC-NN (per-sample and continuous adaptation) and PID on the three paper
trajectories, then summarised per controller and condition.
"""

import math
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
from quad_smc_nn.analysis import beyond, campaign
from quad_smc_nn.analysis.flight_metrics import BATCH_MIN, fly_metrics, SUCCESS_BOUND, TRANSIENT
from quad_smc_nn.analysis.study import PAPER_TRAJECTORIES
from quad_smc_nn.core.controllers import CONTROLLERS as REGISTRY
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_write

# label -> scenario sections: every registered controller, SMC-NN with both of its laws.
CONTROLLERS: Dict[str, Dict[str, Dict[str, str]]] = {}
for _kind, _entry in REGISTRY.items():
    CONTROLLERS[_entry.label] = {'controller': {'kind': _kind}}
    if _kind == 'smc_nn':
        CONTROLLERS[f'{_entry.label} (continuous)'] = {'controller': {'kind': _kind},
                                                       'smc': {'adaptation': 'continuous'}}


def labels_of(kinds: Sequence[str]) -> List[str]:
    """Return the study's controller labels of registered controller names (smc_nn: both)."""
    return [label for label, sections in CONTROLLERS.items()
            if sections['controller']['kind'] in kinds]


TRAJECTORIES = PAPER_TRAJECTORIES
BEYOND = REGISTRY['ismc_adaptive'].label  # the controller beyond the paper (issue 16)


class Condition(NamedTuple):
    """One disturbance kind at one magnitude."""

    kind: str
    magnitude: float
    unit: str


# kind -> (unit, magnitudes); 'nominal' is the undisturbed reference.
KINDS: Dict[str, Tuple[str, Tuple[float, ...]]] = {
    'nominal': ('', (0.0,)),
    'paper A..D': ('1/s^2', (0.8, 2.0, 5.0)),
    'constant wind': ('N', (1.0, 2.0, 4.0)),
    'gusts': ('N std', (0.5, 1.0, 2.0)),
    'payload step': ('kg', (0.2, 0.5, 1.0)),
    'mass mismatch': ('', (-0.3, -0.15, 0.15, 0.3)),
    'inertia mismatch': ('', (-0.3, 0.3)),
    'motor lag': ('s', (0.02, 0.05, 0.1)),
    'sensor noise': ('x base', (0.5, 1.0, 2.0)),
}


def conditions(kinds: Sequence[str] = tuple(KINDS)) -> List[Condition]:
    """Return every (kind, magnitude) of the study (of ``kinds`` only, in KINDS' order)."""
    return [Condition(k, m, unit) for k, (unit, mags) in KINDS.items() if k in kinds
            for m in mags]


def apply_condition(base: Scenario, condition: Condition, seed: int, duration: float) -> Scenario:
    """Return ``base`` under ``condition``; the seed sets wind direction, gusts and noise."""
    m = condition.magnitude
    angle = np.random.default_rng([seed, 99]).uniform(0.0, 2.0 * math.pi)
    disturbance: Dict[str, Any] = {'seed': seed}
    sim: Dict[str, Any] = {'duration': duration}
    if condition.kind == 'paper A..D':
        disturbance.update(gain_a=m, gain_b=m, gain_c=m, gain_d=m)
    elif condition.kind == 'constant wind':
        disturbance.update(wind_x=m * math.cos(angle), wind_y=m * math.sin(angle))
    elif condition.kind == 'gusts':
        disturbance.update(gust_std=m, gust_time_constant=0.5)
    elif condition.kind == 'payload step':
        disturbance.update(payload_mass=m, payload_time=duration / 2.0)
    elif condition.kind == 'mass mismatch':
        disturbance.update(mass_mismatch=m)
    elif condition.kind == 'inertia mismatch':
        disturbance.update(inertia_mismatch=m)
    elif condition.kind == 'motor lag':
        sim.update(motor_time_constant=m)
    elif condition.kind == 'sensor noise':
        disturbance.update(noise_position=0.01 * m, noise_velocity=0.02 * m,
                           noise_angle=0.005 * m, noise_rate=0.02 * m)
    return base.with_(sim=sim, disturbance=disturbance)


class Flight(NamedTuple):
    """What defines one Monte Carlo flight."""

    controller: str
    trajectory: str
    condition: Condition
    seed: int
    scenario: Scenario


def matrix(seeds: Union[int, Sequence[int]] = 4, duration: Optional[float] = None,
           base: Optional[Scenario] = None, controllers: Sequence[str] = tuple(CONTROLLERS),
           trajectories: Sequence[str] = TRAJECTORIES,
           kinds: Sequence[str] = tuple(KINDS)) -> List[Flight]:
    """
    Return every flight: controllers x trajectories x conditions x seeds.

    Each flight is ``base`` (default: the defaults with 40 s flights; ``duration``
    overrides its sim.duration) with the controller, the trajectory and the condition set.
    ``seeds``: a count (seeds 0 .. n-1) or the seeds themselves; ``kinds``: the
    disturbance kinds of :data:`KINDS` to fly.
    """
    seed_list = range(seeds) if isinstance(seeds, int) else list(seeds)
    base = base or Scenario().with_(sim={'duration': 40.0})
    if duration is not None:
        base = base.with_(sim={'duration': duration})
    duration = base.sim.duration
    flights = []
    for controller in controllers:
        for trajectory in trajectories:
            cell = base.with_(**CONTROLLERS[controller],
                              trajectory={'kind': trajectory})
            for condition in conditions(kinds):
                for seed in seed_list:
                    scenario = apply_condition(cell, condition, seed, duration)
                    label = f'{condition.kind}={condition.magnitude:g}'
                    scenario = scenario.with_(
                        name=f'{controller}, {trajectory}, {label}, seed {seed}')
                    flights.append(Flight(controller, trajectory, condition, seed, scenario))
    return flights


def chunks(flights: Sequence[Flight], size: int) -> List[List[int]]:
    """Group flight indices that can share a batch (see :func:`campaign.plan`)."""
    scenarios = [f.scenario for f in flights]
    return campaign.plan(scenarios, range(len(scenarios)), size)


def run(flights: Sequence[Flight], jobs: int = 2, chunk: Optional[int] = None,
        progress: bool = True, engine: str = 'local', address: Optional[str] = None,
        store: Optional[str] = None, arguments: Optional[Dict[str, Any]] = None,
        nodes: Optional[set] = None, stats: Optional[Dict[str, float]] = None,
        stops=None) -> List[Dict[str, Any]]:
    """
    Fly every flight in batched chunks; return their metrics in order.

    ``engine`` 'local' uses ``jobs`` processes, 'ray' Ray tasks (a local instance, or the
    cluster at ``address``). With ``store`` (a folder) the campaign is resumable: each
    chunk's metrics are written as it completes and a run with the same flights flies
    only the missing ones; ``arguments`` name the flights in the one-line refusal of a
    store that holds other flights. On Ray, ``nodes`` collects the nodes that flew;
    ``stats`` gets the chunk count and the workers' CPU seconds; ``stops``: the
    command's StopRule (campaign.run).
    """
    scenarios = [f.scenario for f in flights]
    kept = campaign.Store(store, scenarios, arguments) if store else None
    return campaign.run(scenarios, fly_metrics, jobs=jobs, chunk=chunk, engine=engine,
                        address=address, store=kept, nodes=nodes, stats=stats,
                        progress='robustness' if progress else None, min_batch=BATCH_MIN,
                        stops=stops)


def _stats(values: Sequence[float]) -> Dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if not len(v):
        return {'median': None, 'p90': None, 'max': None, 'mean': None}
    return {'median': float(np.median(v)), 'p90': float(np.percentile(v, 90)),
            'max': float(v.max()), 'mean': float(v.mean())}


def summarize(flights: Sequence[Flight], results: Sequence[Dict[str, Any]]) -> List[Dict]:
    """Return one row per (controller, condition): success rate and distributions."""
    rows: Dict[Tuple, Dict[str, Any]] = {}
    for f, r in zip(flights, results):
        key = (f.controller, f.condition.kind, f.condition.magnitude)
        row = rows.setdefault(key, {'controller': f.controller, 'kind': f.condition.kind,
                                    'magnitude': f.condition.magnitude,
                                    'unit': f.condition.unit, 'flights': 0, 'successes': 0,
                                    '_rmse': [], '_osc': [], '_tv': [], '_eps': [],
                                    '_w': []})
        row['flights'] += 1
        row['successes'] += int(r['success'])
        row['_rmse'].append(r['rmse_3d'])
        row['_osc'].append(r['osc_u1'])
        row['_tv'].append(r['tv_u1'])
        if r['gain_change']['eps'] is not None:
            row['_eps'].append(r['gain_change']['eps'])
            row['_w'].append(r['gain_change']['w'])
    out = []
    for row in rows.values():
        row['success_rate'] = row['successes'] / row['flights']
        row['rmse_3d'] = _stats(row.pop('_rmse'))
        row['osc_u1'] = _stats(row.pop('_osc'))
        row['tv_u1'] = _stats(row.pop('_tv'))
        row['eps_change'] = _stats(row.pop('_eps'))
        row['w_change'] = _stats(row.pop('_w'))
        out.append(row)
    return out


def _pct(x):
    return f'{100 * x:.0f} %'


def _m(x):
    return '-' if x is None else f'{x:.3g} m'


def conclusion(rows: Sequence[Dict], flights: int, seeds: int, duration: float) -> str:
    """Return the Markdown conclusion, every sentence computed from ``rows``."""
    by = {(r['controller'], r['kind'], r['magnitude']): r for r in rows}
    controllers = list(dict.fromkeys(r['controller'] for r in rows))
    kinds = [k for k in KINDS if k != 'nominal']
    lines = [f'{flights} flights of {duration:g} s ({seeds} seeds per cell), success = 3D error '
             f'below {SUCCESS_BOUND:g} m for the whole flight after {TRANSIENT:g} s.', '']
    nominal = {c: by[(c, 'nominal', 0.0)]['rmse_3d']['median'] for c in controllers
               if (c, 'nominal', 0.0) in by}
    if nominal:
        lines.append('- Undisturbed, median RMSE: ' + ', '.join(
            f'{c} {_m(v)}' for c, v in nominal.items()) + '.')
    wins = {'SMC': 0, 'PID': 0}
    osc_wins, cells = 0, 0
    for kind in kinds:
        top = max(KINDS[kind][1], key=abs)
        cell = {c: by[(c, kind, top)] for c in controllers if (c, kind, top) in by}
        if not cell:
            continue
        ranked = sorted(cell.values(), key=lambda r: (-r['success_rate'],
                                                      r['rmse_3d']['median'] or math.inf))
        best = ranked[0]
        unit = KINDS[kind][0]
        parts = ', '.join(f'{c} {_pct(r["success_rate"])} ({_m(r["rmse_3d"]["median"])})'
                          for c, r in cell.items())
        lines.append(f'- {kind} at {top:g} {unit}: success (median RMSE) {parts}; '
                     f'best: {best["controller"]}.')
        for mag in KINDS[kind][1]:
            nn = by.get(('SMC-NN', kind, mag))
            if nn is None:
                continue
            cells += 1
            nn_rmse = nn['rmse_3d']['median'] or math.inf
            for other in wins:
                o = by.get((other, kind, mag))
                if o and nn_rmse < (o['rmse_3d']['median'] or math.inf):
                    wins[other] += 1
            smc = by.get(('SMC', kind, mag))
            if smc and (nn['osc_u1']['median'] or 0) < (smc['osc_u1']['median'] or 0):
                osc_wins += 1
    if cells:
        lines += ['', f'- Over the {cells} disturbed conditions, SMC-NN has a lower median RMSE '
                  f'than SMC in {wins["SMC"]} and than PID in {wins["PID"]}, and a shorter '
                  f'median U1 oscillation time than SMC in {osc_wins}.']
    changes = [r for r in rows if r['controller'].startswith('SMC-NN')
               and r['w_change']['median'] is not None]
    if changes:
        eps = max(r['eps_change']['median'] for r in changes)
        w = max(r['w_change']['median'] for r in changes)
        lines.append(f'- How far the adaptation moves the gains (median of the largest '
                     f'relative change per flight, worst condition): eps {_pct(eps)}, '
                     f'w {_pct(w)}.')
    per = [r for r in rows if r['controller'] == 'SMC-NN']
    cont = [r for r in rows if r['controller'] == 'SMC-NN (continuous)']
    if per and cont:
        per_rate = np.mean([r['success_rate'] for r in per])
        cont_rate = np.mean([r['success_rate'] for r in cont])
        lines.append(f'- Mean success rate over all conditions: SMC-NN per-sample '
                     f'{_pct(per_rate)}, continuous {_pct(cont_rate)}.')
    return '\n'.join(lines) + '\n'


def markdown_table(rows: Sequence[Dict]) -> str:
    """Return the summary rows as a Markdown table."""
    head = ('| condition | magnitude | controller | flights | success | RMSE median [m] | '
            'RMSE p90 [m] | T_osc U1 median [s] | TV U1 median [N/s] |')
    out = [head, '|---|---|---|---|---|---|---|---|---|']

    def f(x):
        return '-' if x is None else f'{x:.3g}'

    for r in sorted(rows, key=lambda r: (list(KINDS).index(r['kind']), r['magnitude'],
                                         list(CONTROLLERS).index(r['controller']))):
        out.append(f'| {r["kind"]} | {r["magnitude"]:g} {r["unit"]} | {r["controller"]} | '
                   f'{r["flights"]} | {_pct(r["success_rate"])} | {f(r["rmse_3d"]["median"])} | '
                   f'{f(r["rmse_3d"]["p90"])} | {f(r["osc_u1"]["median"])} | '
                   f'{f(r["tv_u1"]["median"])} |')
    return '\n'.join(out)


def write_report(flights: Sequence[Flight], results: Sequence[Dict[str, Any]],
                 out_dir: str, seeds: int, duration: float, wall: float,
                 figures: bool = True) -> Dict[str, str]:
    """Write robustness.json, robustness.md and the figures; return their paths."""
    import json
    import os
    from quad_smc_nn.analysis import plots
    os.makedirs(out_dir, exist_ok=True)
    rows = summarize(flights, results)
    text = conclusion(rows, len(flights), seeds, duration)
    paths = {'json': os.path.join(out_dir, 'robustness.json'),
             'markdown': os.path.join(out_dir, 'robustness.md')}
    figure_names = []
    if figures:
        fig_dir = os.path.join(out_dir, 'figures')
        os.makedirs(fig_dir, exist_ok=True)
        for metric, label, name, log in (('rmse_3d', 'RMSE 3D after 10 s [m]', 'rmse', True),
                                         ('osc_u1', 'T_osc U1 [s]', 'oscillation', False)):
            groups: Dict[str, Dict[str, List[float]]] = {}
            for f, r in zip(flights, results):
                groups.setdefault(f.condition.kind, {}).setdefault(f.controller, []).append(
                    r[metric])
            path = plots.robustness_boxes(groups, label, f'{label}, all magnitudes and seeds '
                                          f'of each disturbance kind',
                                          os.path.join(fig_dir, f'{name}_boxes.png'), log)
            figure_names.append(os.path.relpath(path, out_dir))
        path = plots.robustness_curves(rows, os.path.join(fig_dir, 'rmse_vs_magnitude.png'),
                                       SUCCESS_BOUND)
        figure_names.append(os.path.relpath(path, out_dir))
    atomic_write(paths['json'], json.dumps(
        {'flights': len(flights), 'seeds': seeds, 'duration': duration,
         'wall_time': wall, 'success_bound_m': SUCCESS_BOUND, 'summary': rows,
         'runs': [{'name': fl.scenario.name, 'controller': fl.controller,
                   'trajectory': fl.trajectory, 'kind': fl.condition.kind,
                   'magnitude': fl.condition.magnitude, 'seed': fl.seed, **r}
                  for fl, r in zip(flights, results)]}, indent=1, default=str))
    verdicts = beyond.verdict(rows, BEYOND, list(KINDS))
    if verdicts:
        text += '\n' + beyond_section(verdicts, rows, seeds, duration, flights)
    atomic_write(paths['markdown'], '# Robustness study: when does the adaptation matter?\n\n'
                 + text + '\n' + ''.join(f'![{n}]({n})\n' for n in figure_names) + '\n'
                 + markdown_table(rows) + '\n')
    paths['conclusion'] = text
    return paths


def beyond_section(verdicts, rows, seeds: int, duration: float, flights) -> str:
    """Return the closing note: every controller per condition and the verdict for ISMC-A."""
    controllers = [c for c in CONTROLLERS if any(r['controller'] == c for r in rows)]
    lines = [f'## Beyond the paper: {BEYOND} ({REGISTRY["ismc_adaptive"].doc})', '',
             beyond.verdict_markdown(verdicts, BEYOND, controllers), '']
    vehicle = flights[0].scenario.vehicle
    for v in verdicts:
        if not v['failed']:
            continue
        why = ''
        if v['kind'] == 'gusts' and v['failed'] == ['T_osc U1']:
            floor = beyond.gust_force_oscillation(v['magnitude'], 0.5, range(seeds), duration,
                                                  vehicle.mass, vehicle.gravity)
            calm = [f'{c} {r["osc_u1"]["median"]:g} s at {r["rmse_3d"]["median"]:.3g} m'
                    for c, r in v['cells'].items() if c != BEYOND
                    and (r['osc_u1']['median'] or 0.0) <= beyond.OSC_LIMIT]
            why = (f' The vertical gust force alone has a median T_osc of '
                   f'{float(np.median(floor)):g} s by the same metric (theta = 0.025 m g): '
                   f'holding the altitude against it means U1 must carry it. {BEYOND} rejects '
                   f'it (RMSE {v["ratio"]:.2f}x the best other) and oscillates {v["osc"]:g} s; '
                   f'a controller stays within 1 s only by letting the gust move it ('
                   + (', '.join(calm) if calm else 'none here does') + ').')
        lines.append(f'- {v["kind"]} at {v["magnitude"]:g} {v["unit"]}: fails '
                     f'{", ".join(v["failed"])}.{why}')
    return '\n'.join(lines) + '\n'


def replay_subset(flights: Sequence[Flight], count: int) -> List[int]:
    """
    Return up to ``count`` flight indices to replay through the graph.

    Per kind in :data:`KINDS` order, SMC-NN then ISMC-A on the circle, seed 0, at
    the kind's largest magnitude.
    """
    chosen = []
    for kind, (_, magnitudes) in KINDS.items():
        top = max(magnitudes, key=abs)
        for controller in ('SMC-NN', BEYOND):
            for i, f in enumerate(flights):
                if (f.controller, f.trajectory, f.seed, f.condition.kind,
                        f.condition.magnitude) == (controller, 'circle', 0, kind, top):
                    chosen.append(i)
                    break
    return chosen[:count]


def replay_markdown(rows: Sequence[Dict]) -> str:
    """Return the graph-against-core comparison of replayed flights as Markdown."""
    lines = ['# Replayed through the ROS graph (lockstep) against the batched core', '',
             '| flight | RMSE core [m] | RMSE graph [m] | relative difference | T_osc U1 core / '
             'graph [s] | success core / graph |', '|---|---|---|---|---|---|']
    worst = 0.0
    for r in rows:
        a, b = r['core']['rmse_3d'], r['graph']['rmse_3d']
        rel = abs(a - b) / max(abs(a), 1e-12)
        worst = max(worst, rel)
        lines.append(f"| {r['flight']} | {a:.6g} | {b:.6g} | {rel:.2e} | "
                     f"{r['core']['osc_u1']:g} / {r['graph']['osc_u1']:g} | "
                     f"{r['core']['success']} / {r['graph']['success']} |")
    lines += ['', f'Largest relative RMSE difference: {worst:.2e}.', '']
    return '\n'.join(lines)
