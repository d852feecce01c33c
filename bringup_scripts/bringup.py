"""
``quad_bringup``: fly scenarios through the real ROS 2 graph, without a launch system.

``quad_bringup run`` brings up the recorder and the three nodes in a domain of
their own, flies one scenario (lockstep by default), stops everything in order,
checks the bag and evaluates it. ``quad_bringup study --paper`` does that for the
paper's matrix and writes the comparison report (Table 4 beside the paper's
numbers, and the figures) into one folder.
"""

import argparse
import os
import socket
import sys
from typing import Dict, List, Sequence

from bringup_scripts import cli
from bringup_scripts import evaluate as evaluation
from bringup_scripts.orchestrator import (check_free_space, domain_id, RecordStopped, Run,
                                          RunError, Stopped)
from bringup_scripts.scenario_args import add_scenario_options, scenario_from_args
from quad_smc_nn.analysis.campaign import CampaignError
from quad_smc_nn.analysis.study import (PAPER_CASES, paper_matrix, PAPER_TRAJECTORIES, parse_case,
                                        parse_trajectory,
                                        run_name)
from quad_smc_nn.bag.flight_log import EvaluationError
from quad_smc_nn.core.controllers import CONTROLLERS, PLUGIN_PROBLEMS
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import PLUGIN_PROBLEMS as TRAJECTORY_PROBLEMS, TRAJECTORIES
from quad_smc_nn.protocols.live import listen_address, NO_AUTHENTICATION
from quad_smc_nn.protocols.outcome import Outcome
from quad_smc_nn.protocols.stops import for_process, StopRequested
from quad_smc_nn.ros import topics
from quad_smc_nn.supervisor import LaunchError


def say(text: str):
    """Print one line of progress for the user."""
    print(f'quad_bringup: {text}', flush=True)


def live_address(text: str):
    """Parse ``--live [HOST:]PORT``: a free port there, else one line (argparse type)."""
    try:
        address = listen_address(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    if address.port:
        family = socket.AF_INET6 if ':' in address.host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            try:
                probe.bind((address.host, address.port))
            except OSError as error:
                raise argparse.ArgumentTypeError(
                    f'{text!r}: cannot listen there: {error.strerror}') from None
    if not address.loopback:
        print(f'quad_bringup: warning: {NO_AUTHENTICATION.format(host=address.host)}',
              file=sys.stderr, flush=True)
    return address


def run_scenario(args) -> Scenario:
    """Return the scenario of ``quad_bringup run`` (defaults < --scenario < flags)."""
    scenario = scenario_from_args(args)
    d = scenario.disturbance
    name = args.name or run_name(scenario.controller.kind, scenario.trajectory.kind, d.gain_a)
    return scenario.with_(name=name)


def evaluate(bag_dir: str, out_dir: str, name: str, plots: bool, stops=None):
    """Evaluate one bag into ``out_dir``; return its metrics dict."""
    try:
        return evaluation.evaluate_bags([bag_dir], out_dir, plots=plots, names=[name],
                                        stops=stops)[0]
    except EvaluationError as err:
        raise RunError(f'evaluation failed: {err}') from None


def fly(scenario: Scenario, out_dir: str, args) -> Dict:
    """Fly one scenario through the graph; evaluate it unless told not to."""
    say(f'{scenario.name}: {args.time_mode}, {scenario.sim.duration:g} s sim, '
        f'domain {args.domain}, output {out_dir}')
    live = getattr(args, 'live', None)
    result = Run(scenario, out_dir, time_mode=args.time_mode, domain=args.domain,
                 progress=not args.quiet, realtime_priority=args.realtime_priority,
                 writer_history=args.writer_history, stops=args.stops,
                 live=live and (live.host, live.port),
                 on_live=lambda url: say(f'{scenario.name}: live view at {url} (Foxglove: Open '
                                         'connection, Foxglove WebSocket URL)')).execute()
    args.flown = result['bag']
    check, record = result['bag_check'], result['record']
    say(f'{scenario.name}: flew in {result["wall_time"]:.1f} s wall (real-time factor '
        f'{scenario.sim.duration / result["wall_time"]:.2f} including start and stop); bag '
        f'{"finalized" if check["finalized"] else "NOT finalized"}, '
        f'{check["samples"][topics.ODOM]} states, {sum(check["counts"].values())} messages')
    for problem in record['problems']:
        print(f'quad_bringup: {scenario.name}: record incomplete: {problem}', file=sys.stderr,
              flush=True)
    for note in record['notes']:
        say(f'{scenario.name}: {note}')
    if not args.no_eval:
        args.stops.check()
        try:
            result['metrics'] = evaluate(result['bag'], os.path.join(out_dir, 'eval'),
                                         scenario.name, not args.no_plots, args.stops)
        except RunError as error:
            if record['complete']:
                raise
            record['problems'].append(str(error))  # what is there could not be evaluated
            print(f'quad_bringup: {scenario.name}: {error}', file=sys.stderr, flush=True)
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
    parser.add_argument('--no-space-check', action='store_true',
                        help='fly even if the free disk space looks too small for the bags')


def parse_args(argv):
    """Parse the command line."""
    parser = cli.Parser(prog='quad_bringup', description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='fly one scenario through the graph')
    add_flight_options(run)
    run.add_argument('--controller', choices=(*CONTROLLERS, *PLUGIN_PROBLEMS), default=None,
                     help='controller.kind (quad_bringup controllers lists them)')
    run.add_argument('--trajectory', type=parse_trajectory, default=None, metavar='NAME',
                     help='trajectory.kind (quad_bringup trajectories lists them)')
    run.add_argument('--gains', type=float, default=None,
                     help="the paper's disturbance gains A = B = C = D")
    run.add_argument('--writer-history', type=float, default=None, metavar='S',
                     help='graph.writer_history: realtime, how many seconds of each stream its '
                     'writer keeps for a recorder that falls behind (default 5)')
    run.add_argument('--live', type=live_address, default=None, metavar='[HOST:]PORT',
                     help='serve the running graph to Foxglove on this port (host 127.0.0.1 '
                     'unless given; docs/live.md)')
    run.add_argument('--name', default=None, help='run name (default from the scenario)')
    run.add_argument('--out', default=None, help='output folder (default: results/runs/NAME)')
    sub.add_parser('controllers', help='list the controllers: built in and from other packages')
    sub.add_parser('trajectories', help='list the trajectories: built in and from other packages')
    sub.add_parser('vehicles', help='list the vehicle presets (--vehicle NAME) and their sources')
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
    study.add_argument('--trajectories', nargs='+', type=parse_trajectory, metavar='NAME',
                       default=list(PAPER_TRAJECTORIES), help="default: the paper's three")
    study.add_argument('--out', default='results/graph_study', help='output folder '
                       '(default: %(default)s)')
    study.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                       help='graphs flying at once, each in a domain of its own (default: the '
                       'CPU count, %(default)s); with --engine ray, the CPUs of a local Ray '
                       'instance')
    cli.add_engine_options(study)
    study.add_argument('--live', type=live_address, default=None, metavar='[HOST:]PORT',
                       help='serve each graph to Foxglove on this port while it flies (the '
                       'runs then fly one at a time; docs/live.md)')
    args = parser.parse_args(argv)
    if args.command in LISTINGS:
        return args
    try:
        args.domain = domain_id(args.domain_id if args.domain_id is not None
                                else os.environ.get('ROS_DOMAIN_ID'))
    except LaunchError as err:
        parser.error(str(err))
    if not 0 <= args.realtime_priority <= 98:
        parser.error(f'--realtime-priority must be 0-98, got {args.realtime_priority}')
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration must be positive, got {args.duration}')
    history = getattr(args, 'writer_history', None)
    if history is not None and not 0.01 <= history <= 60.0:
        parser.error(f'--writer-history must be 0.01-60 s, got {history}')
    if getattr(args, 'jobs', 1) < 1:
        parser.error(f'--jobs must be at least 1, got {args.jobs}')
    if args.command == 'study' and args.live is not None:
        if args.engine == 'ray':
            parser.error('--live watches the graphs of this machine: not with --engine ray')
        args.jobs = 1  # one graph at a time on the one port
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


def run_one(args, outcome: Outcome) -> None:
    """``quad_bringup run``: fly, evaluate, and say what happened (into ``outcome``)."""
    scenario = run_scenario(args)
    out_dir = args.out or os.path.join('results', 'runs', scenario.name)
    if not args.no_space_check:
        check_free_space([scenario], out_dir, args.time_mode)
    result = fly(scenario, out_dir, args)
    if 'metrics' in result:
        from quad_smc_nn.analysis.study import text_table
        print()
        print(text_table([result['metrics']]))
    for problem in result['record']['problems']:
        outcome.record_incomplete(problem)
    if result['flight']:
        outcome.flight_failed(result['flight'])
        print(f'quad_bringup: flight failed: {result["flight"]}; bag and logs in {out_dir}',
              file=sys.stderr)
    elif outcome.record_problems:
        print(f'quad_bringup: flight complete, record incomplete (exit 3): bag and logs in '
              f'{out_dir}', file=sys.stderr)
    else:
        say(f'done: {out_dir}')


def list_controllers() -> int:
    """Print every registered controller and every one left out (with why); return 0."""
    for name, entry in CONTROLLERS.items():
        print(f'{name:16} {entry.label:14} {entry.group.GROUP + ".*":14} {entry.doc}')
    for line in PLUGIN_PROBLEMS.values():
        print(f'left out: {line}')
    return 0


def list_trajectories() -> int:
    """Print every registered trajectory and every one left out (with why); return 0."""
    for name, cls in TRAJECTORIES.items():
        print(f'{name:16} {cls.doc}')
    for line in TRAJECTORY_PROBLEMS.values():
        print(f'left out: {line}')
    return 0


def list_vehicles() -> int:
    """Print every vehicle preset, what it sets and where each value comes from; return 0."""
    from quad_smc_nn.core.vehicles import PRESETS
    for name, preset in PRESETS.items():
        print(f'{name:12} {preset.doc}')
        for what, source in preset.sources:
            print(f'{"":12}   {what}: {source}')
    return 0


LISTINGS = {'controllers': list_controllers, 'trajectories': list_trajectories,
            'vehicles': list_vehicles}


def main(argv=None, stops=None) -> int:
    """Run quad_bringup; return the exit code (docs/graph.md, "Exit codes")."""
    stops = stops or for_process()  # SIGINT and SIGTERM are recorded, never raised
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.stops = stops
    outcome = Outcome()
    if args.command in LISTINGS:
        return LISTINGS[args.command]()
    try:
        stops.check()
        if args.command == 'study':
            from bringup_scripts.graph_study import run_study
            scenarios = study_scenarios(args)
            if not args.no_space_check:
                check_free_space(scenarios, args.out, args.time_mode)
            return run_study(args, scenarios)
        run_one(args, outcome)
    except (ParameterError, LaunchError, CampaignError) as err:
        print(f'quad_bringup: {err}', file=sys.stderr)
        outcome.refused(str(err))
    except (Stopped, StopRequested) as err:
        kept = (str(err) if isinstance(err, Stopped) and str(err) else
                'nothing had flown' if not getattr(args, 'flown', None) else
                f'the bag in {args.flown} is finalized')
        print(stops.line('quad_bringup', kept, 'the same command flies it again'
                         if args.command == 'run' else ''), file=sys.stderr, flush=True)
        outcome.stopped(stops.signum)
    except RecordStopped as err:
        print(f'quad_bringup: record incomplete: {err}', file=sys.stderr)
        outcome.record_incomplete(str(err))
    except RunError as err:
        print(f'quad_bringup: run failed: {err}', file=sys.stderr)
        outcome.flight_failed(str(err))
    if stops.requested and outcome.signal is None:  # after the last look: all was done
        print(stops.line('quad_bringup', 'it had done its work: '
                         + outcome.describe()), file=sys.stderr, flush=True)
        outcome.stopped(stops.signum)
    return outcome.code()


if __name__ == '__main__':
    sys.exit(main())
