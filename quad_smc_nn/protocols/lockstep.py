"""
The sim node's rules (docs/graph.md): the lockstep handshake, command timeout, pacing.

- :class:`Handshake`: lockstep, the state of sample k waits for the command stamped with
  it; which command answers it, when the awaited state is sent again, when the wait
  times out and what follows (``lockstep_on_timeout``: hold the last command and step on,
  then a short grace per sample while the stall lasts; or wait on).
- :class:`CommandWatch`: no valid command for ``command_timeout`` s of sim time: the
  motors idle (0 rad/s) until the next one.
- :class:`Pacer`: realtime, the physics steps against absolute wall-clock deadlines,
  re-anchored when it falls too far behind.

Times: wall seconds from a monotonic clock the node passes in; sim seconds from the plant.
"""

import collections
from typing import Counter, NamedTuple, Optional

from quad_smc_nn.protocols import Say

RESEND_PERIOD = 0.1  # s wall: lockstep republishes the awaited state this often
HOLD_GRACE = 0.01  # s wall: lockstep 'hold', once timed out, waits this long per sample
MAX_LAG = 0.2  # s wall: realtime re-anchors its clock when this far behind

IGNORED, ANSWERED, BACK = 'ignored', 'answered', 'back'


class Look(NamedTuple):
    """What the lockstep watchdog does now."""

    resend: bool  # publish the awaited state (and its /clock) again
    timed_out: bool  # the wait for this sample's command timed out now
    stall_began: bool  # ... and it is the first sample of a stall (say it)
    waited: float  # s wall since the state went out
    advance: bool = False  # timed out, 'hold': step on with the command in force
    say: Optional[Say] = None  # the line of a stall that began


class Handshake:
    """
    Lockstep: which command answers the state sent, and what the wait for it does.

    :meth:`sent` when a state goes out; :meth:`command` for each valid command;
    :meth:`look` at each watchdog tick. A wait longer than ``lockstep_timeout`` (then, while
    commands stay away, ``hold_grace``) times out once per sample. Counts go to ``counts``
    under the node's diagnostic names.
    """

    def __init__(self, counts: Optional[Counter] = None, resend_period: float = RESEND_PERIOD,
                 hold_grace: float = HOLD_GRACE):
        self.counts = collections.Counter() if counts is None else counts
        self.resend_period, self.hold_grace = resend_period, hold_grace
        self.awaiting: Optional[int] = None  # stamp (ns) of the state whose command we wait for
        self.sent_stamp = 0  # stamp (ns) of the state sent last
        self.wait_start = self.last_send = 0.0
        self.timed_out = self.stalled = False

    def sent(self, stamp_ns: int, now: float) -> None:
        """Await the command of the state stamped ``stamp_ns``, sent at ``now``."""
        self.awaiting, self.sent_stamp = stamp_ns, stamp_ns
        self.wait_start = self.last_send = now
        self.timed_out = False

    def command(self, stamp_ns: int, running: bool = True) -> str:
        """Return IGNORED (an answer to a resent or earlier state), BACK or ANSWERED."""
        if not running or stamp_ns != self.awaiting:
            self.counts['ignored'] += 1
            return IGNORED
        self.counts['received'] += 1
        self.awaiting = None  # (answered once: a second copy of it is ignored)
        if self.stalled:
            self.stalled = False
            return BACK
        return ANSWERED

    def should_take(self, now: float) -> bool:
        """Return whether to look for a command that came without its doorbell."""
        return now - self.last_send > self.resend_period / 2

    def look(self, now: float, lockstep_timeout: float, on_timeout: str = 'hold') -> Look:
        """
        Return what to do at ``now`` while the awaited command has not come.

        ``on_timeout`` (``lockstep_on_timeout``): 'hold' steps on once timed out, 'wait'
        waits on; either way the first sample of a stall says so.
        """
        resend = now - self.last_send > self.resend_period
        if resend:
            self.last_send = now
            self.counts['lockstep_resends'] += 1
        waited = now - self.wait_start
        limit = self.hold_grace if self.stalled else lockstep_timeout
        if waited <= limit or self.timed_out:
            return Look(resend, False, False, waited)
        self.timed_out = True
        began, hold, line = not self.stalled, on_timeout == 'hold', None
        if began:
            self.stalled = True
            self.counts['lockstep_waits'] += 1
            action = 'holding the last command and stepping on' if hold else 'still waiting'
            line = Say('warning', f'lockstep: no command for t = {self.sent_stamp * 1e-9:.3f} '
                       f's after {waited:.2f} s wall ({action})')
        return Look(resend, True, began, waited, hold, line)


class CommandWatch:
    """
    The motors idle once no valid command came for ``command_timeout`` s of sim time.

    :meth:`applied` at each valid command (a line when it ends an idle spell), :meth:`look`
    before each step (a line once when the motors go idle: command 0 rad/s).
    """

    def __init__(self, counts: Optional[Counter] = None):
        self.counts = collections.Counter() if counts is None else counts
        self.idle = False
        self.last_command_time = 0.0

    def applied(self, t: float) -> Optional[Say]:
        """Record a valid command applied at sim time ``t``; say whether the motors resume."""
        self.last_command_time = t
        resumed, self.idle = self.idle, False
        return Say('info', f'commands resumed at t = {t:.3f} s') if resumed else None

    def look(self, t: float, command_timeout: float) -> Optional[Say]:
        """Return the line to say if the motors go idle now, at sim time ``t``; else None."""
        if self.idle or t - self.last_command_time <= command_timeout:
            return None
        self.idle = True
        self.counts['command_timeouts'] += 1
        return Say('warning', f'no valid command for {command_timeout:g} s (sim) at '
                   f't = {t:.3f} s: motors idle (0 rad/s)')


class Pacer:
    """
    Realtime: the wall-clock deadline of each physics step, from an anchor.

    Step n is due at ``anchor + n dt``. :meth:`delay` returns how long to sleep before the
    next step; more than ``max_lag`` behind (a starved process), the anchor moves so that
    the step is due now (counted as an overrun): the sim then runs slower than the wall
    for that moment rather than racing to catch up.
    """

    def __init__(self, dt: float, anchor: float, counts: Optional[Counter] = None,
                 max_lag: float = MAX_LAG):
        self.dt, self.anchor, self.max_lag = dt, anchor, max_lag
        self.counts = collections.Counter() if counts is None else counts
        self.steps = 0

    def delay(self, now: float) -> float:
        """Return the s to sleep before the next step, counted from ``now``."""
        self.steps += 1
        delay = self.anchor + self.steps * self.dt - now
        if delay < -self.max_lag:
            self.counts['overruns'] += 1
            self.anchor = now - self.steps * self.dt
        return max(delay, 0.0)
