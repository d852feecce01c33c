"""The fast tier refuses what only the graph tier may do (test/unit/conftest.py)."""

import multiprocessing
import subprocess

import pytest


def test_a_process_or_a_ros_context_in_the_fast_tier_fails_the_test():
    with pytest.raises(AssertionError, match='in the fast tier: move this test to test/graph/'):
        subprocess.run(['true'])
    with pytest.raises(AssertionError, match='a process in the fast tier'):
        multiprocessing.get_context('spawn').Process(target=print).start()
    import rclpy
    with pytest.raises(AssertionError, match='a ROS context'):
        rclpy.init()
    assert subprocess.run(['git', '--version'], capture_output=True).returncode == 0
