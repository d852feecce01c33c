"""
The fast tier's rule: no ROS context, no process but ``git``; a test that starts one fails.

A test that needs a node, a command or a worker process belongs in ``test/graph/``. The
linters (marked ``linter``) may check files in worker processes of their own.
"""

import multiprocessing.process
import os
import subprocess

import pytest

ALLOWED = ('git',)  # the house's checks list the tracked files


class GraphTierOnly(AssertionError):
    """What a unit test did that only a graph test may do."""


def _refuse(what):
    def refused(*args, **kwargs):
        raise GraphTierOnly(f'{what} in the fast tier: move this test to test/graph/')
    return refused


@pytest.fixture(autouse=True)
def _fast_tier_only(monkeypatch, request):
    try:
        import rclpy
        monkeypatch.setattr(rclpy, 'init', _refuse('rclpy.init (a ROS context)'))
    except ImportError:
        pass
    if request.node.get_closest_marker('linter'):
        return
    popen = subprocess.Popen.__init__

    def only_allowed(self, args, *rest, **kwargs):
        program = os.path.basename(str(args[0] if isinstance(args, (list, tuple)) else args))
        if program not in ALLOWED:
            raise GraphTierOnly(f'process {program!r} in the fast tier: move this test to '
                                'test/graph/')
        popen(self, args, *rest, **kwargs)

    monkeypatch.setattr(subprocess.Popen, '__init__', only_allowed)
    monkeypatch.setattr(os, 'fork', _refuse('os.fork'))
    monkeypatch.setattr(multiprocessing.process.BaseProcess, 'start', _refuse('a process'))
