"""
``quad_bringup``: fly scenarios through the real ROS 2 graph, without a launch system.

``quad_bringup run`` brings up the recorder and the three nodes in a domain of
their own, flies one scenario (lockstep by default), stops everything in order,
checks the bag and evaluates it. ``quad_bringup study --paper`` does that for the
paper's matrix and writes the comparison report (Table 4 beside the paper's
numbers, and the figures) into one folder.
"""

import os
import sys
import time
from typing import Dict, List, Sequence

from bringup_scripts import cli
from bringup_scripts import evaluate as evaluation
from bringup_scripts.orchestrator import domain_id, Run, RunError, Stopped
from bringup_scripts.scenario_args import add_scenario_options, scenario_from_args
from quad_smc_nn.analysis.campaign import CampaignError
from quad_smc_nn.analysis.study import (PAPER_CASES, paper_matrix, PAPER_TRAJECTORIES, parse_case,
                                        run_name)
from quad_smc_nn.bag.flight_log import EvaluationError
from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import TRAJECTORIES
from quad_smc_nn.ros import topics
from quad_smc_nn.supervisor import LaunchError


def say(text: str):
    """Print one line of progress for the user."""
    print(f'quad_bringup: {text}', flush=True)


def run_scenario(args) -> Scenario:
    """Return the scenario of ``quad_bringup run`` (defaults < --scenario < flags)."""
    scenario = scenario_from_args(args)
    d = scenario.disturbance
    name = args.name or run_name(scenario.controller.kind, scenario.trajectory.kind, d.gain_a)
    return scenario.with_(name=name)


def evaluate(bag_dir: str, out_dir: str, name: str, plots: bool):
    """Evaluate one bag into ``out_dir``; return its metrics dict."""
    try:
        return evaluation.evaluate_bags([bag_dir], out_dir, plots=plots, names=[name])[0]
    except EvaluationError as err:
        raise RunError(f'evaluation failed: {err}') from None


def fly(scenario: Scenario, out_dir: str, args) -> Dict:
    """Fly one scenario through the graph; evaluate it unless told not to."""
    say(f'{scenario.name}: {args.time_mode}, {scenario.sim.duration:g} s sim, '
        f'domain {args.domain}, output {out_dir}')
    result = Run(scenario, out_dir, time_mode=args.time_mode, domain=args.domain,
                 progress=not args.quiet, realtime_priority=args.realtime_priority).execute()
    check = result['bag_check']
    say(f'{scenario.name}: flew in {result["wall_time"]:.1f} s wall (real-time factor '
        f'{scenario.sim.duration / result["wall_time"]:.2f} including start and stop); bag '
        f'finalized, {check["samples"][topics.ODOM]} states, '
        f'{sum(check["counts"].values())} messages')
    if not args.no_eval:
        result['metrics'] = evaluate(result['bag'], os.path.join(out_dir, 'eval'),
                                     scenario.name, not args.no_plots)
    return result


def add_flight_options(parser):
    """Options shared by run and study."""
    parser.add_argument('--time-mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help='lockstep (default: as fast as DDS allows, reproduces the '
                        'offline core) or realtime (paced by the wall clock)')
    add_scenario_options(parser, '60')
    parser.add_argument('--realtime-priority', type=int, default=0, metavar='P',
                        help='graph.realtime_priority of the three nodes: SCHED_FIFO priority '
                        '1-98 of their threads (needs CAP_SYS_NICE or root; default 0: the '
                        'default scheduler)')
    parser.add_argument('--domain-id', default=None,
                        help='ROS_DOMAIN_ID for the graph (default: $ROS_DOMAIN_ID, else '
                        'derived from the process id)')
    parser.add_argument('--no-eval', action='store_true', help='skip the evaluation')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def parse_args(argv):
    """Parse the command line."""
    parser = cli.Parser(prog='quad_bringup', description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='fly one scenario through the graph')
    add_flight_options(run)
    run.add_argument('--controller', choices=tuple(CONTROLLERS), default=None)
    run.add_argument('--trajectory', choices=tuple(TRAJECTORIES),
                     default=None)
    run.add_argument('--gains', type=float, default=None,
                     help="the paper's disturbance gains A = B = C = D")
    run.add_argument('--name', default=None, help='run name (default from the scenario)')
    run.add_argument('--out', default=None, help='output folder (default: results/runs/NAME)')
    study = sub.add_parser('study', help='fly a study matrix through the graph')
    add_flight_options(study)
    study.add_argument('--paper', action='store_true', required=True,
                       help="the paper's matrix: SMC with A..D = 0.8, SMC-NN with 0 and 0.8, "
                       'SMC with 0, on the circle, spiral and lemniscate')
    study.add_argument('--sweep-gains', type=float, nargs='+', default=None, metavar='G',
                       help='fly SMC and SMC-NN at each of these A = B = C = D instead of the '
                       "paper's 0 and 0.8")
    study.add_argument('--cases', nargs='+', type=parse_case, default=None,
                       metavar='CONTROLLER:GAIN',
                       help="fly only these cases of the paper's matrix, e.g. smc:0.8 "
                       'smc_nn:0 smc_nn:0.8 (the nine runs of SPEC 11)')
    study.add_argument('--trajectories', nargs='+', choices=PAPER_TRAJECTORIES,
                       default=list(PAPER_TRAJECTORIES))
    study.add_argument('--out', default='results/graph_study', help='output folder '
                       '(default: %(default)s)')
    study.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                       help='graphs flying at once, each in a domain of its own (default: the '
                       'CPU count, %(default)s); with --engine ray, the CPUs of a local Ray '
                       'instance')
    cli.add_engine_options(study)
    args = parser.parse_args(argv)
    try:
        args.domain = domain_id(args.domain_id if args.domain_id is not None
                                else os.environ.get('ROS_DOMAIN_ID'))
    except LaunchError as err:
        parser.error(str(err))
    if not 0 <= args.realtime_priority <= 98:
        parser.error(f'--realtime-priority must be 0-98, got {args.realtime_priority}')
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration must be positive, got {args.duration}')
    if getattr(args, 'jobs', 1) < 1:
        parser.error(f'--jobs must be at least 1, got {args.jobs}')
    return args


def study_scenarios(args) -> List[Scenario]:
    """
    Return the study's scenarios: defaults < --scenario < flags, then the matrix's axes.

    Each run sets its own controller.kind, trajectory.kind and gains A..D (the matrix).
    """
    base = scenario_from_args(args)
    cases: Sequence = args.cases or PAPER_CASES
    if args.sweep_gains:
        cases = [(c, g) for g in args.sweep_gains for c in ('smc', 'smc_nn')]
    return paper_matrix(base, cases=cases, trajectories=args.trajectories)


def run_study(args) -> int:
    """Fly the study matrix, one bag per run, then the comparison report."""
    scenarios = study_scenarios(args)
    if os.path.exists(args.out) and os.listdir(args.out):
        raise LaunchError(f'{args.out} exists and is not empty: choose another --out')
    jobs = min(args.jobs, len(scenarios))
    say(f'study: {len(scenarios)} runs through the graph ({args.time_mode}'
        + (f', {jobs} graphs at once' if jobs > 1 and args.engine == 'local' else '')
        + f'), into {args.out}')
    start = time.monotonic()
    # Each bag is evaluated (in a worker process, nice 19) as soon as its flight ended,
    # while the next ones fly.
    pipeline = None if args.no_eval else evaluation.evaluation_for(
        os.path.join(args.out, 'report'), plots=not args.no_plots)
    crashed: List[str] = []
    try:
        for i, scenario, result in _flights(scenarios, args):
            say(f'[{i}/{len(scenarios)}] {scenario.name}: {result["wall_time"]:.1f} s wall, '
                f'{result["bag_check"]["samples"][topics.ODOM]} states recorded'
                + (f', on CPU {",".join(map(str, result["cpus"]))}' if result.get('cpus') else '')
                + (f' (Ray node {result["node"][:12]} on {result["host"]}, domain '
                   f'{result["domain"]})'
                   if 'node' in result else ''))
            if result['flight']:
                crashed.append(scenario.name)
                print(f'quad_bringup: [{i}/{len(scenarios)}] {scenario.name}: flight failed: '
                      f'{result["flight"]}', file=sys.stderr, flush=True)
            if pipeline is not None:
                pipeline.report_ready()
                pipeline.add(result['bag'], scenario.name)
        flown = time.monotonic() - start
        if pipeline is None:
            say(f'study: {len(scenarios)} runs flown in {flown:.1f} s; evaluation skipped')
            return _failed_flights(crashed, len(scenarios))
        results, failed = pipeline.finish(
            title=f"Graph study ({args.time_mode}): the paper's Table 4 beside ours",
            extra={'time_mode': args.time_mode, 'flight_wall_time': flown, 'graphs_at_once': jobs
                   if args.engine == 'local' else None},
            order=[s.name for s in scenarios])
    finally:
        if pipeline is not None:
            pipeline.pool.shutdown(cancel_futures=True)
    if failed:
        raise RunError(f'evaluation failed: {failed[0]}')
    from quad_smc_nn.analysis.study import text_table
    print()
    print(text_table(results))
    say(f'study: {len(scenarios)} runs in {time.monotonic() - start:.1f} s wall '
        f'({flown:.1f} s flying); report in {os.path.join(args.out, "report")}')
    return _failed_flights(crashed, len(scenarios))


def _flights(scenarios: List[Scenario], args):
    """Yield (number, scenario, result) of each flight: one after another, or as Ray tasks."""
    out = [os.path.join(args.out, 'runs', s.name) for s in scenarios]
    if args.engine == 'ray':
        from bringup_scripts.remote import fly_graph
        say(f'study: {len(scenarios)} Ray tasks, one graph flight each')
        for i, result in fly_graph(list(zip(scenarios, out)), address=args.address,
                                   time_mode=args.time_mode,
                                   realtime_priority=args.realtime_priority, cpus=args.jobs):
            yield i + 1, scenarios[i], result
        return
    if min(args.jobs, len(scenarios)) > 1:
        from bringup_scripts.parallel import fly_parallel
        started = lambda i, domain: say(  # noqa: E731
            f'[{i + 1}/{len(scenarios)}] {scenarios[i].name} (domain {domain})')
        for i, result in fly_parallel(list(zip(scenarios, out)), args.jobs, args.domain,
                                      args.time_mode, args.realtime_priority, started):
            yield i + 1, scenarios[i], result
        return
    for i, scenario in enumerate(scenarios, start=1):
        say(f'[{i}/{len(scenarios)}] {scenario.name}')
        yield i, scenario, Run(scenario, out[i - 1], time_mode=args.time_mode,
                               domain=args.domain, progress=not args.quiet,
                               realtime_priority=args.realtime_priority).execute()


def _failed_flights(crashed: List[str], total: int) -> int:
    """Say how many flights failed (the table marks them); return the exit code."""
    if not crashed:
        return 0
    print(f'quad_bringup: study: {len(crashed)} of {total} flights failed: '
          f'{", ".join(crashed)}', file=sys.stderr)
    return 1


def main(argv=None) -> int:
    """Run quad_bringup; return the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == 'study':
            return run_study(args)
        scenario = run_scenario(args)
        out_dir = args.out or os.path.join('results', 'runs', scenario.name)
        result = fly(scenario, out_dir, args)
        if 'metrics' in result:
            from quad_smc_nn.analysis.study import text_table
            print()
            print(text_table([result['metrics']]))
        if result['flight']:
            print(f'quad_bringup: flight failed: {result["flight"]}; bag and logs in {out_dir}',
                  file=sys.stderr)
            return 1
        say(f'done: {out_dir}')
        return 0
    except (ParameterError, LaunchError, CampaignError) as err:
        print(f'quad_bringup: {err}', file=sys.stderr)
        return 2
    except Stopped as err:
        print(f'quad_bringup: {err}', file=sys.stderr)
        return 130
    except RunError as err:
        print(f'quad_bringup: run failed: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
