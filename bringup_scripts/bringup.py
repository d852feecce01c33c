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
import sys
import time
from typing import Dict, List, Sequence

from bringup_scripts import evaluate as evaluation
from bringup_scripts.orchestrator import domain_id, Run, RunError, Stopped
from quad_smc_nn.bag_log import EvaluationError
from quad_smc_nn.offline import Scenario
from quad_smc_nn.params import ParameterError
from quad_smc_nn.study import (PAPER_CASES, paper_matrix, PAPER_TRAJECTORIES, parse_case,
                               run_name)
from quad_smc_nn.supervisor import LaunchError
import yaml

# --with KIND=VALUE: the stronger disturbances (SPEC 7), each off by default.
KINDS = {
    'wind': lambda v: {'wind_x': v},
    'gust': lambda v: {'gust_std': v},
    'payload': lambda v: {'payload_mass': v},
    'mass_mismatch': lambda v: {'mass_mismatch': v},
    'inertia_mismatch': lambda v: {'inertia_mismatch': v},
    'noise': lambda v: {'noise_position': 0.01 * v, 'noise_velocity': 0.02 * v,
                        'noise_angle': 0.005 * v, 'noise_rate': 0.02 * v},
}


def say(text: str):
    """Print one line of progress for the user."""
    print(f'quad_bringup: {text}', flush=True)


def parse_kind(text: str):
    """Return (kind, value) of ``KIND=VALUE``."""
    kind, _, value = text.partition('=')
    if kind not in KINDS:
        raise ParameterError(f'--with {text}: unknown kind (known: {", ".join(KINDS)})')
    try:
        return kind, float(value)
    except ValueError:
        raise ParameterError(f'--with {text}: {value!r} is not a number') from None


def parse_set(text: str):
    """Return (section, field, value) of ``section.field=value`` (value parsed as YAML)."""
    name, sep, value = text.partition('=')
    section, dot, field = name.partition('.')
    if not (sep and dot):
        raise ParameterError(f'--set {text}: expected section.field=value')
    return section, field, yaml.safe_load(value)


def scenario_from_args(args) -> Scenario:
    """Build the scenario: defaults, then --scenario YAML, then the flags."""
    scenario = Scenario.from_yaml(args.scenario)
    sections: Dict[str, Dict] = {'sim': {}, 'controller': {}, 'trajectory': {},
                                 'disturbance': {}}
    if args.duration is not None:
        sections['sim']['duration'] = args.duration
    if args.physics_rate is not None:
        sections['sim']['physics_rate'] = args.physics_rate
    if args.control_rate is not None:
        sections['sim']['control_rate'] = args.control_rate
    if args.controller:
        sections['controller']['kind'] = args.controller
    if args.trajectory:
        sections['trajectory']['kind'] = args.trajectory
    if args.gains is not None:
        sections['disturbance'].update(gain_a=args.gains, gain_b=args.gains,
                                       gain_c=args.gains, gain_d=args.gains)
    for text in args.with_ or []:
        kind, value = parse_kind(text)
        sections['disturbance'].update(KINDS[kind](value))
    for text in args.set or []:
        section, field, value = parse_set(text)
        sections.setdefault(section, {})[field] = value
    unknown = sorted(set(sections) - {'sim', 'controller', 'trajectory', 'disturbance',
                                      'vehicle'})
    if unknown:
        raise ParameterError(f'--set: unknown section {unknown[0]!r}')
    updated = scenario.with_(**{k: v for k, v in sections.items() if v})
    d = updated.disturbance
    name = args.name or run_name(updated.controller.kind, updated.trajectory.kind, d.gain_a)
    return updated.with_(name=name)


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
    counts = result['bag_check']['counts']
    say(f'{scenario.name}: flew in {result["wall_time"]:.1f} s wall (real-time factor '
        f'{scenario.sim.duration / result["wall_time"]:.2f} including start and stop); bag '
        f'finalized, {counts.get("/quad/odom", 0)} states, {sum(counts.values())} messages')
    if not args.no_eval:
        result['metrics'] = evaluate(result['bag'], os.path.join(out_dir, 'eval'),
                                     scenario.name, not args.no_plots)
    return result


def add_flight_options(parser):
    """Options shared by run and study."""
    parser.add_argument('--time-mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help='lockstep (default: as fast as DDS allows, reproduces the '
                        'offline core) or realtime (paced by the wall clock)')
    parser.add_argument('--duration', type=float, default=None,
                        help="sim seconds per flight (default: the scenario's, 60)")
    parser.add_argument('--realtime-priority', type=int, default=0, metavar='P',
                        help='graph.realtime_priority of the three nodes: SCHED_FIFO priority '
                        '1-98 of their threads (needs CAP_SYS_NICE or root; default 0: the '
                        'default scheduler)')
    parser.add_argument('--physics-rate', type=float, default=None, help='physics rate, Hz')
    parser.add_argument('--control-rate', type=float, default=None, help='control rate, Hz')
    parser.add_argument('--scenario', default=None, help='YAML scenario (sections vehicle, '
                        'sim, disturbance, controller, trajectory)')
    parser.add_argument('--set', action='append', metavar='SECTION.FIELD=VALUE',
                        help='set any scenario parameter, e.g. controller.eps_z=2 (repeatable)')
    parser.add_argument('--with', dest='with_', action='append', metavar='KIND=VALUE',
                        help=f'add a stronger disturbance: {", ".join(KINDS)} (repeatable)')
    parser.add_argument('--domain-id', default=None,
                        help='ROS_DOMAIN_ID for the graph (default: $ROS_DOMAIN_ID, else '
                        'derived from the process id)')
    parser.add_argument('--no-eval', action='store_true', help='skip the evaluation')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def parse_args(argv):
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='quad_bringup', description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='fly one scenario through the graph')
    add_flight_options(run)
    run.add_argument('--controller', choices=('smc', 'smc_nn', 'pid'), default=None)
    run.add_argument('--trajectory', choices=('circle', 'spiral', 'lemniscate', 'hover'),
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
    return args


def study_scenarios(args) -> List[Scenario]:
    """Return the study's scenarios."""
    base = Scenario.from_yaml(args.scenario)
    extra: Dict = {}
    for text in args.with_ or []:
        kind, value = parse_kind(text)
        extra.update(KINDS[kind](value))
    for text in args.set or []:
        section, field, value = parse_set(text)
        base = base.with_(**{section: {field: value}})
    if extra:
        base = base.with_(disturbance=extra)
    cases: Sequence = args.cases or PAPER_CASES
    if args.sweep_gains:
        cases = [(c, g) for g in args.sweep_gains for c in ('smc', 'smc_nn')]
    duration = args.duration if args.duration is not None else base.sim.duration
    sim = {k: v for k, v in (('physics_rate', args.physics_rate),
                             ('control_rate', args.control_rate)) if v is not None}
    if sim:
        base = base.with_(sim=sim)
    return paper_matrix(duration, base, cases=cases, trajectories=args.trajectories)


def run_study(args) -> int:
    """Fly the study matrix, one bag per run, then the comparison report."""
    scenarios = study_scenarios(args)
    if os.path.exists(args.out) and os.listdir(args.out):
        raise LaunchError(f'{args.out} exists and is not empty: choose another --out')
    say(f'study: {len(scenarios)} runs through the graph ({args.time_mode}), into {args.out}')
    start = time.monotonic()
    # Each bag is evaluated (in a worker process) as soon as its flight ended, while the
    # next one flies: the flights leave about a third of the two cores idle.
    pipeline = None if args.no_eval else evaluation.evaluation_for(
        os.path.join(args.out, 'report'), plots=not args.no_plots)
    try:
        for i, scenario in enumerate(scenarios, start=1):
            say(f'[{i}/{len(scenarios)}] {scenario.name}')
            result = Run(scenario, os.path.join(args.out, 'runs', scenario.name),
                         time_mode=args.time_mode, domain=args.domain,
                         progress=not args.quiet,
                         realtime_priority=args.realtime_priority).execute()
            say(f'[{i}/{len(scenarios)}] {scenario.name}: {result["wall_time"]:.1f} s wall, '
                f'{result["bag_check"]["counts"].get("/quad/odom", 0)} states recorded')
            if pipeline is not None:
                pipeline.report_ready()
                pipeline.add(result['bag'], scenario.name)
        flown = time.monotonic() - start
        if pipeline is None:
            say(f'study: {len(scenarios)} runs flown in {flown:.1f} s; evaluation skipped')
            return 0
        results, failed = pipeline.finish(
            title=f"Graph study ({args.time_mode}): the paper's Table 4 beside ours",
            extra={'time_mode': args.time_mode, 'flight_wall_time': flown})
    finally:
        if pipeline is not None:
            pipeline.pool.shutdown(cancel_futures=True)
    if failed:
        raise RunError(f'evaluation failed: {failed[0]}')
    from quad_smc_nn.study import text_table
    print()
    print(text_table(results))
    say(f'study: {len(scenarios)} runs in {time.monotonic() - start:.1f} s wall '
        f'({flown:.1f} s flying); report in {os.path.join(args.out, "report")}')
    return 0


def main(argv=None) -> int:
    """Run quad_bringup; return the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == 'study':
            return run_study(args)
        scenario = scenario_from_args(args)
        out_dir = args.out or os.path.join('results', 'runs', scenario.name)
        result = fly(scenario, out_dir, args)
        if 'metrics' in result:
            from quad_smc_nn.study import text_table
            print()
            print(text_table([result['metrics']]))
        say(f'done: {out_dir}')
        return 0
    except (ParameterError, LaunchError) as err:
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
