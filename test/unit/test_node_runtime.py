"""The nodes' runtime helpers (quad_smc_nn/ros/runtime.py) without a ROS context."""

import threading

from quad_smc_nn.protocols import Say
from quad_smc_nn.ros.runtime import NodeThread, say
import rclpy.logging


def test_a_rules_lines_are_logged_at_their_levels_from_one_call_site(capfd):
    logger = rclpy.logging.get_logger('test_node_runtime')
    for level in ('info', 'warning', 'error', 'fatal', 'info', None):
        say(logger, None if level is None else Say(level, f'line at {level}'))  # one site
    err = capfd.readouterr().err.splitlines()
    assert [line.split(']')[0] + ']' for line in err] == [
        '[INFO]', '[WARN]', '[ERROR]', '[FATAL]', '[INFO]']
    assert [line.rsplit(': ', 1)[1] for line in err] == [
        'line at info', 'line at warning', 'line at error', 'line at fatal', 'line at info']


def test_an_expected_failure_of_a_node_thread_is_its_message_in_one_line():
    said = []

    def diverge():
        raise FloatingPointError('the flight diverged at t = 0.088 s')
    thread = NodeThread('physics', diverge, said.append, (FloatingPointError,))
    thread.start()
    thread.close()
    assert said == ['the physics thread stopped: the flight diverged at t = 0.088 s']


def test_an_unexpected_failure_says_when_and_the_traceback():
    said = []
    thread = NodeThread('physics', lambda: {}['rotor'], said.append, (FloatingPointError,),
                        lambda: ' at t = 1.500 s')
    thread.start()
    thread.close()
    (line,) = said
    assert line.startswith("the physics thread failed at t = 1.500 s: KeyError('rotor')\n")
    assert 'Traceback (most recent call last)' in line


def test_close_stops_the_loop_and_a_thread_never_started_closes_too():
    looping = threading.Event()
    thread = NodeThread('physics', lambda: looping.set() or thread.stop.wait(60.0), print)
    thread.start()
    assert looping.wait(10.0)
    thread.close(timeout=10.0)
    assert not thread.is_alive() and thread.daemon
    NodeThread('physics', print, print).close()  # nothing to join
