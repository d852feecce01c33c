"""
How a command stops on SIGINT and SIGTERM (SPEC 9, "Stops"): one rule for every tool.

A signal handler only records the signal (:meth:`StopRule.received`: a list append, no
lock, no I/O); the order the signals came in is CPython's wake-up byte per signal
(``signal.set_wakeup_fd``, written by its C-level handler as each arrives), read outside
the handler: two signals that came while the main thread was in one long C call (a
``ray.wait``) had their Python handlers run in the order of their numbers, SIGINT
before an earlier SIGTERM. The command looks at the rule where it can stop cleanly
(:meth:`StopRule.check` raises :class:`StopRequested` there), and the rule says how:

- the first signal: stop in order: the flight in hand ends with its bag finalized,
  what finished is kept, nothing is half written (files go whole: quad_smc_nn/files.py);
- a second one (the user insists, or a supervisor's escalation): hurry, children are
  killed rather than waited for (``hurried``), and a half-finished bag is left as it is,
  readable up to its last complete chunk;
- the exit code is 128 + the first signal: 130 for SIGINT, 143 for SIGTERM;
- one line says what was kept and how to go on (:meth:`StopRule.line`).

SIGINT and SIGTERM are alike: to the command or to its whole process group (a
terminal's Ctrl-C, a CI timeout, ``systemctl stop``, a container stop), once or
repeatedly, at any moment of its life.
"""

import os
import signal
import threading
from typing import Callable, Dict, List, Optional

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_WAKEUP = 'wakeup'  # the key of the previous wake-up fd in what install() returns


class StopRequested(Exception):
    """A stop was asked: raised by :meth:`StopRule.check` where the command can stop."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f'stopped by {signal.Signals(self.signum).name}'


class StopRule:
    """The signals a command received, and what they ask of it."""

    def __init__(self):
        self.signals: List[int] = []
        self.arrived: List[int] = []  # the stop signals in the order they came (wake-up)
        self._wakeup: Optional[int] = None  # the reading end of the wake-up pipe, if set

    def received(self, signum: int, frame=None) -> None:
        """Record a signal: the whole of a handler's work."""
        self.signals.append(signum)

    def listen(self) -> int:
        """Open this rule's wake-up pipe; return its writing end (for set_wakeup_fd)."""
        read, write = os.pipe()
        os.set_blocking(read, False)
        os.set_blocking(write, False)
        self._wakeup = read
        return write

    def _read_wakeup(self, close: bool = False) -> None:
        """Note what the wake-up pipe holds (the arrival order); close it if asked."""
        if self._wakeup is None:
            return
        while True:
            try:
                data = os.read(self._wakeup, 256)
            except OSError:  # (nothing more: the non-blocking read's EAGAIN)
                break
            if not data:
                break
            self.arrived += [b for b in data if b in STOP_SIGNALS]
        if close:
            os.close(self._wakeup)
            self._wakeup = None

    def _first(self) -> int:
        """Return the first signal: in arrival order where the wake-up pipe says it."""
        self._read_wakeup()
        return self.arrived[0] if self.arrived else self.signals[0]

    @property
    def requested(self) -> bool:
        """Whether a stop was asked."""
        return bool(self.signals)

    @property
    def hurried(self) -> bool:
        """Whether a second signal asked for a short clean-up: kill, do not wait."""
        return len(self.signals) > 1

    @property
    def signum(self) -> Optional[int]:
        """Return the first signal received, None before any."""
        return self._first() if self.signals else None

    def code(self) -> int:
        """Return the exit code of the stop: 128 + the first signal (130, 143)."""
        if not self.signals:
            raise ValueError('no stop was asked')
        return 128 + int(self._first())

    def check(self) -> None:
        """Raise StopRequested if a stop was asked (called where stopping is clean)."""
        if self.signals:
            raise StopRequested(self._first())

    def grace(self, seconds: float) -> float:
        """Return how long to wait for a child to stop by itself: none once hurried."""
        return 0.0 if self.hurried else seconds

    def line(self, tool: str, kept: str, resume: str = '') -> str:
        """Return the one line of the stop: '<tool>: stopped by SIGTERM; <kept>; <resume>'."""
        name = signal.Signals(self._first()).name if self.signals else 'a signal'
        return f'{tool}: stopped by {name}; {kept}' + (f'; {resume}' if resume else '')


def install(rule: StopRule, handler: Optional[Callable] = None) -> Dict[object, object]:
    """
    Route SIGINT and SIGTERM to ``rule`` (or ``handler``); return what was there before.

    ``rule`` also gets the process's wake-up pipe (the order of arrival). From the main
    thread only (Python's rule for signal handlers and the wake-up fd).
    """
    previous: Dict[object, object] = {
        s: signal.signal(s, handler or rule.received) for s in STOP_SIGNALS}
    if handler is None:
        write = rule.listen()
        previous[_WAKEUP] = (signal.set_wakeup_fd(write, warn_on_full_buffer=False), write,
                             rule)
    return previous


def restore(previous: Dict[object, object]) -> None:
    """Put back the handlers and the wake-up fd :func:`install` returned."""
    for key, handler in previous.items():
        if key == _WAKEUP:
            before, write, rule = handler
            signal.set_wakeup_fd(before)
            os.close(write)
            rule._read_wakeup(close=True)  # (what came is kept in rule.arrived)
        else:
            signal.signal(key, handler)


def for_process() -> StopRule:
    """
    Return the stop rule of this process, SIGINT and SIGTERM routed to it for good.

    A command's ``main`` calls this first: its handlers then stay until the process
    ends (restored, a signal in the last moments would raise KeyboardInterrupt).
    """
    rule = StopRule()
    install(rule)
    return rule


def aside(call: Callable, *args, **kwargs):
    """
    Return ``call(*args, **kwargs)``, run in a thread of its own that takes no stop signal.

    For a library call that would take this command's signals from it. ``ray.init`` set
    its own Python SIGTERM handler (``sys.exit(15)``, raised in the middle of its start,
    which then crashed the command at exit: exit -11) and does so only when called from
    the main thread; the threads it starts inherit the calling thread's signal mask. Run
    aside, it leaves this command's handlers as they are, and its threads never take
    SIGINT or SIGTERM. The main thread waits; a signal meanwhile is recorded by this
    command's handler, at once if the main thread took it, else when the call returns
    (the rule is looked at after the call). The call's exception is raised here.
    """
    outcome: Dict[str, object] = {}

    def run():
        try:
            outcome['value'] = call(*args, **kwargs)
        except BaseException as err:  # given to the caller
            outcome['error'] = err

    worker = threading.Thread(target=run, name=f'aside-{getattr(call, "__name__", "call")}')
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        worker.start()  # (its mask is this one, inherited)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    while worker.is_alive():  # woken every 50 ms: a signal this thread took is handled then
        worker.join(0.05)  # (a wait for a lock is not always cut short by one)
    if 'error' in outcome:
        raise outcome['error']
    return outcome.get('value')
