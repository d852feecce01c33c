"""
Return a process from SCHED_IDLE to a fair policy once one of its threads starves.

A SCHED_IDLE process (the recorder) runs on the CPU time the others leave; on a
machine that has none to spare it can wait for seconds, and a recorder's readers then
stop acknowledging until its writers' histories are full. Its own threads cannot see
that in time: a starved thread does not run, and a Python watchdog thread beside it
would wait for the GIL the starved one holds. So the watch is a process of its own,
under the fair policy. Every ``period`` it reads each thread's run delay (the time it
was runnable but not running, ``/proc/PID/task/TID/schedstat``); once one thread has
waited for a CPU ``lag`` seconds on end, it puts every thread of the process under
SCHED_BATCH (or, ``--default``, SCHED_OTHER), prints one line saying why and exits.
It exits too when the process ends or leaves SCHED_IDLE by itself. Start it under a fair
policy, not SCHED_IDLE (the recorder spawns it with ``posix_spawn``'s ``scheduler``).

    python -m quad_smc_nn.ros.idle_watch PID LAG [--period S] [--default]

:class:`IdleWatch` is the watched process's side (the recorder's): it enters SCHED_IDLE,
spawns the watch, says when the watch released it, and ends it. What SCHED_IDLE buys the
flights: docs/performance.md, "The recorder under SCHED_IDLE" (`bench_lockstep.py
--batch-recorder`).
"""

import argparse
import os
import signal
import sys
import time
from typing import Dict, Optional, Tuple

from quad_smc_nn.procs import alive, thread_files

# A thread counts as waiting through a period when it waited this share of it.
WAITING_SHARE = 0.8


class Starvation:
    """Follow the run delays of a process's threads; say which one starved, and how long."""

    def __init__(self, lag: float):
        self.lag = lag
        self._last: Dict[int, int] = {}
        self._waited: Dict[int, float] = {}

    def update(self, delays: Dict[int, int], elapsed: float) -> Optional[Tuple[int, float]]:
        """
        Take each thread's run delay so far (ns), ``elapsed`` s after the last; say who starved.

        Returns the thread that waited for a CPU through the last ``lag`` s and how long
        (the longest such), or None.

        A thread waits "on end" while each period's delay is at least WAITING_SHARE of it;
        a period below that starts it over. A thread seen the first time has no period yet.
        """
        starved = None
        for tid, delay in delays.items():
            last = self._last.get(tid)
            if last is None or elapsed <= 0:
                self._waited[tid] = 0.0
                continue
            waited = (delay - last) * 1e-9
            total = self._waited.get(tid, 0.0) + waited if waited >= WAITING_SHARE * elapsed \
                else 0.0
            self._waited[tid] = total
            if total >= self.lag and (starved is None or total > starved[1]):
                starved = (tid, total)
        self._last = dict(delays)
        self._waited = {tid: self._waited[tid] for tid in delays}
        return starved


def run_delays(pid: int) -> Dict[int, int]:
    """Return each thread's cumulative run delay (ns) of process ``pid`` (empty: it ended)."""
    return {tid: int(text.split()[1])
            for tid, text in thread_files(pid, 'schedstat').items()}


def is_idle(pid: int) -> bool:
    """Return whether the thread ``pid`` (a process's main thread) is under SCHED_IDLE."""
    try:
        return os.sched_getscheduler(pid) == os.SCHED_IDLE
    except OSError:
        return False


def release(pid: int, policy: int) -> Optional[str]:
    """Put every thread of process ``pid`` under ``policy`` (niceness kept); return the error."""
    error = None
    for tid in run_delays(pid):
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(0))
        except ProcessLookupError:
            continue
        except OSError as exc:
            error = str(exc)
    return error


def watch(pid: int, lag: float, period: float, policy: int) -> Optional[str]:
    """Watch ``pid`` until it starves (release it; return why), ends, or leaves SCHED_IDLE."""
    starvation = Starvation(lag)
    before = time.monotonic()
    starvation.update(run_delays(pid), 0.0)
    while True:
        time.sleep(period)
        now = time.monotonic()
        if not alive(pid) or not is_idle(pid):
            return None
        starved = starvation.update(run_delays(pid), now - before)
        before = now
        if starved is not None:
            error = release(pid, policy)
            return (f'thread {starved[0]} waited {starved[1]:.2f} s for a CPU'
                    + (f'; {error}' if error else ''))


class IdleWatch:
    """
    This process under SCHED_IDLE while it keeps up, watched by a process of this module.

    :meth:`enter` (once), :meth:`look` at each poll (logs why the watch released it, once
    it did), :meth:`stop` (leave SCHED_IDLE and end the watch). ``log`` is the node's
    logger; ``batch``: released to SCHED_BATCH, else to the default policy.
    """

    def __init__(self, lag: float, batch: bool, log):
        self.lag, self.batch, self.log = lag, batch, log
        self.pid: Optional[int] = None  # the watch process while under SCHED_IDLE
        self._out: Optional[int] = None  # the read end of its stdout

    def enter(self) -> None:
        """
        Put every thread under SCHED_IDLE, watched; only if this process may leave it again.

        The watch is spawned under the default policy (posix_spawn's scheduler), so it does
        not inherit SCHED_IDLE.
        """
        from quad_smc_nn.ros.runtime import batch_scheduling, can_leave_idle, idle_scheduling
        if not can_leave_idle():
            self.log.info('idle: no right to leave SCHED_IDLE (CAP_SYS_NICE or RLIMIT_NICE); '
                          'the batch policy runs on')
            return
        error = idle_scheduling()
        if not error:
            read, write = os.pipe()
            try:
                self.pid = os.posix_spawn(
                    sys.executable,
                    [sys.executable, '-m', 'quad_smc_nn.ros.idle_watch', str(os.getpid()),
                     str(self.lag), *([] if self.batch else ['--default'])],
                    os.environ, file_actions=[(os.POSIX_SPAWN_DUP2, write, 1)],
                    scheduler=(os.SCHED_OTHER, os.sched_param(0)))
                self._out = read
            except OSError as exc:
                os.close(read)
                error = f'the watch did not start: {exc}'
            finally:
                os.close(write)
        if error:
            batch_scheduling(self.batch)
            self.log.warning(f'idle: {error}; the batch policy runs on')

    def look(self) -> None:
        """Say why the watch returned this process to a fair policy, once it has."""
        if self.pid is None or os.waitpid(self.pid, os.WNOHANG)[0] == 0:
            return
        from quad_smc_nn.ros.runtime import batch_scheduling
        with os.fdopen(self._out) as stream:
            why = stream.read().strip()
        self.pid = None
        error = batch_scheduling(self.batch)  # done already, unless the watch failed
        policy = 'SCHED_BATCH' if self.batch else 'the default policy'
        self.log.info(f'fell behind under SCHED_IDLE ({why or "the watch ended"}): {policy} '
                      f'for the rest of the recording{f" ({error})" if error else ""}')

    def stop(self) -> None:
        """End the watch and leave SCHED_IDLE (the last messages are taken whatever runs)."""
        if self.pid is None:
            return
        from quad_smc_nn.ros.runtime import batch_scheduling
        batch_scheduling(self.batch)  # the watch then ends by itself; it is told to, too
        try:
            os.kill(self.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self._out)
        self.pid = None


def main(argv=None) -> int:
    """Watch the process given on the command line; print why it was released, if it was."""
    parser = argparse.ArgumentParser(prog='idle_watch', usage=argparse.SUPPRESS,
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('pid', type=int)
    parser.add_argument('lag', type=float, help='s a thread may wait for a CPU on end')
    parser.add_argument('--period', type=float, default=None,
                        help='s between two readings (default: lag / 4)')
    parser.add_argument('--default', action='store_true',
                        help='release to SCHED_OTHER instead of SCHED_BATCH')
    args = parser.parse_args(argv)
    # A Ctrl-C reaches the recorder's whole process group: the recorder ends the watch.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if args.lag <= 0 or (args.period is not None and args.period <= 0):
        parser.error('lag and period must be positive')
    why = watch(args.pid, args.lag, args.period or args.lag / 4,
                os.SCHED_OTHER if args.default else os.SCHED_BATCH)
    if why:
        print(why, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
