"""
What a run came to, and its exit code (docs/graph.md, "Exit codes").

One rule for every command that flies: the first that applies of

- 130 / 143: stopped by SIGINT / SIGTERM (128 + the signal's number, as a shell says it);
- 2: bad input, refused before anything flew (a flag, a file, the disk's free space);
- 1: the flight failed: a node of the flight died, the graph never connected, the
  vehicle fell or its state stopped being finite;
- 3: the flight is complete but its record is not: the bag lacks messages (a recorder
  that fell behind further than the writers keep, was killed, or found the disk full);
  in lockstep, whose flight waits for its recorder, a recorder that cannot go on stops
  the flight, which is then cut short at the time the line says;
- 0: flight and record complete.

An observer's fault (the recorder's, a viewer's) is never a flight failure.
"""

import signal
from typing import List, Optional

COMPLETE, FLIGHT_FAILED, BAD_INPUT, RECORD_INCOMPLETE = 0, 1, 2, 3


def signal_code(signum: int) -> int:
    """Return the exit code of a stop by ``signum`` (128 + its number: 130, 143)."""
    return 128 + int(signum)


class Outcome:
    """The facts of one run (or of a study's runs), and the exit code they give."""

    def __init__(self):
        self.signal: Optional[int] = None
        self.bad_input: Optional[str] = None
        self.flight_failures: List[str] = []
        self.record_problems: List[str] = []

    def stopped(self, signum: int) -> None:
        """Note a stop asked by a signal (the first one counts)."""
        if self.signal is None:
            self.signal = signum

    def refused(self, reason: str) -> None:
        """Note input refused before anything flew."""
        self.bad_input = reason

    def flight_failed(self, reason: str) -> None:
        """Note a failed flight."""
        self.flight_failures.append(reason)

    def record_incomplete(self, reason: str) -> None:
        """Note a record that lacks messages (its flight may be complete)."""
        self.record_problems.append(reason)

    def code(self) -> int:
        """Return the exit code of the facts noted (the module's rule)."""
        if self.signal is not None:
            return signal_code(self.signal)
        if self.bad_input is not None:
            return BAD_INPUT
        if self.flight_failures:
            return FLIGHT_FAILED
        if self.record_problems:
            return RECORD_INCOMPLETE
        return COMPLETE

    def describe(self) -> str:
        """Return what the code means, in a few words."""
        code = self.code()
        if self.signal is not None:
            return f'stopped by {signal.Signals(self.signal).name}'
        return {BAD_INPUT: 'bad input', FLIGHT_FAILED: 'flight failed',
                RECORD_INCOMPLETE: 'flight complete, record incomplete',
                COMPLETE: 'flight and record complete'}[code]
