"""
``quad_bringup study``: a study's matrix through the graph, resumable, stopped in order.

Each run flies as ``quad_bringup run`` does (one after another, several graphs at once
in worker processes, or as Ray tasks), its bag evaluated while the next ones fly; then
the comparison report. The folder keeps what finished: ``study.json`` (the matrix's
key), ``runs/NAME/run.json`` (a flight whose bag was checked) and
``report/NAME/metrics.json`` (its evaluation). The same command on the same folder
flies only what is missing and reuses the evaluations done; another study's folder is
refused in one line. SIGINT or SIGTERM stops the flights in order (bags finalized),
keeps what finished, and says so in one line.
"""

import hashlib
import json
import os
import shutil
import sys
import time
from typing import Dict, List, Optional

from bringup_scripts import evaluate as evaluation
from bringup_scripts.orchestrator import Run, RunError, Stopped
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_write
from quad_smc_nn.protocols.outcome import Outcome
from quad_smc_nn.protocols.stops import StopRequested
from quad_smc_nn.ros import topics
from quad_smc_nn.supervisor import LaunchError

MANIFEST, RUN_FILE = 'study.json', 'run.json'


def say(text: str):
    """Print one line of progress for the user."""
    print(f'quad_bringup: {text}', flush=True)


def study_key(scenarios: List[Scenario], time_mode: str) -> str:
    """Return the key of a study: its scenarios and time mode (not how it is flown)."""
    text = json.dumps({'time_mode': time_mode, 'runs': [s.as_dict() for s in scenarios]},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def kept_runs(out: str, scenarios: List[Scenario], time_mode: str) -> Dict[int, Dict]:
    """
    Return the finished runs of this study in ``out`` by index; make the folder a study's.

    Raise LaunchError for a folder that holds anything else; remove what an interrupted
    flight left (it flies again).
    """
    key, manifest = study_key(scenarios, time_mode), os.path.join(out, MANIFEST)
    if os.path.exists(out) and os.listdir(out):
        try:
            with open(manifest) as stream:
                held = json.load(stream).get('key')
        except (OSError, ValueError, AttributeError):
            held = None
        if held != key:
            raise LaunchError(f'{out} holds another study or other files: choose another '
                              '--out, or remove it to start again')
    os.makedirs(out, exist_ok=True)
    atomic_write(manifest, json.dumps({'key': key, 'runs': [s.name for s in scenarios],
                                       'time_mode': time_mode}, indent=1))
    kept = {}
    for i, scenario in enumerate(scenarios):
        run_dir = os.path.join(out, 'runs', scenario.name)
        try:
            with open(os.path.join(run_dir, RUN_FILE)) as stream:
                kept[i] = json.load(stream)
        except (OSError, ValueError):
            if os.path.exists(run_dir):
                shutil.rmtree(run_dir)  # an interrupted flight: flown again, from scratch
    return kept


def _keep(result: Dict) -> None:
    """Write a flown run's result beside its bag (whole or not at all)."""
    atomic_write(os.path.join(os.path.dirname(result['bag']), RUN_FILE),
                 json.dumps(result, indent=1, default=str))


def run_study(args, scenarios: List[Scenario]) -> int:
    """Fly the study matrix, one bag per run, then the comparison report; return the code."""
    kept = kept_runs(args.out, scenarios, args.time_mode)
    todo = [i for i in range(len(scenarios)) if i not in kept]
    jobs = min(args.jobs, max(1, len(todo)))
    say(f'study: {len(scenarios)} runs through the graph ({args.time_mode}'
        + (f', {jobs} graphs at once' if jobs > 1 and args.engine == 'local' else '')
        + f'), into {args.out}' + (f'; {len(kept)} kept from before' if kept else ''))
    start = time.monotonic()
    # Each bag is evaluated (in a worker process, nice 19) as soon as its flight ended,
    # while the next ones fly; an evaluation kept from before is reused.
    pipeline = None if args.no_eval else evaluation.evaluation_for(
        os.path.join(args.out, 'report'), plots=not args.no_plots, reuse=True)
    progress = {'flown': len(kept), 'failed': [], 'incomplete': []}
    try:
        for i in sorted(kept):
            _arrived(i, scenarios, kept[i], progress, pipeline, 'kept from before')
        for i, result in _flights(scenarios, todo, args):
            _keep(result)
            _arrived(i, scenarios, result, progress, pipeline)
        flown = time.monotonic() - start
        if pipeline is None:
            say(f'study: {len(scenarios)} runs flown in {flown:.1f} s; evaluation skipped')
            return _code(progress, len(scenarios), args.stops)
        results, failed = pipeline.finish(
            title=f"Graph study ({args.time_mode}): the paper's Table 4 beside ours",
            extra={'time_mode': args.time_mode, 'flight_wall_time': flown, 'graphs_at_once': jobs
                   if args.engine == 'local' else None},
            order=[s.name for s in scenarios], stops=args.stops)
    except (Stopped, StopRequested):
        if pipeline is not None:
            pipeline.stop(args.stops)
        evaluated = pipeline.done() if pipeline is not None else 0
        print(args.stops.line('quad_bringup', f'{progress["flown"]} of {len(scenarios)} '
                              f'flights done (each bag finalized) and {evaluated} evaluated, '
                              f'kept in {args.out}', 'the same command flies the rest'),
              file=sys.stderr, flush=True)
        return args.stops.code()
    finally:
        if pipeline is not None:
            pipeline.stop(args.stops)
    if failed:
        raise RunError(f'evaluation failed: {failed[0]}')
    from quad_smc_nn.analysis.study import text_table
    print()
    print(text_table(results))
    say(f'study: {len(scenarios)} runs in {time.monotonic() - start:.1f} s wall '
        f'({flown:.1f} s flying); report in {os.path.join(args.out, "report")}')
    return _code(progress, len(scenarios), args.stops)


def _arrived(i: int, scenarios, result, progress, pipeline, how: str = '') -> None:
    """Say a run's line (flown or kept), note its failures, hand its bag to the evaluation."""
    scenario = scenarios[i]
    n = f'[{i + 1}/{len(scenarios)}] {scenario.name}'
    if how:
        say(f'{n}: {how} ({result["bag_check"]["samples"][topics.ODOM]} states)')
    else:
        progress['flown'] += 1
        say(f'{n}: {result["wall_time"]:.1f} s wall, '
            f'{result["bag_check"]["samples"][topics.ODOM]} states recorded'
            + (f', on CPU {",".join(map(str, result["cpus"]))}' if result.get('cpus') else '')
            + (f' (Ray node {result["node"][:12]} on {result["host"]}, domain '
               f'{result["domain"]})' if 'node' in result else ''))
    if result['flight']:
        progress['failed'].append(scenario.name)
        print(f'quad_bringup: {n}: flight failed: {result["flight"]}', file=sys.stderr,
              flush=True)
    for problem in result['record']['problems']:
        progress['incomplete'].append(scenario.name)
        print(f'quad_bringup: {n}: record incomplete: {problem}', file=sys.stderr, flush=True)
    if pipeline is not None:
        pipeline.report_ready()
        pipeline.add(result['bag'], scenario.name)


def _flights(scenarios: List[Scenario], todo: List[int], args):
    """Yield (index, result) of each flight to fly: one after another, at once, or on Ray."""
    flights = [(scenarios[i], os.path.join(args.out, 'runs', scenarios[i].name)) for i in todo]
    if args.engine == 'ray':
        from bringup_scripts.remote import fly_graph
        say(f'study: {len(flights)} Ray tasks, one graph flight each')
        for k, result in fly_graph(flights, address=args.address, time_mode=args.time_mode,
                                   realtime_priority=args.realtime_priority, cpus=args.jobs,
                                   stops=args.stops):
            yield todo[k], result
        return
    if min(args.jobs, len(flights)) > 1:
        from bringup_scripts.parallel import fly_parallel
        started = lambda k, domain: say(  # noqa: E731
            f'[{todo[k] + 1}/{len(scenarios)}] {flights[k][0].name} (domain {domain})')
        for k, result in fly_parallel(flights, args.jobs, args.domain, args.time_mode,
                                      args.realtime_priority, started, stops=args.stops):
            yield todo[k], result
        return
    for k, (scenario, out) in enumerate(flights):
        args.stops.check()
        say(f'[{todo[k] + 1}/{len(scenarios)}] {scenario.name}')
        live = getattr(args, 'live', None)
        yield todo[k], Run(scenario, out, time_mode=args.time_mode, domain=args.domain,
                           progress=not args.quiet, realtime_priority=args.realtime_priority,
                           stops=args.stops, live=live and (live.host, live.port),
                           on_live=lambda url: say(f'live view at {url}')).execute()


def _code(progress, total: int, stops: Optional[object]) -> int:
    """Say how many flights failed (the table marks them) or lack records; return the code."""
    outcome = Outcome()
    crashed, names = progress['failed'], sorted(set(progress['incomplete']))
    if crashed:
        outcome.flight_failed(', '.join(crashed))
        print(f'quad_bringup: study: {len(crashed)} of {total} flights failed: '
              f'{", ".join(crashed)}', file=sys.stderr)
    if names:
        outcome.record_incomplete(', '.join(names))
        print(f'quad_bringup: study: the records of {len(names)} of {total} flights are '
              f'incomplete: {", ".join(names)}', file=sys.stderr)
    if stops is not None and stops.requested:  # after the last look: all was done
        print(stops.line('quad_bringup', f'the study had done its work ({total} runs, the '
                         'report written)'), file=sys.stderr, flush=True)
        outcome.stopped(stops.signum)
    return outcome.code()
