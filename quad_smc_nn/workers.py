"""
Worker processes of a command: they leave SIGINT and SIGTERM to it, and it stops them.

The commands' pools (:func:`pool`) spawn each worker in a process group of its own, so a
terminal's Ctrl-C or a group's SIGTERM reach the command alone: its stop rule decides
(quad_smc_nn/protocols/stops.py), and :func:`stop_pool` ends the workers: what has not
started is cancelled, what runs is let finish (a task writes its files whole), unless
the stop is hurried (a second signal): then they are killed. A worker also ignores both
signals (:func:`leave_signals_to_parent`, its initializer) and dies with the command (the
kernel's parent-death signal), so a killed command leaves none behind.

Out of the group, because in it a worker starting (its imports, before its initializer
ran) raised KeyboardInterrupt on the group's SIGINT, and ignoring the signals in the
command while a worker was created (so that the worker inherited them ignored) lost
a signal that came meanwhile: another thread of the command took it, ignored (the stop
hunt's find, test_stops.py). A launch in its own group (``setpgid`` between fork and
exec, as ``subprocess``'s ``process_group``) has no such moment.

The workers are spawned: each a fresh interpreter, never forked from a process whose
DDS threads run, and each a child of the command itself. Through a ``forkserver`` a
group's SIGTERM killed the server (its default disposition), the pool saw its workers'
sentinels close, called itself broken and sent every worker SIGTERM once more.
"""

from concurrent.futures import ProcessPoolExecutor
import ctypes
import io
from multiprocessing import popen_spawn_posix, reduction, spawn, util
from multiprocessing.context import set_spawning_popen, SpawnContext, SpawnProcess
import os
import signal
import subprocess
import time
from typing import Callable

PR_SET_PDEATHSIG = 1


def die_with_parent(signum: int = signal.SIGKILL) -> bool:
    """
    Have the kernel send ``signum`` to this process when its parent dies; return if set.

    A parent that died before this call (a worker starts in about a second) is seen in
    the parent pid: the process that started this one (multiprocessing's) is not it any
    more, so ``signum`` comes now.
    """
    import multiprocessing
    try:
        done = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signum)) == 0
    except (AttributeError, OSError):
        return False
    parent = multiprocessing.parent_process()
    if done and parent is not None and os.getppid() != parent.pid:
        os.kill(os.getpid(), signum)
    return done


class _Child(subprocess.Popen):
    """A worker's process handle for its launch only: multiprocessing waits for it."""

    def __del__(self):
        pass  # (Popen's would reap it later, and could reap a reused pid)


def _spawn_in_own_group(path: str, args, passfds) -> int:
    """multiprocessing.util.spawnv_passfds, the child put in a process group of its own."""
    return _Child(args, executable=path, pass_fds=tuple(sorted(map(int, passfds))),
                  close_fds=True, restore_signals=False, process_group=0).pid


class _OwnGroupPopen(popen_spawn_posix.Popen):
    """multiprocessing's spawn launch (CPython 3.11 to 3.13, the same), in its own group."""

    def _launch(self, process_obj):
        from multiprocessing import resource_tracker
        tracker_fd = resource_tracker.getfd()
        self._fds.append(tracker_fd)
        prep_data = spawn.get_preparation_data(process_obj._name)
        fp = io.BytesIO()
        set_spawning_popen(self)
        try:
            reduction.dump(prep_data, fp)
            reduction.dump(process_obj, fp)
        finally:
            set_spawning_popen(None)
        parent_r = child_w = child_r = parent_w = None
        try:
            parent_r, child_w = os.pipe()
            child_r, parent_w = os.pipe()
            cmd = spawn.get_command_line(tracker_fd=tracker_fd, pipe_handle=child_r)
            self._fds.extend([child_r, child_w])
            self.pid = _spawn_in_own_group(spawn.get_executable(), cmd, self._fds)
            self.sentinel = parent_r
            with open(parent_w, 'wb', closefd=False) as stream:
                stream.write(fp.getbuffer())
        finally:
            self.finalizer = util.Finalize(self, util.close_fds,
                                           [fd for fd in (parent_r, parent_w) if fd is not None])
            for fd in (child_r, child_w):
                if fd is not None:
                    os.close(fd)


class _OwnGroupProcess(SpawnProcess):
    @staticmethod
    def _Popen(process_obj):
        return _OwnGroupPopen(process_obj)


class _OwnGroupContext(SpawnContext):
    Process = _OwnGroupProcess


CONTEXT = _OwnGroupContext()


def pool(workers: int, initializer: Callable = None, initargs=()) -> ProcessPoolExecutor:
    """
    Return a ProcessPoolExecutor of ``workers`` spawned processes, each in its own group.

    The group's signals then reach the command alone, whatever thread of it is running
    and whenever a worker starts (at a submit, or from the pool's own thread).
    """
    return ProcessPoolExecutor(max_workers=workers, mp_context=CONTEXT,
                               initializer=initializer, initargs=initargs)


def leave_signals_to_parent() -> None:
    """Ignore SIGINT and SIGTERM here (the parent stops us), and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.set_wakeup_fd(-1)  # (a forked worker's is its parent's stop rule's pipe)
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
    manager = getattr(pool, '_executor_manager_thread', None)  # (shutdown forgets it)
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
    if manager is not None and not any(w.is_alive() for w in workers):
        _unstick(manager)


def _unstick(manager) -> None:
    """
    End a pool's manager thread that reads, forever, the rest of a killed worker's result.

    A worker killed while it wrote its result to the pool's result pipe leaves the
    manager thread in ``recv`` for the rest of that message: the command's own end of
    the pipe keeps it open, so no end of file comes, and the interpreter's exit joins
    that thread forever (the stop hunt's find: a stopped ``quad_study --offline`` that
    never exited, 1 in 40 stops). Once every worker is dead, closing the command's own
    writing end (the manager's ``result_queue._writer``, CPython 3.11 to 3.13: the pool
    forgets both at its shutdown) ends the read.
    """
    manager.join(timeout=1.0)
    if manager.is_alive():
        writer = getattr(getattr(manager, 'result_queue', None), '_writer', None)
        if writer is not None:
            writer.close()
        manager.join(timeout=5.0)
