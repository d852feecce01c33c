"""
``quad_study``: the paper's study (Table 4) flown by the offline core.

``quad_study --offline`` flies SMC with A = B = C = D = 0.8, SMC-NN with 0 and
with 0.8, and SMC with 0, on the circle, spiral and lemniscate (60 s each), and
writes the table beside the paper's numbers as JSON and Markdown.
"""

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
import hashlib
import json
import os
import sys
import time

from bringup_scripts import cli
from bringup_scripts.scenario_args import add_scenario_options, scenario_from_args
import numpy as np
from quad_smc_nn.analysis import beyond, campaign, plots, robustness
from quad_smc_nn.analysis.flight_metrics import flight_metrics
from quad_smc_nn.analysis.study import (evaluate_run, PAPER_CASES, paper_matrix,
                                        PAPER_TRAJECTORIES, parse_case, parse_controller,
                                        parse_trajectory,
                                        run_name, text_table, write_report)
from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.offline import FlightDiverged, fly
from quad_smc_nn.core.params import ControllerFailed, ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_path, atomic_write, remove_temporaries
from quad_smc_nn.protocols.stops import for_process, StopRequested
from quad_smc_nn.workers import leave_signals_to_parent, stop_pool


ROBUSTNESS_DURATION = 40.0  # s: the robustness study's flights unless the scenario or a flag says
PLOT_KEYS = ('t', 'position', 'position_ref', 'thrust_torques', 'rotor_speeds', 'rotor_command',
             'gains')


def _fly_and_evaluate(scenario: Scenario, figure_dir):
    start = time.perf_counter()
    log = fly(scenario)
    result = evaluate_run(scenario, log)
    result['wall_time'] = time.perf_counter() - start
    if figure_dir:
        result['figure'] = plots.flight_figure(
            log, scenario.name, os.path.join(figure_dir, f'{scenario.name}.png'))
    return result, {k: log[k] for k in PLOT_KEYS if k in log}


def write_figures(scenarios, results, logs, figure_dir):
    """Write the comparison figures (paper's Figures 2-4 b/d/f, U1 chattering, Table 4)."""
    by_name = dict(zip((s.name for s in scenarios), logs))
    paths = [plots.table4_figure(results, os.path.join(figure_dir, 'table4.png'))]
    for trajectory in sorted({s.trajectory.kind for s in scenarios}):
        panels = {label: by_name[run_name(c, trajectory, g)] for label, c, g in (
            ('SMC, A..D = 0.8 (Figure 2)', 'smc', 0.8),
            ('SMC-NN, A..D = 0 (Figure 3)', 'smc_nn', 0.0),
            ('SMC-NN, A..D = 0.8 (Figure 4)', 'smc_nn', 0.8)) if run_name(c, trajectory, g)
            in by_name}
        paths.append(plots.altitude_comparison(
            panels, f'{trajectory}: z desired and actual',
            os.path.join(figure_dir, f'altitude-{trajectory}.png')))
        paths.append(plots.thrust_comparison(
            panels, f'{trajectory}: U1 between 20 and 22 s',
            os.path.join(figure_dir, f'thrust-{trajectory}.png')))
    adaptive = {s.name: by_name[s.name] for s in scenarios if 'gains' in by_name[s.name]
                and s.controller.kind == 'smc_nn'}
    if adaptive:
        paths.append(plots.adaptation_figure(
            adaptive, scenarios[0].vehicle.rotor_speed_max,
            os.path.join(figure_dir, 'adaptation.png')))
    return paths


def parse_args(argv):
    """Parse the command line."""
    parser = cli.Parser(
        prog='quad_study', description="Fly the paper's study and print Table 4 beside it.")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument('--offline', action='store_true',
                      help="fly the paper's study with the offline core (no ROS graph)")
    mode.add_argument('--robustness', action='store_true',
                      help='Monte Carlo robustness study on the batched core')
    parser.add_argument('--out', default=None,
                        help='output folder (default: results/offline_study or '
                        'results/robustness)')
    add_scenario_options(parser, '60, robustness: 40')
    parser.add_argument('--controllers', nargs='+', type=parse_controller, default=None,
                        metavar='NAME', help='robustness: fly only these controllers (default: '
                        'every registered one; smc_nn flies both of its adaptation laws)')
    parser.add_argument('--seeds', type=int, default=4,
                        help='robustness: seeds per controller, trajectory and condition '
                        '(default: %(default)s, giving 1,500 flights)')
    parser.add_argument('--trajectories', nargs='+', default=list(PAPER_TRAJECTORIES),
                        type=parse_trajectory, metavar='NAME',
                        help="trajectories to fly (default: the paper's three; any registered, "
                        'quad_bringup trajectories lists them)')
    parser.add_argument('--cases', nargs='+', type=parse_case, default=None,
                        metavar='CONTROLLER:GAIN',
                        help="offline: fly only these cases of the paper's matrix, e.g. "
                        'smc:0.8 smc_nn:0 smc_nn:0.8')
    parser.add_argument('--replay', type=int, default=0, metavar='N',
                        help='robustness: replay N chosen flights (SMC-NN on the circle, the '
                        'largest magnitude of each kind) through the real graph in lockstep '
                        'and compare them with the batched core (default: %(default)s)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='parallel flights (default: %(default)s); with --engine ray, the '
                        'CPUs of a local Ray instance')
    cli.add_engine_options(parser)
    parser.add_argument('--chunk', type=int, default=None, metavar='N',
                        help='robustness: flights per batch of the array core (default: the '
                        f'flights shared out over the workers, at most {campaign.MAX_CHUNK})')
    args = parser.parse_args(argv)
    if not (args.offline or args.robustness):
        parser.error('choose --offline or --robustness (the study through the ROS graph is '
                     '`quad_bringup study --paper`)')
    if args.out is None:
        args.out = 'results/offline_study' if args.offline else 'results/robustness'
    if args.seeds < 1:
        parser.error(f'--seeds must be at least 1, got {args.seeds}')
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration must be positive, got {args.duration}')
    if args.jobs < 1:
        parser.error(f'--jobs must be at least 1, got {args.jobs}')
    if args.chunk is not None and args.chunk < 1:
        parser.error(f'--chunk must be at least 1, got {args.chunk}')
    return args


def campaign_arguments(args) -> dict:
    """Return the arguments that define a robustness campaign's flights (its store's key)."""
    chosen = {'controllers': args.controllers} if args.controllers else {}  # (older stores)
    return {'seeds': args.seeds, 'duration': args.duration, 'trajectories': args.trajectories,
            'scenario': args.scenario, 'set': args.set, 'with': args.with_,
            'physics_rate': args.physics_rate, 'control_rate': args.control_rate, **chosen}


def main(argv=None, stops=None):
    """Run the offline or the robustness study; return the exit code."""
    stops = stops or for_process()  # SIGINT and SIGTERM are recorded, never raised
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.stops = stops
    code = robustness_main(args) if args.robustness else offline_main(args)
    if stops.requested and code not in (130, 143):  # after the last look: all was done
        print(stops.line('quad_study', f'it had done its work (exit {code} otherwise)'),
              file=sys.stderr, flush=True)
        return stops.code()
    return code


def _flight_key(scenario: Scenario) -> str:
    return hashlib.sha256(json.dumps(scenario.as_dict(), sort_keys=True,
                                     default=str).encode()).hexdigest()


def _kept_flight(folder: str, scenario: Scenario):
    """Return the (result, plot log) of a flight kept in ``folder`` from before, else None."""
    try:
        with open(os.path.join(folder, f'{scenario.name}.json'), encoding='utf-8') as stream:
            kept = json.load(stream)
        if kept['key'] != _flight_key(scenario):
            return None
        with np.load(os.path.join(folder, f'{scenario.name}.npz')) as arrays:
            return kept['result'], {k: arrays[k] for k in arrays.files}
    except (OSError, ValueError, KeyError):
        return None


def _keep_flight(folder: str, scenario: Scenario, result, log) -> None:
    """Keep a flown flight (its result and plot log), each file whole or not at all."""
    with atomic_path(os.path.join(folder, f'{scenario.name}.npz')) as temporary:
        np.savez(temporary, **log)
    atomic_write(os.path.join(folder, f'{scenario.name}.json'),
                 json.dumps({'key': _flight_key(scenario), 'result': result}, default=str))


def offline_main(args):
    """Fly the paper's matrix offline, each flight kept as it ends; return the exit code."""
    stops = args.stops
    try:
        scenarios = paper_matrix(scenario_from_args(args), cases=args.cases or PAPER_CASES,
                                 trajectories=args.trajectories)
    except ParameterError as err:
        print(f'quad_study: {err}', file=sys.stderr)
        return 2
    duration = scenarios[0].sim.duration
    store = os.path.join(args.out, 'flights')
    os.makedirs(store, exist_ok=True)
    results, logs = [None] * len(scenarios), [None] * len(scenarios)
    for i, scenario in enumerate(scenarios):
        kept = _kept_flight(store, scenario)
        if kept is not None:
            results[i], logs[i] = kept
    todo = [i for i, r in enumerate(results) if r is None]
    print(f'quad_study: flying {len(todo)} runs of {duration:g} s offline on {args.jobs} '
          'process(es)' + (f' ({len(scenarios) - len(todo)} kept from before in {store})'
                           if len(todo) < len(scenarios) else ''), flush=True)
    start = time.perf_counter()
    figure_dir = None if args.no_plots else os.path.join(args.out, 'figures')
    if figure_dir:
        os.makedirs(figure_dir, exist_ok=True)
    pool = ProcessPoolExecutor(max_workers=args.jobs, initializer=leave_signals_to_parent)
    try:
        futures = {pool.submit(_fly_and_evaluate, scenarios[i], figure_dir): i for i in todo}
        pending, done = set(futures), len(scenarios) - len(todo)
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in finished:
                i = futures[future]
                try:
                    results[i], logs[i] = future.result()
                except (FlightDiverged, ControllerFailed) as err:
                    print(f'quad_study: {err}', file=sys.stderr)
                    return 1
                except BrokenProcessPool:  # a worker killed while it started (a stop)
                    stops.check()
                    raise
                _keep_flight(store, scenarios[i], results[i], logs[i])
                done += 1
                _say_flight(done, len(scenarios), scenarios[i], results[i])
            stops.check()
        extra = {'duration': duration, 'mode': 'offline'}
        if figure_dir:
            print('quad_study: writing the comparison figures', flush=True)
            written = write_figures(scenarios, results, logs, figure_dir)
            extra['adaptation_figures'] = [os.path.relpath(p, args.out) for p in written
                                           if p.endswith('adaptation.png')]
        stops.check()
        if args.cases is None:
            print('quad_study: SMC-NN at 250 Hz and 1 kHz control (the rate dependence)',
                  flush=True)
            extra['control_rate'] = beyond.control_rate_check(scenario_from_args(args))
        stops.check()
    except StopRequested:
        stop_pool(pool, lambda: True)  # a flight is a few seconds of work: not waited for
        for folder in (figure_dir, store):
            if folder:
                remove_temporaries(folder)  # what a killed worker was writing
        flown = sum(r is not None for r in results)
        print(stops.line('quad_study', f'{flown} of {len(scenarios)} flights flown, kept in '
                         f'{store}; the report not written', 'the same command flies the '
                         'rest and writes it'), file=sys.stderr, flush=True)
        return stops.code()
    finally:
        stop_pool(pool, lambda: stops.hurried)
    extra['wall_time'] = time.perf_counter() - start
    wall = extra['wall_time']
    paths = write_report(results, args.out, "Offline study: the paper's Table 4 beside ours",
                         extra)
    print()
    print(text_table(results))
    print(f'\nquad_study: {len(results)} runs in {wall:.1f} s; wrote {paths["markdown"]} and '
          f'{paths["json"]}')
    failed = [f'{r["scenario"]["name"]} ({r["flight"]})' for r in results if r['flight']]
    if failed:
        print(f'quad_study: {len(failed)} of {len(results)} flights failed: {"; ".join(failed)}',
              file=sys.stderr)
        return 1
    return 0


def _say_flight(done: int, total: int, scenario: Scenario, r) -> None:
    after = r['tracking']['after_transient'] or {}
    rmse = after.get('rmse_3d')
    osc = r['oscillation']['u1']['seconds']
    print(f'[{done:2d}/{total}] {scenario.name:24s} {r["wall_time"]:5.2f} s wall  '
          f'T_osc(U1) {osc:4.0f} s  RMSE>10s {rmse if rmse is None else f"{rmse:.2e}"} m',
          flush=True)


def robustness_main(args):
    """Run the Monte Carlo robustness study; return the exit code."""
    try:
        base = scenario_from_args(args, builtin={'sim': {'duration': ROBUSTNESS_DURATION}})
    except ParameterError as err:
        print(f'quad_study: {err}', file=sys.stderr)
        return 2
    if not base.sim.duration > robustness.TRANSIENT:
        print(f'quad_study: --duration must exceed the {robustness.TRANSIENT:g} s transient '
              f'the robustness metrics leave out, got {base.sim.duration:g}', file=sys.stderr)
        return 2
    args.duration = base.sim.duration
    flights = robustness.matrix(seeds=args.seeds, base=base, trajectories=args.trajectories,
                                controllers=robustness.labels_of(
                                    args.controllers or list(CONTROLLERS)))
    where = (f'{args.jobs} process(es)' if args.engine == 'local' else
             f'Ray ({args.address or os.environ.get("RAY_ADDRESS") or "local instance"})')
    store = os.path.join(args.out, 'campaign')
    print(f'quad_study: {len(flights)} robustness flights of {args.duration:g} s on the '
          f'batched core, {where}; results kept in {store}', flush=True)
    start = time.perf_counter()
    nodes: set = set()
    try:
        results = robustness.run(flights, jobs=args.jobs, chunk=args.chunk, engine=args.engine,
                                 address=args.address, store=store,
                                 arguments=campaign_arguments(args), nodes=nodes,
                                 stops=args.stops)
    except campaign.CampaignError as err:
        print(f'quad_study: {err}', file=sys.stderr)
        return 2
    except StopRequested:
        print(args.stops.line('quad_study', f'the finished chunks are kept in {store}',
                              'the same command flies the rest'), file=sys.stderr, flush=True)
        return args.stops.code()
    wall = time.perf_counter() - start
    if args.engine == 'ray':
        print(f'quad_study: the chunks flew on {len(nodes)} Ray node(s): '
              f'{", ".join(sorted(n[:12] for n in nodes)) or "none (all stored)"}', flush=True)
    if args.stops.requested:
        print(args.stops.line('quad_study', f'every flight is kept in {store}; the report '
                              'not written', 'the same command writes it'), file=sys.stderr,
              flush=True)
        return args.stops.code()
    paths = robustness.write_report(flights, results, args.out, args.seeds, args.duration, wall,
                                    figures=not args.no_plots)
    print(paths['conclusion'])
    if args.replay:
        from bringup_scripts.orchestrator import Stopped
        try:
            replay_through_graph(flights, results, args)
        except (Stopped, StopRequested):
            print(args.stops.line('quad_study', f'the robustness report is written in '
                                  f'{args.out}; the replay was stopped (its bags finalized)'),
                  file=sys.stderr, flush=True)
            return args.stops.code()
    print(f'quad_study: {len(flights)} flights in {wall:.1f} s; wrote {paths["markdown"]} and '
          f'{paths["json"]}')
    return 0


def replay_through_graph(flights, results, args):
    """Fly a chosen subset again through the ROS graph (lockstep); compare with the core."""
    from bringup_scripts.orchestrator import Run
    from quad_smc_nn.bag.flight_log import flight_log
    chosen = robustness.replay_subset(flights, args.replay)
    jobs = [(flights[i].scenario.with_(name=f'replay-{n}'),
             os.path.join(args.out, 'replay', f'replay-{n}')) for n, i in enumerate(chosen, 1)]
    if args.engine == 'ray':
        from bringup_scripts.remote import fly_graph
        print(f'quad_study: replaying {len(jobs)} flights through the graph as Ray tasks',
              flush=True)
        runs = dict(fly_graph(jobs, address=args.address, cpus=args.jobs, stops=args.stops))
    else:
        runs = {}
        for n, (scenario, out) in enumerate(jobs):
            print(f'quad_study: replay [{n + 1}/{len(jobs)}] {flights[chosen[n]].scenario.name} '
                  'through the graph', flush=True)
            args.stops.check()
            run = Run(scenario, out, progress=False, stops=args.stops)
            runs[n] = {**run.execute(), 'wall_time': run.wall_time}
    rows = []
    for n, i in enumerate(chosen):
        flight, scenario = flights[i], jobs[n][0]
        log, _ = flight_log(runs[n]['bag'], scenario)
        graph = flight_metrics(log, scenario)
        rows.append({'flight': flight.scenario.name, 'kind': flight.condition.kind,
                     'magnitude': flight.condition.magnitude, 'core': results[i],
                     'graph': graph, 'wall_time': runs[n]['wall_time']})
    text = robustness.replay_markdown(rows)
    atomic_write(os.path.join(args.out, 'replay.md'), text)
    print(text)


if __name__ == '__main__':
    sys.exit(main())
