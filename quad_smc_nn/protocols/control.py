"""
The controller node's rules (SPEC 9): which state it answers, and with which reference.

- :class:`StateAdmission`: each state by its sample index and its age against /clock:
  answered again (a resend of the one answered), dropped (older than the one answered,
  ahead of /clock, stale) or answered; it counts each case and the superseded states.
- :class:`StallClock`: realtime, the /clock a state is judged against after this node
  stalled (frozen or starved), when the middleware hands on queued ticks oldest first.
- :class:`ReferenceBook`: the references by sample and the one a state gets: its own, in
  realtime a recent one extrapolated, else none (the node holds position).
- :class:`StateWatch`: no state for longer than the state timeout (the node stops
  commanding), and when they are back.
- :class:`ReferenceWait`: lockstep, the state whose reference has not come: looked for
  briefly, then pending until it comes or ``reference_wait`` s of wall time passed.
- :class:`PositionHold`: without a usable reference, the position to hold, and when
  tracking resumes.
- :func:`diagnostics` and :func:`summary`: what /diagnostics and the last log line say.

Times are seconds (sim time from the stamps and /clock, wall time from a monotonic clock
the node passes in); sample indices count control periods (``topics.sample_index``).
"""

import collections
from typing import Callable, Counter, Dict, Iterable, Optional, Tuple

from quad_smc_nn.core.state import PSI, X, Y, Z
from quad_smc_nn.core.trajectories import Hover
from quad_smc_nn.protocols import Say

# A node that did not look at /clock for STALL s (wall: it was frozen or starved) reads it
# again for FRESH_CLOCK s (ros/clock_reader.py ``ClockReader.fresh``): the ticks queued in
# the middleware meanwhile are handed on oldest first, so the first read may give one.
STALL, FRESH_CLOCK = 0.05, 0.005
# After a stall, states are also judged against the sim time the wall time allows for this
# long (s): the middleware hands on the states and ticks queued meanwhile oldest first.
RECOVERY = 0.1
KEPT_REFERENCES = 512  # references kept by sample (trajectory_node.lead: up to 0.25 s ahead)
# Lockstep, a state whose reference has not come: look again for this long (s, wall), then
# leave it pending (the watchdog looks every 0.05 s, until controller_node.reference_wait).
REFERENCE_POLL = 0.005

REPEAT, OLD, FUTURE, STALE, ANSWER = 'repeat', 'old', 'future', 'stale', 'answer'


class StateAdmission:
    """
    Which state is answered: fed each state's sample index, stamp and the /clock.

    :meth:`arrived` first (by index alone: REPEAT the command of the sample answered, a
    resend of the sim while it waits; OLD, older than it; None, go on), then :meth:`judge`
    with the state's age (FUTURE, more than ``state_timeout`` plus two periods ahead of
    /clock: answering it would make every later state look old and stop the graph;
    STALE, older than ``state_timeout``; ANSWER). :meth:`answered` records the command
    sent. Counts go to ``counts`` under the node's diagnostic names.
    """

    def __init__(self, period: float, counts: Optional[Counter] = None):
        self.period = period
        self.counts = collections.Counter() if counts is None else counts
        self.answered_index = -1
        self.newest = -1  # newest sample index judged (the skipped ones between: superseded)
        self.last_state_time: Optional[float] = None  # stamp of the newest judged (s)

    def arrived(self, index: int) -> Optional[str]:
        """Return REPEAT, OLD or None (judge it) for a state of sample ``index``."""
        if index == self.answered_index >= 0:
            self.counts['repeated_states'] += 1
            return REPEAT
        if index < self.answered_index:
            self.counts['old_states'] += 1
            return OLD
        return None

    def judge(self, index: int, stamp: float, now: float, state_timeout: float) -> str:
        """Return FUTURE, STALE or ANSWER for a state stamped ``stamp`` at /clock ``now``."""
        age = now - stamp
        if age < -(state_timeout + 2.0 * self.period):
            self.counts['future_states'] += 1
            return FUTURE
        if self.newest >= 0 and index > self.newest + 1:
            self.counts['superseded_states'] += index - self.newest - 1
        self.newest = max(self.newest, index)
        self.counts['states'] += 1
        self.last_state_time = stamp
        if age > state_timeout:
            self.counts['stale_states'] += 1
            return STALE
        return ANSWER

    def answered(self, index: int) -> None:
        """Record that the command of sample ``index`` went out."""
        self.answered_index = index
        self.counts['commands'] += 1


class StallClock:
    """
    Realtime: the /clock (ns) a state is judged against, a moment after this node stalled.

    After a freeze the states and ticks queued in the middleware are handed on oldest
    first: judged against a /clock of the same age, an old state would look fresh. So
    when the wall time since the previous state exceeds ``stall``, the clock is read again
    (``fresh``, given the clock read so far, returns a newer one: ClockReader.fresh), and
    for ``recovery`` s states are judged against at least the /clock of the last state
    before the stall plus the wall time since: as far as a realtime sim's time can have
    gone on meanwhile. (A sim stalled too has its states of those seconds look old: they
    go unanswered, and it holds the last command meanwhile.)
    """

    def __init__(self, stall: float = STALL, recovery: float = RECOVERY):
        self.stall, self.recovery = stall, recovery
        self.last_wall: Optional[float] = None  # wall time of the previous state (s)
        self.last_clock_ns = 0  # the /clock the previous state was judged by
        self.before_stall = (0, 0.0)  # (/clock ns, wall s) of the last state before it
        self.recovering_until = 0.0

    def now(self, clock_ns: int, wall: float, fresh: Callable[[int], int]) -> int:
        """Return the /clock (ns) to judge a state by that came at ``wall``."""
        if self.last_wall is not None and wall - self.last_wall > self.stall:
            self.before_stall = (self.last_clock_ns, self.last_wall)
            self.recovering_until = wall + self.recovery
            clock_ns = fresh(clock_ns)
        self.last_wall, self.last_clock_ns = wall, clock_ns
        if wall < self.recovering_until:
            then_ns, then_wall = self.before_stall
            return max(clock_ns, then_ns + int((wall - then_wall) * 1e9))
        return clock_ns


class ReferenceBook:
    """
    The references by sample index, the newest ``kept``; the one a state of a sample gets.

    :meth:`for_sample`: the sample's own; else, realtime, the newest older one no more
    than ``reference_timeout`` s older, extrapolated to the sample (EXTRAPOLATE, with its
    age); else None (lockstep waits for it; realtime holds position).
    """

    def __init__(self, period: float, kept: int = KEPT_REFERENCES):
        self.period, self.kept = period, kept
        self.references: Dict[int, object] = collections.OrderedDict()

    def add(self, index: int, reference) -> None:
        """Keep ``reference`` for sample ``index``, forgetting the oldest beyond ``kept``."""
        self.references[index] = reference
        while len(self.references) > self.kept:
            self.references.popitem(last=False)

    def exact(self, index: int):
        """Return the reference of sample ``index``, or None."""
        return self.references.get(index)

    def recent(self, index: int, reference_timeout: float):
        """Return (the newest reference up to sample ``index``, its age in s), or None."""
        older = [k for k in self.references if k <= index]
        if not older:
            return None
        age = (index - max(older)) * self.period
        return (self.references[max(older)], age) if age <= reference_timeout else None


class StateWatch:
    """
    Whether the states stopped: fed the sim time of the newest state and of /clock.

    :meth:`look` returns 'missing' once when /clock is more than ``state_timeout`` s past
    the newest state (the node stops commanding and says so), 'back' once when it is not
    any more, and None otherwise.
    """

    def __init__(self, counts: Optional[Counter] = None):
        self.counts = collections.Counter() if counts is None else counts
        self.missing = False

    def look(self, newest_state: Optional[float], now: float, state_timeout: float):
        """Return 'missing', 'back' or None at /clock ``now`` (s)."""
        if newest_state is None:
            return None
        behind = now - newest_state
        if behind > state_timeout and not self.missing:
            self.missing = True
            self.counts['state_timeouts'] += 1
            return 'missing'
        if behind <= state_timeout and self.missing:
            self.missing = False
            return 'back'
        return None


class ReferenceWait:
    """
    Lockstep: the state whose reference has not come, until it comes or times out.

    :meth:`poll` looks for it for ``poll`` s of wall time (in the state's callback: the
    reference is usually a moment behind); then :meth:`wait` leaves the state pending,
    :meth:`came` hands it back when the reference of its sample comes, and
    :meth:`timed_out` when more than ``reference_wait`` s of wall time passed without it
    (the node then holds position). ``pending``: (sample index, state, wall time) or None.
    """

    def __init__(self, counts: Optional[Counter] = None, poll: float = REFERENCE_POLL):
        self.counts = collections.Counter() if counts is None else counts
        self.poll_time = poll
        self.pending: Optional[tuple] = None

    def poll(self, index: int, references: ReferenceBook, take: Callable[[], object],
             wall: Callable[[], float], sleep: Callable[[float], None]):
        """
        Return the reference of sample ``index`` if it comes within poll s, else None.

        Every poll / 50 s of ``wall`` time, ``take`` hands on the references queued.
        """
        deadline = wall() + self.poll_time
        while wall() < deadline:
            sleep(self.poll_time / 50.0)
            take()
            if references.exact(index) is not None:
                return references.exact(index)
        return None

    def wait(self, index: int, state, wall: float) -> None:
        """Leave ``state`` of sample ``index`` pending from wall time ``wall`` (s)."""
        self.pending = (index, state, wall)
        self.counts['reference_waits'] += 1

    def came(self, index: int):
        """Return the state that the reference of sample ``index`` answers, or None."""
        if self.pending is None or self.pending[0] != index:
            return None
        state, self.pending = self.pending[1], None
        return state

    def timed_out(self, wall: float, reference_wait: float) -> Optional[Tuple[int, object]]:
        """Return (index, state) of the pending state if it waited too long at ``wall``."""
        if self.pending is None or wall - self.pending[2] <= reference_wait:
            return None
        (index, state, _), self.pending = self.pending, None
        self.counts['reference_timeouts'] += 1
        return index, state


class PositionHold:
    """
    Without a usable reference: hold the position of the state it went missing at.

    :meth:`reference` is fed each answered state (its time, the state, its reference or
    None) and returns the reference to fly and what to say, if anything: a warning when
    the hold begins (counted as ``holds``), the same hold meanwhile, and a line when a
    reference is back and tracking resumes.
    """

    def __init__(self, counts: Optional[Counter] = None):
        self.counts = collections.Counter() if counts is None else counts
        self.held = None  # the Reference held, or None

    @property
    def holding(self) -> bool:
        """Whether a position is held now."""
        return self.held is not None

    def reference(self, t: float, state, reference) -> Tuple[object, Optional[Say]]:
        """Return (the reference to fly at ``t`` s, a Say or None)."""
        if reference is not None:
            if self.held is None:
                return reference, None
            self.held = None
            return reference, Say('info', f'reference back at t = {t:.3f} s: tracking again')
        if self.held is not None:
            return self.held, None
        self.held = Hover(state[X], state[Y], state[Z], state[PSI]).sample(0.0)
        self.counts['holds'] += 1
        return self.held, Say('warning', f'no usable reference for t = {t:.3f} s: holding '
                              f'position ({state[X]:.2f}, {state[Y]:.2f}, {state[Z]:.2f}) m')


DIAGNOSED = ('states', 'commands', 'superseded_states', 'repeated_states', 'old_states',
             'stale_states', 'future_states', 'references_rejected', 'reference_waits',
             'reference_timeouts', 'extrapolated_references', 'holds', 'state_timeouts')


def diagnostics(time_mode: str, holding: bool, missing: bool, counts: Counter, source,
                refused: int, gains: Iterable[Tuple[str, float]]) -> Tuple[str, bool, dict]:
    """Return the controller's /diagnostics status: (message, warn, values)."""
    values = {'time_mode': time_mode, 'holding_position': str(holding),
              'state_missing': str(missing)}
    values.update({k: str(counts[k]) for k in DIAGNOSED})
    values.update(reference_source=source, references_refused=str(refused))
    values.update({n: f'{v:.6g}' for n, v in gains})
    message = 'holding position' if holding else 'no state' if missing else 'tracking'
    return message, holding or missing, values


def summary(counts: Counter, source: Optional[str], sources: str) -> str:
    """Return the line that says what the flight was (``sources``: the arbiter's summary)."""
    c = counts
    return (f'states answered {c["commands"]}, skipped {c["superseded_states"]} (superseded '
            f'by a newer one), stale {c["stale_states"]}, future {c["future_states"]}, '
            f'repeated {c["repeated_states"]}; references extrapolated '
            f'{c["extrapolated_references"]}, position holds {c["holds"]}, references '
            f'rejected {c["references_rejected"]}; reference source {source or "none"}, '
            f'{sources}')
