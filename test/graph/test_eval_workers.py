"""An evaluation worker does not outlive a killed orchestrator (no orphan blocked forever)."""

import os
import signal
import subprocess
import sys

import graph_harness as gh
import pytest

DRIVER = r"""
import multiprocessing, os, sys, time
from concurrent.futures import ProcessPoolExecutor
from bringup_scripts.evaluate import _leave_signals_to_the_parent
pool = ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context('spawn'),
                           initializer=_leave_signals_to_the_parent)
if sys.argv[1] == 'running':  # both workers ran their initializer: a task of each answered
    answered = set()
    while len(answered) < 2:
        answered |= {f.result() for f in [pool.submit(os.getpid) for _ in range(2)]}
futures = [pool.submit(time.sleep, 120) for _ in range(2)]
print(' '.join(str(p) for p in pool._processes), flush=True)
time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as stream:
            return stream.read().split()[2] != 'Z'
    except FileNotFoundError:
        return False


@pytest.mark.parametrize('when', ['running', 'starting'])
def test_workers_exit_when_the_orchestrator_is_killed(when):
    # 'starting': killed while its workers start, before they could ask for the parent's
    # death signal (they used to live on, blocked, for good).
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    driver = subprocess.Popen([sys.executable, '-c', DRIVER, when], stdout=subprocess.PIPE,
                              text=True, cwd=root, env={**os.environ, 'PYTHONPATH': root})
    workers = [int(p) for p in driver.stdout.readline().split()]
    assert len(workers) == 2 and all(_alive(p) for p in workers)
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    try:
        gh.wait_for(lambda: not any(_alive(p) for p in workers), 30,
                    'the workers to notice their orchestrator is gone')
    finally:
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_workers_run_at_the_lowest_cpu_weight():
    # A study evaluates each bag while the next flight flies: the worker yields the CPU.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from bringup_scripts.evaluate import _leave_signals_to_the_parent
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context('spawn'),
                             initializer=_leave_signals_to_the_parent) as pool:
        niceness = pool.submit(os.getpriority, os.PRIO_PROCESS, 0).result(timeout=60)
    assert niceness == 19
    assert os.getpriority(os.PRIO_PROCESS, 0) < 19  # and not this process
