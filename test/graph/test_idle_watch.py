"""The idle watch (quad_smc_nn/ros/idle_watch.py): its rule alone, then on real processes."""

import os
import subprocess
import sys
import time

import pytest
from quad_smc_nn.ros import idle_watch
from quad_smc_nn.ros.idle_watch import Starvation
from quad_smc_nn.ros.runtime import can_leave_idle

MS = 1_000_000  # ns


def feed(starvation, periods, elapsed=0.05):
    """Feed per-period run delays (ms, per thread); return every update's answer."""
    totals, answers = {}, []
    answers.append(starvation.update(dict.fromkeys(periods[0], 0), 0.0))
    for period in periods:
        for tid, waited in period.items():
            totals[tid] = totals.get(tid, 0) + waited * MS
        answers.append(starvation.update(dict(totals), elapsed))
    return answers


def test_a_thread_waiting_on_end_for_the_lag_is_named_with_how_long():
    answers = feed(Starvation(0.1), [{7: 45, 8: 1}] * 3)
    assert answers[:3] == [None, None, None]  # 45 ms, then 90 ms: under the lag
    assert answers[3][0] == 7 and answers[3][1] == pytest.approx(0.135)


def test_a_period_it_ran_in_starts_the_count_over():
    # 45, 45, then 30 of 50 ms (below the 80 % share): the count starts over.
    answers = feed(Starvation(0.1), [{7: 45}, {7: 45}, {7: 30}, {7: 45}, {7: 45}, {7: 45}])
    assert answers[1:6] == [None] * 5 and answers[6][0] == 7


def test_the_share_that_counts_as_waiting_is_the_boundary():
    share = idle_watch.WAITING_SHARE * 50  # ms of a 50 ms period
    assert feed(Starvation(0.1), [{1: share * (1 + 1e-9)}] * 3)[-1] is not None
    assert feed(Starvation(0.1), [{1: share * (1 - 1e-3)}] * 3)[-1] is None


def test_the_longest_waiter_is_named_and_new_or_gone_threads_have_no_history():
    starvation = Starvation(0.1)
    assert starvation.update({1: 0, 2: 0}, 0.0) is None
    assert starvation.update({1: 50 * MS, 2: 45 * MS}, 0.05) is None
    # Thread 3 is new (no period yet, however large its delay); thread 2 is gone.
    assert starvation.update({1: 100 * MS, 3: 10_000 * MS}, 0.05) == (1, pytest.approx(0.1))
    assert starvation.update({1: 100 * MS, 2: 10_000 * MS}, 0.05) is None  # 2 is new again
    # No time elapsed: nothing can have waited.
    assert Starvation(0.0).update({1: 10 * MS}, 0.0) is None


def test_run_delays_are_read_for_every_thread_and_a_gone_process_has_none():
    delays = idle_watch.run_delays(os.getpid())
    assert set(delays) == {int(t) for t in os.listdir('/proc/self/task')}
    assert all(isinstance(d, int) and d >= 0 for d in delays.values())
    ended = subprocess.run([sys.executable, '-c', 'import os; print(os.getpid())'],
                           capture_output=True, text=True, check=True)
    assert idle_watch.run_delays(int(ended.stdout)) == {}


def test_bad_arguments_are_one_line_and_exit_2():
    for args in (['1', '0'], ['1', '-1'], ['1', '0.1', '--period', '0'], ['x', '0.1']):
        result = subprocess.run([sys.executable, '-m', 'quad_smc_nn.ros.idle_watch', *args],
                                capture_output=True, text=True, timeout=60)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert lines[0].startswith('idle_watch: error:'), result.stderr


# Real processes: a child that goes under SCHED_IDLE when told, then spins or sleeps.
CHILD = """
import os, sys, time
cpu = int(sys.argv[1])
os.sched_setaffinity(0, {cpu})
sys.stdin.readline()
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
print('idle', flush=True)
if sys.argv[2] == 'spin':
    while True:
        pass
if sys.argv[2] == 'leave':
    sys.stdin.readline()
    os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    print('left', flush=True)
time.sleep(60)
"""
HOG = 'import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True:\n    pass\n'
privileged = pytest.mark.skipif(not can_leave_idle(), reason='leaving SCHED_IDLE needs '
                                'CAP_SYS_NICE or RLIMIT_NICE')


class Child:
    """A child under SCHED_IDLE, its watch, and (``hog``) a busy process on the child's CPU."""

    def __init__(self, mode, hog=False, *watch_args):
        cpu = min(os.sched_getaffinity(0))
        self.procs = []
        self.child = self._start([sys.executable, '-c', CHILD, str(cpu), mode],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.tell('idle')
        self.watch = self._start([sys.executable, '-m', 'quad_smc_nn.ros.idle_watch',
                                  str(self.child.pid), '0.1', *watch_args],
                                 stdout=subprocess.PIPE, text=True)
        if hog:
            self._start([sys.executable, '-c', HOG, str(cpu)])

    def _start(self, command, **kwargs):
        proc = subprocess.Popen(command, **kwargs)
        self.procs.append(proc)
        return proc

    def tell(self, expect):
        self.child.stdin.write('\n')
        self.child.stdin.flush()
        assert self.child.stdout.readline().strip() == expect

    def close(self):
        for proc in self.procs:
            proc.kill()
            proc.wait()


@privileged
@pytest.mark.parametrize('watch_args, policy', [((), os.SCHED_BATCH),
                                                (('--default',), os.SCHED_OTHER)])
def test_a_starving_process_is_released_to_the_fair_policy(watch_args, policy):
    # A busy process on the same CPU leaves the SCHED_IDLE one no CPU time.
    run = Child('spin', True, *watch_args)
    try:
        out, _ = run.watch.communicate(timeout=30)
        assert run.watch.returncode == 0
        assert out.startswith(f'thread {run.child.pid} waited ') and 'for a CPU' in out, out
        assert os.sched_getscheduler(run.child.pid) == policy
    finally:
        run.close()


@privileged
def test_a_process_that_keeps_up_is_left_idle_and_the_watch_ends_with_it():
    run = Child('sleep')
    try:
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            assert run.watch.poll() is None
            time.sleep(0.05)
        assert os.sched_getscheduler(run.child.pid) == os.SCHED_IDLE
        run.child.kill()  # a zombie until reaped below: the watch ends all the same
        out, _ = run.watch.communicate(timeout=10)
        assert run.watch.returncode == 0 and out == ''
    finally:
        run.close()


@privileged
def test_the_watch_ends_when_the_process_leaves_idle_by_itself():
    run = Child('leave')
    try:
        run.tell('left')
        out, _ = run.watch.communicate(timeout=10)
        assert run.watch.returncode == 0 and out == ''
        assert run.child.poll() is None  # it is still running: the watch saw it leave
    finally:
        run.close()
