"""The stop rule without processes (SPEC 9, "Stops"): what a signal asks, its handlers."""

import os
import signal
import sys
import threading
import time

import pytest
from quad_smc_nn.protocols.stops import (aside, install, restore, STOP_SIGNALS, StopRequested,
                                         StopRule)


def test_a_signal_is_recorded_and_asks_for_a_stop():
    rule = StopRule()
    assert not rule.requested and rule.signum is None
    rule.check()  # nothing asked: no stop
    rule.received(signal.SIGTERM)
    assert rule.requested and not rule.hurried and rule.code() == 143
    with pytest.raises(StopRequested) as stop:
        rule.check()
    assert stop.value.signum == signal.SIGTERM and str(stop.value) == 'stopped by SIGTERM'
    assert rule.grace(5.0) == 5.0
    rule.received(signal.SIGINT)  # a second one hurries; the first says how it ended
    assert rule.hurried and rule.grace(5.0) == 0.0 and rule.code() == 143
    assert rule.line('quad_study', 'the chunks are kept', 'the same command flies the rest') \
        == ('quad_study: stopped by SIGTERM; the chunks are kept; the same command flies the '
            'rest')
    assert StopRule().line('x', 'kept').startswith('x: stopped by a signal')
    with pytest.raises(ValueError):
        StopRule().code()


def test_the_handler_only_records_a_real_signal():
    rule = StopRule()
    previous = install(rule)
    try:
        os.kill(os.getpid(), signal.SIGINT)  # no KeyboardInterrupt: recorded
        os.kill(os.getpid(), signal.SIGTERM)  # no death: recorded
        deadline = time.monotonic() + 5.0
        while len(rule.signals) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)  # the handlers run between bytecodes of this thread
    finally:
        restore(previous)
    assert rule.signals == [signal.SIGINT, signal.SIGTERM]
    assert signal.getsignal(signal.SIGINT) is previous[signal.SIGINT]


def test_a_call_aside_leaves_the_handlers_and_its_threads_take_no_stop_signal():
    # As ray.init: its own SIGTERM handler when called from the main thread only, and
    # threads of its own (which inherit the caller's mask) that would take the signals.
    rule = StopRule()
    previous = install(rule)
    seen = {}

    def init_like_ray(value):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(signum))
        started = threading.Thread(target=lambda: seen.update(
            child=signal.pthread_sigmask(signal.SIG_BLOCK, [])))
        started.start()
        started.join()
        seen['call'] = signal.pthread_sigmask(signal.SIG_BLOCK, [])
        # To the main thread (a process's signal may go to another thread of the suite,
        # and is then recorded once the call returns): its wait is interrupted for it.
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while not rule.signals and time.monotonic() < deadline:
            time.sleep(0.01)
        seen['during'] = list(rule.signals)
        return value * 2

    try:
        assert aside(init_like_ray, 21) == 42
        assert seen['during'] == rule.signals == [signal.SIGTERM]  # by ours, during the call
        assert signal.getsignal(signal.SIGTERM) == rule.received
        for where in ('call', 'child'):
            assert set(STOP_SIGNALS) <= seen[where], where
        assert not set(STOP_SIGNALS) & signal.pthread_sigmask(signal.SIG_BLOCK, [])
        with pytest.raises(ZeroDivisionError):  # the call's exception, here
            aside(lambda: 1 / 0)
    finally:
        restore(previous)


def test_the_first_signal_is_the_first_that_came_even_when_both_wait_for_the_handlers():
    # Two signals that arrive while the main thread is in one long C call (here a hash of
    # 200 MB, which releases nothing to Python; in the field a ray.wait) have their Python
    # handlers run afterwards in the order of their numbers: SIGINT before an earlier
    # SIGTERM. The wake-up pipe keeps the order they came in.
    import hashlib
    rule = StopRule()
    previous = install(rule)
    data = bytes(200_000_000)
    started = threading.Event()

    def send():
        started.wait()
        time.sleep(0.03)  # into the hash
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.02)  # a moment apart, as a CI job's SIGTERM and a user's Ctrl-C
        os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=send)
    sender.start()
    try:
        started.set()
        hashlib.sha256(data).digest()
        sender.join()
    finally:
        restore(previous)
    assert sorted(rule.signals) == [signal.SIGINT, signal.SIGTERM]
    assert rule.signum == signal.SIGTERM and rule.code() == 143 and rule.hurried
    assert rule.line('x', 'kept').startswith('x: stopped by SIGTERM')
    with pytest.raises(StopRequested) as stop:
        rule.check()
    assert stop.value.signum == signal.SIGTERM
    assert signal.set_wakeup_fd(-1) == -1  # restored: no wake-up fd of ours left behind
