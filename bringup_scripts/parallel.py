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

Ctrl-C or SIGTERM to the orchestrator stops every flight in order (each worker stops
its graph and finalizes its bag), then :class:`~bringup_scripts.orchestrator.Stopped`
is raised; a failed flight stops the others and its error is raised.
"""

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
import multiprocessing
import os
import signal
import threading
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from bringup_scripts.orchestrator import Run, RunError, Stopped
from bringup_scripts.remote import domain_range, DomainClaim
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.supervisor import LaunchError

WATCH_PERIOD = 0.2  # s: how often a worker looks whether it must stop (event, parent gone)


def _watch(stop, parent: int):
    """Stop this worker's flight (SIGINT to itself: Run's handler) on ``stop`` or orphaned."""
    while not stop.wait(WATCH_PERIOD):
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            break
    os.kill(os.getpid(), signal.SIGINT)


def _worker_init(stop, parent: int):
    """Leave Ctrl-C to each Run's own handler (and to the orchestrator between flights)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch, args=(stop, parent), daemon=True).start()


def _fly(scenario: Scenario, out_dir: str, domain: int, time_mode: str,
         realtime_priority: int, cpus: Optional[List[int]]) -> Dict:
    return Run(scenario, out_dir, time_mode=time_mode, domain=domain, progress=False,
               realtime_priority=realtime_priority, cpus=cpus).execute()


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
                 started=None) -> Iterator[Tuple[int, Dict]]:
    """
    Fly each (scenario, output folder), ``jobs`` graphs at once; yield (index, result).

    Results come as the flights end; ``started(index, domain)`` is called as each flight
    is handed to a worker.
    """
    jobs = max(1, min(jobs, len(flights)))
    domains, claims = claim_domains(domain, jobs)
    # Realtime graphs are left to the scheduler: each has three nodes at the control rate.
    shares = dict(zip(domains, cpu_shares(os.sched_getaffinity(0), jobs) if (
        time_mode == 'lockstep') else [None] * jobs))
    context = multiprocessing.get_context('forkserver')
    stop = context.Event()
    signals: List[int] = []

    def on_signal(signum, frame):
        signals.append(signum)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_worker_init,
                               initargs=(stop, os.getpid()))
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
            done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            for future in done:
                i, where = running.pop(future)
                free.append(where)
                try:
                    result = future.result()
                except (RunError, Stopped, LaunchError) as error:
                    if failure is None:
                        failure = error
                    stop.set()  # the other flights stop too
                    continue
                if failure is None and not signals:
                    yield i, result
        if signals:
            raise Stopped(f'stopped by {signal.Signals(signals[0]).name}; each flight stopped '
                          'in order and its bag was finalized')
        if failure is not None:
            raise failure
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        for s, handler in previous.items():
            signal.signal(s, handler)
        for claim in claims:
            claim.release()
