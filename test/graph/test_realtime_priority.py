"""
graph.realtime_priority: every thread of a node under SCHED_FIFO, or one warning.

Each node runs in its own process over real DDS; the test reads the scheduling policy
of every thread of that process from /proc. Where this machine refuses SCHED_FIFO
(no CAP_SYS_NICE), the node must say so and keep running instead.
"""

import os

import graph_harness as gh
import pytest
from quad_smc_nn import procs

SCHED_FIFO = 1  # /proc/<pid>/task/<tid>/stat field 41 (policy)


def fifo_allowed() -> bool:
    """Whether this process may use SCHED_FIFO (then its children may too)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def thread_policies(pid: int) -> dict:
    """Return {tid: (policy, rt priority)} of every thread of a process."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            fields = procs.stat(pid, int(tid))
        except OSError:
            continue  # the thread ended
        out[int(tid)] = (int(fields[38]), int(fields[37]))  # policy, rt_priority
    return out


def node_threads(node: str, domain: int) -> dict:
    """Return {pid: thread_policies} of the processes running ``node`` in ``domain``."""
    return {p.pid: thread_policies(p.pid) for p in procs.processes()
            if p.runs(node) and f'ROS_DOMAIN_ID={domain}' in p.environ()}


@pytest.mark.parametrize('node', gh.NODES)
def test_every_thread_runs_fifo_or_the_node_says_why(node):
    domain = gh.next_domain()
    graph = gh.Graph(domain, {'graph.realtime_priority': 7}, nodes=(node,))
    try:
        expected = 'SCHED_FIFO priority 7' if fifo_allowed() else 'SCHED_FIFO refused'
        gh.wait_for(lambda: expected in graph.output(node), 60, f'{node} to report: {expected}')
        assert graph.processes[node].poll() is None, graph.output(node)
        if expected.endswith('refused'):
            return
        threads = gh.wait_for(lambda: node_threads(node, domain), 10, f'the {node} process')
        for pid, policies in threads.items():
            assert len(policies) > 1, policies  # the executor's and the DDS threads
            assert set(policies.values()) == {(SCHED_FIFO, 7)}, (pid, policies)
    finally:
        graph.stop()
    assert 'Traceback' not in graph.output(node)


def test_without_the_parameter_the_default_scheduler_stays():
    node, domain = 'trajectory_node', gh.next_domain()
    graph = gh.Graph(domain, {}, nodes=(node,))
    try:
        # Started: it has its DDS threads (and would have logged SCHED_FIFO by now).
        threads = gh.wait_for(lambda: {pid: t for pid, t in node_threads(node, domain).items()
                                       if len(t) > 3}, 60, f'{node} to start its threads')
        for policies in threads.values():
            assert {policy for policy, _ in policies.values()} == {0}, policies
    finally:
        graph.stop()
    assert 'SCHED_FIFO' not in graph.output(node)
