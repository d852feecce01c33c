"""
The commands' entry points: SIGINT and SIGTERM go to the stop rule from first to last.

Each installs the process's stop rule (quad_smc_nn/protocols/stops.py: a handler that
only records) and then imports the command, so that a signal while numpy, rclpy or
matplotlib load is recorded and honoured like any other, not raised in the middle of
an import. Once the command has returned its exit code, both signals are ignored: the
interpreter's own shutdown puts the default disposition back for a signal with a Python
handler (CPython does so after the atexit handlers), and a signal then ended the process
by itself, exit -15 or -2 and no line, as the stop hunt found (test_stops.py). An
ignored signal CPython leaves ignored; blocking instead was not enough, the other
threads (a pool's, rclpy's) still took them.
"""

import signal

from quad_smc_nn.protocols.stops import for_process, STOP_SIGNALS


def _finished(code: int) -> int:
    for signum in STOP_SIGNALS:  # the exit code is decided: a later signal changes nothing
        signal.signal(signum, signal.SIG_IGN)
    return code


def quad_bringup():
    """Run quad_bringup."""
    stops = for_process()
    from bringup_scripts import bringup
    return _finished(bringup.main(stops=stops))


def quad_study():
    """Run quad_study."""
    stops = for_process()
    from bringup_scripts import study
    return _finished(study.main(stops=stops))


def quad_eval():
    """Run quad_eval."""
    stops = for_process()
    from bringup_scripts import evaluate
    return _finished(evaluate.main(stops=stops))


def quad_tune():
    """Run quad_tune."""
    stops = for_process()
    from bringup_scripts import tune
    return _finished(tune.main(stops=stops))
