"""
Several graph flights at once on this machine, each graph in a ROS domain of its own.

A lockstep flight is a chain of DDS hops (state, command, state): it keeps about one
core of the machine busy, not two, and its start and stop are mostly waiting. Two
graphs at once on the 2 cores here flew two 30 s flights in 10.9-11.7 s against
15.7 s one after the other (docs/performance.md). Each flight is a
:class:`bringup_scripts.orchestrator.Run` in a worker process of its own (its signal
handlers need a main thread); the first graph takes the study's domain, the others
claim free ones (:class:`bringup_scripts.remote.DomainClaim`, the locks the Ray
tasks use, within ``QUAD_TEST_DOMAINS`` when set), all on loopback. Lockstep graphs
each run on CPUs of their own (:func:`cpu_shares`).

SIGINT or SIGTERM, to the orchestrator or its process group, stops every flight in
order: the orchestrator's stop rule (quad_smc_nn/protocols/stops.py) is looked at by
its waiting loop, which tells the workers (out of its group: quad_smc_nn/workers.py)
by an event; each worker's watch feeds it to the worker's own rule, and its Run stops
its graph and finalizes its bag. Then :class:`~bringup_scripts.orchestrator.Stopped`
is raised; a second signal, told by a second event, kills what is left (each node
still stops by itself: its parent-death signal). A failed flight stops
the others and its error is raised; the flights that ended meanwhile are yielded.
"""

from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
import os
import signal
import threading
import time
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from bringup_scripts.orchestrator import Run, RunError, Stopped
from bringup_scripts.remote import domain_range, DomainClaim
from quad_smc_nn import procs, workers
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.protocols.stops import install, StopRequested, StopRule
from quad_smc_nn.supervisor import LaunchError

WATCH_PERIOD = 0.1  # s: how often a worker looks whether it must stop (event, parent gone)
_WORKER_STOPS = StopRule()  # a worker's stop rule: SIGINT and SIGTERM that reach it


_FLYING = threading.Event()  # a worker's flight is in hand


def _watch(stop, hurry, parent: int):
    """
    Stop this worker's flight on ``stop``, kill it on ``hurry``; end the worker orphaned.

    The events stand for the signals the orchestrator received (its workers are out of
    its process group: quad_smc_nn/workers.py), fed to this worker's rule as its own. The
    pool's workers share its queues, so one left behind never sees them close: a worker
    whose orchestrator is gone stops its flight in order (its rule), then exits.
    """
    while not stop.wait(WATCH_PERIOD) and procs.alive(parent):
        pass
    if not _WORKER_STOPS.requested:  # (a signal sent to this worker may have come first)
        _WORKER_STOPS.received(signal.SIGINT)  # the flight in hand, if any, stops in order
    while not hurry.wait(WATCH_PERIOD) and procs.alive(parent):
        pass  # the orchestrator shuts the pool down (sentinels), or hurries
    if hurry.is_set() and not _WORKER_STOPS.hurried:
        _WORKER_STOPS.received(signal.SIGTERM)  # a second signal: the flight is cut short
    while procs.alive(parent):
        time.sleep(WATCH_PERIOD)
    while _FLYING.is_set():
        time.sleep(WATCH_PERIOD)
    os._exit(0)


def _worker_init(stop, hurry, parent: int):
    """Record the signals that reach this worker; stop when told, or when the parent dies."""
    install(_WORKER_STOPS)
    threading.Thread(target=_watch, args=(stop, hurry, parent), daemon=True).start()


def _fly(scenario: Scenario, out_dir: str, domain: int, time_mode: str,
         realtime_priority: int, cpus: Optional[List[int]]) -> Dict:
    _FLYING.set()
    try:
        _WORKER_STOPS.check()  # a stop asked before this flight began: it does not
        return Run(scenario, out_dir, time_mode=time_mode, domain=domain, progress=False,
                   realtime_priority=realtime_priority, cpus=cpus,
                   stops=_WORKER_STOPS).execute()
    finally:
        _FLYING.clear()


def cpu_shares(cpus: Sequence[int], jobs: int) -> List[Optional[List[int]]]:
    """
    Return the CPUs of each of ``jobs`` lockstep graphs: disjoint equal shares of ``cpus``.

    A lockstep graph is one chain of hops, state to command to state: on a CPU of its
    own its processes hand over to each other without waking another CPU (two 30 s
    flights at once: median 10.1 s for both pinned, 11.1 s not, five pairs alternated).
    With more graphs than CPUs none is pinned (None).
    """
    cpus = sorted(cpus)
    if jobs < 2 or jobs > len(cpus):
        return [None] * jobs
    size = len(cpus) // jobs
    return [cpus[k * size:(k + 1) * size] for k in range(jobs)]


def claim_domains(first: int, count: int) -> Tuple[List[int], List[DomainClaim]]:
    """
    Return ``count`` domains, ``first`` and ``count - 1`` free ones, and their claims.

    ``first`` is locked too where it can be (so that another study's or a Ray task's
    claim passes it by); it is flown in either way, as the user chose it.
    """
    low, high = domain_range()
    claims: List[DomainClaim] = []
    try:
        claims.append(DomainClaim(first, first, skip_own=False))
    except RunError:
        pass  # held by another claimer: the user's choice all the same
    try:
        for _ in range(count - 1):
            claims.append(DomainClaim(low, high, exclude=(first,)))
    except RunError:
        for claim in claims:
            claim.release()
        raise
    return [first] + [c.domain for c in claims if c.domain != first], claims


def fly_parallel(flights: Sequence[Tuple[Scenario, str]], jobs: int, domain: int,
                 time_mode: str = 'lockstep', realtime_priority: int = 0,
                 started=None, stops: Optional[StopRule] = None) -> Iterator[Tuple[int, Dict]]:
    """
    Fly each (scenario, output folder), ``jobs`` graphs at once; yield (index, result).

    Results come as the flights end; ``started(index, domain)`` is called as each flight
    is handed to a worker. ``stops``: the command's stop rule (module doc).
    """
    stops = stops or StopRule()
    jobs = max(1, min(jobs, len(flights)))
    domains, claims = claim_domains(domain, jobs)
    # Realtime graphs are left to the scheduler: each has three nodes at the control rate.
    shares = dict(zip(domains, cpu_shares(os.sched_getaffinity(0), jobs) if (
        time_mode == 'lockstep') else [None] * jobs))
    stop, hurry = workers.CONTEXT.Event(), workers.CONTEXT.Event()
    pool = workers.pool(jobs, _worker_init, (stop, hurry, os.getpid()))
    running: Dict = {}
    queue = list(range(len(flights)))
    free = list(domains)
    failure = None
    try:
        while queue or running:
            while queue and free and not stop.is_set():
                i, where = queue.pop(0), free.pop(0)
                scenario, out_dir = flights[i]
                running[pool.submit(_fly, scenario, out_dir, where, time_mode,
                                    realtime_priority, shares[where])] = (i, where)
                if started is not None:
                    started(i, where)
            if not running:
                break
            done, _ = wait(list(running), timeout=WATCH_PERIOD, return_when=FIRST_COMPLETED)
            if stops.requested:
                stop.set()  # each worker's watch stops its flight in order
            if stops.hurried:
                hurry.set()  # and on a second signal cuts it short
            for future in done:
                i, where = running.pop(future)
                free.append(where)
                try:
                    result = future.result()
                except (RunError, Stopped, StopRequested, LaunchError) as error:
                    failure = failure or error
                    stop.set()  # the other flights stop too
                    continue
                except BrokenProcessPool:
                    failure = failure or RunError('a worker process of the study died')
                    stop.set()
                    continue
                yield i, result
        if stops.requested:
            raise Stopped('each flight stopped in order and its bag was finalized',
                          stops.signum)
        if failure is not None and not isinstance(failure, (Stopped, StopRequested)):
            raise failure
        if failure is not None:  # a worker was stopped by a signal sent to it alone
            raise Stopped('each flight stopped in order and its bag was finalized',
                          getattr(failure, 'signum', signal.SIGINT))
    finally:
        stop.set()
        workers.stop_pool(pool, lambda: stops.hurried)
        for claim in claims:
            claim.release()
