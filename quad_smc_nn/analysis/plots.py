"""
Figures of flights: what a reader of the paper expects to see (its Figures 2-4).

Every function takes flight logs (the mapping of arrays that the offline
simulator and the bag reader both produce) and writes one PNG. matplotlib is
imported lazily with the Agg backend, so nothing here needs a display.
"""

import math
from typing import Dict, Mapping, Sequence

import numpy as np
from quad_smc_nn.analysis.metrics import GAIN_NAMES, PAPER_TABLE4
from quad_smc_nn.core.cascade import SURFACE_NAMES
from quad_smc_nn.files import atomic_path


def _save(fig, path: str) -> None:
    """Save a figure whole or not at all (a full disk or a stop leaves no half PNG)."""
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=90)


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def flight_figure(log: Mapping[str, np.ndarray], title: str, path: str) -> str:
    """
    Write the six-panel figure of one flight and return its path.

    3D path and X-Y plane (desired against actual), z(t), position errors,
    U1..U4, rotor speeds and (when present) the adaptive gains over time.
    """
    plt = _pyplot()
    t, p, r = log['t'], log['position'], log['position_ref']
    fig = plt.figure(figsize=(16, 11))
    fig.suptitle(title)
    grid = fig.add_gridspec(3, 4)
    ax = fig.add_subplot(grid[0, 0], projection='3d')
    ax.plot(*r.T, 'k--', lw=1, label='desired')
    ax.plot(*p.T, 'C0', lw=1, label='actual')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.legend(loc='upper left', fontsize=8)
    ax.set_title('3D path')
    ax = fig.add_subplot(grid[0, 1])
    ax.plot(r[:, 0], r[:, 1], 'k--', lw=1, label='desired')
    ax.plot(p[:, 0], p[:, 1], 'C0', lw=1, label='actual')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title('X-Y plane')
    ax = fig.add_subplot(grid[0, 2])
    ax.plot(t, r[:, 2], 'k--', lw=1, label='desired')
    ax.plot(t, p[:, 2], 'C0', lw=1, label='actual')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('z [m]')
    ax.legend(fontsize=8)
    ax.set_title('altitude')
    ax = fig.add_subplot(grid[0, 3])
    for i, name in enumerate('xyz'):
        ax.plot(t, r[:, i] - p[:, i], lw=1, label=f'e_{name}')
    ax.set_yscale('symlog', linthresh=1e-3)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('error [m]')
    ax.legend(fontsize=8)
    ax.set_title('position error (desired - actual)')
    u = log['thrust_torques']
    for i, (label, unit) in enumerate((('U1', 'N'), ('U2', 'N'), ('U3', 'N'), ('U4', 'N m'))):
        ax = fig.add_subplot(grid[1, i])
        ax.plot(t, u[:, i], f'C{i}', lw=0.6)
        ax.set_xlabel('t [s]')
        ax.set_ylabel(f'{label} [{unit}]')
        ax.set_title(f'applied {label}')
    ax = fig.add_subplot(grid[2, 0:2])
    for i in range(4):
        ax.plot(t, log['rotor_speeds'][:, i], lw=0.6, label=f'rotor {i + 1}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('rotor speed [rad/s]')
    ax.legend(fontsize=8, ncol=4)
    ax.set_title('applied rotor speeds')
    ax = fig.add_subplot(grid[2, 2:4])
    if 'gains' in log:
        g = log['gains']
        for i, name in enumerate(GAIN_NAMES):
            ax.plot(t, g[:, i], lw=1, label=name, ls='-' if i < 4 else '--')
        ax.set_yscale('log')
        ax.legend(fontsize=8, ncol=4)
        ax.set_title('adaptive gains (eps solid, w dashed)')
    elif np.any(log.get('surfaces', 0.0)):  # no adaptive gains: the controller's telemetry
        s = log['surfaces']
        for i, name in enumerate(SURFACE_NAMES):
            ax.plot(t, s[:, i], lw=0.6, label=name)
        ax.set_yscale('symlog', linthresh=1e-3)
        ax.legend(fontsize=8, ncol=3)
        ax.set_title('controller telemetry: surfaces (no adaptive gains)')
    else:
        ax.text(0.5, 0.5, 'no adaptive gains', ha='center', va='center')
        ax.set_axis_off()
    ax.set_xlabel('t [s]')
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def altitude_comparison(logs: Dict[str, Mapping[str, np.ndarray]], title: str,
                        path: str) -> str:
    """Write z(t) desired against actual for several flights (the paper's panels b, d, f)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(logs), 1, figsize=(9, 2.4 * len(logs)), sharex=True,
                             squeeze=False)
    for ax, (label, log) in zip(axes[:, 0], logs.items()):
        ax.plot(log['t'], log['position_ref'][:, 2], 'k--', lw=1, label='desired')
        ax.plot(log['t'], log['position'][:, 2], 'C0', lw=1, label='actual')
        ax.set_ylabel('z [m]')
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=8, loc='lower right')
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def thrust_comparison(logs: Dict[str, Mapping[str, np.ndarray]], title: str, path: str,
                      window: Sequence[float] = (20.0, 22.0)) -> str:
    """Write U1 over a short window for several flights: chattering made visible."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for label, log in logs.items():
        keep = (log['t'] >= window[0]) & (log['t'] <= window[1])
        ax.plot(log['t'][keep], log['thrust_torques'][keep, 0], lw=0.8, label=label)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('U1 [N]')
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def table4_figure(results: Sequence[Mapping], path: str) -> str:
    """Write grouped bars of the oscillation time, ours against the paper's Table 4."""
    plt = _pyplot()
    rows = [r for r in results if r['scenario']['gains'][0] == 0.8
            and r['scenario']['controller'] in ('smc', 'smc_nn')]
    trajectories = [t for t in PAPER_TABLE4 if any(r['scenario']['trajectory'] == t
                                                   for r in rows)]
    fig, ax = plt.subplots(figsize=(8, 3.8))
    width = 0.2
    x = np.arange(len(trajectories))
    series = []
    for controller, label in (('smc', 'SMC'), ('smc_nn', 'SMC-NN')):
        ours = [next((r['oscillation']['u1']['seconds'] for r in rows
                      if r['scenario']['trajectory'] == t
                      and r['scenario']['controller'] == controller), math.nan)
                for t in trajectories]
        paper = [PAPER_TABLE4[t][controller] for t in trajectories]
        series += [(f'{label} paper', paper), (f'{label} ours', ours)]
    for i, (label, values) in enumerate(series):
        bars = ax.bar(x + (i - 1.5) * width, values, width, label=label,
                      hatch='//' if 'paper' in label else None, alpha=0.85)
        ax.bar_label(bars, fmt='%g', fontsize=8)
    ax.set_xticks(x, trajectories)
    ax.set_ylabel('oscillation time [s]')
    ax.set_title('Table 4: oscillation time on U1, A = B = C = D = 0.8')
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def robustness_boxes(groups: Dict[str, Dict[str, Sequence[float]]], ylabel: str, title: str,
                     path: str, log_scale: bool = True) -> str:
    """
    Write one panel per disturbance kind with a box per controller.

    ``groups`` maps kind -> controller -> the values of its flights.
    """
    plt = _pyplot()
    kinds = list(groups)
    cols = 3
    rows = int(math.ceil(len(kinds) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.4 * rows), squeeze=False)
    for ax, kind in zip(axes.flat, kinds):
        labels = list(groups[kind])
        data = [[v for v in groups[kind][c] if math.isfinite(v)] or [math.nan] for c in labels]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), [c.replace(' (', '\n(') for c in labels],
                      fontsize=7)
        if log_scale:
            ax.set_yscale('log')
        ax.set_title(kind, fontsize=10)
        ax.set_ylabel(ylabel, fontsize=8)
    for ax in list(axes.flat)[len(kinds):]:
        ax.set_axis_off()
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def robustness_curves(rows: Sequence[Mapping], path: str, bound: float) -> str:
    """Write median (and 90th percentile) RMSE against magnitude, a panel per kind."""
    plt = _pyplot()
    kinds = [k for k in dict.fromkeys(r['kind'] for r in rows) if k != 'nominal']
    controllers = list(dict.fromkeys(r['controller'] for r in rows))
    cols = 3
    n_rows = int(math.ceil(len(kinds) / cols))
    fig, axes = plt.subplots(n_rows, cols, figsize=(5 * cols, 3.4 * n_rows), squeeze=False)
    for ax, kind in zip(axes.flat, kinds):
        for i, controller in enumerate(controllers):
            mine = sorted((r for r in rows if r['kind'] == kind
                           and r['controller'] == controller), key=lambda r: r['magnitude'])
            x = [r['magnitude'] for r in mine]
            med = [r['rmse_3d']['median'] or math.nan for r in mine]
            p90 = [r['rmse_3d']['p90'] or math.nan for r in mine]
            ax.plot(x, med, 'o-', color=f'C{i}', label=controller, lw=1.2)
            ax.plot(x, p90, ':', color=f'C{i}', lw=1)
        ax.axhline(bound, color='k', lw=0.8, ls='--')
        ax.set_yscale('log')
        unit = next((r['unit'] for r in rows if r['kind'] == kind), '')
        ax.set_xlabel(f'magnitude [{unit}]' if unit else 'magnitude', fontsize=8)
        ax.set_ylabel('RMSE 3D after 10 s [m]', fontsize=8)
        ax.set_title(kind, fontsize=10)
    for ax in list(axes.flat)[len(kinds):]:
        ax.set_axis_off()
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f'RMSE against disturbance magnitude (solid: median, dotted: 90th percentile, '
                 f'dashed: success bound {bound:g} m)')
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def adaptation_figure(logs: Dict[str, Mapping[str, np.ndarray]], rotor_speed_max: float,
                      path: str) -> str:
    """
    Write each adaptive gain over time (relative to its initial value), one panel per run.

    The intervals with a rotor clipped (at 0 or w_max) are shaded: SMC-NN's eps_z
    rises during them, in the first second, and then stays.
    """
    from quad_smc_nn.analysis.beyond import clipped_intervals, saturated_samples
    plt = _pyplot()
    fig, axes = plt.subplots(len(logs), 2, figsize=(13, 3.2 * len(logs)), squeeze=False)
    for row, (title, log) in zip(axes, logs.items()):
        t, g = log['t'], log['gains']
        spans = clipped_intervals(t, saturated_samples(log, rotor_speed_max))
        for ax, columns, span in ((row[0], range(4), (0.0, t[-1])), (row[1], range(4), (0, 2))):
            for a, b in spans:
                ax.axvspan(a, b, color='0.85', lw=0)
            for j in columns:
                ax.plot(t, g[:, j] / g[0, j], lw=1, label=GAIN_NAMES[j])
                ax.plot(t, g[:, 4 + j] / g[0, 4 + j], lw=1, ls='--', label=GAIN_NAMES[4 + j])
            ax.set_xlim(*span)
            ax.set_xlabel('t [s]')
            ax.set_ylabel('gain / initial')
        row[0].set_title(f'{title}: whole flight (grey: a rotor clipped)')
        row[1].set_title('first 2 s')
        row[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def tuned_against_hand(rows: Sequence[Mapping], path: str) -> str:
    """
    Write hand-set against tuned per cell on the hold-out seeds; return the path.

    Left: median RMSE of each cell (below the diagonal: tuned is better); right: the
    success rates. ``rows`` are :func:`quad_smc_nn.analysis.tuning.compare`'s.
    """
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 5.5))
    kinds = list(dict.fromkeys(r['kind'] for r in rows))
    colors = {k: plt.cm.tab10(i % 10) for i, k in enumerate(kinds)}
    top = 1e-3
    for r in rows:
        a, b = r['hand']['rmse_3d'], r['tuned']['rmse_3d']
        a, b = (x if math.isfinite(x) else 10.0 for x in (a, b))  # diverged: drawn at 10 m
        top = max(top, a, b)
        left.scatter(a, b, color=colors[r['kind']], s=25)
        right.scatter(100 * r['hand']['success_rate'], 100 * r['tuned']['success_rate'],
                      color=colors[r['kind']], s=25)
    low = min([min(r['hand']['rmse_3d'], r['tuned']['rmse_3d']) for r in rows] + [top]) / 2
    left.plot([low, top * 2], [low, top * 2], 'k--', lw=0.8)
    left.set(xscale='log', yscale='log', xlabel='hand-set median RMSE [m]',
             ylabel='tuned median RMSE [m]', title='RMSE per cell (hold-out seeds)')
    right.plot([0, 100], [0, 100], 'k--', lw=0.8)
    right.set(xlim=(-5, 105), ylim=(-5, 105), xlabel='hand-set success [%]',
              ylabel='tuned success [%]', title='success per cell (hold-out seeds)')
    for k in kinds:
        left.scatter([], [], color=colors[k], label=k)
    left.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def tuning_figures(study, rows: Sequence[Mapping], folder: str) -> list:
    """
    Write a tuning study's history, its parameter importances and hand-set vs tuned.

    Return the paths written (Optuna's two are left out when the study has too few
    trials to draw them); ``rows``: :func:`quad_smc_nn.analysis.tuning.compare`'s.
    """
    import os
    import optuna
    from optuna.visualization import matplotlib as optuna_plots
    plt = _pyplot()
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name, draw in (('history', optuna_plots.plot_optimization_history),
                       ('importances', lambda s: optuna_plots.plot_param_importances(
                           s, evaluator=optuna.importance.PedAnovaImportanceEvaluator()))):
        try:
            axes = draw(study)
        except (ValueError, RuntimeError, ZeroDivisionError):  # too few trials to say
            continue
        path = os.path.join(folder, f'{name}.png')
        axes.figure.set_size_inches(8, 5)
        axes.figure.tight_layout()
        _save(axes.figure, path)
        plt.close(axes.figure)
        paths.append(path)
    return paths + [tuned_against_hand(rows, os.path.join(folder, 'holdout.png'))]
