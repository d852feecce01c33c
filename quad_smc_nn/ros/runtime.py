"""How every node of the package runs: executor, SCHED_FIFO, the canonical main loop."""

import gc
import os
import signal
import threading
import traceback
from typing import Any, Callable, Optional

from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.protocols import Say
from quad_smc_nn.ros.parameters import default_args

SPIN_TIMEOUT = 0.05  # s: how often the spin loop looks at the stop flag of the signal handlers
ACK_TIMEOUT = 5.0  # s: at exit, how long a publisher waits for its readers to acknowledge
_STOP = []  # the signals run_node's handlers received (a handler only records them)


def stopping() -> bool:
    """Return whether SIGINT or SIGTERM asked the node of this process to stop."""
    return bool(_STOP)


def hurried() -> bool:
    """Return whether a second signal asked to stop at once (no waiting for readers)."""
    return len(_STOP) > 1


def say(logger, line: Optional[Say]) -> None:
    """
    Log a rule's line (:class:`quad_smc_nn.protocols.Say`) at its level; None: nothing.

    One call per level: rclpy refuses a second severity at one call site of a node.
    """
    if line is None:
        return
    if line.level == 'fatal':
        logger.fatal(line.line)
    elif line.level == 'error':
        logger.error(line.line)
    elif line.level == 'warning':
        logger.warning(line.line)
    else:
        logger.info(line.line)


class NodeThread(threading.Thread):
    """
    A node's own loop on a daemon thread (the realtime physics): it ends the node, never hangs it.

    ``target`` runs once :meth:`start` is called and should return when :attr:`stop` is
    set (:meth:`close` sets it and joins). An exception in it is handed to ``failed`` as
    one line: its message for one of ``plain`` (an expected failure, such as a diverged
    flight), else its repr, ``where()`` (when it happened) and the traceback.
    """

    def __init__(self, name: str, target: Callable[[], None], failed: Callable[[str], None],
                 plain=(), where: Callable[[], str] = str):
        super().__init__(name=name, daemon=True)
        self.stop = threading.Event()
        self._loop, self._failed, self._plain, self._where = target, failed, plain, where

    def run(self) -> None:
        """Run the loop; report how it failed, if it did."""
        try:
            self._loop()
        except self._plain as error:
            self._failed(f'the {self.name} thread stopped: {error}')
        except Exception as error:  # noqa: B902 - reported in one line, then the node ends
            self._failed(f'the {self.name} thread failed{self._where()}: {error!r}\n'
                         f'{traceback.format_exc()}')

    def close(self, timeout: float = 2.0) -> None:
        """Ask the loop to stop and wait for it (up to ``timeout`` s) if it started."""
        self.stop.set()
        if self.is_alive():
            self.join(timeout)


def make_executor(context=None, kind: str = 'events'):
    """
    Return rclpy's EventsExecutor (measured faster here), or a SingleThreadedExecutor.

    ``kind`` 'single' asks for the SingleThreadedExecutor (message info with send times);
    an rclpy without the experimental executor gives it too.
    """
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def _each_thread(action: Callable[[int], None]) -> Optional[str]:
    """Call ``action(tid)`` for every thread of this process; return the error, if any."""
    try:
        for tid in sorted(os.listdir('/proc/self/task')):
            try:
                action(int(tid))
            except ProcessLookupError:
                continue  # the thread ended meanwhile
    except (OSError, AttributeError, ValueError) as error:
        return str(error)
    return None


def set_fifo_priority(priority: int) -> Optional[str]:
    """
    Run every thread of this process under SCHED_FIFO at ``priority``; return the error, if any.

    Threads started later (the sim's physics thread) inherit it from their creator.
    """
    try:
        param = os.sched_param(priority)
    except (AttributeError, ValueError, OverflowError) as error:
        return str(error)
    return _each_thread(lambda tid: os.sched_setscheduler(tid, os.SCHED_FIFO, param))


def lower_priority(niceness: int) -> Optional[str]:
    """
    Add ``niceness`` to every thread of this process (the middleware's too); return the error.

    Linux keeps a niceness per thread; threads started later inherit their creator's.
    """
    return _each_thread(lambda tid: os.setpriority(
        os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + niceness)))


def batch_scheduling(batch: bool = True) -> Optional[str]:
    """
    Run every thread of this process under SCHED_BATCH (its niceness kept); return the error.

    A woken SCHED_BATCH thread does not preempt the running one (Linux's fair scheduler:
    "batch tasks do not preempt non-batch tasks"), so a consumer that need not answer at
    once (the recorder) takes a writer's burst of messages in one wake-up when the writer
    blocks, instead of taking the CPU from it at each message. Its share of the CPU is
    unchanged. Threads started later inherit it from their creator. ``batch`` False:
    the default policy (SCHED_OTHER) instead.
    """
    policy = os.SCHED_BATCH if batch else os.SCHED_OTHER
    return _each_thread(lambda tid: os.sched_setscheduler(tid, policy, os.sched_param(0)))


def idle_scheduling() -> Optional[str]:
    """
    Run every thread of this process under SCHED_IDLE; return the error, if any.

    A SCHED_IDLE thread runs on the CPU time the other threads leave (its weight is 3,
    a nice-0 thread's 1,024) and any other thread that wakes preempts it at once. It can
    starve: leave it with :func:`batch_scheduling`, which needs :func:`can_leave_idle`.
    """
    return _each_thread(lambda tid: os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0)))


def can_leave_idle() -> bool:
    """
    Return whether a thread of this process may go from SCHED_IDLE back to SCHED_BATCH.

    Linux counts SCHED_IDLE as niceness 20: leaving it needs CAP_SYS_NICE (root) or an
    RLIMIT_NICE that allows the thread's niceness. Tried on a thread of its own, which
    then ends, so that no thread of the caller is left under SCHED_IDLE.
    """
    import threading
    allowed = []

    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
            allowed.append(True)
        except (OSError, AttributeError):
            allowed.append(False)
    thread = threading.Thread(target=probe, name='idle_probe')
    thread.start()
    thread.join()
    return allowed == [True]


def run_node(factory: Callable[[], Any], name: str, args=None, **defaults) -> int:
    """
    Run a node in the canonical main() style: init, build, spin, clean up; return the exit code.

    A ParameterError while the node is built is logged as one line and gives 2. The
    node may have a ``done`` future (spinning stops when it completes), an
    ``exit_code``, an ``executor_kind`` ('events' or 'single'), a ``spin_step(executor,
    timeout)`` run instead of ``executor.spin_once`` (the recorder takes its readers
    itself) and a ``finish(executor)`` called once spinning ends (a recorder drains and
    closes its bag there).
    ``defaults`` are parameter defaults placed before the user's args.
    SIGINT and SIGTERM end the spin loop cleanly (our own handlers, not rclpy's,
    which would shut the context down at once): before the node is destroyed,
    every publisher waits until its readers (a recorder) acknowledged what it
    sent, so a clean stop loses nothing.
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from quad_smc_nn.ros import dds
    dds.use_profile(os.environ)  # by hand too: no shared memory (dds.py), faster discovery
    rclpy.init(args=default_args(args, **defaults) if defaults else args,
               signal_handler_options=SignalHandlerOptions.NO)
    _STOP.clear()
    previous = {s: signal.signal(s, lambda signum, frame: _STOP.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = factory()
        executor = make_executor(kind=getattr(node, 'executor_kind', 'events'))
        executor.add_node(node)
        priority = getattr(node, 'realtime_priority', 0)
        if priority:
            error = set_fifo_priority(priority)
            if error:
                node.get_logger().warning(f'graph.realtime_priority {priority}: SCHED_FIFO '
                                          f'refused ({error}); the default scheduler runs on')
            else:
                node.get_logger().info(f'SCHED_FIFO priority {priority} for every thread')
        # Everything built so far lives as long as the node: out of the collector's sight,
        # a full collection (9 ms for the 35,000 objects of a node here) is no pause.
        gc.freeze()
        done = getattr(node, 'done', None)
        step = getattr(node, 'spin_step', None) or (
            lambda executor, timeout: executor.spin_once(timeout_sec=timeout))
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1.6 stalls timers here.
        while rclpy.ok() and not _STOP and not (done is not None and done.done()):
            step(executor, SPIN_TIMEOUT)
    except ParameterError as error:
        rclpy.logging.get_logger(name).error(str(error))
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            finish = getattr(node, 'finish', None)
            if finish is not None:
                finish(executor)
            for publisher in node.publishers:
                if hurried():
                    break  # a second signal: no waiting for the readers
                try:
                    publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
                except Exception:  # noqa: B902 (a context already shut down: nothing to wait for)
                    break
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return getattr(node, 'exit_code', 0)
