"""
Worker processes of a command: they leave SIGINT and SIGTERM to it, and it stops them.

A command's pool workers share its process group, so a terminal's Ctrl-C or a group's
SIGTERM reach them too. A ProcessPoolExecutor's workers ignore both
(:func:`leave_signals_to_parent`, its initializer: a worker killed under it breaks the
pool): the command's stop rule decides (quad_smc_nn/protocols/stops.py), and
:func:`stop_pool` ends them: what has not started is cancelled, what runs is let finish
(a task writes its files whole), unless the stop is hurried (a second signal): then
they are killed. A worker dies with the command (the kernel's parent-death signal), so
a killed command leaves none behind.

The pools start their workers with multiprocessing's ``spawn``: each a fresh
interpreter, never forked from a process whose DDS threads run, and each a child of
the command itself. Through a ``forkserver`` a group's SIGTERM killed the server (its
default disposition), the pool saw its workers' sentinels close, called itself broken
and sent every worker SIGTERM once more: a second signal, which hurried their flights
to a kill and left their bags unfinalized.
"""

import contextlib
import ctypes
import signal
import time
from typing import Callable

PR_SET_PDEATHSIG = 1
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def die_with_parent(signum: int = signal.SIGKILL) -> bool:
    """Have the kernel send ``signum`` to this process when its parent dies; return if set."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signum)) == 0
    except (AttributeError, OSError):
        return False


@contextlib.contextmanager
def starting_workers():
    """
    Start processes (a pool's submit or creation) with SIGINT and SIGTERM ignored in them.

    A spawned worker imports its modules before its initializer runs; a group's SIGINT
    meanwhile raised KeyboardInterrupt there (a traceback on the command's stderr, the
    stop hunt's find). Ignored in the parent while the worker is created, both stay
    ignored in it through exec, and Python leaves an ignored SIGINT ignored. Here they
    are blocked first, so that one that reaches this process meanwhile is kept pending,
    and delivered to its handler once that is back (one that came just before the
    ignoring is raised again). The worker inherits the block too: its initializer
    unblocks them (:func:`unblock_stop_signals`), else the nodes it starts would never
    get the SIGINT that stops them.
    """
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    handlers = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    early = signal.sigpending() & set(STOP_SIGNALS)  # setting SIG_IGN would discard them
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    try:
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for signum in early:
            signal.raise_signal(signum)


def unblock_stop_signals() -> None:
    """Let SIGINT and SIGTERM through (a worker started by :func:`starting_workers`)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def alive(pid: int) -> bool:
    """Return whether process ``pid`` runs (a zombie, exited but not reaped, does not)."""
    try:
        with open(f'/proc/{pid}/stat') as stream:
            return stream.read().rsplit(')', 1)[1].split()[0] not in ('Z', 'X')
    except (OSError, IndexError):
        return False


def leave_signals_to_parent() -> None:
    """Ignore SIGINT and SIGTERM here (the parent stops us), and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    unblock_stop_signals()
    die_with_parent()


def pool_processes(pool) -> list:
    """
    Return the worker processes of a ProcessPoolExecutor or a multiprocessing Pool.

    Through their ``_processes`` and ``_pool`` (CPython 3.8 to 3.13 keep them), the one
    way to kill a worker that ignores SIGTERM, or that a SIGTERM reached while it was
    still starting, its signals ignored (Pool.terminate() then waited for it forever, as
    the stop hunt found); test_stops.py fails when an upgrade moves them.
    """
    found = getattr(pool, '_processes', None)
    if isinstance(found, dict):
        return list(found.values())
    return list(getattr(pool, '_pool', None) or [])


def kill_workers(pool) -> None:
    """Kill a pool's workers now (SIGKILL), whatever their dispositions."""
    for worker in pool_processes(pool):
        if worker.is_alive():
            worker.kill()


def stop_pool(pool, hurry: Callable[[], bool] = lambda: False, timeout: float = 60.0) -> None:
    """Cancel what has not started, let the running tasks end, kill them once ``hurry()``."""
    workers = pool_processes(pool)
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + timeout
    while any(w.is_alive() for w in workers):
        if hurry() or time.monotonic() > deadline:
            for worker in workers:
                if worker.is_alive():
                    worker.kill()
            break
        time.sleep(0.05)
    for worker in workers:
        worker.join(timeout=5.0)
