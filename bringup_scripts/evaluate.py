"""
``quad_eval``: the SPEC 8 metrics and the figures of recorded flights.

    quad_eval BAG [BAG ...] [--out DIR] [--transient 10] [--scenario YAML] [--no-plots]

Each BAG (a bag directory or an .mcap file) is turned into a flight log aligned in
sim time (``quad_smc_nn.bag.flight_log``), evaluated like an offline run
(``quad_smc_nn.analysis.study.evaluate_run``) and written to ``DIR/<bag name>/``:
``metrics.json``, ``metrics.md`` and ``flight.png``. With several bags, the
side-by-side table goes to ``DIR/study.json`` and ``DIR/study.md`` (and stdout),
with ``altitude-<trajectory>.png`` per trajectory flown by several bags and
``table4.png`` when SMC and SMC-NN under A..D = 0.8 share a trajectory. The
scenario of a bag comes from ``--scenario``, else its ``scenario.yaml``, else the
defaults. Exit 0 when every bag was evaluated, 2 otherwise (one line per problem).
"""

from concurrent.futures import CancelledError, FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
import json
import os
import sys
import time

from bringup_scripts import cli
from quad_smc_nn.analysis import plots
from quad_smc_nn.analysis.study import (CONTROLLER_LABELS, evaluate_run, markdown_table, NOTES,
                                        text_table, write_report)
from quad_smc_nn.bag.flight_log import bag_scenario, EvaluationError, flight_log, gap_text
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.files import atomic_write
from quad_smc_nn.protocols.stops import for_process, StopRequested
from quad_smc_nn.workers import leave_signals_to_parent, pool, stop_pool

ERROR_EXIT = 2


def _progress(text: str) -> None:
    print(f'quad_eval: {text}', file=sys.stderr, flush=True)


def parse_args(argv):
    """Parse the command line."""
    parser = cli.Parser(
        prog='quad_eval', description='Evaluate recorded flights (SPEC 8 metrics, figures).')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='bag directory (metadata.yaml + .mcap) or .mcap file')
    parser.add_argument('--out', default='eval', help='output directory (default: eval)')
    parser.add_argument('--transient', type=float, default=10.0,
                        help='seconds excluded by the after-transient errors (default: 10)')
    parser.add_argument('--scenario', default=None,
                        help="scenario YAML for every bag (default: each bag's scenario.yaml, "
                             'else the defaults)')
    parser.add_argument('--mass', type=float, default=None,
                        help='vehicle mass in kg (overrides the scenario)')
    parser.add_argument('--gravity', type=float, default=None,
                        help='gravity in m/s^2 (overrides the scenario)')
    parser.add_argument('--thrust-to-weight', type=float, default=None,
                        help='thrust over weight, sets the rotor limit (overrides the scenario)')
    parser.add_argument('--no-plots', action='store_true', help='write no figures')
    return parser.parse_args(argv)


def _names(bags):
    """Return a distinct output name per bag (its directory or file name)."""
    names, used = [], {}
    for bag in bags:
        base = os.path.basename(os.path.normpath(bag)) or 'bag'
        if base.endswith('.mcap'):
            base = base[:-len('.mcap')]
        count = used.get(base, 0)
        used[base] = count + 1
        names.append(base if count == 0 else f'{base}-{count + 1}')
    return names


def _scenario(bag, args):
    scenario, source = bag_scenario(bag, args.scenario)
    vehicle = {key: value for key, value in (
        ('mass', args.mass), ('gravity', args.gravity),
        ('thrust_to_weight', args.thrust_to_weight)) if value is not None}
    if vehicle:
        try:
            scenario = scenario.with_(vehicle=vehicle)
        except ParameterError as exc:
            raise EvaluationError(str(exc).splitlines()[0]) from None
    return scenario, source


def _label(result) -> str:
    s = result['scenario']
    return (f'{result["bag"]["name"]}: {CONTROLLER_LABELS.get(s["controller"], s["controller"])}'
            f', A..D = {s["gains"][0]:g}')


def record_text(info) -> str:
    """Return what the bag's record says of its completeness, and what the log lacks."""
    record = info.get('record')
    state = ('no record of completeness' if record is None else 'complete' if record['complete']
             else 'INCOMPLETE: ' + '; '.join(
                 f'{g["topic"]} lacks {g["missing"]:,}' for g in record['gaps'][:6])
             + (f'; the writing stopped: {record["write_error"]}'
                if record['write_error'] else ''))
    missing = gap_text(info)
    return state + (f'; {missing}' if missing else '')


def bag_markdown(result) -> str:
    """Return the Markdown report of one evaluated bag."""
    info, s = result['bag'], result['scenario']
    lines = [f'# {info["name"]}', '',
             f'- bag: `{info["bag"]}`',
             f'- scenario: {s["name"]} ({info["scenario_source"]}); controller '
             f'{s["controller"]}, trajectory {s["trajectory"]}, A..D = '
             f'{", ".join(f"{g:g}" for g in s["gains"])}',
             f'- samples: {info["samples"]} from t = {info["t_start"]:.3f} s to '
             f'{info["t_end"]:.3f} s; dropped {info["dropped"]["total"]} '
             f'(lacking: {json.dumps(info["dropped"]["lacking"])}); '
             f'{info["clipped_commands"]} commands clipped to w_max = '
             f'{info["rotor_speed_max"]:.6g} rad/s',
             f'- record: {record_text(info)}', '',
             markdown_table([result]), '', '## Tracking', '',
             '| error | whole run | after transient |', '|---|---|---|']
    tracking = result['tracking']
    for key in tracking['all']:
        late = tracking['after_transient'][key]
        unit = 'rad' if 'yaw' in key else 'm'
        lines.append(f'| {key} [{unit}] | {tracking["all"][key]:.6g} | '
                     f'{"-" if late is None else format(late, ".6g")} |')
    lines += ['', '## Oscillation, chattering, effort', '',
              '| signal | threshold | T_osc [s] | theta x0.5/1/2 [s] |', '|---|---|---|---|']
    for name, entry in result['oscillation'].items():
        sens = '/'.join(f'{entry["sensitivity"][k]:g}' for k in sorted(
            entry['sensitivity'], key=float))
        lines.append(f'| {name} | {entry["threshold"]:.4g} | {entry["seconds"]:g} | {sens} |')
    lines += ['', '| channel | TV per s | RMS | integral abs |', '|---|---|---|---|']
    for name, tv in result['chattering'].items():
        effort = result['control_effort'][name]
        lines.append(f'| {name} | {tv:.6g} | {effort["rms"]:.6g} | '
                     f'{effort["integral_abs"]:.6g} |')
    saturation = result['saturation']
    if saturation:
        lines += ['', f'Rotor saturation: {saturation["any"]:g} s (per rotor: '
                  f'{", ".join(f"{v:g}" for v in saturation["per_rotor"])} s).']
    if result['gains']:
        lines += ['', '## Adaptive gains', '', '| gain | initial | final | min | max |',
                  '|---|---|---|---|---|']
        for name, g in result['gains'].items():
            lines.append(f'| {name} | {g["initial"]:.6g} | {g["final"]:.6g} | '
                         f'{g["min"]:.6g} | {g["max"]:.6g} |')
    lines += ['', NOTES, '']
    return '\n'.join(lines)


def evaluate_bag(bag, name, args):
    """Evaluate one bag; write its JSON, Markdown and figure; return (result, log)."""
    scenario, source = _scenario(bag, args)
    log, info = flight_log(bag, scenario)
    info.update(name=name, scenario_source=source)
    try:
        result = evaluate_run(scenario, log, transient=args.transient)
    except ValueError as exc:
        raise EvaluationError(f'{bag}: {exc}'.splitlines()[0]) from None
    result['bag'] = info
    out_dir = os.path.join(args.out, name)
    os.makedirs(out_dir, exist_ok=True)
    result['files'] = {'json': os.path.join(out_dir, 'metrics.json'),
                       'markdown': os.path.join(out_dir, 'metrics.md')}
    if not args.no_plots:
        result['files']['figure'] = plots.flight_figure(
            log, f'{name}: {scenario.controller.kind}, {scenario.trajectory.kind}',
            os.path.join(out_dir, 'flight.png'))
    atomic_write(result['files']['json'], json.dumps(result, indent=2))
    atomic_write(result['files']['markdown'], bag_markdown(result))
    return result, log


def comparison_figures(results, logs, out_dir):
    """Write altitude-<trajectory>.png per shared trajectory and table4.png; return paths."""
    paths = []
    by_trajectory = {}
    for result, log in zip(results, logs):
        by_trajectory.setdefault(result['scenario']['trajectory'], []).append((result, log))
    for trajectory, runs in sorted(by_trajectory.items()):
        if len(runs) >= 2:
            paths.append(plots.altitude_comparison(
                {_label(r): log for r, log in runs}, f'{trajectory}: z desired and actual',
                os.path.join(out_dir, f'altitude-{trajectory}.png')))
    paper = {(r['scenario']['trajectory'], r['scenario']['controller']) for r in results
             if r['scenario']['gains'] == [0.8] * 4}
    if any((t, 'smc') in paper and (t, 'smc_nn') in paper for t, _ in paper):
        paths.append(plots.table4_figure(results, os.path.join(out_dir, 'table4.png')))
    return paths


def evaluation_for(out_dir, plots=True, transient=10.0, jobs=None,
                   reuse=False) -> 'Evaluation':
    """
    Return an :class:`Evaluation` into ``out_dir`` with quad_eval's default options.

    ``reuse``: a bag whose evaluation is already in ``out_dir`` (a resumed study) is
    not evaluated again; its metrics are read back and its log taken from the bag.
    """
    args = parse_args(['--out', out_dir, '--transient', str(transient)]
                      + ([] if plots else ['--no-plots']) + ['--', 'none'])
    args.bags, args.reuse = [], reuse
    return Evaluation(args, jobs)


def evaluate_bags(bags, out_dir, plots=True, names=None, title='Evaluation of recorded flights',
                  extra=None, transient=10.0, stops=None):
    """
    Evaluate bags as ``quad_eval`` does (the orchestrator's entry point); return the results.

    Raises EvaluationError on the first bag that cannot be evaluated.
    """
    evaluation = evaluation_for(out_dir, plots, transient, jobs=min(len(bags),
                                                                    os.cpu_count() or 1))
    for bag, name in zip(bags, names or _names(bags)):
        evaluation.add(bag, name)
    results, failed = evaluation.finish(title, extra or {}, stops=stops)
    if failed:
        raise EvaluationError(failed[0])
    return results


WORKER_NICE = 19  # the evaluation of one bag yields the CPU to the flight of the next


def _leave_signals_to_the_parent():
    """
    Leave SIGINT and SIGTERM to the parent; die with it; yield the CPU to the flight.

    The parent's stop rule decides and stops the pool (quad_smc_nn/workers.py); killed,
    it leaves no worker behind (the kernel's parent-death signal). A study evaluates
    each bag while the next flight flies: at the lowest CPU weight (nice 19) the
    evaluation takes only the CPU the flight's nodes leave, and runs at full speed once
    they are done.
    """
    leave_signals_to_parent()
    try:
        os.nice(WORKER_NICE)
    except OSError:
        pass


def _kept_evaluation(bag, name, args):
    """Return (result, log) of an evaluation already written for ``bag``, else None."""
    try:
        with open(os.path.join(args.out, name, 'metrics.json'), encoding='utf-8') as stream:
            result = json.load(stream)
        if os.path.abspath(result['bag']['bag']) != os.path.abspath(bag):
            return None
        scenario, _ = _scenario(bag, args)
        return result, flight_log(bag, scenario)[0]
    except (OSError, ValueError, KeyError, TypeError, EvaluationError):
        return None


def _timed_evaluation(bag, name, args):
    start = time.perf_counter()
    kept = _kept_evaluation(bag, name, args) if getattr(args, 'reuse', False) else None
    if kept is not None:
        return (*kept, None, time.perf_counter() - start)
    try:
        result, log = evaluate_bag(bag, name, args)
    except (EvaluationError, OSError) as exc:
        return None, None, str(exc).splitlines()[0], 0.0
    return result, log, None, time.perf_counter() - start


class Evaluation:
    """
    Evaluate bags in worker processes as they are added; finish() writes the report.

    A study adds each bag as its flight ends, so the evaluation overlaps the next
    flight; :meth:`finish` waits for all and writes the comparison report.

    The workers are spawned (quad_smc_nn/workers.py): never forked from a process whose
    DDS threads are running (the orchestrator's).
    """

    def __init__(self, args, jobs=None):
        self.args = args
        self.pool = pool(jobs or os.cpu_count() or 1, _leave_signals_to_the_parent)
        self.futures, self.names, self.outcomes, self.reported = [], [], [], set()

    def add(self, bag: str, name: str) -> None:
        """Start evaluating ``bag`` into ``args.out/name``."""
        self.futures.append(self.pool.submit(_timed_evaluation, bag, name, self.args))
        self.names.append(name)
        self.outcomes.append(None)

    def report_ready(self) -> None:
        """Print the line of every evaluation that finished since the last call."""
        for i, future in enumerate(self.futures):
            if i not in self.reported and future.done():
                self._report(i)

    def _report(self, i: int) -> None:
        self.reported.add(i)
        try:
            self.outcomes[i] = result, _, error, wall = self.futures[i].result()
        except (BrokenProcessPool, CancelledError) as exc:  # a worker killed (a stop)
            self.outcomes[i] = result, _, error, wall = None, None, f'{type(exc).__name__}: ' \
                f'{exc}'.splitlines()[0], 0.0
        if error is not None:
            print(f'quad_eval: error: {error}', file=sys.stderr, flush=True)
            return
        info = result['bag']
        missing = gap_text(info)  # the samples dropped are among those missing
        _progress(f'[{len(self.reported)}/{len(self.futures)}] {self.names[i]}: '
                  f'{info["samples"]} samples'
                  + (f' ({missing})' if missing else '')
                  + f', T_osc U1 {result["oscillation"]["u1"]["seconds"]:g} s, RMSE 3D '
                  f'{result["tracking"]["all"]["rmse_3d"]:.4g} m ({wall:.1f} s) -> '
                  f'{os.path.join(self.args.out, self.names[i])}')

    def stop(self, stops=None) -> None:
        """
        Stop the pool: the evaluations not started are dropped.

        Those running end (each writes whole files), or are killed once the stop is hurried.
        """
        stop_pool(self.pool, (lambda: stops.hurried) if stops is not None else lambda: False)

    def done(self) -> int:
        """Return how many evaluations finished without error."""
        return sum(1 for f in self.futures if f.done() and not f.cancelled()
                   and f.exception() is None and f.result()[2] is None)

    def finish(self, title='Evaluation of recorded flights', extra=None, order=None,
               stops=None):
        """
        Wait for every evaluation, write the comparison; return (results, errors).

        ``order``: the names in the order of the report (default: as added). With
        ``stops`` (a StopRule), a stop asked meanwhile stops the pool and raises
        StopRequested (the report is not written; the evaluations done are kept).
        """
        index = {future: i for i, future in enumerate(self.futures)}
        pending = set(self.futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in done:
                    if index[future] not in self.reported:
                        self._report(index[future])
                if stops is not None:
                    stops.check()
        finally:
            self.stop(stops)
        if stops is not None:
            stops.check()
        outcomes = self.outcomes
        if order is not None:
            rank = {name: k for k, name in enumerate(order)}
            outcomes = [o for _, o in sorted(zip(self.names, outcomes),
                                             key=lambda pair: rank.get(pair[0], len(rank)))]
        results = [o[0] for o in outcomes if o[2] is None]
        logs = [o[1] for o in outcomes if o[2] is None]
        failed = [o[2] for o in outcomes if o[2] is not None]
        if len(results) >= 2:
            paths = write_report(results, self.args.out, title,
                                 {'bags': [r['bag']['bag'] for r in results],
                                  'transient': self.args.transient, **(extra or {})})
            if not self.args.no_plots:
                paths['figures'] = comparison_figures(results, logs, self.args.out)
            _progress(f'comparison of {len(results)} bags -> {paths["markdown"]}')
        return results, failed


def evaluate_all(args, names=None, title='Evaluation of recorded flights', extra=None,
                 stops=None, started=None):
    """
    Evaluate ``args.bags`` (in parallel processes when several); return (results, errors).

    ``started``: a list the :class:`Evaluation` is appended to (what a stop asks about).
    """
    names = names or _names(args.bags)
    evaluation = Evaluation(args, jobs=min(len(args.bags), os.cpu_count() or 1))
    if started is not None:
        started.append(evaluation)
    for bag, name in zip(args.bags, names):
        evaluation.add(bag, name)
    return evaluation.finish(title, extra, stops=stops)


def main(argv=None, stops=None) -> int:
    """Run quad_eval; return the exit code (0 only when every bag was evaluated)."""
    stops = stops or for_process()  # SIGINT and SIGTERM are recorded, never raised
    args = parse_args(sys.argv[1:] if argv is None else argv)
    started = []
    try:
        stops.check()
        results, failed = evaluate_all(args, stops=stops, started=started)
    except StopRequested:
        done = started[0].done() if started else 0
        print(stops.line('quad_eval', f'{done} of {len(args.bags)} bags evaluated, each into '
                         f'{args.out}/NAME whole; the comparison report not written',
                         'the same command evaluates them again'), file=sys.stderr, flush=True)
        return stops.code()
    if results:
        print(text_table(results))
    if stops.requested:  # after the last check: everything was done, the stop is said
        print(stops.line('quad_eval', f'{len(results)} of {len(args.bags)} bags were '
                         f'evaluated into {args.out}, the report written'), file=sys.stderr,
              flush=True)
        return stops.code()
    if failed:
        _progress(f'{len(failed)} of {len(args.bags)} bags could not be evaluated')
        return ERROR_EXIT
    return 0


if __name__ == '__main__':
    sys.exit(main())
