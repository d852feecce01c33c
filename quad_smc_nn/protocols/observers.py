"""
What the graph's writers do about their readers (SPEC 9: no observer holds the control path).

- :class:`ObserverGate`: lockstep's owner of time lets its readers catch up every so
  many samples, so that no keep-all writer of the graph reaches its resource limit
  (where the middleware would refuse a publish); docs/graph.md, "Observers".
- :class:`StallWatch`: when a wait (a publish the middleware holds, a gate that stays
  shut) is said: once per stall, after a delay, and once more when it ends.
"""

from typing import Optional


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
