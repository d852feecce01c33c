"""The graph harness itself: a graph whose start fails leaves no node behind."""

import os

import graph_harness as gh
import pytest
from quad_smc_nn import procs


def _children(names) -> list:
    """Return the pids of this process's children running one of ``names``."""
    found = []
    for process in procs.processes():
        command = ' '.join(process.argv)
        if process.ppid == os.getpid() and any(name in command for name in names):
            found.append(process.pid)
    return found


def test_a_failed_before_sim_stops_the_nodes_started_so_far():
    started = []

    def fail():
        started.extend(_children(('trajectory_node', 'smc_nn_controller_node')))
        raise RuntimeError('the condition before the sim failed')

    with pytest.raises(RuntimeError, match='before the sim failed'):
        gh.Graph(gh.next_domain(), {'graph.time_mode': 'lockstep'}, before_sim=fail)
    assert len(started) == 2  # the trajectory node and the controller were running
    assert not any(os.path.exists(f'/proc/{pid}') for pid in started)  # stopped and reaped
