"""
What the graph's writers do about their readers (SPEC 9: no observer holds the control path).

- :class:`ObserverGate`: lockstep's owner of time lets its readers catch up every so
  many samples, so that no keep-all writer of the graph reaches its resource limit
  (where the middleware would refuse a publish); docs/graph.md, "Observers".
- :class:`StallWatch`: when a wait (a publish the middleware holds, a gate that stays
  shut) is said: once per stall, after a delay, and once more when it ends.
- :class:`ReaderGate`: the two together, as the sim node uses them: the sample held at
  the gate, and the lines of a wait for the readers.
"""

from typing import Callable, Optional

from quad_smc_nn.protocols import Say


class ObserverGate:
    """
    Lockstep: every ``every`` samples the sim waits until its readers acknowledged all.

    The graph's lockstep writers keep all (ros/topics.py) up to the Fast DDS profile's
    resource limit; each publishes about one sample per control sample (the trajectory
    node's resends while the graph waits: at most a lead's worth per 0.1 s). A gate well
    below the limit keeps every writer below it, so the reader that lags (a frozen
    recorder) holds the owner of time, not a writer in the middle of the chain (a
    trajectory node stuck in a publish would leave the controller without references).
    """

    def __init__(self, every: int):
        if every < 1:
            raise ValueError(f'the gate opens every sample at most, not every {every}')
        self.every = every

    def due(self, sample: int) -> bool:
        """Return whether the readers must have caught up before sample ``sample`` goes out."""
        return sample > 0 and sample % self.every == 0


class StallWatch:
    """
    Say a wait once it lasts ``after`` seconds, and its end; say nothing of a short one.

    Fed the wall time at each look while waiting (:meth:`waiting`) and when the wait ends
    (:meth:`ended`); each returns the line to say, or None.
    """

    def __init__(self, what: str, after: float):
        self.what, self.after = what, after
        self.since: Optional[float] = None
        self.said = False
        self.stalls = 0  # waits that were said

    def waiting(self, now: float, detail: str = '') -> Optional[str]:
        """Return the line to say now that the wait goes on at ``now`` (once per stall)."""
        if self.since is None:
            self.since = now
        if self.said or now - self.since < self.after:
            return None
        self.said = True
        self.stalls += 1
        return f'{self.what} for {now - self.since:.1f} s{f" ({detail})" if detail else ""}'

    def ended(self, now: float) -> Optional[str]:
        """Return the line to say now that the wait ended at ``now`` (if it was said)."""
        line = (f'{self.what}: went on after {now - self.since:.1f} s'
                if self.said and self.since is not None else None)
        self.since, self.said = None, False
        return line


class ReaderGate:
    """
    Lockstep: the sample due at the gate is held until the readers acknowledged all.

    :meth:`hold` after each step (True: the sample waits, held as given); :meth:`looked`
    with each answer of the writers (acknowledged or not: the line to say, if any);
    :meth:`release` hands the held sample back once they have.
    """

    WHAT = 'lockstep: the flight waits for the readers of its streams to take what they were sent'

    def __init__(self, every: int, after: float = 1.0):
        self.gate, self.watch = ObserverGate(every), StallWatch(self.WHAT, after)
        self.held = None

    def hold(self, sample: int, held) -> bool:
        """Return whether sample ``sample`` waits at the gate (then ``held`` is kept)."""
        if not self.gate.due(sample):
            return False
        self.held = held
        return True

    def looked(self, acknowledged: bool, now: float,
               readers: Callable[[], str] = str) -> Optional[Say]:
        """Return the line to say now that the readers have (or have not) acknowledged all."""
        if acknowledged:
            line = self.watch.ended(now)
            return None if line is None else Say('info', line)
        line = self.watch.waiting(now, readers())
        return None if line is None else Say('warning', line)

    def release(self):
        """Return the held sample and hold none."""
        held, self.held = self.held, None
        return held
