"""
``quad_tune``: a controller's own parameter group tuned over the robustness cells.

Each trial flies the cells (trajectories x disturbance conditions x training seeds)
on the batched core; the study lives in Optuna's storage (``--storage``, a SQLite
file in the output folder by default) and the same command resumes it. The best
trial and the hand-set values are then flown on hold-out seeds and compared per
cell; ``tuned.yaml`` is a scenario file and a ROS 2 parameters file at once.
"""

import argparse
import os
import sys
import time

from bringup_scripts import cli
from bringup_scripts.scenario_args import add_scenario_options, scenario_from_args
from quad_smc_nn.analysis import campaign, tuning, tuning_study
from quad_smc_nn.analysis.flight_metrics import BATCH_MIN, fly_metrics, TRANSIENT
from quad_smc_nn.analysis.robustness import conditions
from quad_smc_nn.analysis.study import PAPER_TRAJECTORIES, parse_controller, parse_trajectory
from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.protocols.stops import for_process, StopRequested

DURATION = 40.0  # s: the robustness study's flights, unless the scenario or a flag says


def parse_kind(text: str) -> str:
    """Parse a disturbance kind's command-line name (argparse type)."""
    if text not in tuning.KIND_NAMES:
        known = ', '.join(tuning.KIND_NAMES)
        raise argparse.ArgumentTypeError(f'{text!r}: a kind is one of {known}')
    return tuning.KIND_NAMES[text]


def parse_args(argv):
    """Parse the command line."""
    parser = cli.Parser(prog='quad_tune', description="Tune a controller's own parameter "
                        'group over the robustness cells with Optuna; judge it on hold-out '
                        'seeds.')
    parser.add_argument('--controller', type=parse_controller, default='smc_nn',
                        help='the registered controller whose group is tuned (default: '
                        '%(default)s)')
    add_scenario_options(parser, str(DURATION))
    parser.add_argument('--trials', type=int, default=30,
                        help='trials the study holds when done (default: %(default)s; the '
                        'first of a new study is the hand-set values)')
    parser.add_argument('--train-seeds', type=int, default=2,
                        help='seeds per cell the trials are scored on (default: %(default)s)')
    parser.add_argument('--holdout-seeds', type=int, default=4,
                        help='seeds per cell the result is judged on, after the training ones '
                        '(default: %(default)s)')
    parser.add_argument('--trajectories', nargs='+', type=parse_trajectory,
                        default=list(PAPER_TRAJECTORIES), metavar='NAME',
                        help="the cells' trajectories (default: the paper's three)")
    parser.add_argument('--kinds', nargs='+', type=parse_kind, default=None, metavar='KIND',
                        help="the cells' disturbance kinds (default: all): "
                        + ', '.join(tuning.KIND_NAMES))
    parser.add_argument('--tune', nargs='+', default=None, metavar='FIELD',
                        help="the group's fields searched (default: every number that is not "
                        '0), e.g. smc.k4 smc.k5')
    parser.add_argument('--range', action='append', default=[], metavar='FIELD=LOW:HIGH',
                        help="a field's search range, within its parameter range (repeatable)")
    parser.add_argument('--freeze', action='append', default=[], metavar='FIELD[=VALUE]',
                        help="hold a field (at VALUE, else the scenario's; repeatable)")
    parser.add_argument('--span', type=float, default=tuning.SPAN,
                        help='a field without --range searches [value / SPAN, value * SPAN] '
                        'on a log scale, within its range (default: %(default)s)')
    parser.add_argument('--objective', choices=tuning.OBJECTIVES, default='mean',
                        help='mean (default): failed flights, then the weighted RMSE, U1 '
                        'oscillation and effort over all flights; cells: failed flights, '
                        "then how many cells are worse than the hand-set values' "
                        '(docs/tuning.md)')
    parser.add_argument('--storage', default=None, metavar='URL',
                        help="the study's SQLAlchemy URL (default: sqlite:///OUT/study.db; "
                        'postgresql:// or mysql:// for many machines)')
    parser.add_argument('--study-name', default=None,
                        help="the study in the storage (default: the controller's name, "
                        "and the vehicle preset unless the paper's: smc_nn_crazyflie)")
    parser.add_argument('--seed', type=int, default=0, help="the sampler's seed (default: 0)")
    parser.add_argument('--heartbeat', type=int, default=tuning_study.HEARTBEAT,
                        metavar='SECONDS', help='a running trial heartbeats this often; one '
                        'silent twice as long (its process died) is flown again (default: '
                        '%(default)s)')
    parser.add_argument('--out', default=None,
                        help='output folder (default: results/tune/STUDY_NAME)')
    parser.add_argument('--parallel', type=int, default=1, metavar='K',
                        help='trials flown at once, all in the one storage (default: '
                        '%(default)s: the same seed gives the same trials)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='parallel flights of a trial (default: %(default)s); with '
                        '--engine ray, the CPUs of a local Ray instance')
    cli.add_engine_options(parser)
    parser.add_argument('--chunk', type=int, default=None, metavar='N',
                        help='flights per batch of the array core')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    args = parser.parse_args(argv)
    for name, least in (('trials', 1), ('train_seeds', 1), ('holdout_seeds', 1), ('jobs', 1),
                        ('heartbeat', 1), ('parallel', 1)):
        if getattr(args, name) < least:
            parser.error(f'--{name.replace("_", "-")} must be at least {least}, got '
                         f'{getattr(args, name)}')
    if args.chunk is not None and args.chunk < 1:
        parser.error(f'--chunk must be at least 1, got {args.chunk}')
    return args


def main(argv=None, stops=None):
    """Tune, judge and write the report; return the exit code."""
    stops = stops or for_process()
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        code = tune(args, stops)
    except (ParameterError, tuning_study.TuneError, campaign.CampaignError) as err:
        print(f'quad_tune: {err}', file=sys.stderr)
        return 2
    except StopRequested:
        print(stops.line('quad_tune', f'the finished trials are kept in {args.where}',
                         'the same command goes on'), file=sys.stderr, flush=True)
        return stops.code()
    return code


def tune(args, stops) -> int:
    """Run the study of ``args``; ParameterError or TuneError on bad input (nothing written)."""
    kind = args.controller
    base = scenario_from_args(args, builtin={'sim': {'duration': DURATION}})
    if not base.sim.duration > TRANSIENT:
        raise ParameterError(f'--duration must exceed the {TRANSIENT:g} s transient the '
                             f'metrics leave out, got {base.sim.duration:g}')
    preset = base.vehicle.preset
    args.study_name = args.study_name or kind + ('' if preset == 'paper' else f'_{preset}')
    args.out = args.out or os.path.join('results', 'tune', args.study_name)
    group = CONTROLLERS[kind].group
    ranges = [tuning.parse_range(t) for t in args.range]
    frozen = [tuning.parse_freeze(t) for t in args.freeze]
    named = [t.partition('=')[0] for t in args.range + args.freeze]
    tuning.check_group_names(group, [*(args.tune or ()), *named])
    own = base.section(group.GROUP)
    space = tuning.Space.of(group, [tuning.field_name(n) for n in args.tune or ()] or None,
                            {n: (lo, hi) for n, lo, hi in ranges}, dict(frozen), args.span,
                            base=own)
    kinds = args.kinds or list(tuning.KIND_NAMES.values())
    train, holdout = tuning.split_seeds(args.train_seeds, args.holdout_seeds)
    url = args.storage or f'sqlite:///{os.path.abspath(os.path.join(args.out, "study.db"))}'
    args.where = tuning_study.shown(url)
    if args.storage is None:
        os.makedirs(args.out, exist_ok=True)
    study = tuning_study.open_study(url, args.study_name, tuning_study.definition(
        kind, space, base, train, args.trajectories, kinds, args.objective), args.seed,
        args.heartbeat)

    def fly(scenarios):
        return campaign.run(scenarios, fly_metrics, jobs=args.jobs, chunk=args.chunk,
                            engine=args.engine, address=args.address, progress=None,
                            min_batch=BATCH_MIN, stops=stops)

    tuning_study.settle(study, args.heartbeat)
    per_trial = len(args.trajectories) * len(conditions(kinds)) * len(train)
    done = tuning_study.finished(study)
    print(f'quad_tune: {CONTROLLERS[kind].label}, {len(space.dims)} fields of {group.GROUP} '
          f'searched ({args.objective} objective), {args.trials} trials of {per_trial} '
          f'flight(s) of {base.sim.duration:g} s '
          f'(seeds {", ".join(map(str, train))}); study {args.study_name!r} in {args.where}'
          + (f', {done} done before' if done else ''), flush=True)
    start = time.perf_counter()
    clock = {'trial': start}

    def said(study, trial):
        now = time.perf_counter()
        score = trial.user_attrs.get('score')
        what = (f'{trial.value:.4g} (success {100 * score["success_rate"]:.0f} %, median RMSE '
                f'{score["rmse_3d"] or float("nan"):.3g} m)' if score and trial.value is not None
                else f'{trial.state.name.lower()} ({trial.user_attrs.get("invalid", "")})')
        try:
            top = f'best {study.best_value:.4g} (trial {study.best_trial.number})'
        except ValueError:
            top = 'no best yet'
        again = trial.system_attrs.get('failed_trial', trial.user_attrs.get('retry_of'))
        hand = (' [hand-set]' if trial.user_attrs.get('hand_set') else '') + (
            f' [again: trial {again}]' if again is not None else '')
        print(f'[{tuning_study.finished(study):3d}/{args.trials}] trial {trial.number}{hand}: '
              f'{what}, {top}, {now - clock["trial"]:.1f} s', flush=True)
        clock['trial'] = now
        stops.check()

    if args.engine == 'ray':  # once, before trials fly in parallel
        campaign.connect_ray(args.address, args.jobs, stops)
    objective = tuning_study.objective(space, base, kind, train, args.trajectories, kinds, fly,
                                       args.objective)
    tuning_study.run(study, space, own.as_dict(), args.trials, objective, said, args.parallel)
    values = tuning_study.best(study, space)
    print(f'quad_tune: judging trial {study.best_trial.number} against the hand-set values on '
          f'hold-out seeds {holdout[0]}..{holdout[-1]}', flush=True)
    rows = tuning_study.judge(base, kind, group.GROUP, values, holdout, args.trajectories,
                              kinds, fly)
    lines = tuning_study.provenance(study, url, kind, group.GROUP, train, holdout,
                                    args.trajectories, kinds, base.sim.duration, rows,
                                    args.objective)
    paths = tuning_study.write_report(args.out, study, space, kind, values, rows, lines,
                                      figures=not args.no_plots,
                                      extra={'wall_time': time.perf_counter() - start})
    print(tuning.compare_markdown(rows).splitlines()[-1])
    print(f'quad_tune: wrote {paths["yaml"]} (use it with --scenario or --ros-args '
          f'--params-file), {paths["markdown"]} and {paths["json"]}')
    return 0
