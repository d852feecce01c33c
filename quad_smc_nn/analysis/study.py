"""
The paper's study matrix and its Table-4-style report.

Used by ``quad_study --offline`` (the core alone) and by the graph study, so both
fly the same scenarios and print the same table beside the paper's numbers.
"""

import argparse
import json
import math
import os
from typing import Any, Dict, List, Sequence, Tuple

from quad_smc_nn.analysis import beyond, metrics
from quad_smc_nn.core.controllers import CONTROLLERS, PLUGIN_PROBLEMS
from quad_smc_nn.core.flight_check import verdict
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import PLUGIN_PROBLEMS as TRAJECTORY_PROBLEMS, TRAJECTORIES
from quad_smc_nn.files import atomic_write

PAPER_TRAJECTORIES = ('circle', 'spiral', 'lemniscate')
# (controller, A = B = C = D): the paper's three cases plus SMC without disturbance.
PAPER_CASES = (('smc', 0.8), ('smc_nn', 0.0), ('smc_nn', 0.8), ('smc', 0.0))
CONTROLLER_LABELS = {kind: entry.label for kind, entry in CONTROLLERS.items()}


def _registered(text: str, registry, problems, what: str) -> str:
    """Return ``text`` if it names an entry of ``registry``; else its one line (argparse)."""
    if text in problems:
        raise argparse.ArgumentTypeError(problems[text])
    if text not in registry:
        raise argparse.ArgumentTypeError(f'{text!r}: the {what} is one of '
                                         f'{", ".join(registry)}')
    return text


def parse_trajectory(text: str) -> str:
    """Parse the name of a registered trajectory (argparse type)."""
    return _registered(text, TRAJECTORIES, TRAJECTORY_PROBLEMS, 'trajectory')


def parse_controller(text: str) -> str:
    """Parse the name of a registered controller (argparse type)."""
    return _registered(text, CONTROLLERS, PLUGIN_PROBLEMS, 'controller')


def parse_case(text: str) -> Tuple[str, float]:
    """Parse ``CONTROLLER:GAIN`` (a case of the study; argparse type)."""
    controller, _, gain = text.partition(':')
    if controller in PLUGIN_PROBLEMS:
        raise argparse.ArgumentTypeError(PLUGIN_PROBLEMS[controller])
    if controller not in CONTROLLERS:
        raise argparse.ArgumentTypeError(f'{text!r}: the controller is one of '
                                         f'{", ".join(CONTROLLERS)}')
    try:
        value = float(gain)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: the gain after ":" is a number, '
                                         'e.g. smc_nn:0.8') from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'{text!r}: the gain is finite and >= 0')
    return controller, value


def run_name(controller: str, trajectory: str, gain: float) -> str:
    """Return the file-friendly name of one run, e.g. ``smc_nn-circle-d0.8``."""
    return f'{controller}-{trajectory}-d{gain:g}'


def paper_matrix(base: Scenario = Scenario(),
                 cases: Sequence[Tuple[str, float]] = PAPER_CASES,
                 trajectories: Sequence[str] = PAPER_TRAJECTORIES) -> List[Scenario]:
    """
    Return the study's scenarios: every case on every trajectory.

    Each run is ``base`` (its duration, vehicle, rates, other disturbances) with the
    matrix's own axes set: controller.kind, trajectory.kind and the gains A..D.
    """
    out = []
    for trajectory in trajectories:
        for controller, gain in cases:
            out.append(base.with_(
                name=run_name(controller, trajectory, gain), controller={'kind': controller},
                trajectory={'kind': trajectory},
                disturbance={'gain_a': gain, 'gain_b': gain, 'gain_c': gain, 'gain_d': gain}))
    return out


def evaluate_run(scenario: Scenario, log, transient: float = 10.0) -> Dict[str, Any]:
    """Return the SPEC 8 metrics of one flight together with what defines it."""
    v = scenario.vehicle
    result = metrics.evaluate(log, mass=v.mass, gravity=v.gravity,
                              rotor_speed_max=v.rotor_speed_max, transient=transient)
    d = scenario.disturbance
    result['scenario'] = {'name': scenario.name, 'controller': scenario.controller.kind,
                          'trajectory': scenario.trajectory.kind,
                          'gains': [d.gain_a, d.gain_b, d.gain_c, d.gain_d]}
    result['scenario_parameters'] = scenario.as_dict()
    result['flight'] = verdict(log['t'], log['position'], log['position_ref'], scenario.check)
    result['alternative'] = beyond.alternative_metrics(log, v.mass, v.gravity,
                                                       scenario.controller.tilt_limit)
    result['adaptation'] = beyond.adaptation_windup(log, v.rotor_speed_max)
    return result


def _fmt(value, digits=3):
    if value is None:
        return '-'
    if isinstance(value, float) and (abs(value) >= 1e4 or (0 < abs(value) < 1e-3)):
        return f'{value:.2e}'
    return f'{value:.{digits}g}' if isinstance(value, float) else str(value)


TABLE_COLUMNS = ('trajectory', 'controller', 'A..D', 'T_osc U1 [s]', 'paper [s]',
                 'T_osc z [s]', 'U1 at theta x0.5/1/2 [s]', 'RMSE 3D >10s [m]',
                 'max 3D >10s [m]', 'TV U1 [N/s]', 'saturated [s]', 'eps_z final',
                 'w_z final', 'flight')


def table_rows(results: Sequence[Dict[str, Any]]) -> List[List[str]]:
    """Return one row of :data:`TABLE_COLUMNS` per evaluated run."""
    rows = []
    for r in results:
        s = r['scenario']
        gain = s['gains'][0]
        paper = metrics.PAPER_TABLE4.get(s['trajectory'], {}).get(s['controller'])
        osc = r['oscillation']
        sens = osc['u1']['sensitivity']
        after = r['tracking']['after_transient'] or {}
        gains = r.get('gains') or {}
        rows.append([
            s['trajectory'], CONTROLLER_LABELS.get(s['controller'], s['controller']),
            _fmt(gain), _fmt(osc['u1']['seconds']),
            _fmt(paper) if gain == 0.8 else '-', _fmt(osc['z_error']['seconds']),
            '/'.join(_fmt(sens[k]) for k in sorted(sens, key=float)),
            _fmt(after.get('rmse_3d')), _fmt(after.get('max_3d')),
            _fmt(r['chattering']['u1']), _fmt((r.get('saturation') or {}).get('any')),
            _fmt(gains.get('eps_z', {}).get('final')), _fmt(gains.get('w_z', {}).get('final')),
            'ok' if not r.get('flight') else 'FAILED',
        ])
    return rows


def markdown_table(results: Sequence[Dict[str, Any]]) -> str:
    """Return the study table as GitHub Markdown."""
    lines = ['| ' + ' | '.join(TABLE_COLUMNS) + ' |',
             '|' + '|'.join('---' for _ in TABLE_COLUMNS) + '|']
    lines += ['| ' + ' | '.join(row) + ' |' for row in table_rows(results)]
    return '\n'.join(lines)


def text_table(results: Sequence[Dict[str, Any]]) -> str:
    """Return the study table aligned for a terminal."""
    rows = [list(TABLE_COLUMNS)] + table_rows(results)
    widths = [max(len(row[i]) for row in rows) for i in range(len(TABLE_COLUMNS))]
    out = ['  '.join(c.ljust(w) for c, w in zip(row, widths)) for row in rows]
    out.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(out)


NOTES = (
    'T_osc: 1 s windows of the linearly detrended signal whose RMS exceeds theta '
    '(U1: 0.025 m g; z error: 5 mm) with at least 4 zero crossings (SPEC 8). '
    'paper: Table 4 of the source paper (A = B = C = D = 0.8 only). '
    'TV U1: total variation of U1 per second (chattering). '
    'flight: ok, or FAILED when the vehicle fell or was lost (the check section, '
    'quad_smc_nn/core/flight_check.py; the reason is listed below the table).')


TABLE4_NOTE = (
    "Table 4's SMC-NN figures (10/9/25 s) cannot come out of the SPEC U1 metric on this "
    'model: it gives {nn_osc} s for SMC-NN at A..D = 0.8 on every trajectory, at theta x1, '
    'x0.1, x0.01 and x0.001 alike (column "T_osc U1 at theta x1/0.1/0.01/0.001" below). The '
    "paper's own text says the lemniscate shows no chattering, then gives it the largest "
    "figure. The metrics below are not the paper's and are labelled so: they show the "
    "paper's shape where one exists (the lemniscate longest) but none separates SMC from "
    'SMC-NN the way Table 4 does.')


def alternative_table(results: Sequence[Dict[str, Any]]) -> str:
    """Return the alternative metrics (not the paper's) and the take-off figures as Markdown."""
    cols = ('run', 'paper T_osc [s]', 'T_osc U1 [s]',
            'T_osc U1 at theta x1/0.1/0.01/0.001 [s]', 'z settling into +-1 cm [s]',
            'time with 3D error > 1 cm [s]', 'T_osc of high-passed U1 [s]',
            'high-passed U1 RMS >10 s [N]', 'U1 peak to peak / detrended RMS >10 s [N]',
            'peak U1 demand [N]', 'rotor clipped [s]', 'max tilt / limit [deg]')
    lines = ['| ' + ' | '.join(cols) + ' |', '|' + '---|' * len(cols)]
    for r in results:
        a, s = r.get('alternative') or {}, r['scenario']
        if not a:
            continue
        paper = metrics.PAPER_TABLE4.get(s['trajectory'], {}).get(s['controller'])
        factors = a['u1_osc_factors']
        lines.append('| ' + ' | '.join((
            s['name'], _fmt(paper) if s['gains'][0] == 0.8 else '-',
            _fmt(r['oscillation']['u1']['seconds']),
            '/'.join(_fmt(factors[k]) for k in sorted(factors, key=float, reverse=True)),
            _fmt(a['z_settling']), _fmt(a['time_3d_above']), _fmt(a['u1_hf_osc']),
            _fmt(a.get('u1_hf_rms')),
            f"{_fmt(a.get('u1_peak_to_peak'))} / {_fmt(a.get('u1_detrended_rms'))}",
            _fmt(a.get('u1_demand_peak')), _fmt((r.get('saturation') or {}).get('any')),
            f"{_fmt(a.get('max_tilt'))} / {_fmt(a.get('tilt_limit'))}")) + ' |')
    return '\n'.join(lines)


def findings_markdown(results: Sequence[Dict[str, Any]], extra: Dict[str, Any]) -> str:
    """Return the Table 4 note, the alternative metrics and the adaptation findings."""
    nn = [r for r in results if r['scenario']['controller'] == 'smc_nn'
          and r['scenario']['gains'][0] == 0.8]
    osc = sorted({_fmt(r['oscillation']['u1']['seconds']) for r in nn}) or ['-']
    out = ['## What Table 4 can and cannot mean', '', TABLE4_NOTE.format(nn_osc='/'.join(osc)),
           '', alternative_table(results), '',
           'z settling: the first time after which |z error| stays within 1 cm; high-passed U1: '
           'U1 minus its centred 0.2 s moving average (about 5 Hz and up), then the SPEC '
           'window test at theta = 0.025 m g; peak U1 demand: what the controller asked for, '
           'the rotors give at most 4 Kp w_max^2; rotor clipped: time with a rotor at 0 or '
           'w_max; max tilt: arccos(cos phi cos theta) of the flown attitude against '
           'controller.tilt_limit (the limit of the commanded angles).', '']
    rows = [(r['scenario']['name'], r['adaptation']) for r in results if r.get('adaptation')
            and r['scenario']['controller'] == 'smc_nn']
    if rows:
        out += ['## SMC-NN adaptation: take-off wind-up', '',
                '| run | eps_z initial / at 1 s / final | share of the eps_z rise while a rotor '
                'was clipped | largest w change | a w ever decreased | largest attitude eps '
                'change |', '|---|---|---|---|---|---|']
        for name, a in rows:
            share = a['rise_share_saturated']
            out.append(f"| {name} | {a['eps_z_initial']:.3g} / {a['eps_z_at_1s']:.3g} / "
                       f"{a['eps_z_final']:.3g} | {'-' if share is None else f'{share:.0%}'} | "
                       f"{a['w_change_max']:.2e} | {a['w_ever_decreases']} | "
                       f"{a['eps_attitude_change_max']:.2e} |")
        out += ['', "eq. 32's w increment eta e^2 G eps (1 - tanh^2 s) is never negative: w "
                'only grows. One learning rate serves channels whose gains G differ about 90x '
                '(m = 2 kg against Ix/d = 0.026 kg m), so the attitude eps barely move.', '']
    if extra.get('control_rate'):
        out += ['## SMC-NN adaptation against the control rate', '',
                '| control rate [Hz] | adaptation | eps_z final | w_z final | RMSE 3D >10 s [m] |',
                '|---|---|---|---|---|']
        out += [f"| {r['rate']:g} | {r['adaptation']} | {r['eps_z']:.4g} | {r['w_z']:.4g} | "
                f"{_fmt(r['rmse'])} |" for r in extra['control_rate']]
        out += ['', 'SMC-NN on the circle with A..D = 0.8: the per-sample law adds eta x '
                'gradient once per sample, so the same flight adapts more at a higher rate; the '
                'continuous law (eta x period) hardly adapts at all. The tracking after 10 s '
                'barely changes.', '']
    return '\n'.join(out)


def write_report(results: Sequence[Dict[str, Any]], out_dir: str, title: str,
                 extra: Dict[str, Any]) -> Dict[str, str]:
    """Write ``study.json`` and ``study.md`` into ``out_dir``; return their paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = {'json': os.path.join(out_dir, 'study.json'),
             'markdown': os.path.join(out_dir, 'study.md')}
    atomic_write(paths['json'], json.dumps({'title': title, **extra, 'runs': list(results)},
                                           indent=2))
    failed = [f'- {r["scenario"]["name"]}: {r["flight"]}' for r in results if r.get('flight')]
    text = f'# {title}\n\n{markdown_table(results)}\n\n{NOTES}\n'
    if failed:
        text += '\nFailed flights:\n\n' + '\n'.join(failed) + '\n'
    text += '\n' + findings_markdown(results, extra)
    text += ''.join(f'\n![{figure}]({figure})\n' for figure in extra.get('adaptation_figures', ()))
    atomic_write(paths['markdown'], text)
    return paths
